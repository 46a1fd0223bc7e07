"""imlib's window filters and binary morphology on numpy arrays (``filter.c``, ``binary.c``):
mean, median, midpoint, mode, morph (gaussian and laplacian kernels), erode/dilate, binary.

As ``_imlib``: the scalar C path of each release, float32 without fused multiply-add; where
imlib has a SIMD (``ARM_MATH_DSP``) path it is taken to give the scalar result (for the filters
read here the window sums, counts and saturations are the same, inferred from reading it, not
compared on hardware). Arrays: GRAYSCALE uint8 (h, w), RGB565 uint16 (h, w), BINARY 0/1 uint8.
"""

import math

import numpy as np

from host_emulator.openmv._imlib import (BINARY, RGB565, binary_max, channels, dtype_of, f32,
                                         rgb565, threshold_hits, y_of)


# --- windows --------------------------------------------------------------------------------------
def windows(a, k):
    """All (2k+1)^2 clamped-border windows of ``a``: shape (h, w, n, n)."""
    p = np.pad(a, k, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(p, (2 * k + 1, 2 * k + 1))


def _threshold_out(new, old, fmt, threshold, offset, invert):
    """The adaptive-threshold tail shared by mean/median/mode/midpoint/morph."""
    if not threshold:
        return new
    if fmt == RGB565:
        hit = ((y_of(new) - offset) < y_of(old)) ^ bool(invert)
    else:
        hit = ((new.astype(np.int32) - offset) < old.astype(np.int32)) ^ bool(invert)
    return np.where(hit, binary_max(fmt), 0).astype(new.dtype)


def _masked(new, old, mask):
    return new if mask is None else np.where(mask, new, old).astype(old.dtype)


def mean_filter(pix, fmt, k, threshold=False, offset=0, invert=False, mask=None):
    n = (2 * k + 1) ** 2
    over = 65536 // n
    outs = []
    for c in channels(pix, fmt):
        acc = windows(c, k).sum(axis=(2, 3), dtype=np.int64)
        outs.append((acc * over) >> 16)
    new = rgb565(*outs) if fmt == RGB565 else outs[0].astype(dtype_of(fmt))
    return _masked(_threshold_out(new, pix, fmt, threshold, offset, invert), pix, mask)


def median_filter(pix, fmt, k, percentile=0.5, threshold=False, offset=0, invert=False,
                  mask=None):
    n = (2 * k + 1) ** 2
    cutoff = int(math.floor(f32(f32(percentile) * f32(n))))
    outs = []
    for c in channels(pix, fmt):
        if fmt == BINARY:
            outs.append((windows(c, k).sum(axis=(2, 3)) >= cutoff).astype(np.int64))
            continue
        w = np.sort(windows(c, k).reshape(c.shape[0], c.shape[1], n), axis=2)
        # hist_median: the first value whose cumulative count reaches the cutoff; a cutoff
        # of 0 returns index -1, stored as uint8 255
        outs.append(w[:, :, cutoff - 1].astype(np.int64) if cutoff >= 1
                    else np.full(c.shape, 255, np.int64))
    new = rgb565(*outs) if fmt == RGB565 else outs[0].astype(dtype_of(fmt))
    return _masked(_threshold_out(new, pix, fmt, threshold, offset, invert), pix, mask)


def midpoint_filter(pix, fmt, k, bias=0.5, threshold=False, offset=0, invert=False, mask=None):
    """``imlib_midpoint_filter``: min + floor((max - min) * bias), with the C loop's min/max
    (``if (p < min) min = p; else if (p > max) max = p;`` over the window in row order)."""
    table = np.array([int(math.floor(f32(f32(i) * f32(bias)))) for i in range(256)], np.int64)
    outs = []
    for c, top in zip(channels(pix, fmt), ([31, 63, 31] if fmt == RGB565 else
                                           [1 if fmt == BINARY else 255])):
        win = windows(c, k).reshape(c.shape[0], c.shape[1], -1).astype(np.int64)
        mn = np.minimum.accumulate(np.concatenate(
            [np.full(win.shape[:2] + (1,), top), win], axis=2), axis=2)
        # a pixel raises max only when it did not lower min at its turn
        lowered = win < mn[:, :, :-1]
        cand = np.where(lowered, 0, win)
        mx = cand.max(axis=2)
        lo = mn[:, :, -1]
        diff = mx - lo
        # a strictly falling window leaves max below min: the C code then reads before the
        # bias table; the emulator takes 0 there (inferred, see docs/fidelity.md)
        outs.append(lo + np.where(diff >= 0, table[np.clip(diff, 0, 255)], 0))
    if fmt == BINARY:
        new = (outs[0] & 1).astype(np.uint8)
    elif fmt == RGB565:
        new = rgb565(*outs)
    else:
        new = outs[0].astype(np.uint8)
    return _masked(_threshold_out(new, pix, fmt, threshold, offset, invert), pix, mask)


def mode_filter(pix, fmt, k, threshold=False, offset=0, invert=False, mask=None):
    """``imlib_mode_filter``: the incremental mode of the C code, whose ties depend on the
    order pixels enter and leave the window, run as written (vectorised over rows): border
    pixels recount the window in row-major order (the first value to reach the top count
    wins); inside, the left column leaves and the right column enters row by row, a new value
    wins only with a strictly higher count, and when the mode's count falls below n/2 the
    lowest value with the highest count is searched (``find_mode``). BINARY: majority."""
    h, w = pix.shape
    nn = (2 * k + 1) ** 2
    n2 = nn // 2
    if mask is not None:
        raise NotImplementedError("image.Image.mode(mask=) is not emulated; see "
                                  "docs/fidelity.md")
    if fmt == BINARY:
        new = (windows(pix, k).sum(axis=(2, 3)) > n2).astype(np.uint8)
        return _threshold_out(new, pix, fmt, threshold, offset, invert)
    outs = []
    for c, nbins in zip(channels(pix, fmt), ([32, 64, 32] if fmt == RGB565 else [256])):
        outs.append(_mode_channel(c.astype(np.int64), k, nbins, n2))
    new = rgb565(*outs) if fmt == RGB565 else outs[0].astype(np.uint8)
    return _threshold_out(new, pix, fmt, threshold, offset, invert)


def _recount(c, rows, x, k, nbins):
    """Slow path at column x for the given rows: (bins, mode, mcount)."""
    h, w = c.shape
    r = np.asarray(rows)
    bins = np.zeros((len(r), nbins), np.int64)
    mode = np.zeros(len(r), np.int64)
    mcount = np.full(len(r), -1, np.int64)
    ar = np.arange(len(r))
    for j in range(-k, k + 1):
        yj = np.clip(r + j, 0, h - 1)
        for kk in range(-k, k + 1):
            p = c[yj, min(max(x + kk, 0), w - 1)]
            bins[ar, p] += 1
            m = bins[ar, p]
            up = m > mcount
            mcount = np.where(up, m, mcount)
            mode = np.where(up, p, mode)
    return bins, mode, mcount


def _mode_channel(c, k, nbins, n2):
    h, w = c.shape
    out = np.zeros((h, w), np.int64)
    for x in range(w):
        out[:, x] = _recount(c, np.arange(h), x, k, nbins)[1] if (x <= k or x >= w - k) else 0
    inner = np.arange(k, h - k)
    if len(inner) and w - k > k + 1:
        ar = np.arange(len(inner))
        bins, mode, mcount = _recount(c, inner, k, k, nbins)
        for x in range(k + 1, w - k):
            for j in range(-k, k + 1):
                row = c[inner + j]
                p = row[:, x - k - 1]
                bins[ar, p] -= 1
                m = bins[ar, p]
                hit = p == mode
                mcount = np.where(hit, np.where(m < n2, 256, m), mcount)
                p = row[:, x + k]
                bins[ar, p] += 1
                m = bins[ar, p]
                up = m > mcount
                mcount = np.where(up, m, mcount)
                mode = np.where(up, p, mode)
            search = mcount == 256
            if search.any():
                best = np.argmax(bins[search], axis=1)
                mode = mode.copy()
                mode[search] = best
                mcount = mcount.copy()
                mcount[search] = bins[search][np.arange(int(search.sum())), best]
            out[inner, x] = mode
    # rows above and below the interior are border rows: every x recounts
    for y in list(range(0, min(k, h))) + list(range(max(h - k, k), h)):
        for x in range(w):
            out[y, x] = _recount(c, [y], x, k, nbins)[1][0]
    return out


def _round_half_even(x):
    return int(round(float(f32(x))))


def morph(pix, fmt, k, krn, m, b, threshold=False, offset=0, invert=False, mask=None):
    """``imlib_morph``: acc = sum(krn * window) per channel, then
    __USAT_ASR(acc * round(65536 * m) + round(65536 * b), bits, 16), int32 maths."""
    m_int = _round_half_even(f32(65536) * f32(m))
    b_int = _round_half_even(f32(65536) * f32(b))
    kr = np.asarray(krn, np.int64).reshape(2 * k + 1, 2 * k + 1)
    outs = []
    bits = [5, 6, 5] if fmt == RGB565 else [1 if fmt == BINARY else 8]
    for c, nb in zip(channels(pix, fmt), bits):
        acc = np.einsum("hwij,ij->hw", windows(c, k).astype(np.int64), kr)
        acc = ((acc + 2 ** 31) % 2 ** 32) - 2 ** 31              # int32
        tmp = acc * m_int + b_int
        tmp = ((tmp + 2 ** 31) % 2 ** 32) - 2 ** 31
        outs.append(np.clip(tmp >> 16, 0, (1 << nb) - 1))
    if fmt == RGB565:
        new = rgb565(*outs)
    else:
        new = outs[0].astype(np.uint8)
    if threshold:
        if fmt == RGB565:
            hit = ((y_of(new) - offset) < y_of(pix)) ^ bool(invert)
        else:
            hit = ((new.astype(np.int32) - offset) < pix.astype(np.int32)) ^ bool(invert)
        new = np.where(hit, binary_max(fmt), 0).astype(new.dtype)
    return _masked(new, pix, mask)


def pascal_row(k):
    row = [1]
    for i in range(2 * k):
        row.append((row[i] * (2 * k - i)) // (i + 1))
    return row


def gaussian_kernel(k, unsharp=False):
    p = pascal_row(k)
    n = 2 * k + 1
    krn = [p[i] * p[j] for i in range(n) for j in range(n)]
    total = sum(krn)
    if unsharp:
        krn[(n * n) // 2] -= total * 2
        total = -total
    return krn, total


def laplacian_kernel(k, sharpen=False):
    p = pascal_row(k)
    n = 2 * k + 1
    krn = [-(p[i] * p[j]) for i in range(n) for j in range(n)]
    total = -sum(krn)
    krn[(n * n) // 2] += total
    if sharpen:
        krn[(n * n) // 2] += total
    return krn, total


# --- binary morphology ----------------------------------------------------------------------------
def erode_dilate(pix, fmt, k, threshold, dilate, mask=None):
    """``imlib_erode_dilate``: count of window pixels > 0 (erode leaves the centre out);
    erode clears when the count < threshold, dilate sets when it is > threshold."""
    cnt = (windows(pix, k) > 0).sum(axis=(2, 3)).astype(np.int64)
    if dilate:
        out = np.where(cnt > threshold, binary_max(fmt), pix)
    else:
        out = np.where(cnt - 1 < threshold, 0, pix)
    return _masked(out.astype(pix.dtype), pix, mask)


def binary(pix, fmt, out_fmt, thresholds, invert, zero, mask):
    """``imlib_binary``: 1 where any threshold matches; drawn onto the output (0/max), or with
    ``zero`` the matching pixels of the input set to 0."""
    bmp = np.zeros(pix.shape, bool)
    for t in thresholds:
        bmp |= threshold_hits(pix, fmt, t, invert)
    if zero:
        keep = ~bmp if mask is None else ~(bmp & mask)
        return np.where(keep, pix, 0).astype(pix.dtype)
    drawn = np.where(bmp, binary_max(out_fmt), 0).astype(dtype_of(out_fmt))
    if mask is None:
        return drawn
    old = pix if out_fmt == fmt else np.zeros(pix.shape, dtype_of(out_fmt))
    return np.where(mask, drawn, old).astype(drawn.dtype)
