"""Record synchronised (frame, force, orientation) samples from the rig into the dataset format.

Sources run side by side, each stamped on the host monotonic clock:

- the paw (collection mode firmware, ``tools.collect.paw.PawStream``): frames whose device times
  are mapped to host time by the link's clock fit;
- a force/torque sensor (``tools.collect.ftsensor``) read in a thread into a rolling series;
- a pose camera (any callable returning ``(t_host, gray)`` or None) read in a thread; each image
  gives the paw's rotation relative to the platform (``tools.collect.pose.MarkerPose``) or is
  dropped and counted.

For each paw frame: the force is linearly interpolated to the frame's host time; the rotation is
interpolated between the two pose images around it (a linear blend of the matrices projected
back onto a rotation, as good as a slerp for the few degrees between two pose images), or
taken from the nearest within ``pose_tolerance_s``; the force is rotated into the paw frame and
the row written through ``tools.dataset.DatasetWriter``. Frames of the first ``settle_s`` (while
the link's clock fit has seen too little to be trusted) are skipped, and so is a frame whose
mapped time does not come after the previous row's (the fit stepped back), both counted.
Everything is flushed every second, so a crash or an unplugged cable loses at most the last
second. ``rig.csv`` beside the dataset
keeps each row's paw frame index, device time, how late its last byte arrived after the
mapped capture time, and the gaps it was interpolated over.

Error estimates (the summary): ``sync_error_us`` adds in quadrature the link clock fit's error
(``clock_error()``, e.g. ``PawStream.sync_error_us``) and half the force sample gap (95th
percentile); ``pose_error_deg`` is the 95th percentile of
how far each pose image's rotation lies from the interpolation of its two neighbours, which
bounds the detection noise plus the interpolation error over twice the real gap.
"""
import csv
import os
import threading
import time

import numpy as np

from tools.collect.pose import euler_rpy
from tools.collect.sync import RollingSeries

PUBLISHED_RANGES = {"fx": (-66, 75), "fy": (-92, 80), "fz": (2, 133),
                    "roll": (-50, 50), "pitch": (-40, 40), "yaw": (-180, 180)}
RIG_COLUMNS = ("frame", "paw_index", "t_device_us", "late_ms", "saturated", "force_gap_ms",
               "pose_gap_ms")


def project_rotation(M):
    """The rotation matrix nearest to M (polar decomposition)."""
    u, _, vt = np.linalg.svd(M)
    R = u @ vt
    if np.linalg.det(R) < 0:
        u[:, -1] *= -1
        R = u @ vt
    return R


def angle_deg(A, B):
    """Angle of the rotation between A and B, degrees."""
    c = (np.trace(A.T @ B) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


class Counters:
    """What the status line and the summary show."""

    def __init__(self):
        self.frames_in = 0
        self.written = 0
        self.settling = 0
        self.clock_steps = 0
        self.paused = 0
        self.no_pose = 0
        self.no_force = 0
        self.saturated = 0
        self.ft_samples = 0
        self.pose_images = 0
        self.pose_seen = 0
        self.force_gap_s = []
        self.pose_gap_s = []
        self.pose_dev_deg = []


class Recorder:
    """Join paw frames, force and pose into dataset rows.

    ``frames`` yields ``(t_host, index, gray (160, 240)[, t_device_us, t_arrival])`` or None
    while idle (``tools.collect.paw.PawStream.frames``).
    """

    def __init__(self, writer, frames, sensor, camera, pose, clock_error=lambda: 0.0,
                 pose_tolerance_s=0.1, wait_s=0.5, settle_s=2.0, monotonic=time.monotonic):
        self.writer = writer
        self.frames = frames
        self.sensor = sensor
        self.camera = camera
        self.pose = pose
        self.clock_error = clock_error
        self.pose_tolerance = pose_tolerance_s
        self.wait = wait_s
        self.settle = settle_s
        self._last_t = -np.inf
        self.monotonic = monotonic
        self.force = RollingSeries(7)       # 6 wrench values + saturation flag
        self.rotation = RollingSeries(9)
        self.counters = Counters()
        self.paused = threading.Event()
        self.error = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._threads = [threading.Thread(target=self._guard, args=(loop,), daemon=True)
                         for loop in (self._read_force, self._read_pose)]
        self.ranges = {k: [np.inf, -np.inf] for k in PUBLISHED_RANGES}
        self.last_force = np.full(3, np.nan)
        self.last_markers = 0               # markers seen in the newest pose image
        self._rig_f = open(os.path.join(writer.root, "rig.csv"), "w", newline="")
        self._rig = csv.writer(self._rig_f, lineterminator="\n")
        self._rig.writerow(RIG_COLUMNS)

    # -- source threads ---------------------------------------------------------------------

    def _guard(self, loop):
        try:
            loop()
        except Exception as exc:            # a dead sensor or camera ends the recording
            self.error = exc
            self._stop.set()

    def _read_force(self):
        while not self._stop.is_set():
            batch = self.sensor.read()
            with self._lock:
                self.force.extend(batch.t, np.column_stack([batch.wrench, batch.saturated]))
                self.counters.ft_samples += len(batch)

    def _read_pose(self):
        history = []
        while not self._stop.is_set():
            got = self.camera()
            if got is None:
                continue
            t, gray = got
            found = self.pose.marker_rotations(gray)
            R = self.pose.relative_from(found)
            with self._lock:
                self.counters.pose_images += 1
                self.last_markers = len(found)
                if R is None:
                    continue
                self.counters.pose_seen += 1
                self.rotation.extend([t], R.reshape(1, 9))
                history = (history + [(t, R)])[-3:]
                if len(history) == 3:
                    (t0, R0), (t1, R1), (t2, R2) = history
                    w = (t1 - t0) / (t2 - t0) if t2 > t0 else 0.5
                    mid = project_rotation((1 - w) * R0 + w * R2)
                    self.counters.pose_dev_deg.append(angle_deg(mid, R1))

    # -- joining ----------------------------------------------------------------------------

    def _wait_past(self, series, t):
        """Wait (up to ``wait_s``) until ``series`` has a sample at or after ``t``."""
        deadline = self.monotonic() + self.wait
        while not self._stop.is_set():
            with self._lock:
                if series.t and series.t[-1] >= t:
                    return True
            if self.monotonic() > deadline:
                return False
            time.sleep(0.002)
        return False

    def _force_at(self, t):
        self._wait_past(self.force, t)
        with self._lock:
            if self.force.covers(t):
                return self.force.interpolate(t)
        return None, None

    def _rotation_at(self, t):
        self._wait_past(self.rotation, t)
        with self._lock:
            if self.rotation.covers(t):
                M, gap = self.rotation.interpolate(t)
                if gap <= 2 * self.pose_tolerance:
                    return project_rotation(M.reshape(3, 3)), gap
            R, dt = self.rotation.nearest(t, self.pose_tolerance)
        if R is None:
            return None, None
        return R.reshape(3, 3), 2 * abs(dt)

    def _row(self, t_host, index, gray, t_device_us=None, t_arrival=None):
        c = self.counters
        if t_host <= self._last_t:          # the clock fit moved back: keep t_us increasing
            c.clock_steps += 1
            return
        wrench, gap = self._force_at(t_host)
        if wrench is None:
            c.no_force += 1
            return
        R, pose_gap = self._rotation_at(t_host)
        if R is None:
            c.no_pose += 1
            return
        f = self.pose.force_in_paw_frame(R, wrench[:3])
        roll, pitch, yaw = euler_rpy(R)
        saturated = bool(wrench[6] > 0.5)
        c.saturated += saturated
        c.force_gap_s.append(gap)
        c.pose_gap_s.append(pose_gap)
        name = self.writer.add_frame(int(round(t_host * 1e6)), gray, f[0], f[1], f[2],
                                     roll, pitch, yaw)
        self._rig.writerow([name, index, "" if t_device_us is None else int(t_device_us),
                            "" if t_arrival is None else "%.3f" % ((t_arrival - t_host) * 1e3),
                            int(saturated), "%.3f" % (gap * 1e3), "%.3f" % (pose_gap * 1e3)])
        c.written += 1
        self._last_t = t_host
        self.last_force = f
        for k, v in zip(PUBLISHED_RANGES, (f[0], f[1], f[2], roll, pitch, yaw)):
            lo, hi = self.ranges[k]
            self.ranges[k] = [min(lo, v), max(hi, v)]

    # -- control ----------------------------------------------------------------------------

    def stop(self):
        self._stop.set()

    def toggle_pause(self):
        if self.paused.is_set():
            self.paused.clear()
        else:
            self.paused.set()
        return self.paused.is_set()

    def flush(self):
        self.writer.flush()
        self._rig_f.flush()
        os.fsync(self._rig_f.fileno())

    def run(self, max_frames=None, max_seconds=None, on_status=None, on_row=None):
        """Record until ``max_frames`` rows, ``max_seconds``, :meth:`stop`, or the frames end.

        ``on_status(recorder)`` is called about once a second, ``on_row(recorder)`` after each
        row written. A sensor or camera error stops the recording and is raised after the
        data so far has been flushed."""
        for th in self._threads:
            th.start()
        start = last_flush = self.monotonic()
        settled = None
        try:
            for item in self.frames:
                if self._stop.is_set():
                    break
                if item is not None:
                    self.counters.frames_in += 1
                    settled = settled or self.monotonic() + self.settle
                    if self.monotonic() < settled:
                        self.counters.settling += 1
                    elif self.paused.is_set():
                        self.counters.paused += 1
                    else:
                        written = self.counters.written
                        self._row(*item)
                        if on_row and self.counters.written > written:
                            on_row(self)
                now = self.monotonic()
                if now - last_flush >= 1.0:
                    self.flush()
                    last_flush = now
                    if on_status:
                        on_status(self)
                if max_frames is not None and self.counters.written >= max_frames:
                    break
                if max_seconds is not None and now - start >= max_seconds:
                    break
        finally:
            self._stop.set()
            self.flush()
            self._rig_f.close()
            for th in self._threads:
                th.join(timeout=2)
        if self.error is not None:
            raise self.error
        return self.summary()

    # -- figures ----------------------------------------------------------------------------

    def sync_error_us(self):
        """Timing error of a row: the clock fit's error and half the force gap, in quadrature."""
        c = self.counters
        gap = np.percentile(c.force_gap_s, 95) / 2 if c.force_gap_s else 0.0
        return float(np.hypot(self.clock_error(), gap * 1e6))

    def pose_error_deg(self):
        c = self.counters
        return float(np.percentile(c.pose_dev_deg, 95)) if c.pose_dev_deg else float("nan")

    def summary(self):
        c = self.counters
        coverage = {}
        for k, (lo, hi) in PUBLISHED_RANGES.items():
            got = self.ranges[k]
            span = max(0.0, min(hi, got[1]) - max(lo, got[0])) if np.isfinite(got[0]) else 0.0
            coverage[k] = {"recorded": [float(v) for v in got], "published": [lo, hi],
                           "covered": span / (hi - lo)}
        return {"frames_in": c.frames_in, "written": c.written, "paused": c.paused,
                "settling": c.settling, "clock_steps": c.clock_steps,
                "dropped_no_pose": c.no_pose, "dropped_no_force": c.no_force,
                "saturated": c.saturated, "ft_samples": c.ft_samples,
                "pose_images": c.pose_images,
                "pose_without_both_markers": c.pose_images - c.pose_seen,
                "sync_error_us": self.sync_error_us(), "pose_error_deg": self.pose_error_deg(),
                "coverage": coverage}
