"""The emulator's ``virtual:walk`` stimulus: camera frames and microphone audio of a walk.

``host_emulator.stimulus`` builds it with ``make(unit=U, seed=S, terrain=NAME|mixed,
camera=P, acoustics=P)`` and then asks for frames at 43 FPS and audio in 512-sample blocks on
the device's virtual clock. ``camera`` is a preset of :data:`tools.virtual_paw.camera.PRESETS`
(the sensor's noise gain), ``acoustics`` one of
:data:`tools.virtual_paw.microphone.ACOUSTICS` ("paper": ``microphone.CALIBRATED``, as the
dataset generator applies it); the defaults are the shipped paw's, the walk as before. The
camera, the microphone and the ground truth all follow one :class:`tools.virtual_paw.gait.Gait`,
so the footstep the camera sees and the impact the microphone hears happen together.
Everything is deterministic for (unit, seed, terrain, camera, acoustics) and generated
lazily, so a run can last any length of device time.
"""
import bisect

import numpy as np

from tools.virtual_paw.camera import Camera
from tools.virtual_paw.gait import FRAME_US, POSE, Gait
from tools.virtual_paw.microphone import SAMPLE_RATE, Stream
from tools.virtual_paw.seeding import Streams

BLOCK = 64                  # frames whose poses and truth are computed together


def _us_to_sample(t_us):
    return int(round(t_us * SAMPLE_RATE / 1e6))


class Stimulus:
    """Frames, audio and ground truth of one walk (see :func:`make`)."""

    def __init__(self, unit=0, seed=0, terrain="mixed", camera="default", acoustics="default"):
        self.unit, self.seed, self.terrain = int(unit), int(seed), terrain
        self.camera = Camera(self.unit, preset=camera)
        self.gait = Gait(self.seed, terrain)
        self.microphone = Stream(self.seed, self._events, gain=self.camera.unit.mic_gain,
                                 acoustics=acoustics)
        self._first, self._t, self._rows = 0, [], []
        self._streams = Streams((self.seed, 1))
        self._event_t, self._event_list = [], []

    def _events(self, until_sample):
        """The microphone's impacts up to ``until_sample``: (onset sample, terrain, strength)
        of every touchdown at or before it, converted once each (host speed only)."""
        until_us = until_sample * 1e6 / SAMPLE_RATE
        for t, terrain, strength in self.gait.touchdowns(until_us, start=len(self._event_t)):
            self._event_t.append(t)
            self._event_list.append((_us_to_sample(t), terrain, strength))
        n = bisect.bisect_right(self._event_t, until_us)
        return self._event_list if n == len(self._event_list) else self._event_list[:n]

    def _row(self, index, t_us):
        """Pose (6,) and ground truth of frame ``index`` at ``t_us``.

        Host speed only: the frames the sensor asks for complete at ``int(index * FRAME_US)``,
        so poses and truth come for up to BLOCK frames from that index in one vectorised
        ``gait.pose`` (element-wise the same numbers as one call per frame), as far as the
        steps already generated reach (so no step is drawn sooner than one call per frame
        would draw it: ``impacts()`` is unchanged). Any other instant is computed alone.
        """
        j = index - self._first
        if not (0 <= j < len(self._t) and self._t[j] == t_us):
            if int(index * FRAME_US) != t_us:
                return self._rows_at(np.array([t_us], np.float64))[0]
            self.gait.pose(t_us)                    # the steps a call for this frame draws
            t0 = self.gait.steps["t0"]
            t = np.array([int(k * FRAME_US) for k in range(index, index + BLOCK)], np.float64)
            t = t[t + 1e6 <= t0[-1]]
            self._first, self._t, self._rows = index, t.tolist(), self._rows_at(t)
            j = 0
        return self._rows[j]

    def _rows_at(self, t):
        """[(pose (6,), truth dict without t_us), ...] for device times ``t`` (n,)."""
        g = self.gait
        poses, _ = g.pose(t)
        k = np.searchsorted(g.steps["t0"], t, side="right") - 1
        impact = (k >= 0) & (g.steps["t0"][np.maximum(k, 0)] > t - FRAME_US)
        rows = []
        for pose, values, ki, hit in zip(poses, poses.tolist(), k.tolist(), impact.tolist()):
            truth = dict(zip(POSE, values))
            truth["impact"] = int(hit)
            truth["terrain"] = g.step_terrain[max(ki, 0)]
            rows.append((pose, truth))
        return rows

    def frame(self, index, t_us):
        """Camera frame (160, 240) uint8 completed at device time ``t_us``."""
        pose = self._row(index, t_us)[0]
        # the frame's own stream, default_rng([seed, 1, index]), without building one
        return self.camera.render(*pose, rng=self._streams.at(index))

    def audio(self, start_sample, n):
        """Microphone samples ``start_sample .. + n`` as int16 (n,)."""
        return self.microphone.read(int(start_sample), int(n))

    def truth_row(self, index, t_us):
        """Ground truth of frame ``index``: t_us, paw-frame force (N), orientation (deg),
        impact (1 if a footstep impact starts during this frame's period, ending at t_us),
        terrain."""
        row = {"t_us": int(t_us)}
        row.update(self._row(index, t_us)[1])
        return row

    def impacts(self):
        """Footstep impacts generated so far: list of (t_us onset, terrain)."""
        return [(t, terrain) for t, terrain, _ in self.gait.touchdowns(self.gait.horizon_us())]


def make(unit=0, seed=0, terrain="mixed", camera="default", acoustics="default"):
    """The ``virtual:walk[,unit=U,seed=S,terrain=NAME|mixed,camera=P,acoustics=P]`` stimulus."""
    return Stimulus(unit, seed, terrain, camera, acoustics)
