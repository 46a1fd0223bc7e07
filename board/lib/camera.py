"""The camera: set-up, settling, and one frame per loop pass timed on the frame grid.

    cam = Camera(faults)
    if cam.open():                      # False: a CAMERA fault says why
        cam.settle(wait)                # wait(): called before each settling snapshot
    img = cam.capture()                 # the next frame, or None
    cam.last_frame, cam.frames, cam.dropped

Up to v4.7.x no scheduled callback runs while ``snapshot()`` waits (docs/fidelity.md
"sensor"), so the set-up comes before the microphone starts (its first snapshot after the
format change skips a frame: up to two periods, 47 ms) and the settling runs snapshots from
Python (a C ``skip_frames`` would hold the audio callback off throughout). A capture that
fails (it blocks for its 3 s timeout) is tried again only every ``RETRY_MS``; until then
``capture`` sleeps 10 ms (the loop's pace for the audio work) and returns None.
"""
import time

import faults as F
from tasks import short

RETRY_MS = 30000    # after a failed capture, try the camera again this much later
SLACK_US = 500      # a return this close to the next grid point is a fresh frame
WAITED_US = 1000    # a snapshot that took this long waited for its frame
SETTLE_MS = 100     # settling time after the microphone started

ticks_us = time.ticks_us
ticks_diff = time.ticks_diff
ticks_add = time.ticks_add


class Camera:
    def __init__(self, faults):
        self.faults = faults
        self.sensor = None
        self.period = 0             # frame period (us), measured while settling
        self.last_frame = None      # ticks_us of the newest frame (on the grid)
        self.frames = 0
        self.dropped = 0            # frames the camera produced that the loop never took
        self._anchor = None         # time of the last frame a snapshot waited for
        self._late = 0              # a frame this long after the last one follows a drop
        self._retry = 0             # ticks_ms of the next try after a failed capture (no
        #                             camera: 0 with no sensor, until it has settled)

    def _fault(self, e):
        self.faults.set(F.CAMERA, "camera: " + short(e))

    def open(self):
        """Grayscale HQVGA with three frame buffers on every release: capture never stops,
        and a snapshot after a long pass returns the newest frame at once instead of
        aborting and waiting up to two periods (framebuffer.c, sensor.c; docs/fidelity.md
        "sensor"). Then the snapshot that skips a frame, before audio streams."""
        try:
            import sensor
            sensor.reset()
            sensor.set_pixformat(sensor.GRAYSCALE)
            sensor.set_framesize(sensor.HQVGA)
            sensor.set_framebuffers(3)
            sensor.snapshot()
        except Exception as e:          # ImportError, RuntimeError, OSError, MemoryError...
            self._fault(e)
            return False
        self.sensor = sensor
        return True

    def settle(self, wait):
        """Settle for ``SETTLE_MS`` with snapshots from Python, calling ``wait()`` before
        each, and measure the frame period. The first ones may return frames buffered during
        the microphone's start (at once); the period is the shortest interval between two
        snapshots that both waited (``WAITED_US`` or more), which return as their frames
        complete. False (a CAMERA fault, no camera) if a snapshot fails."""
        sensor = self.sensor
        try:
            t0 = time.ticks_ms()
            prev = None
            period = 0
            while ticks_diff(time.ticks_ms(), t0) < SETTLE_MS or period == 0:
                wait()
                t_call = ticks_us()
                sensor.snapshot()
                now = ticks_us()
                if ticks_diff(now, t_call) < WAITED_US:
                    prev = None             # buffered (or too close to tell): no interval
                    continue
                if prev is not None:
                    dt = ticks_diff(now, prev)
                    if period == 0 or dt < period:
                        period = dt
                prev = now
        except Exception as e:          # RuntimeError, MemoryError...
            self._fault(e)
            self.sensor = None
            return False
        self._retry = None
        self.period = period
        # n frames since the last: n > 1 (a drop) from 1.5 periods on, as round() would say
        self._late = 2 * period - period // 2
        # the loop's first frame follows on the grid of the last one (the loop idles first)
        self.last_frame = self._anchor = prev      # None if the last one was buffered
        return True

    def capture(self):
        """The next frame, or None (no camera, or the camera waiting for its retry). When
        the frame was: a snapshot that waited returns as the frame completes (at the next
        point of the frame grid: the period measured at start, anchored on the last such
        return); one that returned well before that point gave a buffered frame, which
        completed on the grid at or before the call. Frames between two taken ones count in
        ``dropped``."""
        if self._retry is not None:
            return self._retry_capture()
        t_call = ticks_us()
        try:
            img = self.sensor.snapshot()
        except Exception as e:          # RuntimeError (timeout), MemoryError...
            # a failing capture blocks (3 s timeout): retry only now and then, audio goes on
            self._fault(e)
            self._retry = ticks_add(time.ticks_ms(), RETRY_MS)
            self.last_frame = self._anchor = None
            return None
        now = ticks_us()
        t = now
        anchor = self._anchor
        if ticks_diff(now, t_call) >= WAITED_US or anchor is None:
            self._anchor = now
        else:
            period = self.period
            k = ticks_diff(t_call, anchor) // period
            if ticks_diff(now, ticks_add(anchor, (k + 1) * period)) < -SLACK_US:
                t = ticks_add(anchor, k * period)       # buffered: on the grid
            else:
                self._anchor = now
        last = self.last_frame
        if last is not None and ticks_diff(t, last) >= self._late:
            period = self.period
            self.dropped += (ticks_diff(t, last) + period // 2) // period - 1
        self.last_frame = t
        self.frames += 1
        return img

    def _retry_capture(self):
        if self.sensor is None or ticks_diff(self._retry, time.ticks_ms()) > 0:
            time.sleep_ms(10)           # no camera: pace the loop for the audio work
            return None
        self._retry = None
        img = self.capture()
        if img is not None:
            self.faults.clear(F.CAMERA)
        return img
