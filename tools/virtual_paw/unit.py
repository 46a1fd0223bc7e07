"""One physical paw: the manufacturing variation a unit seed draws.

Two paws cast from the same mould still differ: the inked lattice is placed by hand, the LEDs and
the camera module are glued in with some play, the silicone batch cures a little softer or harder.
:class:`Unit` draws all of it from one integer so a dataset, a test or the emulator can name the
paw it was made with (``unit_seed`` in the dataset manifest).
"""
import numpy as np

SEED_TAG = 0x7AC3  # keeps unit streams apart from scenario seeds that share the same integer


class Unit:
    """Physical parameters of paw number ``seed`` (all lengths in image pixels at 240x160).

    Attributes (ranges are the manufacturing spread):

    - ``lattice_pitch`` 10.5..13.5 px, ``lattice_angle`` -4..4 deg, ``jitter`` 0.2..0.8 px (std of
      each dot's placement error), ``missing_fraction`` 0..4 % of dots without ink;
    - ``dot_radius`` 0.20..0.27 x pitch, ``ink_contrast`` 0.55..0.85 (1 = black ink), per-dot spread
      of both;
    - ``led_brightness`` 175..225 DN, ``led_asymmetry`` -0.35..0.35 (left/right LED ratio - 1);
    - ``camera_offset`` +-8 px, ``camera_rotation`` +-8 deg, ``camera_scale`` 0.95..1.05,
      ``focus_blur`` 1.2..2.4 px (edge-spread width of a dot);
    - ``stiffness`` 0.8..1.2 (silicone modulus relative to nominal Shore 10A);
    - ``mic_gain`` 0.7..1.4 (microphone sensitivity and PDM gain).
    """

    def __init__(self, seed=0):
        self.seed = int(seed)
        rng = np.random.default_rng([SEED_TAG, self.seed])
        self.lattice_pitch = rng.uniform(10.5, 13.5)
        self.lattice_angle = rng.uniform(-4.0, 4.0)
        self.jitter = rng.uniform(0.2, 0.8)
        self.missing_fraction = rng.uniform(0.0, 0.04)
        self.dot_radius = rng.uniform(0.20, 0.27) * self.lattice_pitch
        self.ink_contrast = rng.uniform(0.55, 0.85)
        self.led_brightness = rng.uniform(175.0, 225.0)
        self.led_asymmetry = rng.uniform(-0.35, 0.35)
        self.camera_offset = rng.uniform(-8.0, 8.0, 2)
        self.camera_rotation = rng.uniform(-8.0, 8.0)
        self.camera_scale = rng.uniform(0.95, 1.05)
        self.focus_blur = rng.uniform(1.2, 2.4)
        self.stiffness = rng.uniform(0.8, 1.2)
        self.mic_gain = rng.uniform(0.7, 1.4)
        # Seed for the per-dot draws (placement error, ink, missing dots) and fixed-pattern noise.
        self.pattern_seed = int(rng.integers(2**31))

    def describe(self):
        """The drawn parameters as a plain dict (for manifests and reports)."""
        return {k: (v.round(3).tolist() if isinstance(v, np.ndarray) else
                    (round(v, 4) if isinstance(v, float) else v))
                for k, v in vars(self).items()}

    def __repr__(self):
        return "Unit(%d)" % self.seed
