"""``image.Image.draw_image``, ``blend``, ``replace`` and the math operations (``difference``,
``add``, ``sub``, ``rsub``, ``min``, ``max``): ``py_image_line_op`` on v4.5+, the v4.4
``py_image_draw_image`` and ``imlib_image_operation`` mathops.

Functions of an image (``self``), attached to ``image.Image`` as its methods; the drawn pixels
come from ``_resample.resample`` and are mixed by ``_blend`` / ``_imlib.line_op``."""

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import _blend, _imlib
from host_emulator.openmv._args import (LINE_OP_KW, clip_roi, color_value, draw_image_args_44,
                                        kw_int, mask_of, openmv_tag, palette_arg, scale_arg,
                                        to_int)
from host_emulator.openmv._pixfmt import (APPLY_COLOR_PALETTE_FIRST, BINARY, BLACK_BACKGROUND,
                                          EXTRACT_RGB_CHANNEL_FIRST, GRAYSCALE, RGB565,
                                          SCALE_ASPECT_IGNORE, pixels_of, put_pixels,
                                          rgb888_to_y)
from host_emulator.openmv._resample import resample


def draw_image(self, image, *args, **kwargs):
    """``py_image_draw_image``: on 4.5+ ``py_image_line_op`` (image, x=0, y=0, then
    keyword-only x_scale, y_scale, roi, rgb_channel, alpha (0..255), color_palette,
    alpha_palette, hint, mask); on 4.4 positional (image, x, y, x_scale, y_scale, roi,
    rgb_channel, alpha (0..256), color_palette, alpha_palette, hint, x_size, y_size)."""
    return _line_op(self, image, args, kwargs, None, "draw_image")


def blend(self, image, *args, **kwargs):
    if openmv_tag() == "v4.4.2":
        return _mathop_44(self, "blend", image, args, kwargs)
    return _line_op(self, image, args, kwargs, None, "blend")


def replace(self, image=None, *args, **kwargs):
    if openmv_tag() == "v4.4.2":
        return _replace_44(self, image, args, kwargs)
    return _line_op(self, image, args, kwargs, None, "replace")


def math_op(op):
    """The method ``op`` (``difference``, ``add``...): a line operation with another image,
    path or colour (v4.5+), or a v4.4 mathop."""
    def method(self, image, *args, **kwargs):
        return _math(self, op, image, args, kwargs)
    method.__name__ = method.__qualname__ = op
    return method


def _line_op(dst, image, args, kwargs, op, what):
    """``py_image_line_op`` (v4.5+) and ``py_image_draw_image@v4.4.2``: draw ``image`` (an
    Image, a path, an int pixel value or an RGB888 tuple) onto ``dst``; with ``op`` the drawn
    pixels go through a math line operation."""
    dev = runtime.device()
    v44 = openmv_tag(dev) == "v4.4.2"
    if v44:
        a = draw_image_args_44(args, kwargs)
    else:
        if len(args) > 2:
            raise TypeError("function takes 3 positional arguments but %d were given"
                            % (len(args) + 2))
        a = {"x": 0, "y": 0, "x_scale": None, "y_scale": None, "roi": None, "rgb_channel": -1,
             "alpha": 255, "color_palette": None, "alpha_palette": None, "hint": 0,
             "mask": None}
        for key, value in zip(("x", "y"), args):
            a[key] = value
        for key, value in kwargs.items():
            if key not in LINE_OP_KW + ("x", "y"):
                raise TypeError("unexpected keyword argument '%s'" % key)
            a[key] = value
    hint = to_int(a["hint"])
    if isinstance(image, (int, np.integer)) and not isinstance(image, bool):
        src = dst._wrap(bytearray(4), 1, 1, dst._fmt, False)
        put_pixels(src, np.array([[to_int(image)
                             & {GRAYSCALE: 0xFF, RGB565: 0xFFFF, BINARY: 1}[dst._fmt]]]))
        hint |= SCALE_ASPECT_IGNORE
    elif isinstance(image, (tuple, list)):
        if len(image) != 3:
            raise ValueError("tuple/list has wrong length")
        r, g, b = (max(0, min(255, to_int(v))) for v in image)
        y = rgb888_to_y(r, g, b)
        value = {BINARY: int(y > 127), GRAYSCALE: y,
                 RGB565: ((r >> 3) << 11) | ((g >> 2) << 5) | (b >> 3)}[dst._fmt]
        src = dst._wrap(bytearray(4), 1, 1, dst._fmt, False)
        put_pixels(src, np.array([[value]]))
        hint |= SCALE_ASPECT_IGNORE
    elif image is None:
        src = dst
    else:
        src = dst._arg_image(dev, image)
    roi = clip_roi(src, a["roi"])
    channel = to_int(a["rgb_channel"])
    alpha = to_int(a["alpha"])
    if v44:
        if not -1 <= channel <= 2:
            raise ValueError("-1 <= rgb_channel <= 2!")
        if not 0 <= alpha <= 256:
            raise ValueError("0 <= alpha <= 256!")
        xs, ys = a["xs"], a["ys"]
    else:
        if not -1 <= channel <= 2:
            raise ValueError("RGB channel can be 0, 1, or 2")
        if not 0 <= alpha <= 255:
            raise ValueError("Alpha ranges between 0 and 255")
        xs, ys = scale_arg(a["x_scale"], a["y_scale"])
    cpal = palette_arg(dst, dev, a["color_palette"], RGB565)
    apal = palette_arg(dst, dev, a["alpha_palette"], GRAYSCALE)
    if hint & (EXTRACT_RGB_CHANNEL_FIRST | APPLY_COLOR_PALETTE_FIRST) and (
            channel != -1 or cpal is not None):
        raise NotImplementedError("image.EXTRACT_RGB_CHANNEL_FIRST/APPLY_COLOR_PALETTE_FIRST "
                                  "are not emulated; see docs/fidelity.md")
    if v44 and _blend.dma2d_used_44(src._fmt, dst._fmt, alpha, channel, cpal, apal, hint):
        raise NotImplementedError("image.Image.%s onto an RGB565 image through the DMA2D "
                                  "engine (v4.4) is not emulated; see docs/fidelity.md" % what)
    mask = None if v44 else mask_of(dst, dev, a["mask"])
    x, y = to_int(a["x"]), to_int(a["y"])
    src_pix = pixels_of(src)
    got = resample(src_pix, src._fmt, roi, xs, ys, hint, dst._w, dst._h, x, y)
    dev.charge(dev.cost.image(dst._w * dst._h if got is None else got[2].size))
    if got is None or alpha == 0:
        return dst
    if apal is not None and not apal.any():
        return dst
    rows, cols, res = got
    pix = pixels_of(dst)
    region = pix[rows[:, None], cols[None, :]]
    black = bool(hint & BLACK_BACKGROUND) or op is not None or mask is not None
    drawn = _blend.row_op(res, src._fmt, np.zeros_like(region) if black else region, dst._fmt,
                          alpha=alpha, v44=v44, rgb_channel=channel, color_palette=cpal,
                          alpha_palette=apal, black=black)
    if op is not None:
        drawn = _imlib.line_op(op, region, drawn, dst._fmt)
    if mask is not None:
        drawn = np.where(mask[rows[:, None], cols[None, :]], drawn, region)
    pix[rows[:, None], cols[None, :]] = drawn
    put_pixels(dst, pix)
    return dst


def _math(img, op, image, args, kwargs):
    if openmv_tag() == "v4.4.2":
        return _mathop_44(img, op, image, args, kwargs)
    return _line_op(img, image, args, kwargs, op, op)


def _other_44(dev, img, image, args, kwargs, mask_index):
    """The other operand of a v4.4 mathop (``imlib_image_operation``): a path or an Image
    the same size and format ("Images not equal!"), or a scalar colour filling the image."""
    if isinstance(image, str) or img._is_image(image):
        other = img._arg_image(dev, image)
        if (other._w, other._h, other._fmt) != (img._w, img._h, img._fmt):
            raise OSError("Images not equal!")
        return pixels_of(other)
    value = color_value(img._fmt, image)
    return np.full((img._h, img._w), value, _imlib.dtype_of(img._fmt))


def _mathop_44(img, op, image, args, kwargs):
    dev = runtime.device()
    if op == "blend":
        alpha = kw_int(args, 0, kwargs, "alpha", 128)
        frac = np.float32(np.float32(alpha) / np.float32(256.0))
        if not 0 <= frac <= 1:
            raise OSError("Error: 0 <= alpha <= 256!")
        mask_arg = kwargs.get("mask", args[1] if len(args) > 1 else None)
    else:
        mask_arg = kwargs.get("mask", args[0] if args else None)
    other = _other_44(dev, img, image, args, kwargs, 0)
    pix = pixels_of(img)
    if op == "blend":
        out = _imlib.blend_44(pix, other, img._fmt, frac)
    else:
        out = _imlib.line_op(op, pix, other, img._fmt)
    mask = mask_of(img, dev, mask_arg)
    if mask is not None:
        out = np.where(mask, out, pix)
    put_pixels(img, out)
    dev.charge(dev.cost.image(img._w * img._h))
    return img


def _replace_44(img, image, args, kwargs):
    """``py_image_replace@v4.4.2``: copy another image/path/colour over this one, optionally
    mirrored/flipped; same size and format required."""
    dev = runtime.device()
    hmirror = bool(kw_int(args, 0, kwargs, "hmirror", False))
    vflip = bool(kw_int(args, 1, kwargs, "vflip", False))
    transpose = bool(kw_int(args, 2, kwargs, "transpose", False))
    mask_arg = kwargs.get("mask", args[3] if len(args) > 3 else None)
    if transpose:
        raise NotImplementedError("image.Image.replace(transpose=True) on 4.4 is not emulated; "
                                  "see docs/fidelity.md")
    other = pixels_of(img) if image is None else _other_44(dev, img, image, args, kwargs, 3)
    if hmirror:
        other = other[:, ::-1]
    if vflip:
        other = other[::-1]
    pix = pixels_of(img)
    mask = mask_of(img, dev, mask_arg)
    put_pixels(img, other if mask is None else np.where(mask, other, pix))
    dev.charge(dev.cost.image(img._w * img._h))
    return img
