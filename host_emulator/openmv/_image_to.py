"""``py_image_to``: ``Image.scale``/``crop``/``copy``/``to_grayscale``/``to_rgb565``/``to_bitmap``.

Profile 4.4 takes the positional order x_scale, y_scale, roi, rgb_channel, alpha,
color_palette, alpha_palette, hint, x_size, y_size, copy and ignores unknown keywords; profile
4.6 is keyword-only without x_size/y_size (``_args.parse_to_args``). Output is
floor(roi.w * x_scale) x floor(roi.h * y_scale) (float32 maths), resampled by
``_resample.draw``. In place by default; a result larger than the buffer raises OSError;
``copy=True`` results are charged to the modelled GC heap; ``copy_to_fb=True`` puts the result
in the frame buffer.
"""

import math

import numpy as np

from host_emulator import runtime
from host_emulator.openmv._args import clip_roi, parse_to_args
from host_emulator.openmv._framebuffer import fit_message, framebuffer
from host_emulator.openmv._pixfmt import (BINARY, BLACK_BACKGROUND, CENTER, image_size,
                                          pack_binary, source_pixels, view_of)
from host_emulator.openmv._resample import draw


def convert(img, dst_fmt, copy_method, args, kwargs):
    dev = runtime.device()
    a = parse_to_args(dev, copy_method, args, kwargs)
    x_scale, y_scale = a.get("x_scale"), a.get("y_scale")
    roi = clip_roi(img, a.get("roi"))
    rgb_channel = int(a.get("rgb_channel", -1))
    if not -1 <= rgb_channel <= 2:
        raise ValueError("-1 <= rgb_channel <= 2!")
    alpha = int(a.get("alpha", 256))
    if not 0 <= alpha <= 256:
        raise ValueError("0 <= alpha <= 256!")
    palettes = a.get("color_palette"), a.get("alpha_palette")
    if rgb_channel != -1 or palettes != (None, None):
        raise NotImplementedError("emulator: rgb_channel and palettes are not emulated")
    hint = int(a.get("hint", 0))
    x_size, y_size = a.get("x_size"), a.get("y_size")
    if x_scale is not None and x_size is not None:
        raise ValueError("Choose either x_scale or x_size not both!")
    if y_scale is not None and y_size is not None:
        raise ValueError("Choose either y_scale or y_size not both!")
    xs = np.float32(1.0) if x_scale is None else np.float32(x_scale)
    ys = np.float32(1.0) if y_scale is None else np.float32(y_scale)
    if x_size is not None:
        xs = np.float32(int(x_size)) / np.float32(roi[2])
    if y_size is not None:
        ys = np.float32(int(y_size)) / np.float32(roi[3])
    if x_scale is None and x_size is None and (y_scale is not None or y_size is not None):
        xs = ys
    if y_scale is None and y_size is None and (x_scale is not None or x_size is not None):
        ys = xs

    fmt = img._fmt if dst_fmt is None else dst_fmt
    dst_w = int(math.floor(np.float32(roi[2]) * xs))
    dst_h = int(math.floor(np.float32(roi[3]) * ys))
    nbytes = image_size(abs(dst_w), abs(dst_h), fmt)
    dst_w, dst_h = abs(dst_w), abs(dst_h)

    copy = a.get("copy", False)
    to_fb = bool(a.get("copy_to_fb", False))
    target = None
    if copy_method:
        copy = True
    elif img._is_image(copy):
        target, copy = copy, False
    else:
        copy = bool(copy)
    fb = framebuffer(dev)
    out = draw(source_pixels(img), img._fmt, roi, xs, ys,
               (hint & ~CENTER) | BLACK_BACKGROUND, dst_w, dst_h, fmt, alpha=alpha)
    dev.charge(dev.cost.image(dst_w * dst_h))
    if copy and to_fb:
        if nbytes > len(fb.store):
            raise OSError(fit_message(dev))
        result = img._wrap(fb.store, dst_w, dst_h, fmt, True)
        fb.set(dev, dst_w, dst_h, fmt)
    elif copy:
        result = img._wrap(bytearray(nbytes), dst_w, dst_h, fmt, False)
        dev.heap.alloc(nbytes, "image.Image", owner=result)
    else:
        target = target or img
        limit = len(fb.store) if target._fb else target.size()
        if nbytes > limit:
            raise OSError(fit_message(dev))
        result = img._wrap(target._store, dst_w, dst_h, fmt, target._fb)
        target._w, target._h, target._fmt = dst_w, dst_h, fmt
        if target._fb:
            fb.set(dev, dst_w, dst_h, fmt)
    if fmt == BINARY:
        pack_binary(out, result._store, dst_w, dst_h)
    else:
        view_of(result)[:] = out
    return result
