"""``image.Image`` geometry and equalisation calls: ``lens_corr``, ``logpolar``/``linpolar``,
``rotation_corr``, ``histeq``, ``mean_pooled`` (the pixel work is ``_geometry``).

Functions of an image (``self``), attached to ``image.Image`` as its methods."""

import math

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import _geometry, _imlib
from host_emulator.openmv._args import kw_float, kw_int, mask_of, seq, to_int
from host_emulator.openmv._pixfmt import RGB565, image_size, pixels_of, put_pixels


# geometry and equalisation ---------------------------------------------
def lens_corr(self, *args, **kwargs):
    if self._w % 2:
        raise OSError("Width must be even!")
    if self._h % 2:
        raise OSError("Height must be even!")
    strength = kw_float(args, 0, kwargs, "strength", 1.8)
    if not strength > 0:
        raise OSError("Strength must be > 0!")
    zoom = kw_float(args, 1, kwargs, "zoom", 1.0)
    if not zoom > 0:
        raise OSError("Zoom must be > 0!")
    x_corr = kw_float(args, 2, kwargs, "x_corr", 0.0)
    y_corr = kw_float(args, 3, kwargs, "y_corr", 0.0)
    return _geom(self, _geometry.lens_corr, strength, zoom, x_corr, y_corr)


def logpolar(self, *args, **kwargs):
    return _polar(self, args, kwargs, linear=False)


def linpolar(self, *args, **kwargs):
    return _polar(self, args, kwargs, linear=True)


def _polar(self, args, kwargs, linear):
    if self._w % 2:
        raise OSError("Width must be even!")
    if self._h % 2:
        raise OSError("Height must be even!")
    if kw_int(args, 0, kwargs, "reverse", False):
        raise NotImplementedError("image.Image.%s(reverse=True) is not emulated; see "
                                  "docs/fidelity.md" % ("linpolar" if linear else "logpolar"))
    return _geom(self, _geometry.logpolar, linear)


def rotation_corr(self, *args, **kwargs):
    """``imlib_rotation_corr``: the matrices of the C code; the inverse and the corner
    homography come from numpy (not bit-exact, see ``_geometry``)."""
    deg = math.pi / 180
    xr = float(np.float32(kw_float(args, 0, kwargs, "x_rotation", 0.0) * deg))
    yr = float(np.float32(kw_float(args, 1, kwargs, "y_rotation", 0.0) * deg))
    zr = float(np.float32(kw_float(args, 2, kwargs, "z_rotation", 0.0) * deg))
    xt = kw_float(args, 3, kwargs, "x_translation", 0.0)
    yt = kw_float(args, 4, kwargs, "y_translation", 0.0)
    zoom = kw_float(args, 5, kwargs, "zoom", 1.0)
    if not zoom > 0:
        raise OSError("Zoom must be > 0!")
    fov_deg = kw_float(args, 6, kwargs, "fov", 60.0)
    fov = float(np.float32(fov_deg * deg))
    if not 0 < fov < 180:
        raise OSError("FOV must be > 0 and < 180!")
    corners = kwargs.get("corners", args[7] if len(args) > 7 else None)
    if corners is not None:
        pts = [tuple(float(v) for v in seq(p)) for p in seq(corners)]
        if len(pts) != 4 or any(len(p) != 2 for p in pts):
            raise ValueError("tuple/list has wrong length")
        corners = pts
    return _geom(self, _geometry.rotation_corr, xr, yr, zr, xt, yt, zoom, fov, corners)


def _geom(self, fn, *params):
    dev = runtime.device()
    out = fn(pixels_of(self), *params)
    put_pixels(self, out)
    dev.charge(dev.cost.image(self._w * self._h) * 4)
    return self


def histeq(self, *args, **kwargs):
    adaptive = bool(kw_int(args, 0, kwargs, "adaptive", False))
    if adaptive:
        raise NotImplementedError("image.Image.histeq(adaptive=True) (CLAHE) is not "
                                  "emulated; see docs/fidelity.md")
    mask_arg = kwargs.get("mask", args[2] if len(args) > 2 else None)
    dev = runtime.device()
    mask = mask_of(self, dev, mask_arg)
    put_pixels(self, _geometry.histeq(pixels_of(self), self._fmt, mask))
    dev.charge(dev.cost.image(self._w * self._h) * 2)
    return self


def mean_pooled(self, x_div, y_div):
    """``py_image_mean_pooled@v4.4.2``: a new image of (w // x_div, h // y_div) block means
    (integer division), the blocks centred on the leftover margin."""
    dev = runtime.device()
    xd, yd = to_int(x_div), to_int(y_div)
    if xd < 1:
        raise OSError("Width divisor must be greater than >= 1")
    if xd > self._w:
        raise OSError("Width divisor must be less than <= img width")
    if yd < 1:
        raise OSError("Height divisor must be greater than >= 1")
    if yd > self._h:
        raise OSError("Height divisor must be less than <= img height")
    ow, oh = self._w // xd, self._h // yd
    x0, y0 = (self._w % xd) // 2, (self._h % yd) // 2
    pix = pixels_of(self)[y0:y0 + oh * yd, x0:x0 + ow * xd]
    n = xd * yd
    chans = []
    for c in _imlib.channels(pix, self._fmt):
        chans.append(c.reshape(oh, yd, ow, xd).sum(axis=(1, 3)) // n)
    out = _imlib.rgb565(*chans) if self._fmt == RGB565 else chans[0].astype(np.uint8)
    result = self._wrap(bytearray(image_size(ow, oh, self._fmt)), ow, oh, self._fmt, False)
    dev.heap.alloc(result.size(), "image.Image", owner=result)
    put_pixels(result, out)
    dev.charge(dev.cost.image(self._w * self._h))
    return result
