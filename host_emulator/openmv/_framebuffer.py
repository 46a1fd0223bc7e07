"""The board's one main frame buffer (``framebuffer.c``): its bytes and its header (w, h, format).

Snapshot images alias it; ``copy_to_fb=True`` puts an image there. The memory it takes is the
device's frame-buffer model (``host_emulator/framebuffer.py``, ``dev.fb.set_frame``)."""

from host_emulator import runtime
from host_emulator.openmv._pixfmt import image_size


class FrameBuffer:
    """The board's one main frame buffer: its bytes and its header (w, h, format)."""

    def __init__(self, nbytes):
        self.store = bytearray(nbytes)
        self.w = self.h = self.fmt = 0
        self.valid = False

    def set(self, dev, w, h, fmt):
        self.w, self.h, self.fmt, self.valid = w, h, fmt, True
        dev.fb.set_frame(image_size(w, h, fmt))


def framebuffer(dev=None):
    """The current device's :class:`FrameBuffer` (kept in ``dev.state['framebuffer']``)."""
    dev = dev or runtime.device()
    fb = dev.state.get("framebuffer")
    if fb is None:
        fb = dev.state["framebuffer"] = FrameBuffer(dev.fb.fb_bytes)
    return fb


def fit_message(dev):
    return ("The new image won't fit in the target frame buffer!" if dev.profile.image_errors_v44
            else "The image doesn't fit in the frame buffer!")
