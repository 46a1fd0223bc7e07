"""Pixel formats, hints and pixel storage of ``image`` (``imlib.h``), as numpy arrays.

- Formats are ``pixformat_t`` (bit-packed), hints ``image_hint_t``; ``BLACK_BACKGROUND`` is
  exported by the ``image`` module only from v4.5.6 (``image.__getattr__``).
- Storage: RGB565 is native little-endian uint16 (R 15-11, G 10-5, B 4-0); 8-bit expansion
  copies the top bits down; RGB->Y is (38R + 75G + 15B) >> 7; Y->RGB565 is (Y>>3, Y>>2, Y>>3).
  BINARY rows are ceil(w/32) little-endian uint32 words.
- An image here is anything with ``_store`` (its bytes), ``_w``, ``_h`` and ``_fmt``
  (``image.Image``); :func:`pixels_of` / :func:`put_pixels` give and take the arrays imlib's
  algorithms work on (GRAYSCALE uint8, RGB565 uint16, BINARY 0/1 uint8, each (h, w)).
"""

import numpy as np

# pixel formats (imlib.h pixformat_t, bit-packed)
BINARY = 0x08010000
GRAYSCALE = 0x08020001
RGB565 = 0x0C030002
BAYER = 0x05040001
YUV422 = 0x14050002
JPEG = 0x06060000

# hints (imlib.h image_hint_t)
AREA = 1
BILINEAR = 2
BICUBIC = 4
HMIRROR = 16
VFLIP = 32
TRANSPOSE = 64
CENTER = 128
EXTRACT_RGB_CHANNEL_FIRST = 256
APPLY_COLOR_PALETTE_FIRST = 512
SCALE_ASPECT_KEEP = 1024
SCALE_ASPECT_EXPAND = 2048
SCALE_ASPECT_IGNORE = 4096
BLACK_BACKGROUND = 1 << 31          # exported as image.BLACK_BACKGROUND from v4.5.6 only
PALETTE_RAINBOW = 0                 # color_palette_t (imlib.h): the tables are not emulated
PALETTE_IRONBOW = 1

FORMAT_NAMES = {BINARY: "BINARY", GRAYSCALE: "GRAYSCALE", RGB565: "RGB565", BAYER: "BAYER",
                YUV422: "YUV422", JPEG: "JPEG"}
EMULATED = (BINARY, GRAYSCALE, RGB565)


def image_size(w, h, fmt):
    """Bytes an image of this size and format occupies (``image_size`` in imlib.c)."""
    if fmt == BINARY:
        return ((w + 31) // 32) * 4 * h
    if fmt == GRAYSCALE:
        return w * h
    if fmt == RGB565:
        return w * h * 2
    raise NotImplementedError("emulator: pixel format %s is not emulated"
                              % FORMAT_NAMES.get(fmt, fmt))


def profile_formats(dev):
    """The formats ``image.Image()`` accepts on the device's profile (``image_formats``)."""
    return [globals()[name] for name in dev.profile.image_formats]


# --- storage --------------------------------------------------------------------------------------
def view_of(img, w=None, h=None, fmt=None):
    w, h, fmt = w or img._w, h or img._h, fmt or img._fmt
    if fmt == GRAYSCALE:
        return np.frombuffer(img._store, np.uint8, w * h).reshape(h, w)
    if fmt == RGB565:
        return np.frombuffer(img._store, "<u2", w * h).reshape(h, w)
    return np.frombuffer(img._store, "<u4", ((w + 31) // 32) * h).reshape(h, -1)


def get_bit(img, x, y):
    return int(view_of(img)[y, x >> 5] >> (x & 31)) & 1


def set_bit(img, x, y, value):
    row = view_of(img)[y]
    bit = np.uint32(1 << (x & 31))
    row[x >> 5] = (row[x >> 5] | bit) if value else (row[x >> 5] & ~bit)


def unpack_binary(img):
    words = view_of(img)
    bits = (words[:, :, None] >> np.arange(32, dtype=np.uint32)) & 1
    return bits.reshape(img._h, -1)[:, :img._w].astype(np.uint8)


def pack_binary(bits, store, w, h):
    padded = np.zeros((h, ((w + 31) // 32) * 32), np.uint32)
    padded[:, :w] = bits
    words = (padded.reshape(h, -1, 32) << np.arange(32, dtype=np.uint32)).sum(axis=2)
    np.frombuffer(store, "<u4", words.size)[:] = words.ravel().astype(np.uint32)


def pixels_of(img):
    """The image as imlib's algorithms take it: uint8 / uint16 (h, w), BINARY as 0/1."""
    if img._fmt == JPEG:
        raise NotImplementedError("operations on JPEG images (other than size, bytes and "
                                  "save) are not emulated; see docs/fidelity.md")
    if img._fmt == BINARY:
        return unpack_binary(img)
    return view_of(img).copy()


def put_pixels(img, pix):
    pix = np.asarray(pix)
    if img._fmt == BINARY:
        pack_binary((pix & 1).astype(np.uint8), img._store, img._w, img._h)
    else:
        view_of(img)[:] = pix


def source_pixels(img):
    """Pixel array of an image as the resampler reads it (BINARY unpacked to 0/1 uint8)."""
    return unpack_binary(img) if img._fmt == BINARY else view_of(img)


def pixels(img):
    """Host-only: numpy view (no copy) of ``img``'s pixels, shape (h, w), uint8 for GRAYSCALE,
    uint16 for RGB565, uint32 words (h, ceil(w/32)) for BINARY. Writes change the image."""
    return view_of(img)


# --- colour conversions ---------------------------------------------------------------------------
def rgb565_to_rgb888(p):
    r5, g6, b5 = (p >> 11) & 0x1F, (p >> 5) & 0x3F, p & 0x1F
    return ((r5 << 3) | (r5 >> 2), (g6 << 2) | (g6 >> 4), (b5 << 3) | (b5 >> 2))


def rgb888_to_y(r, g, b):
    return (r * 38 + g * 75 + b * 15) >> 7


def gray_to_rgb565(y):
    """uint8 array -> RGB565 uint16 array (COLOR_Y_TO_RGB565: U = V = 0)."""
    y = y.astype(np.uint16)
    return ((y >> 3) << 11) | ((y >> 2) << 5) | (y >> 3)


def rgb565_to_gray(p):
    """RGB565 uint16 array -> uint8 Y array (COLOR_RGB565_TO_Y)."""
    p = p.astype(np.int32)
    r5, g6, b5 = (p >> 11) & 0x1F, (p >> 5) & 0x3F, p & 0x1F
    r, g, b = (r5 << 3) | (r5 >> 2), (g6 << 2) | (g6 >> 4), (b5 << 3) | (b5 >> 2)
    return ((r * 38 + g * 75 + b * 15) >> 7).astype(np.uint8)


def as_format(arr, src_fmt, dst_fmt):
    """Convert a GRAYSCALE/RGB565/BINARY-as-uint8 pixel array between formats."""
    if src_fmt == dst_fmt:
        return arr
    gray = arr if src_fmt == GRAYSCALE else (
        rgb565_to_gray(arr) if src_fmt == RGB565 else (arr * 255).astype(np.uint8))
    if dst_fmt == GRAYSCALE:
        return gray
    if dst_fmt == RGB565:
        return gray_to_rgb565(gray)
    return (gray > 127).astype(np.uint8)
