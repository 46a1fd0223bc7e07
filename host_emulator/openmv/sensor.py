"""OpenMV ``sensor`` module for the Nicla Vision's GC2145 camera.

Follows the OpenMV sources (``openmv/openmv@v4.5.5:
src/omv/modules/py_sensor.c``, ``src/omv/common/sensor_utils.c``, ``src/omv/ports/stm32/sensor.c``,
``src/omv/sensors/gc2145.c``; ``@v4.4.3:py_sensor.c`` for the 4.4 control errors).

Virtual time (``docs/architecture.md``): frame k completes at ``k * 1e6 / 43`` us for every frame
size. ``snapshot()`` waits for the first frame that completes after the call started; frames that
completed since the previous snapshot count in ``dev.stats['frames_dropped']``, captured ones in
``dev.stats['frames']``. A frame skipped after a format/size change is counted in
``dev.stats['frames_skipped']``.

Device hooks (read with ``getattr`` defaults; nothing else in the device is required):

- ``dev.stimulus.frame(index, t_us)`` -> uint8 (160, 240) grayscale; it is resized (nearest) to
  other frame sizes; ``None`` stimulus gives a mid-gray (128) frame.
- ``dev.on_frame(index, t_us, frame_us)`` is called for every captured frame; it counts captured
  and dropped frames (``stats['frames_captured']``, ``stats['frames_dropped']``) and records
  ground truth. A device without it gets the same two counters from this module.
- ``dev.camera_fault``: ``None`` (default); ``'timeout'`` -> ``snapshot()`` waits
  SENSOR_TIMEOUT_MS (3000 ms) of device time then raises RuntimeError "Frame capture has timed
  out."; ``'absent'`` -> :func:`_board_import_check` (called by the import bridge when board code
  imports ``sensor``) raises RuntimeError "Failed to detect the image sensor or image sensor is
  detached.".
- ``dev.state['sensor']``: this module's state (:class:`_State`), created on first use.
- ``dev.print``: where the 4.6 "WARNING: ..." lines go.
"""

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import image

# pixel formats (imlib.h) and chip id
BINARY, GRAYSCALE, RGB565 = image.BINARY, image.GRAYSCALE, image.RGB565
BAYER, YUV422, JPEG = image.BAYER, image.YUV422, image.JPEG
GC2145 = 0x2145

# frame sizes: enum index -> (w, h) (resolution[][2] of sensor_utils.c)
_RESOLUTION = [
    (0, 0), (88, 72), (176, 144), (352, 288), (88, 60), (176, 120), (352, 240), (40, 30),
    (80, 60), (160, 120), (320, 240), (640, 480), (30, 20), (60, 40), (120, 80), (240, 160),
    (480, 320), (64, 32), (64, 64), (128, 64), (128, 128), (160, 160), (320, 320), (128, 160),
    (128, 160), (720, 480), (752, 480), (800, 600), (1024, 768), (1280, 768), (1280, 1024),
    (1280, 960), (1600, 1200), (1280, 720), (1920, 1080), (2560, 1440), (2048, 1536),
    (2560, 1600), (2592, 1944),
]
(QQCIF, QCIF, CIF, QQSIF, QSIF, SIF, QQQQVGA, QQQVGA, QQVGA, QVGA, VGA, HQQQQVGA, HQQQVGA,
 HQQVGA, HQVGA, HVGA, B64X32, B64X64, B128X64, B128X128, B160X160, B320X320, LCD, QQVGA2, WVGA,
 WVGA2, SVGA, XGA, WXGA, SXGA, SXGAM, UXGA, HD, FHD, QHD, QXGA, WQXGA, WQXGA2) = range(1, 39)

SINGLE_BUFFER, DOUBLE_BUFFER, TRIPLE_BUFFER, VIDEO_FIFO = 1, 2, 3, 4

FPS = 43.0
FRAME_US = 1e6 / FPS
SENSOR_TIMEOUT_MS = 3000
_MAX_W, _MAX_H = 1600, 1200                     # GC2145 active array (UXGA)
_GC2145_FORMATS = (RGB565, YUV422, GRAYSCALE, BAYER)

ERR_CTL = "Sensor control failed."
ERR_UNSUPPORTED = "The requested operation is not supported by the image sensor."
ERR_TIMEOUT = "Frame capture has timed out."
ERR_FRAMESIZE = "Frame size is not supported or is not set."
ERR_PIXFORMAT = "Pixel format is not supported or is not set."
ERR_OVERFLOW = "Frame buffer overflow, try reducing the frame size."
ERR_DETECT = "Failed to detect the image sensor or image sensor is detached."


class _State:
    """Sensor registers after ``sensor_init()``: everything zero (INVALID)."""

    def __init__(self):
        self.pixformat = 0
        self.framesize = 0
        self.window = (0, 0, 0, 0)
        self.hmirror = self.vflip = self.transpose = False
        self.auto_exposure = self.auto_whitebal = True
        self.skip_next = False
        self.delays = True
        self.last_index = None          # frame index of the previous snapshot
        self.framebuffers = 1
        self.explicit_buffers = False   # set_framebuffers() called: no auto re-pick


def _dev():
    return runtime.device()


def _state(dev=None):
    dev = dev or _dev()
    st = dev.state.get("sensor")
    if st is None:
        st = dev.state["sensor"] = _State()
    return st


def _board_import_check():
    """Called by the import bridge when board code imports ``sensor``."""
    if getattr(_dev(), "camera_fault", None) == "absent":
        raise RuntimeError(ERR_DETECT)


def _settle(dev, st, window=False):
    """Shared tail of set_pixformat/set_framesize: 100 ms delay, skip a frame, re-pick the
    buffer count; ``window``: back to the full frame (set_framesize only: set_pixformat keeps
    the window, sensor_set_pixformat in sensor_utils.c@v4.4.2, omv_csi.c@v4.6.20/@v5.0.0)."""
    if st.delays:
        dev.wait_until(dev.now_us() + 100_000)
    st.skip_next = True
    if window or st.window[2] == 0:
        w, h = _RESOLUTION[st.framesize]
        st.window = (0, 0, w, h)
    if not st.explicit_buffers:
        st.framebuffers = _auto_buffers(dev, st)
    st.last_index = None


def _auto_buffers(dev, st):
    """``framebuffer_auto_adjust_buffers`` (framebuffer.c@v4.4.2), ``omv_csi_set_framebuffers(-1)``
    (@v4.6.20, @v5.0.0): the release's own rule, through the memory model, which reserves the
    buffers (``FrameBufferModel.set_buffers``; buffers are sized w * h * 2 of the window). A
    frame that fits no buffer is reported by ``snapshot()`` ("Frame buffer overflow"), not
    here (inferred)."""
    try:
        return _set_buffers(dev, st, -1)
    except RuntimeError:
        return 1


def _set_buffers(dev, st, count):
    w, h = st.window[2], st.window[3]
    if not w or not h:
        w, h = _RESOLUTION[st.framesize] if st.framesize else (0, 0)
    if not w or not h:
        return st.framebuffers if count == -1 else count
    set_buffers = getattr(dev.fb, "set_buffers", None)
    if set_buffers is None:
        return 3 if count == -1 else count
    try:
        return set_buffers(count, w * h * 2)
    except ValueError:
        raise RuntimeError(ERR_OVERFLOW) from None


def reset():
    """sensor_reset: pixformat, framesize, mirror/flip/transpose back to 0; buffers flushed."""
    dev = _dev()
    st = _state(dev)
    st.pixformat = st.framesize = 0
    st.hmirror = st.vflip = st.transpose = False
    st.window = (0, 0, 0, 0)
    st.skip_next = False
    image.framebuffer(dev).valid = False
    if st.delays:
        dev.wait_until(dev.now_us() + 100_000)


def disable_delays(disable=None):
    st = _state()
    if disable is None:
        return not st.delays
    st.delays = not disable


def set_pixformat(pixformat):
    dev = _dev()
    st = _state(dev)
    if pixformat == st.pixformat:
        return
    if pixformat not in _GC2145_FORMATS:
        raise RuntimeError(ERR_CTL)
    if pixformat not in (GRAYSCALE, RGB565):
        raise NotImplementedError("emulator: only GRAYSCALE and RGB565 capture is emulated")
    st.pixformat = pixformat
    _settle(dev, st)


def get_pixformat():
    st = _state()
    if not st.pixformat:
        raise RuntimeError(ERR_PIXFORMAT)
    return st.pixformat


def set_framesize(framesize):
    dev = _dev()
    st = _state(dev)
    if framesize == st.framesize:
        return
    if not 0 < int(framesize) < len(_RESOLUTION):
        raise ValueError("Invalid frame size")
    w, h = _RESOLUTION[framesize]
    if w > _MAX_W or h > _MAX_H:
        raise RuntimeError(ERR_CTL)
    st.framesize = int(framesize)
    _settle(dev, st, window=True)


def get_framesize():
    st = _state()
    if not st.framesize:
        raise RuntimeError(ERR_FRAMESIZE)
    return st.framesize


def width():
    """Full frame-size width (ignores windowing); 0 before a size is set."""
    return _RESOLUTION[_state().framesize][0]


def height():
    return _RESOLUTION[_state().framesize][1]


def get_id():
    return GC2145


def set_framebuffers(count):
    """1-3 buffers (4 and more is the video FIFO, not emulated); the queue restarts."""
    count = int(count)
    if count < 1:
        raise ValueError("Invalid number of frame buffers")
    if count > 3:
        raise NotImplementedError("sensor.set_framebuffers(%d) (video FIFO) is not emulated; "
                                  "see docs/fidelity.md" % count)
    dev = _dev()
    st = _state(dev)
    st.framebuffers = _set_buffers(dev, st, count)
    st.explicit_buffers = True
    st.last_index = None


def get_framebuffers():
    return _state().framebuffers


def set_windowing(roi, *more):
    """(w, h) centred, (x, y, w, h), or 2/4 bare ints; a partly-outside ROI is clipped."""
    st = _state()
    if not st.framesize:
        raise RuntimeError(ERR_FRAMESIZE)
    vals = (roi,) + more if more else tuple(roi) if isinstance(roi, (tuple, list)) else (roi,)
    res_w, res_h = _RESOLUTION[st.framesize]
    if len(vals) == 2:
        w, h = int(vals[0]), int(vals[1])
        x, y = (res_w - w) // 2, (res_h - h) // 2
    elif len(vals) == 4:
        x, y, w, h = (int(v) for v in vals)
    else:
        raise ValueError("The tuple/list must either be (x, y, w, h) or (w, h)")
    if w < 1 or h < 1:
        raise ValueError("Invalid ROI dimensions!")
    x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, res_w), min(y + h, res_h)
    if x1 <= x0 or y1 <= y0:
        raise ValueError("ROI does not overlap on the image!")
    st.window = (x0, y0, x1 - x0, y1 - y0)


def get_windowing():
    return _state().window


def _flag(name, value):
    st = _state()
    if value is None:
        return getattr(st, name)
    setattr(st, name, bool(value))


def set_hmirror(enable):
    _flag("hmirror", enable)


def get_hmirror():
    return _flag("hmirror", None)


def set_vflip(enable):
    _flag("vflip", enable)


def get_vflip():
    return _flag("vflip", None)


def set_transpose(enable):
    _flag("transpose", enable)


def get_transpose():
    return _flag("transpose", None)


def _unsupported(what):
    """A control the GC2145 driver lacks: 4.4 raises, 4.6 prints a warning (commit dbf4996f2)."""
    if _dev().profile.unsupported_ctrl == "raise":
        raise RuntimeError(ERR_UNSUPPORTED)
    dev = _dev()
    (getattr(dev, "print", None) or print)(
        "WARNING: %s control is not supported by this image sensor." % what)


def set_auto_gain(enable, gain_db=None, gain_db_ceiling=None):
    """GC2145 never provides auto gain."""
    _unsupported("Auto Gain")


def set_auto_exposure(enable, exposure_us=None):
    """Enable bit only; ``exposure_us`` is ignored by the GC2145 driver."""
    _state().auto_exposure = bool(enable)


def set_auto_whitebal(enable, rgb_gain_db=None):
    _state().auto_whitebal = bool(enable)


def get_gain_db():
    raise RuntimeError(ERR_UNSUPPORTED)


def get_exposure_us():
    raise RuntimeError(ERR_UNSUPPORTED)


def _frame_pixels(dev, st, index, t_us):
    """The stimulus frame for ``index`` at the current frame size and window, as stored."""
    stim = getattr(dev, "stimulus", None)
    gray = np.full((160, 240), 128, np.uint8) if stim is None else np.asarray(
        stim.frame(index, t_us), dtype=np.uint8)
    res_w, res_h = _RESOLUTION[st.framesize]
    if gray.shape != (res_h, res_w):
        ys = np.arange(res_h) * gray.shape[0] // res_h
        xs = np.arange(res_w) * gray.shape[1] // res_w
        gray = gray[ys[:, None], xs[None, :]]
    x, y, w, h = st.window
    gray = gray[y:y + h, x:x + w]
    if st.hmirror:
        gray = gray[:, ::-1]
    if st.vflip:
        gray = gray[::-1, :]
    if st.transpose:
        gray = gray.T
    return gray if st.pixformat == GRAYSCALE else image.gray_to_rgb565(gray)


def _next_index(now, st):
    """The camera frame ``snapshot()`` called at ``now`` returns (frame k completes at k * P and
    is captured during the period before it; sensor.c@v4.4.2 DCMI/DMA callbacks, framebuffer.c):

    - 3 buffers: capture never stops; the newest frame completed since the previous snapshot
      comes back at once (stale by up to a period, the ones before it are dropped), else the
      next one to complete.
    - 2 buffers: one is the caller's, one takes the next frame; a frame that starts with no free
      buffer aborts the capture and flushes the queue, so a call after the next frame started
      waits for a fresh capture from the following frame start (1-2 periods).
    - 1 buffer: capture into the freed buffer starts at the next frame start.
    """
    done = int(now // FRAME_US)                 # frames completed by now
    starting = done + 1 if done * FRAME_US < now else done + 0
    last = st.last_index
    n = st.framebuffers
    if n >= 3:
        if last is not None and done > last:
            return done
        return done + 1
    if n == 2:
        if last is None or now <= (last + 1) * FRAME_US:
            return max(done + 1 if done * FRAME_US < now else done, (last or 0) + 1)
        return starting + 1
    return starting + 1


def snapshot(**kwargs):
    """Wait for the next frame and return a new Image aliasing the frame buffer."""
    dev = _dev()
    st = _state(dev)
    if not st.pixformat:
        raise RuntimeError(ERR_PIXFORMAT)
    if not st.framesize:
        raise RuntimeError(ERR_FRAMESIZE)
    if getattr(dev, "camera_fault", None) == "timeout":
        dev.wait_until(dev.now_us() + SENSOR_TIMEOUT_MS * 1000,
                       deliver=dev.profile.snapshot_runs_callbacks)    # the same WFI wait
        raise RuntimeError(ERR_TIMEOUT)
    w, h = st.window[2], st.window[3]
    if st.transpose:
        w, h = h, w
    nbytes = image.image_size(w, h, st.pixformat)
    fb = image.framebuffer(dev)
    if nbytes > len(fb.store):
        raise RuntimeError(ERR_OVERFLOW)
    index = _next_index(dev.now_us(), st)
    stats = dev.stats
    if st.skip_next:
        st.skip_next = False
        stats["frames_skipped"] = stats.get("frames_skipped", 0) + 1
        index = max(index, int(dev.now_us() // FRAME_US) + 1) + 1
    t_us = index * FRAME_US                 # when the frame completed (earlier if buffered)
    # The 4.x wait is a bare WFI loop: scheduled callbacks stay pending until snapshot returns
    # (sensor.c@v4.4.2, omv_csi.c@v4.6.20); v4.8.0+ call mp_event_handle_nowait() in it.
    dev.wait_until(max(int(np.ceil(t_us)), dev.now_us()),
                   deliver=dev.profile.snapshot_runs_callbacks)
    fb.set(dev, w, h, st.pixformat)
    img = image.Image._wrap(fb.store, w, h, st.pixformat, True)
    image.pixels(img)[:] = _frame_pixels(dev, st, index, int(t_us))
    on_frame = getattr(dev, "on_frame", None)
    if on_frame is not None:
        on_frame(index, int(t_us), FRAME_US)
    else:
        stats["frames_captured"] = stats.get("frames_captured", 0) + 1
        if st.last_index is not None and index > st.last_index + 1:
            stats["frames_dropped"] = stats.get("frames_dropped", 0) + index - st.last_index - 1
    st.last_index = index
    return img


def skip_frames(*args, **kwargs):
    """``skip_frames([n], time=ms)``: take ``n`` snapshots (stop early only if ``time`` was
    given and ran out); with no ``n``, snapshots until ``time`` (default 300) ms have passed.
    Only a positional ``n`` and the ``time`` keyword are read, so ``skip_frames(n=10)`` acts
    like ``skip_frames()``."""
    n = args[0] if args else None
    time = kwargs.get("time")
    dev = _dev()
    start = dev.now_us()
    if n is None:
        limit = (300 if time is None else time) * 1000
        while dev.now_us() - start < limit:
            snapshot()
        return
    for _ in range(int(n)):
        if time is not None and dev.now_us() - start >= time * 1000:
            break
        snapshot()


def get_fb():
    """A new Image over the current frame buffer, or None before the first frame."""
    dev = _dev()
    fb = image.framebuffer(dev)
    if not fb.valid:
        return None
    return image.Image._wrap(fb.store, fb.w, fb.h, fb.fmt, True)


# host-only work, run untraced under the line tracer (runtime.host_work): a callback its wait
# delivers (snapshot_runs_callbacks) runs traced and charged as ever (Clock.untraced)
runtime.host_work_table(globals(), "snapshot skip_frames")
