"""Reference frame of the unloaded sole: what makes a force model transfer between paws.

Every cast sole, inked lattice, LED and camera placement differs, so the raw picture of one paw
is not the picture of another. A force model whose sidecar has ``input.reference`` is trained on
the *difference* between a frame and the same paw unloaded; the firmware captures that
reference itself and feeds the model the difference, so the unit's own pattern, illumination and
camera pose largely cancel (docs/model_contract.md, docs/training.md)::

    ref = Reference({"frames": 8, "offset": 128}, 45, 30)
    ref.apply(img)      # img: grayscale, already shrunk to 45x30; changed in place

The first ``frames`` frames after boot are the reference, and again the first ``frames`` after
``restart()`` (a tare, REQ_TARE: the robot asks with the foot in the air, in swing; at boot the
foot may be in stance). While they are being taken each frame is also used against the mean so
far, so the model sees a near-zero difference and reports its unloaded output. A taking frame
is whole-array work: the 16-bit sums in ulab (uint16 ``+=`` of the frame's view), the mean as
C ``round()`` of the float ``sum / k`` written into ``lo``'s pixels, then the two saturated
halves by image operations; about 0.9 ms on the board's cost model, where a per-pixel Python
loop took 11 ms (docs/firmware.md "The tare"). After that every frame becomes, in place,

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
        self._sum = None        # 16-bit sums while a reference is being taken, else None
        self._mean = None       # their float quotient (made once per reference, not per frame)
        self.taken = 0
        self.restart()

    def ready(self):
        return self.taken >= self.frames

    def restart(self):
        """The next ``frames`` frames become the reference (a tare, the foot in the air); while
        they are taken each one is used against the mean so far, as at boot. The old reference
        stays in use until the first of them arrives."""
        if self._sum is None:
            n = self.width * self.height
            self._sum = np.zeros(n, dtype=np.uint16)
            self._mean = np.zeros(n, dtype=np.float)
        else:
            self._sum -= self._sum      # a tare while one is being taken: start again
        self.taken = 0

    def apply(self, img):
        """Turn ``img`` (grayscale, ``width`` x ``height``) into its difference from the
        reference, in place; return it."""
        if self.taken < self.frames:
            self._take(img)
        img.sub(self.lo)
        img.add(self.hi)
        return img

    def _take(self, img):
        """Add one frame to the reference and rebuild ``lo`` / ``hi`` from the mean so far, in
        whole-array operations (the per-pixel Python loop took 11.2 ms of a 23 ms frame)."""
        if img.width() != self.width or img.height() != self.height:
            raise ValueError("reference: frame %dx%d, wanted %dx%d"
                             % (img.width(), img.height(), self.width, self.height))
        s = self._sum
        s += np.frombuffer(img.bytearray(), dtype=np.uint8)    # in place, uint16
        self.taken += 1
        k = self.taken
        # the mean: C round() of the float32 s / k (ndarray_copy_view_convert_type), which is
        # (s + k // 2) // k exactly: a tie is q + 1/2, exact in float32; any other quotient is
        # 1/128 or more from one, far beyond float32's error at 255. The quotient in place in
        # its own buffer: the assignment's uint8 copy is the frame's one allocation of pixels
        m = self._mean
        m -= m                  # -= and += in place on every port (the unix port's
        m += s                  # stand-ins make a new array for *= and /=)
        m /= k
        self._lo[:] = m
        self._hi[:] = self.offset
        self.hi.sub(self.lo)            # hi = max(offset - mean, 0), saturating
        self.lo.add(self.hi)            # lo = max(mean, offset) (at most 255)
        self._lo -= self.offset         # lo = max(mean - offset, 0), in place, uint8
        if k >= self.frames:
            self._sum = self._mean = None
