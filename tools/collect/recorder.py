"""Record synchronised (frame, force, orientation) samples from the rig into the dataset format.

Sources run side by side, each stamped on the host monotonic clock:

- the paw (collection mode firmware) over ``tools.pawlink.connection.Connection``: frame
  messages whose device times are mapped to host time by the link's clock fit;
- a force/torque sensor (``tools.collect.ftsensor``) read in a thread into a rolling series;
- a pose camera (any callable returning ``(t_host, gray)``) read in a thread; each image gives
  the paw's rotation relative to the platform (``tools.collect.pose.MarkerPose``) or is dropped.

For each paw frame: the force is linearly interpolated to the frame's host time, the nearest
pose within ``pose_tolerance_s`` is taken, the force is rotated into the paw frame, and the row
is written through ``tools.dataset.DatasetWriter``, flushed every second, so a crash or an
unplugged cable loses at most the last second.
"""
import threading
import time

import numpy as np

from tools.collect.pose import euler_rpy
from tools.collect.sync import RollingSeries

PUBLISHED_RANGES = {"fx": (-66, 75), "fy": (-92, 80), "fz": (2, 133),
                    "roll": (-50, 50), "pitch": (-40, 40), "yaw": (-180, 180)}


class Counters:
    """What the status line and the summary show."""

    def __init__(self):
        self.frames_in = 0
        self.written = 0
        self.no_pose = 0
        self.no_force = 0
        self.saturated = 0
        self.ft_samples = 0
        self.pose_images = 0
        self.pose_seen = 0
        self.force_gap_s = []
        self.pose_dt_s = []


class Recorder:
    """Join paw frames, force and pose into dataset rows."""

    def __init__(self, writer, frames, sensor, camera, pose, clock_jitter=lambda: 0.0,
                 pose_tolerance_s=0.05, force_wait_s=0.5, monotonic=time.monotonic):
        self.writer = writer
        self.frames = frames                # iterable of (t_host, index, gray (160, 240))
        self.sensor = sensor
        self.camera = camera
        self.pose = pose
        self.clock_jitter = clock_jitter
        self.pose_tolerance = pose_tolerance_s
        self.force_wait = force_wait_s
        self.monotonic = monotonic
        self.force = RollingSeries(7)       # 6 wrench values + saturation flag
        self.rotation = RollingSeries(9)
        self.counters = Counters()
        self.paused = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads = [threading.Thread(target=self._read_force, daemon=True),
                         threading.Thread(target=self._read_pose, daemon=True)]
        self.ranges = {k: [np.inf, -np.inf] for k in PUBLISHED_RANGES}
        self.last_force = np.zeros(3)

    def _read_force(self):
        while not self._stop.is_set():
            batch = self.sensor.read()
            with self._lock:
                self.force.extend(batch.t, np.column_stack([batch.wrench, batch.saturated]))
                self.counters.ft_samples += len(batch)

    def _read_pose(self):
        while not self._stop.is_set():
            got = self.camera()
            if got is None:
                continue
            t, gray = got
            R = self.pose.relative(gray)
            with self._lock:
                self.counters.pose_images += 1
                if R is not None:
                    self.counters.pose_seen += 1
                    self.rotation.extend([t], R.reshape(1, 9))

    def _force_at(self, t):
        deadline = self.monotonic() + self.force_wait
        while self.monotonic() < deadline:
            with self._lock:
                if self.force.covers(t):
                    return self.force.interpolate(t)
                newest = self.force.t[-1] if self.force.t else None
            if newest is not None and self.force.t and self.force.t[0] > t:
                return None, None           # older than the buffer: cannot interpolate
            time.sleep(0.002)
        return None, None

    def _row(self, t_host, index, gray):
        c = self.counters
        wrench, gap = self._force_at(t_host)
        if wrench is None:
            c.no_force += 1
            return
        with self._lock:
            rot, dt = self.rotation.nearest(t_host, self.pose_tolerance)
        if rot is None:
            c.no_pose += 1
            return
        R = rot.reshape(3, 3)
        f = self.pose.force_in_paw_frame(R, wrench[:3])
        roll, pitch, yaw = euler_rpy(R)
        c.saturated += int(wrench[6] > 0.5)
        c.force_gap_s.append(gap)
        c.pose_dt_s.append(dt)
        self.writer.add_frame(int(round(t_host * 1e6)), gray, f[0], f[1], f[2], roll, pitch, yaw)
        c.written += 1
        self.last_force = f
        for k, v in zip(("fx", "fy", "fz", "roll", "pitch", "yaw"), (*f, roll, pitch, yaw)):
            lo, hi = self.ranges[k]
            self.ranges[k] = [min(lo, v), max(hi, v)]

    def run(self, max_frames=None, max_seconds=None, on_status=None):
        """Record until ``max_frames`` rows, ``max_seconds``, or the frame source ends."""
        for th in self._threads:
            th.start()
        start = last_flush = self.monotonic()
        try:
            for t_host, index, gray in self.frames:
                self.counters.frames_in += 1
                if not self.paused.is_set():
                    self._row(t_host, index, gray)
                now = self.monotonic()
                if now - last_flush >= 1.0:
                    self.writer.flush()
                    last_flush = now
                    if on_status:
                        on_status(self)
                if max_frames is not None and self.counters.written >= max_frames:
                    break
                if max_seconds is not None and now - start >= max_seconds:
                    break
        finally:
            self._stop.set()
            self.writer.flush()
        return self.summary()

    def sync_error_us(self):
        """Estimated timing error of a row: clock-fit jitter, half the force interpolation
        gap, and the pose match offset, added in quadrature (95th percentiles)."""
        c = self.counters
        gap = np.percentile(c.force_gap_s, 95) / 2 if c.force_gap_s else 0.0
        dt = np.percentile(np.abs(c.pose_dt_s), 95) if c.pose_dt_s else 0.0
        return float(np.sqrt(self.clock_jitter() ** 2 + (gap * 1e6) ** 2 + (dt * 1e6) ** 2))

    def summary(self):
        c = self.counters
        coverage = {}
        for k, (lo, hi) in PUBLISHED_RANGES.items():
            got = self.ranges[k]
            span = max(0.0, min(hi, got[1]) - max(lo, got[0])) if np.isfinite(got[0]) else 0.0
            coverage[k] = {"recorded": got, "published": [lo, hi], "covered": span / (hi - lo)}
        return {"frames_in": c.frames_in, "written": c.written, "dropped_no_pose": c.no_pose,
                "dropped_no_force": c.no_force, "saturated": c.saturated,
                "ft_samples": c.ft_samples, "pose_images": c.pose_images,
                "pose_without_both_markers": c.pose_images - c.pose_seen,
                "sync_error_us": self.sync_error_us(), "coverage": coverage}
