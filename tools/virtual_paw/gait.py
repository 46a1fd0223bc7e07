"""Gait scenarios: a legged walk with the paw's force, orientation and terrain at every instant.

One foot of a walking robot, step after step (deterministic for a seed, generated lazily in
blocks of steps, so a scenario runs for any length of device time):

- step frequency 1-3 Hz (a slow random walk), duty factor 0.55-0.7: stance then swing;
- stance force in the heading frame (x forward, y left, z up), phase s in 0..1:
  ``Fz = P * hump(s)`` (double-hump walking profile, peak P 60-130 N),
  ``Fx = -a_x P sin(2 pi s)`` (braking then propulsion, a_x 0.1-0.35),
  ``Fy = P (a_y sin(pi s) + b_y)`` (lateral, a_y +-0.2, b_y +-0.08);
- slips on 8 % of steps: after a random phase the shear collapses to 30 % within 5 % of the
  stance with a 25 Hz stick-slip ripple;
- orientation: pitch rolls over from heel (10..30 deg) to toe (-30..-10 deg), roll 0+-12 deg per
  step with a small sway, yaw (the paw's twist about its leg) a random walk over +-180 deg; in
  swing everything returns smoothly to the next touchdown and the force is zero;
- the ground reaction force is turned into the paw frame (:func:`to_paw_frame`), so yaw turns
  the shear direction the camera sees;
- terrain: one name for the whole walk, or ``mixed``: patches of 4-12 steps of one terrain;
- impact at every touchdown, strength log-normal (touchdown speed varies).
"""
import numpy as np

from tools.dataset import TERRAINS
from tools.virtual_paw.microphone import draw_strength

FPS = 43
FRAME_US = 1e6 / FPS
RANGES = {"fx": (-66.0, 75.0), "fy": (-92.0, 80.0), "fz": (2.0, 133.0),
          "roll": (-50.0, 50.0), "pitch": (-40.0, 40.0), "yaw": (-180.0, 180.0)}
POSE = ("fx", "fy", "fz", "roll", "pitch", "yaw")
BLOCK = 64                        # steps generated at a time
_S = np.linspace(0.0, 1.0, 1001)
_HUMP_MAX = np.max(np.sin(np.pi * _S) + 0.25 * np.sin(3 * np.pi * _S))


def to_paw_frame(f_world, roll, pitch, yaw):
    """Force (..., 3) in the heading frame -> paw frame; R = Rz(yaw) Ry(pitch) Rx(roll), f_paw =
    R^T f_world. Angles in degrees, broadcast against the force's leading axes."""
    r, p, y = (np.radians(np.asarray(a, np.float64)) for a in (roll, pitch, yaw))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    f = np.asarray(f_world, np.float64)
    fx, fy, fz = f[..., 0], f[..., 1], f[..., 2]
    # rows of R^T = columns of R
    x = cy * cp * fx + sy * cp * fy - sp * fz
    yy = (cy * sp * sr - sy * cr) * fx + (sy * sp * sr + cy * cr) * fy + cp * sr * fz
    z = (cy * sp * cr + sy * sr) * fx + (sy * sp * cr - cy * sr) * fy + cp * cr * fz
    return np.stack([x, yy, z], -1)


class Gait:
    """A deterministic walk for ``seed`` on ``terrain`` (a name from TERRAINS or ``mixed``)."""

    def __init__(self, seed=0, terrain="mixed"):
        if terrain != "mixed" and terrain not in TERRAINS:
            raise ValueError("terrain %r: expected mixed or one of %s"
                             % (terrain, ", ".join(TERRAINS)))
        self.seed = int(seed)
        self.terrain = terrain
        self._rng = np.random.default_rng([0x6A17, self.seed])
        self._freq = self._rng.uniform(1.0, 3.0)
        self._yaw = self._rng.uniform(-180.0, 180.0)
        self._patch = (0, terrain if terrain != "mixed" else None)
        self._t_next = int(self._rng.uniform(0.1e6, 0.4e6))   # first touchdown
        self.steps = {k: np.empty(0) for k in _STEP_FIELDS}
        self.step_terrain = []

    def _block(self):
        rng, n = self._rng, BLOCK
        st = {k: np.empty(n) for k in _STEP_FIELDS}
        for i in range(n):
            self._freq = float(np.clip(self._freq + rng.normal(0.0, 0.08), 1.0, 3.0))
            period = 1e6 / self._freq
            duty = rng.uniform(0.55, 0.7)
            left, name = self._patch
            if left == 0:
                choices = [t for t in TERRAINS if t != name] if self.terrain == "mixed" else [name]
                left, name = int(rng.integers(4, 13)), choices[int(rng.integers(len(choices)))]
            self._patch = (left - 1, name)
            self.step_terrain.append(name)
            self._yaw = (self._yaw + rng.normal(0.0, 8.0) + 180.0) % 360.0 - 180.0
            vals = dict(t0=self._t_next, stance=duty * period, swing=(1 - duty) * period,
                        peak=rng.uniform(60.0, 130.0), ax=rng.uniform(0.1, 0.35),
                        ay=rng.uniform(-0.2, 0.2), by=rng.uniform(-0.08, 0.08),
                        slip=rng.uniform(0.3, 0.8) if rng.random() < 0.08 else 2.0,
                        pitch_td=rng.uniform(10.0, 30.0), pitch_lo=rng.uniform(-30.0, -10.0),
                        roll=float(np.clip(rng.normal(0.0, 12.0), -40.0, 40.0)), yaw=self._yaw,
                        strength=draw_strength(rng))
            for k, v in vals.items():
                st[k][i] = v
            self._t_next += int(round(period))
        for k in _STEP_FIELDS:
            self.steps[k] = np.concatenate([self.steps[k], st[k]])

    def _ensure(self, t_us):
        while not len(self.steps["t0"]) or self.steps["t0"][-1] < t_us:
            self._block()

    def horizon_us(self):
        """Device time up to which steps (and impacts) are generated."""
        return int(self.steps["t0"][-1]) if len(self.steps["t0"]) else 0

    def pose(self, t_us):
        """Paw-frame force (N) and orientation (deg) at device time(s) ``t_us``.

        Returns an array (..., 6) of fx, fy, fz, roll, pitch, yaw and a bool array (...) that is
        True in stance.
        """
        t = np.asarray(t_us, np.float64)
        self._ensure(float(np.max(t)) + 1e6)
        s = self.steps
        i = np.searchsorted(s["t0"], t, side="right") - 1
        before = i < 0
        i = np.maximum(i, 0)
        nxt = np.minimum(i + 1, len(s["t0"]) - 1)
        dt = t - s["t0"][i]
        stance = (dt < s["stance"][i]) & ~before
        ph = np.clip(dt / s["stance"][i], 0.0, 1.0)
        peak = s["peak"][i]
        fz = peak * (np.sin(np.pi * ph) + 0.25 * np.sin(3 * np.pi * ph)) / _HUMP_MAX
        fx = -s["ax"][i] * peak * np.sin(2 * np.pi * ph)
        fy = peak * (s["ay"][i] * np.sin(np.pi * ph) + s["by"][i])
        slip = np.clip((ph - s["slip"][i]) / 0.05, 0.0, 1.0)
        shear = 1.0 - 0.7 * slip + 0.15 * slip * (1 - slip) * np.sin(2 * np.pi * 25e-6 * dt)
        f = np.stack([fx * shear, fy * shear, np.maximum(fz, 0.0)], -1) * stance[..., None]
        sway = 3.0 * np.sin(2 * np.pi * ph)
        pitch = s["pitch_td"][i] + (s["pitch_lo"][i] - s["pitch_td"][i]) * ph
        roll = s["roll"][i] + sway
        yaw = s["yaw"][i]
        # swing: blend smoothly from lift-off to the next touchdown
        u = np.clip((dt - s["stance"][i]) / s["swing"][i], 0.0, 1.0)
        w = np.where(stance | before, 0.0, 0.5 - 0.5 * np.cos(np.pi * u))
        pitch = (1 - w) * np.where(stance, pitch, s["pitch_lo"][i]) + w * s["pitch_td"][nxt]
        roll = (1 - w) * roll + w * s["roll"][nxt]
        dyaw = (s["yaw"][nxt] - yaw + 180.0) % 360.0 - 180.0
        yaw = (yaw + w * dyaw + 180.0) % 360.0 - 180.0
        fp = to_paw_frame(f, roll, pitch, yaw)
        return np.concatenate([fp, np.stack([roll, pitch, yaw], -1)], -1), stance

    def touchdowns(self, until_us, start=0):
        """Impacts up to ``until_us``: list of (t_us onset, terrain, strength), from the
        ``start``-th on."""
        self._ensure(until_us)
        s = self.steps
        n = int(np.searchsorted(s["t0"], until_us, side="right"))
        return [(int(s["t0"][k]), self.step_terrain[k], float(s["strength"][k]))
                for k in range(start, n)]

    def step_index(self, t_us):
        """Index of the step whose touchdown is the last at or before ``t_us`` (-1: none yet)."""
        self._ensure(t_us)
        return int(np.searchsorted(self.steps["t0"], t_us, side="right")) - 1


_STEP_FIELDS = ("t0", "stance", "swing", "peak", "ax", "ay", "by", "slip", "pitch_td",
                "pitch_lo", "roll", "yaw", "strength")


def sweep(rng, n):
    """Rig-like poses (n, 6): every channel wanders smoothly over its whole published range
    (phase of a sine driven by a random-walk frequency, periods 3-25 s at 43 FPS)."""
    out = np.empty((n, 6))
    for c, name in enumerate(POSE):
        lo, hi = RANGES[name]
        freq = np.exp(np.log(1.0 / rng.uniform(3.0, 25.0)) + np.cumsum(rng.normal(0, 0.02, n)))
        phase = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.cumsum(freq) / FPS
        out[:, c] = lo + (hi - lo) * (0.5 + 0.5 * np.sin(phase))
    return out


def dataset_poses(n, seed=0):
    """Poses for a force dataset: (t_us (n,) int64, poses (n, 6)).

    Time-ordered segments of 300-900 frames at 43 FPS with 1-3 s gaps, alternating walking
    stance (frames with Fz >= 2 N of a gait, clipped to the published ranges) and rig sweeps
    that cover the ranges broadly; contiguous blocks are therefore meaningful for splits.
    """
    if n <= 0:                  # an audio-only dataset (dataset --frames 0)
        return np.zeros(0, dtype=np.int64), np.zeros((0, len(POSE)))
    rng = np.random.default_rng([0xDA7A, int(seed)])
    t_parts, p_parts, t0, done, k = [], [], 0.0, 0, 0
    while done < n:
        m = min(n - done, int(rng.integers(300, 901)))
        if k % 2 == 0:
            gait = Gait(int(rng.integers(2**31)), "mixed")
            t = np.arange(int(m / 0.55) + 200) * FRAME_US
            poses, stance = gait.pose(t)
            poses = poses[stance & (poses[:, 2] >= RANGES["fz"][0])][:m]
            t = t[:len(poses)]
            lo = np.array([RANGES[c][0] for c in POSE])
            hi = np.array([RANGES[c][1] for c in POSE])
            poses = np.clip(poses, lo, hi)
            m = len(poses)
        else:
            poses = sweep(rng, m)
            t = np.arange(m) * FRAME_US
        t_parts.append(np.round(t0 + t).astype(np.int64))
        p_parts.append(poses)
        t0 = t_parts[-1][-1] + rng.uniform(1e6, 3e6)
        done += m
        k += 1
    return np.concatenate(t_parts)[:n], np.concatenate(p_parts)[:n]
