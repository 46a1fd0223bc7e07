"""The emulator's ``virtual:stand`` stimulus: the foot in the air, then the robot standing on it.

``virtual:stand[,unit=U,seed=S,fz=N,air=A,before=B,terrain=NAME,camera=P,acoustics=P]``
(:func:`make`): what a new paw sees while its force gain is fitted from the robot standing
(``python -m tools.train gain --csv``, README "Bringing up a new paw" step 3):

- ``before`` seconds (default 0) standing at the load from boot (a paw booted with the robot
  standing: its boot reference is taken under load), then the lift-off;
- ``air`` seconds (default 1.5) with the foot in the air, unloaded and flat: the robot's tare
  (``tools.swing_tare.SwingTare``, sent one frame period after the lift-off; the take needs K = 8
  still frames, 186 ms);
- the touch-down, then standing still at ``fz`` N (default 90) for as long as the run lasts,
  with a standing robot's sway, shear and load fluctuation: the poses of
  :func:`standing` (the ``--unit`` path's), the first frame after the
  touch-down its frame 0 and so on at 43 FPS, so the stand's first F frames are the poses that
  ``gain --unit U --loads N --seed S --frames F`` renders. The load rises (and falls at a
  lift-off) over ``TOUCH_US``, two frame periods, on a half cosine.

The microphone is the walk's (:class:`tools.virtual_paw.microphone.Stream`: background noise
and the unit's gain) with one impact, at the touch-down, on ``terrain`` (default: one drawn
from the seed) with a log-normal strength as the walk's touch-downs; standing makes no other
sound. ``gait`` is the contact schedule as :class:`tools.virtual_paw.gait.Gait` shows it to the
robot's tare (``steps`` t0 / stance, ``step_index``, ``touchdowns``, ``horizon_us``, ``pose``):
one swing, from the lift-off to the touch-down, so ``tools.emulate`` tares in it by default.
Everything is deterministic for the parameters and generated lazily (any run length).
"""
import math

import numpy as np

from host_emulator.stimulus import StimulusError
from tools.dataset import TERRAINS
from tools.virtual_paw.camera import Camera
from tools.virtual_paw.gait import FPS, FRAME_US, POSE
from tools.virtual_paw.microphone import SAMPLE_RATE, Stream, draw_strength
from tools.virtual_paw.seeding import Streams

# a standing robot: the body sways (roll, pitch within +-SWAY_DEG), the feet carry a little
# shear (fx, fy within +-SHEAR of the load) and the load fluctuates (+-FLUCT, plus NOISE rms)
SWAY_DEG = 1.5
SHEAR = 0.03
FLUCT = 0.02
NOISE = 0.005
STANDING_TAG = 0x57A4       # keeps the standing draws apart from other streams of a seed


def standing(loads, frames, seed=0):
    """(poses (n, 6) fx, fy, fz, roll, pitch, yaw; the load of each frame (n,)): ``frames``
    frames at 43 FPS standing at each load in turn, foot flat with a slow sway, each block of
    its own stream (seed, STANDING_TAG, block)."""
    poses, load = [], []
    t = np.arange(frames) / FPS
    for j, L in enumerate(loads):
        rng = np.random.default_rng([int(seed), STANDING_TAG, j])
        f = rng.uniform(0.2, 0.6, 5)        # Hz: body sway, shear and load fluctuation
        ph = rng.uniform(0.0, 2 * np.pi, 5)
        wave = np.sin(2 * np.pi * f[:, None] * t[None] + ph[:, None])
        block = np.zeros((frames, 6))
        block[:, 0] = SHEAR * L * wave[0]
        block[:, 1] = SHEAR * L * wave[1]
        block[:, 2] = L * (1.0 + FLUCT * wave[2] + NOISE * rng.standard_normal(frames))
        block[:, 3] = SWAY_DEG * wave[3]
        block[:, 4] = SWAY_DEG * wave[4]
        poses.append(block)
        load.append(np.full(frames, float(L)))
    return np.concatenate(poses), np.concatenate(load)


FZ = 90.0                   # N: the default load
AIR_S = 1.5                 # s: the default unloaded phase (hello at 0.54 s on 4.4, 0.52 on 4.6)
TOUCH_US = 2 * FRAME_US     # the load's rise at a touch-down (and fall at a lift-off)
FAR_US = 1e15               # "never": the stance that lasts the run
STAND_TAG = 0x57A0          # the touch-down's terrain and strength stream of a seed


def _ramp(u):
    """0 -> 1 on a half cosine over u in 0..1 (clipped)."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(u, 0.0, 1.0))


class Schedule:
    """The stand's contact schedule and poses: loaded up to ``before_us`` (if > 0), lifted
    over TOUCH_US, in the air to ``down_us``, then standing; poses of
    :func:`standing` at ``fz`` and ``seed``, times the load envelope."""

    def __init__(self, fz, seed, before_us, air_us, terrain, strength):
        self.fz, self.seed, self.before_us = float(fz), int(seed), float(before_us)
        self.off_us = before_us + TOUCH_US if before_us > 0 else 0.0
        self.down_us = self.off_us + air_us
        # step 0: the boot (a stance of before_us, or none), step 1: the stand, step 2: never
        self.steps = {"t0": np.array([0.0, self.down_us, FAR_US]),
                      "stance": np.array([self.off_us, FAR_US, FAR_US])}
        self.step_terrain = [terrain] * 3
        self._touchdown = (int(self.down_us), terrain, float(strength))
        self._poses = np.zeros((0, 6))

    def horizon_us(self):
        return int(self.down_us)

    def step_index(self, t_us):
        """Index of the last step that began at or before ``t_us`` (0 until the touch-down)."""
        return int(np.searchsorted(self.steps["t0"], t_us, side="right")) - 1

    def touchdowns(self, until_us, start=0):
        """[(t_us, terrain, strength)] of the touch-down if at or before ``until_us``."""
        return [self._touchdown][start:] if self._touchdown[0] <= until_us else []

    def envelope(self, t):
        """The share of the load on the foot at device time(s) ``t`` (us), 0..1."""
        t = np.asarray(t, np.float64)
        w = _ramp((t - self.down_us) / TOUCH_US)
        if self.before_us > 0:
            w = np.where(t < self.off_us, 1.0 - _ramp((t - self.before_us) / TOUCH_US), w)
        return w

    def _standing(self, k):
        """Standing poses (n, 6) up to frame index max(k), generated in doubling blocks
        (standing's streams give the same first frames whatever the length)."""
        need = int(np.max(k)) + 1
        if need > len(self._poses):
            n = max(need, 2 * len(self._poses), 256)
            self._poses = standing([self.fz], n, self.seed)[0]
        return self._poses[k]

    def pose(self, t_us):
        """(poses (..., 6) fx, fy, fz, roll, pitch, yaw in the paw frame, stance (...) bool) at
        device time(s) ``t_us``: standing frame k, k the frame periods since the touch-down
        (since boot before it), times the envelope (flat and unloaded in the air)."""
        t = np.asarray(t_us, np.float64)
        since = np.where(t >= self.down_us, t - self.down_us, t)    # the stand, or the boot's
        k = np.maximum(np.floor(since / FRAME_US), 0).astype(np.int64)
        w = self.envelope(t)
        return self._standing(k) * w[..., None], w > 0


class Stimulus:
    """Frames, audio and ground truth of one stand (see :func:`make`)."""

    def __init__(self, unit=0, seed=0, fz=FZ, air=AIR_S, before=0.0, terrain=None,
                 camera="default", acoustics="default"):
        self.unit, self.seed, self.fz = int(unit), int(seed), float(fz)
        rng = np.random.default_rng([STAND_TAG, self.seed])
        drawn = TERRAINS[int(rng.integers(len(TERRAINS)))]
        self.terrain = terrain or drawn
        self.camera = Camera(self.unit, preset=camera)
        self.gait = Schedule(fz, seed, before * 1e6, air * 1e6, self.terrain, draw_strength(rng))
        onset = int(round(self.gait.down_us * SAMPLE_RATE / 1e6))
        event = [(onset, self.terrain, self.gait.touchdowns(FAR_US)[0][2])]
        self.microphone = Stream(self.seed, lambda until: event if onset <= until else [],
                                 gain=self.camera.unit.mic_gain, acoustics=acoustics)
        self._streams = Streams((self.seed, 1))

    def frame(self, index, t_us):
        """Camera frame (160, 240) uint8 completed at device time ``t_us``."""
        pose = self.gait.pose(float(t_us))[0]
        return self.camera.render(*pose, rng=self._streams.at(index))

    def audio(self, start_sample, n):
        """Microphone samples ``start_sample .. + n`` as int16 (n,)."""
        return self.microphone.read(int(start_sample), int(n))

    def truth_row(self, index, t_us):
        """Ground truth of frame ``index``: t_us, paw-frame force (N), orientation (deg),
        impact (1 if the touch-down falls in this frame's period, ending at t_us), terrain."""
        row = {"t_us": int(t_us)}
        row.update(zip(POSE, self.gait.pose(float(t_us))[0].tolist()))
        row["impact"] = int(t_us - FRAME_US < self.gait.down_us <= t_us)
        row["terrain"] = self.terrain
        return row

    def impacts(self):
        """The touch-down: [(t_us onset, terrain)]."""
        return [(t, terrain) for t, terrain, _ in self.gait.touchdowns(FAR_US)]


def checked(opts, spec):
    """``opts`` of a ``virtual:stand`` spec with each value checked: StimulusError naming the
    option and ``spec`` on a bad one."""
    out = dict(opts)

    def bad(key, want):
        raise StimulusError("stimulus %r: %s=%s: %s" % (spec, key, opts[key], want))

    for key in ("unit", "seed"):
        if key in opts and not (isinstance(opts[key], int) and opts[key] >= 0):
            bad(key, "a non-negative integer")
    for key, ok, want in (("fz", lambda v: v > 0, "the load in N, > 0"),
                          ("air", lambda v: v > 0, "seconds in the air, > 0"),
                          ("before", lambda v: v >= 0, "seconds standing before, >= 0")):
        if key in opts:
            v = opts[key]
            if not (isinstance(v, (int, float)) and math.isfinite(v) and ok(v)):
                bad(key, want)
            out[key] = float(v)
    if "terrain" in opts and opts["terrain"] not in TERRAINS:
        bad("terrain", "one of %s" % ", ".join(TERRAINS))
    return out


def make(unit=0, seed=0, fz=FZ, air=AIR_S, before=0.0, terrain=None, camera="default",
         acoustics="default"):
    """The ``virtual:stand[,unit=U,seed=S,fz=N,air=A,before=B,terrain=NAME,camera=P,
    acoustics=P]`` stimulus."""
    return Stimulus(unit, seed, fz, air, before, terrain, camera, acoustics)
