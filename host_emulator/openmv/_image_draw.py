"""``image.Image`` drawing calls (``py_image_draw_*``, ``py_image_clear``): the arguments as
``py_helper.c`` reads them, the strokes by ``_draw`` / ``_ellipse`` (``draw.c``) per release.

Functions of an image (``self``), attached to ``image.Image`` as its methods."""

import math

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import _draw, _ellipse
from host_emulator.openmv._args import (color_arg, consume, kw_int, mask_of, openmv_tag, seq,
                                        to_int)
from host_emulator.openmv._pixfmt import pixels_of, put_pixels


# drawing -------------------------------------------------------------
def clear(self, mask=None):
    """``py_image_clear``: all pixels 0, or those under ``mask`` (``imlib_zero``)."""
    dev = runtime.device()
    if mask is None:
        self._store[:self.size()] = bytes(self.size())
    else:
        m = mask_of(self, dev, mask)
        pix = pixels_of(self).copy()
        pix[m] = 0
        put_pixels(self, pix)
    dev.charge(dev.cost.image(self._w * self._h))
    return self


def flush(self):
    """Sends the frame to OpenMV IDE's preview: there is no IDE here."""
    return None


def draw_line(self, *args, **kwargs):
    (x0, y0, x1, y1), rest = consume(args, 4)
    c = color_arg(self, rest, 0, kwargs)
    th = kw_int(rest, 1, kwargs, "thickness", 1)
    _draw.draw_line(_draw.Canvas(self), x0, y0, x1, y1, c, th, openmv_tag())
    return _drawn(self)


def draw_rectangle(self, *args, **kwargs):
    (x, y, w, h), rest = consume(args, 4)
    c = color_arg(self, rest, 0, kwargs)
    th = kw_int(rest, 1, kwargs, "thickness", 1)
    fill = bool(kw_int(rest, 2, kwargs, "fill", False))
    _draw.draw_rectangle(_draw.Canvas(self), x, y, w, h, c, th, fill)
    return _drawn(self)


def draw_circle(self, *args, **kwargs):
    (cx, cy, r), rest = consume(args, 3)
    c = color_arg(self, rest, 0, kwargs)
    th = kw_int(rest, 1, kwargs, "thickness", 1)
    fill = bool(kw_int(rest, 2, kwargs, "fill", False))
    _draw.draw_circle(_draw.Canvas(self), cx, cy, r, c, th, fill, openmv_tag())
    return _drawn(self)


def draw_ellipse(self, *args, **kwargs):
    # py_image_draw_ellipse reads the colour at offset + 1 (one past the five values)
    (cx, cy, rx, ry, rot), rest = consume(args, 5)
    c = color_arg(self, rest, 1, kwargs)
    th = kw_int(rest, 2, kwargs, "thickness", 1)
    fill = bool(kw_int(rest, 3, kwargs, "fill", False))
    _ellipse.draw_ellipse(_draw.Canvas(self), cx, cy, rx, ry, rot, c, th, fill, openmv_tag())
    return _drawn(self)


def draw_cross(self, *args, **kwargs):
    (x, y), rest = consume(args, 2)
    c = color_arg(self, rest, 0, kwargs)
    size = kw_int(rest, 1, kwargs, "size", 5)
    th = kw_int(rest, 2, kwargs, "thickness", 1)
    cv, tag = _draw.Canvas(self), openmv_tag()
    _draw.draw_line(cv, x - size, y, x + size, y, c, th, tag)
    _draw.draw_line(cv, x, y - size, x, y + size, c, th, tag)
    return _drawn(self)


def draw_arrow(self, *args, **kwargs):
    (x0, y0, x1, y1), rest = consume(args, 4)
    c = color_arg(self, rest, 0, kwargs)
    s = kw_int(rest, 1, kwargs, "size", 10)
    th = kw_int(rest, 2, kwargs, "thickness", 1)
    dx, dy = x1 - x0, y1 - y0
    length = _draw.fast_sqrtf(dx * dx + dy * dy)
    f32 = np.float32
    ux = f32(f32(dx) / length) if length else f32(0)
    uy = f32(f32(dy) / length) if length else f32(0)
    vx, vy = -uy, ux
    # (arg_s * vx * 0.5) is a double expression; fast_roundf takes the float of the sum
    a0x = _draw.fast_roundf(float(f32(x1) - f32(s * ux)) + float(f32(s * vx)) * 0.5)
    a0y = _draw.fast_roundf(float(f32(y1) - f32(s * uy)) + float(f32(s * vy)) * 0.5)
    a1x = _draw.fast_roundf(float(f32(x1) - f32(s * ux)) - float(f32(s * vx)) * 0.5)
    a1y = _draw.fast_roundf(float(f32(y1) - f32(s * uy)) - float(f32(s * vy)) * 0.5)
    cv, tag = _draw.Canvas(self), openmv_tag()
    _draw.draw_line(cv, x0, y0, x1, y1, c, th, tag)
    _draw.draw_line(cv, x1, y1, a0x, a0y, c, th, tag)
    _draw.draw_line(cv, x1, y1, a1x, a1y, c, th, tag)
    return _drawn(self)


def draw_edges(self, corners, *args, **kwargs):
    pts = [tuple(to_int(v) for v in seq(p)) for p in seq(corners)]
    if len(pts) != 4 or any(len(p) != 2 for p in pts):
        raise ValueError("tuple/list has wrong length")
    c = color_arg(self, args, 0, kwargs)
    size = kw_int(args, 1, kwargs, "size", 0)
    th = kw_int(args, 2, kwargs, "thickness", 1)
    fill = bool(kw_int(args, 3, kwargs, "fill", False))
    cv, tag = _draw.Canvas(self), openmv_tag()
    for i in range(4):
        (xa, ya), (xb, yb) = pts[i], pts[(i + 1) % 4]
        _draw.draw_line(cv, xa, ya, xb, yb, c, th, tag)
    if size >= 1:
        for x, y in pts:
            _draw.draw_circle(cv, x, y, size, c, th, fill, tag)
    return _drawn(self)


def draw_keypoints(self, keypoints, *args, **kwargs):
    c = color_arg(self, args, 0, kwargs)
    size = kw_int(args, 1, kwargs, "size", 10)
    th = kw_int(args, 2, kwargs, "thickness", 1)
    fill = bool(kw_int(args, 3, kwargs, "fill", False))
    if not isinstance(keypoints, (tuple, list)):
        raise NotImplementedError("image.Image.draw_keypoints of a keypoints object is not "
                                  "emulated; see docs/fidelity.md")
    cv, tag = _draw.Canvas(self), openmv_tag()
    for item in keypoints:
        t = seq(item)
        if len(t) != 3:
            raise ValueError("tuple/list has wrong length")
        cx, cy, angle = to_int(t[0]), to_int(t[1]), to_int(t[2])
        angle = int(math.fmod(angle, 360)) if angle >= 0 else -((-angle) % 360)
        si = int(np.float32(_draw.SIN_TABLE[angle] * np.float32(size)))
        co = int(np.float32(_draw.COS_TABLE[angle] * np.float32(size)))
        _draw.draw_line(cv, cx, cy, cx + co, cy + si, c, th, tag)
        _draw.draw_circle(cv, cx, cy, _draw.cdiv(size - 2, 2), c, th, fill, tag)
    return _drawn(self)


def _drawn(self):
    dev = runtime.device()
    dev.charge(dev.cost.call_us)
    return self
