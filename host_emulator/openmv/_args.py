"""Argument parsing of the ``image`` methods (``py_helper.c``, ``mp_arg_parse_all``), per release.

Errors are the firmware's: a float where an int is wanted is ``TypeError: can't convert float to
int``; ``roi``, thresholds, colours, masks and palettes are checked as ``py_helper_*`` does. An
image argument (mask, palette) is resolved by the image it is given to
(``img._arg_image``: an ``image.Image`` or a path), so this module does not import ``image``.
"""

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import _imlib, _surface
from host_emulator.openmv._pixfmt import (BINARY, GRAYSCALE, PALETTE_IRONBOW, PALETTE_RAINBOW,
                                          RGB565, pixels_of, view_of)


def openmv_tag(dev=None):
    """The OpenMV tag the current profile mirrors (``names/<profile>.json``)."""
    dev = dev or runtime.device()
    data = _surface.names(dev.profile.name)
    return data["openmv"] if data else "v4.6.20"


def to_int(value):
    """``mp_obj_get_int``: coordinates and colours must be ints (a float is a TypeError)."""
    if isinstance(value, (int, np.integer)):
        return int(value)
    raise TypeError("can't convert %s to int" % type(value).__name__)


def xy_arg(x, y):
    if y is None:
        x, y = x
    return to_int(x), to_int(y)


def consume(args, n):
    """``py_helper_consume_array``: n values from a tuple/list first argument or from the
    positional arguments; returns (ints, remaining positional arguments)."""
    if args and isinstance(args[0], (tuple, list)):
        vals = list(args[0])
        if len(vals) != n:
            raise ValueError("tuple/list has wrong length")
        return [to_int(v) for v in vals], args[1:]
    if len(args) < n:
        raise OSError("Not enough positional arguments!")
    return [to_int(v) for v in args[:n]], args[n:]


def kw_int(args, index, kwargs, name, default):
    """``py_helper_keyword_int``: the keyword wins, then the positional slot."""
    if name in kwargs:
        return to_int(kwargs[name])
    if len(args) > index:
        return to_int(args[index])
    return default


def kw_float(args, index, kwargs, name, default):
    """``py_helper_keyword_float``: keyword, else positional slot, else default (float32)."""
    value = kwargs.get(name, args[index] if len(args) > index else None)
    if value is None:
        return float(np.float32(default))
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise TypeError("can't convert %s to float" % type(value).__name__)
    return float(np.float32(value))


def no_extra(kwargs):
    for key in kwargs:
        raise TypeError("unexpected keyword argument '%s'" % key)


def filter_args(args, kwargs, names, defaults, partial=False):
    """Arguments after the first of a filter: keyword-only from v4.5 (``mp_arg_parse_all``
    with MP_ARG_KW_ONLY), keyword-or-positional on v4.4 (``py_helper_keyword_*``)."""
    out = dict(defaults)
    if openmv_tag() == "v4.4.2":
        for name, value in zip(names, args):
            out[name] = value
    elif args and not partial:
        raise TypeError("extra positional arguments given")
    for key, value in kwargs.items():
        if key in names:
            out[key] = value
        elif not partial:
            raise TypeError("unexpected keyword argument '%s'" % key)
    return out


def ksize_arg(value):
    k = to_int(value)
    if k < 0:
        raise ValueError("Kernel Size must be >= 0")
    return k


def seq(x):
    """A tuple or list argument as a list (``mp_obj_get_array``)."""
    if isinstance(x, (list, tuple)):
        return list(x)
    raise TypeError("object '%s' isn't a tuple or list" % type(x).__name__)


# --- colours, thresholds, ROI, scales -------------------------------------------------------------
def color_arg(img, args, index, kwargs, default=-1):
    """``py_helper_keyword_color``: an int is the raw value; a 3-tuple is RGB888 saturated to
    0..255, packed as RGB565 and, for GRAYSCALE/BINARY, converted from that RGB565."""
    if "color" in kwargs:
        value = kwargs["color"]
    elif len(args) > index:
        value = args[index]
    else:
        return default
    return color_value(img._fmt, value)


def color_value(fmt, color):
    """Raw pixel value of a colour argument (``py_helper_keyword_color``): an int is the raw
    value; a tuple is RGB888, each channel saturated to 0..255 (``__USAT``), packed to RGB565
    and, for GRAYSCALE/BINARY images, converted from that RGB565 (``COLOR_RGB565_TO_Y``,
    ``> 127``)."""
    if isinstance(color, (tuple, list)):
        if len(color) != 3:
            raise ValueError("tuple/list has wrong length")
        r, g, b = (max(0, min(255, to_int(c))) for c in color)
        p = ((r >> 3) << 11) | ((g >> 2) << 5) | (b >> 3)
        if fmt == RGB565:
            return p
        y = int(_imlib.y_of(np.array([p], np.uint16))[0])
        return y if fmt == GRAYSCALE else int(y > 127)
    color = to_int(color)
    return color & {GRAYSCALE: 0xFF, RGB565: 0xFFFF, BINARY: 1}[fmt]


def _usat8(v):
    return max(0, min(255, v))


def _ssat8(v):
    return max(-128, min(127, v))


def parse_thresholds(arg):
    """``py_helper_arg_to_thresholds``: a list of 2- to 6-tuples -> [(Lmin, Lmax, Amin, Amax,
    Bmin, Bmax)], each pair sorted."""
    out = []
    for item in seq(arg):
        t = seq(item)
        if not t:
            continue
        v = [to_int(x) for x in t]
        lmin = _usat8(v[0]) if len(v) > 0 else 0
        lmax = _usat8(v[1]) if len(v) > 1 else 255
        amin = _ssat8(v[2]) if len(v) > 2 else -128
        amax = _ssat8(v[3]) if len(v) > 3 else 127
        bmin = _ssat8(v[4]) if len(v) > 4 else -128
        bmax = _ssat8(v[5]) if len(v) > 5 else 127
        out.append((min(lmin, lmax), max(lmin, lmax), min(amin, amax), max(amin, amax),
                    min(bmin, bmax), max(bmin, bmax)))
    return out


def clip_roi(img, roi):
    """``roi`` argument -> (x, y, w, h) clipped to the image (py_helper_keyword_rectangle_roi)."""
    if roi is None:
        return (0, 0, img._w, img._h)
    if len(roi) != 4:
        raise ValueError("Expected a tuple/list of 4 elements for roi")
    x, y, w, h = (int(v) for v in roi)
    if w < 1 or h < 1:
        raise ValueError("Invalid ROI dimensions!")
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, img._w), min(y + h, img._h)
    if x1 <= x0 or y1 <= y0:
        raise ValueError("ROI does not overlap on the image!")
    return (x0, y0, x1 - x0, y1 - y0)


def scale_arg(x_scale, y_scale):
    """``py_helper_arg_to_scale``: a missing scale takes the other's value."""
    xs = np.float32(1.0) if x_scale is None else np.float32(float(x_scale))
    ys = np.float32(1.0) if y_scale is None else np.float32(float(y_scale))
    if x_scale is None and y_scale is not None:
        xs = ys
    elif y_scale is None and x_scale is not None:
        ys = xs
    return xs, ys


# --- image arguments: masks and palettes ----------------------------------------------------------
def mask_of(img, dev, mask):
    """``image_get_mask_pixel`` over ``img``: True where the mask image (resolved by ``img``,
    read at its coordinates) is set; outside the mask image False. None for no mask."""
    if mask is None:
        return None
    m = img._arg_image(dev, mask)
    w, h = img._w, img._h
    pix = pixels_of(m)
    if m._fmt == RGB565:
        on = _imlib.y_of(pix) > 127
    elif m._fmt == GRAYSCALE:
        on = pix > 127
    else:
        on = pix.astype(bool)
    out = np.zeros((h, w), bool)
    hh, ww = min(h, m._h), min(w, m._w)
    out[:hh, :ww] = on[:hh, :ww]
    return out


def palette_arg(img, dev, value, fmt):
    """``py_helper_arg_to_palette``: a 256-pixel image (resolved by ``img``) of the given
    format -> its values; the built-in rainbow/ironbow tables are firmware data the emulator
    does not carry."""
    if value is None:
        return None
    if isinstance(value, int) and not isinstance(value, bool):
        if value in (PALETTE_RAINBOW, PALETTE_IRONBOW):
            raise NotImplementedError("image.PALETTE_RAINBOW/PALETTE_IRONBOW colour tables are "
                                      "not emulated; see docs/fidelity.md")
        raise ValueError("Invalid color palette")
    pal = img._arg_image(dev, value)
    if pal._fmt != fmt:
        raise ValueError("Unexpcted color palette format")
    if pal._w * pal._h != 256:
        raise ValueError("Color palette must be 256 pixels")
    return view_of(pal).reshape(-1).astype(np.int64)


# --- py_image_to (scale, crop, copy, to_*) and draw_image@v4.4.2 ----------------------------------
TO_ARGS_44 = ("x_scale", "y_scale", "roi", "rgb_channel", "alpha", "color_palette",
              "alpha_palette", "hint", "x_size", "y_size", "copy")
TO_KWARGS_46 = ("x_scale", "y_scale", "roi", "rgb_channel", "alpha", "color_palette",
                "alpha_palette", "hint", "copy", "copy_to_fb", "quality")


def parse_to_args(dev, copy_method, args, kwargs):
    """The arguments of ``py_image_to`` as a dict: keyword-only on 4.6/5.0 (unknown keywords
    are a TypeError), positional-or-keyword in ``TO_ARGS_44`` order on 4.4 (others ignored)."""
    if dev.profile.scale_kwonly:
        if args:
            raise TypeError("extra positional arguments given")
        for key in kwargs:
            if key not in TO_KWARGS_46:
                raise TypeError("unexpected keyword argument '%s'" % key)
        got = dict(kwargs)
    else:
        if len(args) > len(TO_ARGS_44):
            raise TypeError("function takes at most %d positional arguments"
                            % (len(TO_ARGS_44) + 1))
        # slot 11 is read under the keyword "copy_to_fb" by copy() and "copy" by the others
        names = TO_ARGS_44[:-1] + (("copy_to_fb",) if copy_method else ("copy",))
        got = {k: v for k, v in kwargs.items() if k in names}
        got.update(zip(names, args))
    return got


# the keyword-only arguments of py_image_line_op (v4.5+) after image, x, y
LINE_OP_KW = ("x_scale", "y_scale", "roi", "rgb_channel", "alpha", "color_palette",
              "alpha_palette", "hint", "mask")


def draw_image_args_44(args, kwargs):
    """Positional/keyword arguments of ``py_image_draw_image@v4.4.2`` after the image."""
    (x, y), rest = consume(args, 2) if args else ((0, 0), ())
    names = ("x_scale", "y_scale", "roi", "rgb_channel", "alpha", "color_palette",
             "alpha_palette", "hint", "x_size", "y_size")
    a = dict(zip(names, rest))
    for key, value in kwargs.items():
        if key in names:
            a[key] = value
    got_xs, got_ys = a.get("x_scale") is not None, a.get("y_scale") is not None
    got_xz, got_yz = a.get("x_size") is not None, a.get("y_size") is not None
    if got_xs and got_xz:
        raise ValueError("Choose either x_scale or x_size not both!")
    if got_ys and got_yz:
        raise ValueError("Choose either y_scale or y_size not both!")
    xs = np.float32(float(a["x_scale"])) if got_xs else np.float32(1.0)
    ys = np.float32(float(a["y_scale"])) if got_ys else np.float32(1.0)
    a["xs"], a["ys"] = xs, ys
    a.update(x=x, y=y)
    a.setdefault("roi", None)
    a.setdefault("rgb_channel", -1)
    a.setdefault("alpha", 256)
    a.setdefault("color_palette", None)
    a.setdefault("alpha_palette", None)
    a.setdefault("hint", 0)
    a["mask"] = None
    if got_xz or got_yz:
        raise NotImplementedError("image.Image.draw_image(x_size=/y_size=) on 4.4 is not "
                                  "emulated; see docs/fidelity.md")
    return a
