"""``image.Image`` pixel access: single pixels, the sequence protocol, ndarrays (``py_image.c``).

Functions of an image (``self``), attached to ``image.Image`` as its methods."""

import numpy as np

from host_emulator import runtime
from host_emulator.openmv import _imlib
from host_emulator.openmv._args import color_value, to_int, xy_arg
from host_emulator.openmv._pixfmt import (BINARY, GRAYSCALE, JPEG, RGB565, get_bit,
                                          gray_to_rgb565, pixels_of, put_pixels,
                                          rgb565_to_rgb888, set_bit, view_of)


# pixels --------------------------------------------------------------
def get_pixel(self, x, y=None, rgbtuple=None):
    x, y = xy_arg(x, y)
    if not (0 <= x < self._w and 0 <= y < self._h):
        return None
    value = int(view_of(self)[y, x]) if self._fmt != BINARY else get_bit(self, x, y)
    if rgbtuple is None:
        rgbtuple = self._fmt == RGB565
    if not rgbtuple:
        return value
    # py_image_get_pixel: every format goes through RGB565 for the tuple
    if self._fmt == GRAYSCALE:
        value = int(gray_to_rgb565(np.uint8(value)))
    elif self._fmt == BINARY:
        value = 0xFFFF if value else 0
    return rgb565_to_rgb888(value)


def set_pixel(self, x, y=None, color=-1):
    if y is None or isinstance(x, (tuple, list)):
        color = -1 if y is None else y
    x, y = xy_arg(x, y if not isinstance(x, (tuple, list)) else None)
    if 0 <= x < self._w and 0 <= y < self._h:
        value = color_value(self._fmt, color)
        if self._fmt == BINARY:
            set_bit(self, x, y, value)
        else:
            view_of(self)[y, x] = value
    return self


# sequences and buffers ------------------------------------------------
def length(self):
    """``py_image_unary_op`` LEN: the number of rows (of bytes for a JPEG image)."""
    return self._jpeg_len if self._fmt == JPEG else self._h


def iterate(self):
    """``py_image_it_iternext``: one list of raw pixel values per row (RGB565 as the
    16-bit value, BINARY as 0/1); a JPEG image yields its bytes."""
    if self._fmt == JPEG:
        yield from bytes(self._store[:self._jpeg_len])
        return
    pix = pixels_of(self)
    for y in range(self._h):
        yield [int(v) for v in pix[y]]


def _index(self, index):
    n = self._w * self._h
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise TypeError("indices must be integers, not %s" % type(index).__name__)
    i = int(index)
    if i < 0:
        i += n
    if not 0 <= i < n:
        raise IndexError("Image index out of range")
    return i


def getitem(self, index):
    """``py_image_subscr`` load: flat pixel index (or a step-1 slice, as a tuple);
    GRAYSCALE/BINARY give ints, RGB565 an (r, g, b) tuple of 8-bit values."""
    pix = pixels_of(self).reshape(-1)
    if isinstance(index, slice):
        start, stop, step = index.indices(pix.size)
        if step != 1:
            raise OSError("only slices with step=1 (aka None) are supported")
        return tuple(_item(self, int(v)) for v in pix[start:stop])
    return _item(self, int(pix[_index(self, index)]))


def _item(self, v):
    if self._fmt == RGB565:
        return rgb565_to_rgb888(v)
    return v


def setitem(self, index, value):
    """``py_image_subscr`` store: an int (GRAYSCALE/BINARY) or an (r, g, b) tuple (RGB565,
    ``COLOR_R8_G8_B8_TO_RGB565`` without clamping)."""
    pix = pixels_of(self).reshape(-1).copy()
    if isinstance(index, slice):
        start, stop, step = index.indices(pix.size)
        if step != 1:
            raise OSError("only slices with step=1 (aka None) are supported")
        if isinstance(value, list):
            if len(value) != stop - start:
                raise OSError("cannot grow or shrink image")
            pix[start:stop] = [_raw(self, v) for v in value]
        else:
            pix[start:stop] = _raw(self, value)
    else:
        pix[_index(self, index)] = _raw(self, value)
    put_pixels(self, pix.reshape(self._h, self._w))


def _raw(self, value):
    if self._fmt == RGB565:
        if not isinstance(value, (tuple, list)) or len(value) != 3:
            raise ValueError("tuple/list has wrong length")
        r, g, b = (to_int(v) for v in value)
        return (((r >> 3) << 11) | ((g >> 2) << 5) | (b >> 3)) & 0xFFFF
    v = to_int(value)
    return v & 1 if self._fmt == BINARY else v & 0xFF


def to_ndarray(self, dtype, *, buffer=None):
    """``py_image_to_ndarray`` (py_image.c@v4.6.20, @v5.0.0; absent on 4.4, whose ulab has
    two dimensions): GRAYSCALE -> (h, w), RGB565 -> (h, w, 3) of R8, G8, B8; dtype 'f'
    gives the value as float, 'B' the value, 'b' value ^ 0x80. With ``buffer=`` the array
    is a view on that buffer."""
    from host_emulator.openmv.ulab import _ndarray as nd
    dev = runtime.device()
    code = dtype if isinstance(dtype, int) else (str(dtype) or "\\0")[0]
    code = chr(code) if isinstance(code, int) else code
    if code not in ("b", "B", "f"):
        raise ValueError("Unsupported dtype")
    if self._fmt == GRAYSCALE:
        vals = view_of(self).astype(np.int32)
    elif self._fmt == RGB565:
        p = view_of(self)
        vals = np.stack([_imlib.r8(p), _imlib.g8(p), _imlib.b8(p)], axis=-1)
    else:
        raise ValueError("Unsupported pixformat")
    np_dtype = {"f": np.float32, "B": np.uint8, "b": np.int8}[code]
    out = vals.astype(np.float32) if code == "f" else (
        (vals ^ 0x80).astype(np.uint8).view(np.int8) if code == "b" else vals.astype(np.uint8))
    dev.charge(dev.cost.image(vals.size))
    if buffer is None:
        return nd.new(np.ascontiguousarray(out), dev)
    raw = memoryview(buffer).cast("B")
    if out.nbytes > raw.nbytes:
        raise ValueError("Buffer is too small")
    view = np.frombuffer(raw, dtype=np_dtype, count=out.size).reshape(out.shape)
    view[...] = out
    return nd.view(view, buffer, dev)


def from_ndarray(arr):
    """``py_image_make_new`` for a ulab ndarray (v4.5+): float dtype only; (h, w) ->
    GRAYSCALE, (h, w, 3) -> RGB565; values rounded (half even) and saturated to 0..255."""
    from host_emulator.openmv.ulab import to_numpy
    host = to_numpy(arr)
    if host.dtype != np.float32:
        raise ValueError("Expected a ndarray with dtype float")
    if not (host.ndim == 2 or (host.ndim == 3 and host.shape[-1] == 3)):
        raise ValueError("Expected a ndarray with shape (height, width) or (height, width, 3")
    vals = np.clip(np.rint(host), 0, 255).astype(np.int64)
    h, w = host.shape[0], host.shape[1]
    if host.ndim == 2:
        return w, h, GRAYSCALE, vals.astype(np.uint8)
    return w, h, RGB565, _imlib.rgb888_to_565(vals[..., 0], vals[..., 1], vals[..., 2])
