"""The paw in collection mode (``board/lib/collect.py``), read in a thread from the link.

    paw = PawStream(Connection("/dev/ttyACM0"))
    paw.start()
    for t_host, index, gray, t_device_us in paw.frames():   # gray: uint8 (160, 240)
        ...

A reader thread drains the link as fast as it arrives (so a slow consumer never makes the
port's buffer overflow) into two bounded queues: frames and audio chunks. A full queue drops its
oldest entry and counts it (``dropped_frames``, ``dropped_audio``).

Host times: ``tools.pawlink.connection.Connection`` maps each message's device time to host
time with its online clock fit (``ClockMap``) on the wall clock ``time.time()``. The rig's other
sources run on ``time.monotonic()``, so each message's time is moved onto the monotonic clock by
the two clocks' current difference, read when the message is handed over: both tick at the same
rate (short of an NTP slew), so the mapping keeps the fit's offset and drift.

Half frames (120x80, ``"collect": {"frame": "half"}``) are stored at the dataset's 240x160 by
repeating each pixel 2x2; the manifest records it (``paw_frame``).
"""
import queue
import threading
import time

import numpy as np

from tools.dataset import FRAME_SIZE

FULL = FRAME_SIZE                     # (240, 160)
HALF = (FRAME_SIZE[0] // 2, FRAME_SIZE[1] // 2)


class PawError(RuntimeError):
    """A paw that cannot be used (port missing or busy, no hello, not in collection mode)."""


def frame_image(width, height, pixels):
    """A frame message's pixels as uint8 (160, 240); half frames are repeated 2x2."""
    img = np.frombuffer(pixels, np.uint8)
    if (width, height) == FULL:
        return img.reshape(FULL[1], FULL[0])
    if (width, height) == HALF:
        return np.repeat(np.repeat(img.reshape(HALF[1], HALF[0]), 2, axis=0), 2, axis=1)
    raise PawError("frame message of %dx%d: the rig expects %dx%d or %dx%d"
                   % ((width, height) + FULL + HALF))


def host_to_monotonic(t_host):
    """A ``time.time()`` instant as ``time.monotonic()``, by the clocks' current difference."""
    return t_host - (time.time() - time.monotonic())


class PawStream:
    """Frames and audio chunks from a :class:`Connection`, on the monotonic clock."""

    def __init__(self, connection, max_frames=256, max_audio=256):
        self.conn = connection
        self._frames = queue.Queue(max_frames)
        self._audio = queue.Queue(max_audio)
        self.frame_size = None
        self.status = None                  # newest status message fields
        self.received_frames = 0
        self.dropped_frames = 0
        self.dropped_audio = 0
        self.error = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="paw-reader", daemon=True)

    @property
    def source(self):
        return self.conn.source

    def start(self):
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        self.conn.close()
        self._thread.join(timeout=2)

    def clock_jitter_us(self):
        return self.conn.clock.jitter_us

    def link_stats(self):
        return self.conn.stats.as_dict()

    def request_clip(self):
        from tools.pawlink.protocol import P
        return self.conn.request(P.REQ_AUDIO_CLIP)

    def _put(self, q, item, counter):
        while True:
            try:
                q.put_nowait(item)
                return
            except queue.Full:
                try:
                    q.get_nowait()
                    setattr(self, counter, getattr(self, counter) + 1)
                except queue.Empty:
                    pass

    def _run(self):
        try:
            for msg in self.conn.messages():
                if self._stop.is_set():
                    break
                if msg.kind == "frame":
                    self.received_frames += 1
                    self.frame_size = (msg.width, msg.height)
                    item = (host_to_monotonic(msg.t_host), msg.t_device_us, msg.index,
                            frame_image(msg.width, msg.height, msg.pixels))
                    self._put(self._frames, item, "dropped_frames")
                elif msg.kind == "audio_clip":
                    item = (msg.first_sample_t_us, msg.rate,
                            np.frombuffer(msg.samples, "<i2").astype(np.int16))
                    self._put(self._audio, item, "dropped_audio")
                elif msg.kind == "status":
                    self.status = msg.fields
        except Exception as exc:            # handed to the consumer, who names the device
            if not self._stop.is_set():
                self.error = exc
        finally:
            self._frames.put(None)
            self._audio.put(None)

    def _drain(self, q, timeout):
        while True:
            try:
                item = q.get(timeout=timeout)
            except queue.Empty:
                if self._stop.is_set():
                    return
                yield "idle"
                continue
            if item is None:
                if self.error is not None:
                    raise self.error
                return
            yield item

    def frames(self, timeout=0.5):
        """Yield ``(t_host, index, gray, t_device_us)`` until the link ends; None while idle."""
        for item in self._drain(self._frames, timeout):
            if isinstance(item, str):
                yield None
            else:
                t_host, t_device_us, index, gray = item
                yield t_host, index, gray, t_device_us

    def audio(self, timeout=0.5):
        """Yield ``(first_sample_t_us, rate, int16 samples)``; None while nothing arrives."""
        for item in self._drain(self._audio, timeout):
            yield None if isinstance(item, str) else item
