"""imlib's per-pixel algorithms on numpy arrays: colour spaces, thresholds, histograms and
statistics, the math line operations, gamma (the filters and binary morphology are in
``_imlib_filters``; the thresholds' argument parsing is ``_args.parse_thresholds``).

Every function reproduces the scalar C path of the release (``src/omv/imlib/*.c@v4.4.2`` /
``@v4.6.20``, ``lib/imlib/*.c@v5.0.0``; ``docs/fidelity.md`` lists them). Where imlib also has a
SIMD (``ARM_MATH_DSP``) path the emulator assumes it gives the scalar result; for the filters
read here (mean, median, mode, midpoint, morph, erode/dilate, difference/add/sub) the SIMD
code computes the same window sums, counts and saturations (inferred from reading it, not
compared on hardware). Float maths is float32 without fused multiply-add (inferred: the
compiler's contraction is not visible in the source).

Arrays: GRAYSCALE uint8 (h, w), RGB565 uint16 (h, w), BINARY 0/1 uint8 (h, w).
"""

import functools
import math

import numpy as np

from host_emulator.openmv._pixfmt import BINARY, GRAYSCALE, RGB565  # the formats' one source

f32 = np.float32


# --- colour ---------------------------------------------------------------------------------------
def r5(p):
    return (p.astype(np.int32) >> 11) & 0x1F


def g6(p):
    return (p.astype(np.int32) >> 5) & 0x3F


def b5(p):
    return p.astype(np.int32) & 0x1F


def r8(p):
    v = r5(p)
    return (v << 3) | (v >> 2)


def g8(p):
    v = g6(p)
    return (v << 2) | (v >> 4)


def b8(p):
    v = b5(p)
    return (v << 3) | (v >> 2)


def rgb565(r, g, b):
    """COLOR_R5_G6_B5_TO_RGB565 with C int overflow of out-of-range fields, stored as uint16."""
    return (((np.asarray(r, np.int64) << 11) | (np.asarray(g, np.int64) << 5)
             | np.asarray(b, np.int64)) & 0xFFFF).astype(np.uint16)


def rgb888_to_565(r, g, b):
    return rgb565(np.asarray(r) >> 3, np.asarray(g) >> 2, np.asarray(b) >> 3)


def y_of(p):
    """COLOR_RGB565_TO_Y."""
    return ((r8(p) * 38 + g8(p) * 75 + b8(p) * 15) >> 7).astype(np.int32)


def y_to_565(y):
    """COLOR_Y_TO_RGB565 (U = V = 0)."""
    y = np.asarray(y, np.int32)
    return rgb565(y >> 3, y >> 2, y >> 3)


def _cbrt(x):
    """``fast_cbrtf`` (fmath.c): integer bit trick on the float's bits."""
    ix = np.asarray(x, np.float32).view(np.int32).astype(np.int64)

    def cdiv(a, b):                     # ix is positive for the positive inputs it gets
        return np.where(a >= 0, a // b, -((-a) // b))
    ix = cdiv(ix, 4) + cdiv(ix, 16)
    ix = ix + cdiv(ix, 16)
    ix = ix + cdiv(ix, 256)
    ix = 0x2a511cd0 + ix
    return (ix & 0xFFFFFFFF).astype(np.uint32).view(np.float32)


@functools.lru_cache(maxsize=1)
def lab_table():
    """(L, A, B) int arrays indexed by RGB565 value: ``imlib_rgb565_to_l/a/b`` (the Nicla's
    imlib_config leaves IMLIB_ENABLE_LAB_LUT off, so the firmware computes them in float32
    from ``xyz_table``, the "%9.6f" print of ``tools/gen_rgb2lab.py``'s lin())."""
    def lin(c):
        return 100 * ((c / 12.92) if c <= 0.04045 else pow((c + 0.055) / 1.055, 2.4))
    xyz = np.array([float("%9.6f" % lin(i / 255.0)) for i in range(256)], np.float32)
    p = np.arange(65536, dtype=np.uint32)
    rl, gl, bl = xyz[r8(p)], xyz[g8(p)], xyz[b8(p)]

    def comb(a, b, c, ka, kb, kc, div):
        s = f32(rl * f32(ka)) if a else None
        s = (rl * f32(ka)).astype(np.float32) + (gl * f32(kb)).astype(np.float32)
        s = s.astype(np.float32) + (bl * f32(kc)).astype(np.float32)
        return (s.astype(np.float32) * f32(1.0 / div)).astype(np.float32)

    def f(t):
        lo = (t * f32(7.787037)).astype(np.float32) + f32(0.137931)
        return np.where(t > f32(0.008856), _cbrt(t), lo.astype(np.float32)).astype(np.float32)
    x = f(comb(1, 1, 1, 0.4124, 0.3576, 0.1805, 95.047))
    y = f(comb(1, 1, 1, 0.2126, 0.7152, 0.0722, 100.000))
    z = f(comb(1, 1, 1, 0.0193, 0.1192, 0.9505, 108.883))
    ll = np.clip(np.floor((f32(116) * y).astype(np.float32)).astype(np.int32) - 16, 0, 100)
    aa = np.clip(np.floor((f32(500) * (x - y).astype(np.float32)).astype(np.float32)), -128, 127)
    bb = np.clip(np.floor((f32(200) * (y - z).astype(np.float32)).astype(np.float32)), -128, 127)
    return ll.astype(np.int32), aa.astype(np.int32), bb.astype(np.int32)


def lab(p):
    ll, aa, bb = lab_table()
    p = np.asarray(p).astype(np.int64)
    return ll[p], aa[p], bb[p]


def channels(pix, fmt):
    if fmt == RGB565:
        return [r5(pix), g6(pix), b5(pix)]
    return [pix.astype(np.int32)]


# --- thresholds -----------------------------------------------------------------------------------
def threshold_hits(pix, fmt, t, invert):
    """COLOR_THRESHOLD_<fmt> over an array: bool mask."""
    if fmt == RGB565:
        ll, aa, bb = lab(pix)
        hit = ((t[0] <= ll) & (ll <= t[1]) & (t[2] <= aa) & (aa <= t[3])
               & (t[4] <= bb) & (bb <= t[5]))
    else:
        v = pix.astype(np.int32)
        hit = (t[0] <= v) & (v <= t[1])
    return hit ^ bool(invert)


# --- binary values per format ---------------------------------------------------------------------
def binary_max(fmt):
    return {BINARY: 1, GRAYSCALE: 255, RGB565: 0xFFFF}[fmt]


def dtype_of(fmt):
    return np.uint16 if fmt == RGB565 else np.uint8


# --- histograms and statistics --------------------------------------------------------------------
L_MIN, L_MAX, A_MIN, A_MAX, B_MIN, B_MAX = 0, 100, -128, 127, -128, 127


def _bin_index(values, vmin, vmax, bins):
    mult = f32(f32(bins - 1) / f32(vmax - vmin))
    return np.rint((f32(1) * (values - vmin).astype(np.float32) * mult).astype(np.float32)
                   ).astype(np.int64)


def histogram(pix, fmt, thresholds, invert, bins):
    """``imlib_get_histogram``: per-channel float32 bins normalised by the pixel count (only
    pixels matching the thresholds count when a list is given)."""
    if thresholds:
        sel = np.zeros(pix.shape, bool)
        for t in thresholds:
            sel |= threshold_hits(pix, fmt, t, invert)
        # each threshold adds its own matches, as the C loops do
        reps = [threshold_hits(pix, fmt, t, invert) for t in thresholds]
    else:
        reps = [np.ones(pix.shape, bool)]
    if fmt == RGB565:
        ll, aa, bb = lab(pix)
        chans = [(ll, L_MIN, L_MAX), (aa, A_MIN, A_MAX), (bb, B_MIN, B_MAX)]
    elif fmt == BINARY:
        chans = [(pix.astype(np.int64), 0, 1)]
    else:
        chans = [(pix.astype(np.int64), 0, 255)]
    out = []
    for (vals, lo, hi), nb in zip(chans, bins):
        counts = np.zeros(nb, np.int64)
        total = 0
        for sel in reps:
            idx = _bin_index(vals[sel], lo, hi, nb)
            counts += np.bincount(idx, minlength=nb)[:nb]
            total += int(sel.sum())
        inv = f32(f32(1) / f32(total)) if total else f32(0)
        out.append([f32(f32(c) * inv) for c in counts])
    return out


def percentile(bins, vmin, vmax, pct):
    mult = f32(f32(vmax - vmin) / f32(len(bins) - 1))
    acc = f32(0)
    pct = f32(pct)
    for i, b in enumerate(bins):
        if acc < pct <= f32(acc + b):
            return int(math.floor(f32(f32(f32(i) * mult) + f32(vmin))))
        acc = f32(acc + b)
    return 0


def statistics(bins, vmin, vmax):
    """``imlib_get_statistics`` for one channel: (mean, median, mode, stdev, min, max, lq, uq)."""
    mult = f32(f32(vmax - vmin) / f32(len(bins) - 1))
    avg = stdev = acc = mode_count = f32(0)
    lq = med = uq = mode = mn = mx = 0
    min_flag = False
    for i, b in enumerate(bins):
        vf = f32(f32(f32(i) * mult) + f32(vmin))
        v = int(math.floor(vf))
        avg = f32(avg + f32(vf * b))
        stdev = f32(stdev + f32(f32(vf * vf) * b))
        nxt = f32(acc + b)
        if acc < f32(0.25) <= nxt:
            lq = v
        if acc < f32(0.5) <= nxt:
            med = v
        if acc < f32(0.75) <= nxt:
            uq = v
        if b > mode_count:
            mode_count, mode = b, v
        if b > 0 and not min_flag:
            min_flag, mn = True, v
        if b > 0:
            mx = v
        acc = nxt
    mean = int(math.floor(avg))
    sd = int(math.floor(np.sqrt(f32(stdev - f32(avg * avg)))))
    return mean, med, mode, sd, mn, mx, lq, uq


# --- math line operations (mathop.c) --------------------------------------------------------------
def line_op(op, a, b, fmt):
    """Combine destination ``a`` with the drawn other image ``b`` (same format) per pixel."""
    if fmt == BINARY:
        a1, b1 = a.astype(np.int32) & 1, b.astype(np.int32) & 1
        res = {"difference": a1 ^ b1, "add": a1 | b1, "sub": (a1 > b1).astype(np.int32),
               "rsub": (b1 > a1).astype(np.int32), "min": a1 & b1, "max": a1 | b1}[op]
        return res.astype(np.uint8)
    if fmt == GRAYSCALE:
        x, y = a.astype(np.int32), b.astype(np.int32)
        res = {"difference": np.abs(x - y), "add": np.minimum(x + y, 255),
               "sub": np.maximum(x - y, 0), "rsub": np.maximum(y - x, 0),
               "min": np.minimum(x, y), "max": np.maximum(x, y)}[op]
        return res.astype(np.uint8)
    outs = []
    for ca, cb, top in ((r5(a), r5(b), 31), (g6(a), g6(b), 63), (b5(a), b5(b), 31)):
        res = {"difference": np.abs(ca - cb), "add": np.minimum(ca + cb, top),
               "sub": np.maximum(ca - cb, 0), "rsub": np.maximum(cb - ca, 0),
               "min": np.minimum(ca, cb), "max": np.maximum(ca, cb)}[op]
        outs.append(res)
    return rgb565(*outs)


def blend_44(a, b, fmt, alpha):
    """``imlib_blend_line_op@v4.4.2``: int((a * alpha) + (b * (1 - alpha))) in float32."""
    al = f32(alpha)
    be = f32(f32(1) - al)

    def mix(x, y):
        return np.trunc((x.astype(np.float32) * al).astype(np.float32)
                        + (y.astype(np.float32) * be).astype(np.float32)).astype(np.int64)
    if fmt == RGB565:
        return rgb565(mix(r5(a), r5(b)), mix(g6(a), g6(b)), mix(b5(a), b5(b)))
    out = mix(a, b)
    return (out & 1).astype(np.uint8) if fmt == BINARY else (out & 0xFF).astype(np.uint8)


def fast_powf(a, b):
    """``fast_powf`` (fmath.c): exponent-bits approximation."""
    x = int(np.array([f32(a)], np.float32).view(np.int32)[0])
    x = int(f32(f32(f32(b) * f32(x - 1064866805)) + f32(1064866805)))
    x = ((x + 2 ** 31) % 2 ** 32) - 2 ** 31
    return np.array([x], np.int32).view(np.float32)[0]


def gamma_lut(gamma, contrast, brightness, vmax):
    """``imlib_gamma`` (isp.c@v4.6.20): lut[i] = __USAT((int)(((fast_powf(i / max, 1 / gamma)
    * contrast) + brightness) * max), bits) for a channel whose maximum is ``vmax``."""
    g = f32(f32(1) / f32(gamma)) if gamma else f32(0)
    scale = f32(vmax)
    div = f32(f32(1) / scale)
    out = []
    for i in range(vmax + 1):
        v = f32(f32(f32(fast_powf(f32(f32(i) * div), g)) * f32(contrast)) + f32(brightness))
        p = int(f32(v * scale))             # C float -> int truncates toward zero
        out.append(max(0, min(vmax, p)))
    return np.array(out, np.int64)
