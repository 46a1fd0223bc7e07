"""Reference frame of the unloaded sole: what makes a force model transfer between paws.

Every cast sole, inked lattice, LED and camera placement differs, so the raw picture of one paw
is not the picture of another. A force model whose sidecar has ``input.reference`` is trained on
the *difference* between a frame and the same paw unloaded; the firmware captures that
reference itself and feeds the model the difference, so the unit's own pattern, illumination and
camera pose largely cancel (docs/model_contract.md, docs/training.md)::

    ref = Reference({"frames": 8, "offset": 128}, 45, 30)
    ref.apply(img)      # img: grayscale, already shrunk to 45x30; changed in place

The reference is the rounded mean of a *take* of ``frames`` still frames (``take.Take``: its
first frame the anchor, a frame added only when its RMS difference to it is at most
``input.reference.still``; one that is not makes the take wait for the next tare). A take
begins at boot and at ``tare()`` (REQ_TARE: the robot asks with the foot in the air, in
swing), resumes a waiting one, or changes nothing while one runs. The reference in use stays
in use while a take runs or waits; the take's last frame replaces it at once. Before the first
take completes (boot) every frame becomes the offset: the model sees a zero difference and
reports its unloaded output (``lo`` all 255, ``hi`` all offset). A take frame is whole-array
ulab work (the stillness check and the 16-bit sums, ``take.py``); the last one makes the mean,
C ``round()`` of the float ``sum / k`` written into ``lo``'s pixels, then the two saturated
halves by image operations (docs/firmware.md "The tare"), where a per-pixel Python loop took
11 ms. After that every frame becomes, in place,

    clamp(pixel - reference + offset, 0, 255)

by two saturating whole-image operations of OpenMV's C image library on images made at boot:
``img.sub(lo)`` with ``lo = max(reference - offset, 0)``, then ``img.add(hi)`` with
``hi = max(offset - reference, 0)``. On grayscale both saturate on every supported release
(``imlib_add_line_op`` / ``imlib_sub_line_op``: ``IM_MIN(p, COLOR_GRAYSCALE_MAX)`` /
``IM_MAX(p, COLOR_GRAYSCALE_MIN)`` in ``src/omv/imlib/mathop.c``@v4.4.2; ``__UQADD8`` /
``__UQSUB8`` in ``src/omv/imlib/mathop.c``@v4.6.20 and ``lib/imlib/mathop.c``@v5.0.0; entry
points ``py_image_add`` / ``py_image_sub``), so nothing is
allocated per frame and the result is exact integer arithmetic on every release.
The training pipeline computes the same function on the host (``tools/train/reference.py``).
"""
import image
from ulab import numpy as np

import take as takes

MAX_FRAMES = 64         # sums of up to 64 frames of 0..255 fit the 16-bit sums


class Reference:
    """The reference of one force model: ``spec`` is the sidecar's ``input.reference``."""

    def __init__(self, spec, width, height):
        self.frames = spec["frames"]
        self.offset = spec["offset"]
        self.width = width
        self.height = height
        self.lo = image.Image(width, height, image.GRAYSCALE)
        self.hi = image.Image(width, height, image.GRAYSCALE)
        # ulab views of their pixels, made once (headers only: the images own the memory)
        self._lo = np.frombuffer(self.lo.bytearray(), dtype=np.uint8)
        self._hi = np.frombuffer(self.hi.bytearray(), dtype=np.uint8)
        self._take = takes.Take(spec, width * height, floats=True)
        self._lo[:] = 255               # no reference yet: every frame becomes the offset
        self._hi[:] = self.offset
        self.busy = True                # a take is running: the next frame is a take frame

    def ready(self):
        """A reference is in use and no take is in progress."""
        return self._take.state == takes.READY

    def state(self):
        """The take's state: ``protocol.REF_TAKING`` / ``REF_WAITING`` / ``REF_READY``."""
        return self._take.state

    def tare(self):
        """REQ_TARE (``take.Take.request``): begin a take, resume a waiting one, or nothing
        while one runs; the reference in use stays in use until the take completes."""
        t = self._take
        t.request()
        self.busy = t.state == takes.TAKING

    def apply(self, img):
        """Turn ``img`` (grayscale, ``width`` x ``height``) into its difference from the
        reference, in place; return it."""
        if self.busy:
            self._step(img)
        img.sub(self.lo)
        img.add(self.hi)
        return img

    def _step(self, img):
        """A take frame: checked and added (``take.Take.offer``); on the take's last frame
        ``lo`` / ``hi`` from the new mean, in whole-array operations (the per-pixel Python
        loop took 11.2 ms of a 23 ms frame)."""
        if img.width() != self.width or img.height() != self.height:
            raise ValueError("reference: frame %dx%d, wanted %dx%d"
                             % (img.width(), img.height(), self.width, self.height))
        t = self._take
        done = t.offer(np.frombuffer(img.bytearray(), dtype=np.uint8))
        self.busy = t.state == takes.TAKING
        if not done:
            return
        k = t.n
        # the mean: C round() of the float32 s / k (ndarray_copy_view_convert_type), which is
        # (s + k // 2) // k exactly: a tie is q + 1/2, exact in float32; any other quotient is
        # 1/128 or more from one, far beyond float32's error at 255. The quotient in place in
        # the take's floats (the check leaves finite values there); the assignment's uint8
        # copy is the completion's one allocation of pixels
        m = t.floats
        m -= m
        m += t.sums             # -= and += in place on every port (the unix port's stand-ins
        m /= k                  # make a new array for *= and /=: bound to m here)
        self._lo[:] = m
        self._hi[:] = self.offset
        self.hi.sub(self.lo)            # hi = max(offset - mean, 0), saturating
        self.lo.add(self.hi)            # lo = max(mean, offset) (at most 255)
        self._lo -= self.offset         # lo = max(mean - offset, 0), in place, uint8
