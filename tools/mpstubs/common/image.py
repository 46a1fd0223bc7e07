"""Stand-in for OpenMV's ``image`` module: what lives where, not what the pixels become.

``Image(w, h, fmt)`` puts its zeroed pixels on the GC heap, as ``xalloc0`` does; a frame from
``sensor.snapshot()`` or ``copy_to_fb=True`` lives in the frame buffer (off the heap).
``scale``/``crop`` work in place by default and ``copy=True`` or ``copy()`` makes a heap image,
with OpenMV's argument rules per profile (positional with ``x_size``/``y_size`` up to v4.5.4,
keyword-only from v4.5.5; ``openmv_api.md`` section 2). Pixels of frame-buffer images exist
only if board code reads them; that host-only buffer is counted in ``_paw.fb_shadow`` and
subtracted by ``tools/budget.py``. Resizing keeps the pixel values unspecified (zeros).
"""
import _paw
import _profile

BINARY = 0x08010000
GRAYSCALE = 0x08020001
RGB565 = 0x0C030002
AREA = 1                    # imlib.h image_hint_t (values: host_emulator/openmv/_pixfmt.py)
BILINEAR = 2
BICUBIC = 4
CENTER = 128
_BPP = {BINARY: 0, GRAYSCALE: 1, RGB565: 2}
_shadow = None


def _nbytes(w, h, fmt):
    if fmt == BINARY:
        return ((w + 31) // 32) * 4 * h
    return w * h * _BPP[fmt]


class Image:
    def __init__(self, w, h=None, fmt=GRAYSCALE, buffer=None, copy_to_fb=False):
        if isinstance(w, str):
            raise OSError("stand-in cannot load image files")
        if w <= 0 or h <= 0:
            raise OSError("Invalid image size")
        if fmt not in _BPP:
            raise OSError("Pixel format is not set or unsupported")
        self._w = w
        self._h = h
        self._fmt = fmt
        self._fb = copy_to_fb
        if buffer is not None:
            self._buf = buffer
        elif copy_to_fb:
            self._buf = None
        else:
            self._buf = bytearray(_nbytes(w, h, fmt))

    def width(self):
        return self._w

    def height(self):
        return self._h

    def format(self):
        return self._fmt

    def size(self):
        return _nbytes(self._w, self._h, self._fmt)

    def bytearray(self):
        if self._buf is None:
            return _fb_pixels(self.size())
        return self._buf

    def get_pixel(self, x, y, rgbtuple=None):
        if not (0 <= x < self._w and 0 <= y < self._h):
            return None
        return 0 if self._fmt == GRAYSCALE else (0, 0, 0)

    def _to(self, w, h, copy, copy_to_fb):
        if copy is True or isinstance(copy, Image):
            out = copy if isinstance(copy, Image) else Image(w, h, self._fmt, copy_to_fb=copy_to_fb)
            out._w, out._h = w, h
            return out
        if not self._fb and self._buf is not None and _nbytes(w, h, self._fmt) > len(self._buf):
            raise OSError("The new image won't fit in the target frame buffer!")
        self._w, self._h = w, h
        return self

    def scale(self, *args, **kw):
        if args and _profile.SCALE_KWONLY:
            raise TypeError("function doesn't take positional arguments")
        names = ("x_scale", "y_scale", "roi", "rgb_channel", "alpha", "color_palette",
                 "alpha_palette", "hint", "x_size", "y_size", "copy")
        for name, value in zip(names, args):
            kw[name] = value
        if _profile.SCALE_KWONLY and ("x_size" in kw or "y_size" in kw):
            raise TypeError("unexpected keyword argument 'x_size'")
        roi = kw.get("roi") or (0, 0, self._w, self._h)
        xs, ys = kw.get("x_scale"), kw.get("y_scale")
        xn, yn = kw.get("x_size"), kw.get("y_size")
        if (xs is not None and xn is not None) or (ys is not None and yn is not None):
            raise ValueError("Choose either x_scale or x_size not both!")
        if xn is not None or yn is not None:
            w = xn if xn is not None else int(roi[2] * yn / roi[3])
            h = yn if yn is not None else int(roi[3] * xn / roi[2])
        else:
            xs = 1.0 if xs is None and ys is None else (ys if xs is None else xs)
            ys = xs if ys is None else ys
            w, h = int(roi[2] * xs), int(roi[3] * ys)
        if w <= 0 or h <= 0:
            raise ValueError("Invalid scale")
        return self._to(w, h, kw.get("copy", False), kw.get("copy_to_fb", False))

    crop = scale

    def to_ndarray(self, dtype, buffer=None):
        """``Image.to_ndarray(dtype, buffer=None)`` (py_image.c, from v4.5.6): an ndarray of
        (h, w) for grayscale, (h, w, 3) for RGB565, dtype 'b', 'B' or 'f'; with ``buffer`` the
        array is a view of it (only the ndarray object is new), else a new dense array."""
        if _profile.VERSION < (4, 5, 6):
            raise AttributeError("'Image' object has no attribute 'to_ndarray'")
        from ulab import numpy as np
        code = dtype if isinstance(dtype, int) else ord(dtype[0])
        size = {98: 1, 66: 1, 102: 4}.get(code)
        if size is None:
            raise ValueError("Unsupported dtype")
        if self._fmt == GRAYSCALE:
            shape = (self._h, self._w)
        elif self._fmt == RGB565:
            shape = (self._h, self._w, 3)
        else:
            raise ValueError("Unsupported pixformat")
        n = 1
        for d in shape:
            n *= d
        if buffer is None:
            return np.zeros(shape, dtype=code)
        if n * size > len(buffer):
            raise ValueError("Buffer is too small")
        return np.frombuffer(buffer, dtype=code, count=n).reshape(shape)

    def _mathop(self, image, *args, **kw):
        """``add``/``sub`` with another image (py_image.c ``imlib_image_operation``): in place,
        nothing allocated; the pixel values are not modelled."""
        if (isinstance(image, Image)
                and (image._w, image._h, image._fmt) != (self._w, self._h, self._fmt)):
            raise OSError("Images not equal!")
        return self

    add = _mathop
    sub = _mathop

    def copy(self, roi=None, x_scale=1.0, y_scale=1.0, copy_to_fb=False, **kw):
        w, h = (roi[2], roi[3]) if roi else (self._w, self._h)
        return self._to(int(w * x_scale), int(h * y_scale), True, copy_to_fb)


def _fb_pixels(n):
    """Host-only pixels for a frame-buffer image; grown once, counted as ``fb_shadow``."""
    global _shadow
    if _shadow is None or len(_shadow) < n:
        _shadow = bytearray(n)
        _paw.fb_shadow = n
    return memoryview(_shadow)[:n]
