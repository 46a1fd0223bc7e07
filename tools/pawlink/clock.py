"""Device microseconds -> host seconds: an online minimum-delay fit of offset and drift.

    clock = ClockMap()
    clock.update(msg.t_device_us, time.time())   # at each message's arrival
    clock.to_host(msg.t_device_us)                # host time at which it was measured

Model: ``host = offset + (1 + drift) * device_s + delay``. The transport delay is never
negative and is mostly small, with occasional long stalls (USB scheduling, a busy host). So
the device clock is read off the *lower envelope* of the arrival times, not their mean. The
fit works like this:

1. Arrivals are grouped into buckets of ``bucket_s`` device-seconds. A bucket keeps only its
   minimum-delay sample (the smallest ``host - device_s``). Only closed buckets count: the open
   bucket's minimum is not a minimum yet (a stall at its start would tilt the line).
2. The last ``buckets`` closed minima (a sliding window, 60 s by default) get a least-squares
   line: its intercept is the offset, its slope the drift.
3. Minima whose residual is more than 3 robust sigmas (and ``min_reject_us``) from the line are
   rejected, and the line is fitted again. This drops a bucket spent entirely in a stall, and a
   host clock step.
4. The drift is clamped to +-``max_drift_ppm`` (crystal oscillators: +-500 ppm covers both
   ends' tolerance and temperature); a clamped line keeps its slope and is refitted for offset.

Until ``min_buckets`` closed buckets exist, the drift is taken as 0 and the offset is the
running minimum of every arrival so far. The
mapping lands on the minimum-delay path. That path still contains the link's smallest one-way
latency, which no one-way method can observe (about 0.1-1 ms over USB full speed).
``jitter_us`` is the robust spread (1.4826 MAD) of recent arrivals around the fit.
``delay_us`` is their median distance above it.
"""
import collections
import statistics


class ClockMap:
    """Online offset/drift estimate from (device_us, host_s) pairs; see the module docstring."""

    def __init__(self, bucket_s=2.0, buckets=30, min_reject_us=200.0, recent=256, min_buckets=3,
                 max_drift_ppm=500.0):
        if min_buckets < 2:
            raise ValueError("min_buckets=%r: a drift needs at least 2 buckets" % (min_buckets,))
        self.bucket_us = bucket_s * 1e6
        self.min_buckets = min_buckets
        self.max_drift = max_drift_ppm * 1e-6
        self.min_reject_s = min_reject_us * 1e-6
        self._minima = collections.deque(maxlen=buckets)
        self._recent = collections.deque(maxlen=recent)
        self.reset()

    def reset(self):
        """Forget everything (a device restart starts its clock again)."""
        self._minima.clear()
        self._recent.clear()
        self._d0 = None
        self._bucket = None             # [index, device_s, y] of the open bucket's minimum
        self._a = 0.0                   # y at device_s = 0 (relative to d0)
        self._b = 0.0                   # drift (s/s)
        self.samples = 0
        self.rejected = 0

    # -- public -----------------------------------------------------------------------------

    @property
    def ready(self):
        return self._d0 is not None

    @property
    def offset(self):
        """Host seconds minus device seconds, now (at the newest sample's device time)."""
        if self._d0 is None:
            return 0.0
        d = self._recent[-1][0]
        return self._a + self._b * d - self._d0 * 1e-6

    @property
    def drift_ppm(self):
        return self._b * 1e6

    @property
    def jitter_us(self):
        res = self._residuals()
        if len(res) < 2:
            return 0.0
        med = statistics.median(res)
        return 1.4826 * statistics.median(abs(r - med) for r in res) * 1e6

    @property
    def delay_us(self):
        res = self._residuals()
        return statistics.median(res) * 1e6 if res else 0.0

    def update(self, device_us, host_s):
        if self._d0 is None:
            self._d0 = device_us
        d = (device_us - self._d0) * 1e-6
        y = host_s - d
        self.samples += 1
        self._recent.append((d, y))
        index = int((device_us - self._d0) // self.bucket_us)
        bucket = self._bucket
        if bucket is None or index != bucket[0]:
            if bucket is not None:
                self._minima.append((bucket[1], bucket[2]))
            self._bucket = [index, d, y]
            self._fit()
        elif y < bucket[2]:
            bucket[1] = d
            bucket[2] = y
            if len(self._minima) < self.min_buckets:
                self._fit()

    def to_host(self, device_us):
        if self._d0 is None:
            raise ValueError("ClockMap.to_host before any update()")
        d = (device_us - self._d0) * 1e-6
        return d + self._a + self._b * d

    # -- internals --------------------------------------------------------------------------

    def _fit(self):
        pts = list(self._minima)
        if len(pts) < self.min_buckets:
            low = min(p[1] for p in pts) if pts else self._bucket[2]
            self._a, self._b = min(low, self._bucket[2]), 0.0
            return
        a, b = self._line(pts)
        res = [y - (a + b * d) for d, y in pts]
        med = statistics.median(res)
        limit = max(3 * 1.4826 * statistics.median(abs(r - med) for r in res), self.min_reject_s)
        kept = [p for p, r in zip(pts, res) if abs(r - med) <= limit]
        if self.min_buckets <= len(kept) < len(pts):
            self.rejected += len(pts) - len(kept)
            a, b = self._line(kept)
        self._a, self._b = a, b

    def _line(self, pts):
        a, b = _line(pts)
        if abs(b) > self.max_drift:
            b = max(-self.max_drift, min(self.max_drift, b))
            a = sum(y - b * d for d, y in pts) / len(pts)
        return a, b

    def _residuals(self):
        return [y - (self._a + self._b * d) for d, y in self._recent]


def _line(pts):
    n = len(pts)
    md = sum(p[0] for p in pts) / n
    my = sum(p[1] for p in pts) / n
    sdd = sum((p[0] - md) ** 2 for p in pts)
    if sdd == 0:
        return my, 0.0
    b = sum((p[0] - md) * (p[1] - my) for p in pts) / sdd
    return my - b * md, b
