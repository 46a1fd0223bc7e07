"""``image.Image`` filters (``py_image.c`` -> ``filter.c``, ``binary.c``, ``isp.c``): mean, median,
mode, midpoint, morph, gaussian, laplacian, binary, erode/dilate/open/close, gamma_corr.

Functions of an image (``self``), attached to ``image.Image`` as its methods; the pixel work
is ``_imlib_filters`` / ``_imlib``. Arguments after the first are keyword-only from v4.5,
keyword-or-positional on v4.4 (``_args.filter_args``).
"""

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import _imlib, _imlib_filters
from host_emulator.openmv._args import (filter_args, ksize_arg, mask_of, no_extra, openmv_tag,
                                        parse_thresholds, seq, to_int)
from host_emulator.openmv._framebuffer import framebuffer
from host_emulator.openmv._pixfmt import (BINARY, GRAYSCALE, RGB565, image_size, pixels_of,
                                          put_pixels)

# the window filters: (their extra parameter and its default, the algorithm); the parameter
# comes first, then threshold, offset, invert, mask (py_image_mean/median/mode/midpoint)
_WINDOW = {"mean": (None, None, _imlib_filters.mean_filter),
           "median": ("percentile", 0.5, _imlib_filters.median_filter),
           "mode": (None, None, _imlib_filters.mode_filter),
           "midpoint": ("bias", 0.5, _imlib_filters.midpoint_filter)}


def _window(img, what, ksize, args, kwargs):
    param, default, fn = _WINDOW[what]
    names = ("threshold", "offset", "invert", "mask")
    defaults = {"threshold": False, "offset": 0, "invert": False, "mask": None}
    extra = ()
    if param is not None:
        names, defaults[param] = (param,) + names, default
    a = filter_args(args, kwargs, names, defaults)
    if param is not None:
        value = float(a.pop(param))
        if not 0 <= value <= 1:
            raise ValueError("0 <= %s <= 1!" % param)
        extra = (value,)
    dev = runtime.device()
    k = ksize_arg(ksize)
    mask = mask_of(img, dev, a.pop("mask"))
    out = fn(pixels_of(img), img._fmt, k, *extra, threshold=bool(a["threshold"]),
             offset=to_int(a["offset"]), invert=bool(a["invert"]), mask=mask)
    put_pixels(img, out)
    dev.charge(dev.cost.image(img._w * img._h * (2 * k + 1) ** 2))
    return img


def mean(self, ksize, *args, **kwargs):
    return _window(self, "mean", ksize, args, kwargs)


def median(self, ksize, *args, **kwargs):
    return _window(self, "median", ksize, args, kwargs)


def mode(self, ksize, *args, **kwargs):
    return _window(self, "mode", ksize, args, kwargs)


def midpoint(self, ksize, *args, **kwargs):
    return _window(self, "midpoint", ksize, args, kwargs)


def morph(self, ksize, kernel, *args, **kwargs):
    k = ksize_arg(ksize)
    n = 2 * k + 1
    if n > 31:
        raise ValueError("Kernel size too large!")
    items = seq(kernel)
    if len(items) == n:
        krn = []
        for row in items:
            row = seq(row)
            if len(row) != n:
                raise ValueError("Unexpected kernel dimensions!")
            krn += [to_int(v) for v in row]
    elif len(items) == n * n:
        krn = [to_int(v) for v in items]
    else:
        raise ValueError("Unexpected kernel dimensions!")
    return _morph(self, k, krn, sum(krn) or 1, args, kwargs, ())


def gaussian(self, ksize, *args, **kwargs):
    return _kernel(self, ksize, args, kwargs, "unsharp", _imlib_filters.gaussian_kernel)


def laplacian(self, ksize, *args, **kwargs):
    return _kernel(self, ksize, args, kwargs, "sharpen", _imlib_filters.laplacian_kernel)


def _kernel(img, ksize, args, kwargs, flag, kernel):
    """``gaussian``/``laplacian``: ``morph`` with the kernel of ``kernel`` (its first argument
    after ksize, ``flag``: unsharp/sharpen, may be positional on every release)."""
    k = ksize_arg(ksize)
    if 2 * k + 1 > 31:
        raise ValueError("Kernel size too large!")
    a = filter_args(args, kwargs, (flag,), {flag: False}, partial=True)
    krn, total = kernel(k, bool(a[flag]))
    return _morph(img, k, krn, total, args[1:] if args else (), kwargs, (flag,))


def _morph(self, k, krn, total, args, kwargs, skip):
    kw = {key: v for key, v in kwargs.items() if key not in skip}
    a = filter_args(args, kw, ("mul", "add", "threshold", "offset", "invert", "mask"),
                     {"mul": None, "add": None, "threshold": False, "offset": 0,
                      "invert": False, "mask": None})
    mul = 1.0 if a["mul"] is None else float(a["mul"])
    add = 0.0 if a["add"] is None else float(a["add"])
    dev = runtime.device()
    mask = mask_of(self, dev, a["mask"])
    pix = pixels_of(self)
    scale = np.float32(np.float32(mul) / np.float32(total))
    out = _imlib_filters.morph(pix, self._fmt, k, krn, scale, add, bool(a["threshold"]),
                               to_int(a["offset"]), bool(a["invert"]), mask)
    put_pixels(self, out)
    dev.charge(dev.cost.image(self._w * self._h * len(krn)))
    return self


def binary(self, thresholds, *args, **kwargs):
    names = ("invert", "zero", "mask", "to_bitmap", "copy")
    a = filter_args(args, kwargs, names, {"invert": False, "zero": False, "mask": None,
                                           "to_bitmap": False, "copy": False})
    dev = runtime.device()
    to_bitmap, copy = bool(a["to_bitmap"]), bool(a["copy"])
    if to_bitmap and self._fmt != BINARY and (a["zero"] or a["mask"] is not None):
        raise ValueError("Incompatible arguments!")
    if to_bitmap and not copy:
        if self._fmt == GRAYSCALE and self._w < 4 or self._fmt == RGB565 and self._w < 2:
            raise OSError("Can't convert to bitmap in place!")
    ts = parse_thresholds(thresholds)
    mask = mask_of(self, dev, a["mask"])
    out_fmt = BINARY if to_bitmap else self._fmt
    out = _imlib_filters.binary(pixels_of(self), self._fmt, out_fmt, ts, bool(a["invert"]),
                        bool(a["zero"]), mask)
    dev.charge(dev.cost.image(self._w * self._h * max(1, len(ts))))
    if copy:
        result = self._wrap(bytearray(image_size(self._w, self._h, out_fmt)), self._w,
                             self._h, out_fmt, False)
        dev.heap.alloc(result.size(), "image.Image", owner=result)
    else:
        result = self
        if out_fmt != self._fmt:
            self._fmt = out_fmt
            if self._fb:
                framebuffer(dev).set(dev, self._w, self._h, out_fmt)
    put_pixels(result, out)
    return result


def erode(self, ksize, *args, **kwargs):
    return _morph_op(self, ksize, args, kwargs, dilate=False)


def dilate(self, ksize, *args, **kwargs):
    return _morph_op(self, ksize, args, kwargs, dilate=True)


def open(self, ksize, *args, **kwargs):
    self.erode(ksize, *args, **kwargs)
    return self.dilate(ksize, *args, **kwargs)


def close(self, ksize, *args, **kwargs):
    self.dilate(ksize, *args, **kwargs)
    return self.erode(ksize, *args, **kwargs)


def _morph_op(self, ksize, args, kwargs, dilate):
    a = filter_args(args, kwargs, ("threshold", "mask"), {"threshold": 0, "mask": None})
    dev = runtime.device()
    k = ksize_arg(ksize)
    thr = to_int(a["threshold"])
    n = (2 * k + 1) ** 2
    mask = mask_of(self, dev, a["mask"])
    out = _imlib_filters.erode_dilate(pixels_of(self), self._fmt, k,
                              thr if dilate else n - 1 - thr, dilate, mask)
    put_pixels(self, out)
    dev.charge(dev.cost.image(self._w * self._h * n))
    return self


def gamma_corr(self, *args, **kwargs):
    """``imlib_gamma`` / ``imlib_gamma_corr@v4.4.2``: a lookup table per channel."""
    if openmv_tag() == "v4.4.2":
        names = ("gamma", "contrast", "brightness")
        a = filter_args(args, kwargs, names, {"gamma": 1.0, "contrast": 1.0,
                                               "brightness": 0.0})
    else:
        if args:
            raise TypeError("extra positional arguments given")
        a = {"gamma": kwargs.pop("gamma", None), "contrast": kwargs.pop("contrast", None),
             "brightness": kwargs.pop("brightness", None)}
        no_extra(kwargs)
        a = {"gamma": 1.0 if a["gamma"] is None else a["gamma"],
             "contrast": 1.0 if a["contrast"] is None else a["contrast"],
             "brightness": 0.0 if a["brightness"] is None else a["brightness"]}
    g, c, b = float(a["gamma"]), float(a["contrast"]), float(a["brightness"])
    dev = runtime.device()
    pix = pixels_of(self)
    if self._fmt == RGB565:
        out = _imlib.rgb565(_imlib.gamma_lut(g, c, b, 31)[_imlib.r5(pix)],
                            _imlib.gamma_lut(g, c, b, 63)[_imlib.g6(pix)],
                            _imlib.gamma_lut(g, c, b, 31)[_imlib.b5(pix)])
    else:
        top = 1 if self._fmt == BINARY else 255
        out = _imlib.gamma_lut(g, c, b, top)[pix.astype(np.int64)].astype(np.uint8)
    put_pixels(self, out)
    dev.charge(dev.cost.image(self._w * self._h))
    return self
