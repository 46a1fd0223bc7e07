"""Put every source on the host monotonic clock and resample force to frame times.

The paw's device timestamps are mapped to host time by the same online clock fit the robot-side
client uses (``tools.pawlink.clock.ClockMap``). Force/torque samples (typically 1 kHz) are kept in
a rolling buffer and linearly interpolated to each frame's host time; pose samples are matched to
the nearest pose-camera frame within a tolerance.
"""
import collections

import numpy as np


class RollingSeries:
    """A time-ordered buffer of (t, vector) samples with interpolation and nearest look-up."""

    def __init__(self, width, horizon_s=5.0):
        self.t = collections.deque()
        self.v = collections.deque()
        self.width = width
        self.horizon = horizon_s

    def extend(self, times, values):
        for t, v in zip(np.atleast_1d(times), np.asarray(values).reshape(-1, self.width)):
            if self.t and t < self.t[-1]:
                continue                  # out-of-order sample: drop rather than corrupt the series
            self.t.append(float(t))
            self.v.append(np.asarray(v, dtype=float))
        while self.t and self.t[-1] - self.t[0] > self.horizon:
            self.t.popleft()
            self.v.popleft()

    def covers(self, t):
        return bool(self.t) and self.t[0] <= t <= self.t[-1]

    def interpolate(self, t):
        """Linear interpolation at t and the gap (s) between the two samples used."""
        ts = np.fromiter(self.t, float, len(self.t))
        i = int(np.searchsorted(ts, t))
        if i == 0 or i >= len(ts):
            raise ValueError("t=%.6f outside the buffered span %.6f..%.6f" % (t, ts[0], ts[-1]))
        t0, t1 = ts[i - 1], ts[i]
        w = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
        return (1 - w) * self.v[i - 1] + w * self.v[i], t1 - t0

    def nearest(self, t, tolerance):
        """The sample nearest to t and its time offset, or (None, None) beyond ``tolerance``."""
        if not self.t:
            return None, None
        ts = np.fromiter(self.t, float, len(self.t))
        i = int(np.argmin(np.abs(ts - t)))
        dt = ts[i] - t
        if abs(dt) > tolerance:
            return None, None
        return self.v[i], dt
