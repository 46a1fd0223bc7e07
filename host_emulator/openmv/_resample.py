"""The resampler of ``imlib_draw_image`` (``src/omv/imlib/draw.c``), a pure function on arrays.

:func:`resample` walks a ROI of a source array (GRAYSCALE uint8, RGB565 uint16 or BINARY 0/1,
each (h, w)) onto a destination grid and returns the drawn rows, columns and pixels;
:func:`draw` puts them into a destination array in a (possibly other) format. No image object,
device or cost is involved: ``image.Image.scale``/``crop``/``copy``/``to_*``, ``draw_image`` and
the model-input path call it.

- 16.16 fixed-point stepping, ``src_x_frac = floor(65536 / x_scale)``,
  ``accum_reset = floor((src_x_start << 16) / x_scale)`` where ``src_x_start`` includes
  ``floor(roi.x * x_scale)`` (so a ROI offset is rounded to the destination grid), source index
  ``accum >> 16``. Nearest neighbour (hint 0) is a pure gather; BILINEAR and BICUBIC subtract
  0x8000 (sample at ``i / scale - 0.5``) and clamp neighbours to the ROI; bilinear uses 8-bit
  weights for GRAYSCALE and 5-bit weights per channel for RGB565; bicubic is the 15-bit
  fixed-point Catmull-Rom of draw.c. AREA only shrinks: integer ratios sum whole blocks (the
  fast path), fractional ratios weight the edge pixels with 8-bit (GRAYSCALE) or 7-bit (RGB565)
  fractions and round in stages exactly as the slow path does. GRAYSCALE is checked against
  draw.c itself compiled for the host (tests/test_emu_resize_oracle.py,
  tests/test_emu_resample.py); draw.c's RGB565 slow path weighs with 6-bit fractions
  (``64 + ((frac >> 10) & 0x3F)``), not checked here.
- SCALE_ASPECT_KEEP/EXPAND/IGNORE and CENTER follow ``imlib_draw_image_scale_and_center_helper``.
"""

import functools
import math

import numpy as np

from host_emulator.openmv._pixfmt import (AREA, BICUBIC, BILINEAR, CENTER, GRAYSCALE, HMIRROR,
                                          RGB565, SCALE_ASPECT_EXPAND, SCALE_ASPECT_IGNORE,
                                          SCALE_ASPECT_KEEP, TRANSPOSE, VFLIP, as_format)


@functools.lru_cache(maxsize=256)
def _axis(roi_start, roi_len, dst_len, scale, dst_start, mirror, shift):
    """Fixed-point walk along one axis. Returns (dst_indices, accum) or None if nothing is drawn.

    ``scale`` is a float32 scalar as float; ``shift`` subtracts 0x8000 (bilinear/bicubic)."""
    scale = np.float32(scale)
    delta = -1 if (scale < 0) != mirror else 1
    scale = np.float32(abs(scale))
    scaled = int(math.floor(scale * np.float32(roi_len)))
    if scaled < 1:
        return None
    src_start = 0
    if dst_start < 0:
        src_start, dst_start = -dst_start, 0
    if dst_start >= dst_len or scaled - src_start <= 0:
        return None
    dst_end = min(dst_start + scaled - src_start, dst_len)
    if delta < 0:
        src_start = min(dst_start, scaled - (dst_end - dst_start))
    src_start += int(math.floor(np.float32(roi_start) * scale))
    frac = int(math.floor(np.float32(65536.0) / scale))
    accum0 = int(math.floor(np.float32(src_start << 16) / scale)) - (0x8000 if shift else 0)
    n = dst_end - dst_start
    accum = accum0 + frac * np.arange(n, dtype=np.int64)
    dst = np.arange(dst_start, dst_end) if delta > 0 else np.arange(dst_end - 1, dst_start - 1, -1)
    return dst, accum, frac


def _aspect(dst_w, dst_h, roi, xs, ys, hint):
    """imlib_draw_image_scale_and_center_helper: SCALE_ASPECT_* and CENTER -> scales, start."""
    if hint & (SCALE_ASPECT_KEEP | SCALE_ASPECT_EXPAND | SCALE_ASPECT_IGNORE):
        fx = np.float32(dst_w) / np.float32(roi[2])
        fy = np.float32(dst_h) / np.float32(roi[3])
        if hint & SCALE_ASPECT_IGNORE:
            xs, ys = np.float32(xs * fx), np.float32(ys * fy)
        else:
            s = min(fx, fy) if hint & SCALE_ASPECT_KEEP else max(fx, fy)
            xs, ys = np.float32(xs * s), np.float32(ys * s)
    x0 = y0 = 0
    if hint & CENTER:
        x0 = int(math.floor((dst_w - int(math.floor(abs(xs) * np.float32(roi[2])))) / 2.0))
        y0 = int(math.floor((dst_h - int(math.floor(abs(ys) * np.float32(roi[3])))) / 2.0))
    return xs, ys, x0, y0


def resample(src, src_fmt, roi, x_scale, y_scale, hint, dst_w, dst_h, dst_x=0, dst_y=0):
    """The scaling walk of ``imlib_draw_image`` (draw.c): ``roi`` of ``src`` scaled by x_scale,
    y_scale (float32; negative mirrors), placed at (dst_x, dst_y) (plus CENTER / SCALE_ASPECT_*
    of ``hint``) in a dst_w x dst_h destination. Returns (dst_rows, dst_cols, pixels) with
    ``pixels`` still in ``src_fmt`` (BINARY as 0/1), or None when nothing is drawn."""
    if hint & TRANSPOSE:
        raise NotImplementedError("image.TRANSPOSE (the transposed draw of imlib_draw_image) is "
                                  "not emulated; see docs/fidelity.md")
    geometry = _cached_walks(roi, x_scale, y_scale, hint, dst_w, dst_h, dst_x, dst_y)
    if geometry is None:
        return None
    hint, ax, ay, plan = geometry
    work = src if src_fmt in (GRAYSCALE, RGB565) else src.astype(np.uint8)
    if hint & AREA:
        res = _area(work, src_fmt, ax, ay, roi)
    elif hint & BICUBIC:
        res = _bicubic(work, src_fmt, ax, ay, roi)
    elif hint & BILINEAR:
        res = _bilinear(work, src_fmt, ax, ay, roi, plan)
    else:
        nearest = plan.get("nearest")
        if nearest is None:
            nearest = plan["nearest"] = ((ay[1] >> 16)[:, None], (ax[1] >> 16)[None, :])
        res = work[nearest]
    return ay[0], ax[0], res


_WALKS = {}                     # resample's walks by their arguments (host speed only)


_WALKS_MAX = 256


def _cached_walks(roi, x_scale, y_scale, hint, dst_w, dst_h, dst_x, dst_y):
    """(hint, x walk, y walk, plan) of a resample, or None when nothing is drawn: a pure
    function of the arguments, kept per distinct call (a frame's resizes repeat every frame;
    the arrays are read-only). ``plan`` keeps what a method derives from the walks."""
    key = None
    if all(type(v) is int for v in (*roi, hint, dst_w, dst_h, dst_x, dst_y)):
        key = (tuple(roi), int(np.float32(x_scale).view(np.uint32)),
               int(np.float32(y_scale).view(np.uint32)), hint, dst_w, dst_h, dst_x, dst_y)
        if key in _WALKS:
            return _WALKS[key]
    got = _walks(roi, x_scale, y_scale, hint, dst_w, dst_h, dst_x, dst_y)
    if got is not None:
        for walk in got[1:3]:
            for arr in walk[:2]:
                arr.setflags(write=False)
        got = got + ({},)
    if key is not None:
        if len(_WALKS) >= _WALKS_MAX:
            _WALKS.clear()
        _WALKS[key] = got
    return got


def _walks(roi, x_scale, y_scale, hint, dst_w, dst_h, dst_x, dst_y):
    xs, ys, x0, y0 = _aspect(dst_w, dst_h, roi, np.float32(x_scale), np.float32(y_scale), hint)
    rx, ry, rw, rh = roi
    frac_x = int(math.floor(np.float32(65536.0) / np.float32(abs(xs)))) if xs else 0
    frac_y = int(math.floor(np.float32(65536.0) / np.float32(abs(ys)))) if ys else 0
    if frac_x == 65536 and frac_y == 65536:
        hint &= ~(AREA | BICUBIC | BILINEAR)
    if hint & AREA and abs(xs) >= 1 and abs(ys) >= 1:
        hint &= ~(AREA | BICUBIC | BILINEAR)
    if rw <= 3 or rh <= 3:
        if hint & BICUBIC:
            hint |= BILINEAR
        hint &= ~BICUBIC
    if rw <= 1 or rh <= 1:
        hint &= ~(AREA | BILINEAR)
    shift = bool(hint & (BICUBIC | BILINEAR))     # applied even when AREA wins, as in draw.c
    ax = _axis(rx, rw, dst_w, float(xs), x0 + dst_x, bool(hint & HMIRROR), shift)
    ay = _axis(ry, rh, dst_h, float(ys), y0 + dst_y, bool(hint & VFLIP), shift)
    if ax is None or ay is None:
        return None
    return hint, ax, ay


def draw(src, src_fmt, roi, x_scale, y_scale, hint, dst_w, dst_h, dst_fmt, alpha=256,
         dst=None):
    """Draw ``roi`` of ``src`` (pixel array in ``src_fmt``) scaled into a dst_w x dst_h array.

    Returns the destination array in ``dst_fmt`` (BINARY as 0/1 uint8); pixels not covered
    stay as in ``dst`` (zeros by default)."""
    dtype = np.uint16 if dst_fmt == RGB565 else np.uint8
    out = np.zeros((dst_h, dst_w), dtype) if dst is None else dst
    got = resample(src, src_fmt, roi, x_scale, y_scale, hint, dst_w, dst_h)
    if got is None:
        return out
    rows, cols, res = got
    res = as_format(res, src_fmt, dst_fmt)
    if alpha != 256:
        res = _fade(res, dst_fmt, alpha)
    out[rows[:, None], cols[None, :]] = res
    return out


def _fade(res, fmt, alpha):
    """alpha < 256 over the black background: (alpha * pixel) >> 8 per channel."""
    if fmt == RGB565:
        p = res.astype(np.int32)
        r, g, b = (p >> 11) & 0x1F, (p >> 5) & 0x3F, p & 0x1F
        out = ((r * alpha) >> 8) << 11 | ((g * alpha) >> 8) << 5 | ((b * alpha) >> 8)
        return out.astype(np.uint16)
    if fmt == GRAYSCALE:
        return ((res.astype(np.int32) * alpha) >> 8).astype(np.uint8)
    return res


def _channels(arr, fmt):
    if fmt == RGB565:
        p = arr.astype(np.int64)
        return [(p >> 11) & 0x1F, (p >> 5) & 0x3F, p & 0x1F]
    return [arr.astype(np.int64)]


def _merge(chans, fmt):
    if fmt == RGB565:
        r, g, b = chans
        return ((r << 11) | (g << 5) | b).astype(np.uint16)
    return chans[0].astype(np.uint8)


def _pairs(idx, start, length):
    """Bilinear neighbours clamped as draw.c does: below start -> both start, at/after the
    last pixel -> both last."""
    limit = start + length - 1
    i0 = np.where(idx < start, start, np.where(idx >= limit, limit, idx))
    i1 = np.where(idx < start, start, np.where(idx >= limit, limit, idx + 1))
    return i0, i1


def _bilinear(src, fmt, ax, ay, roi, plan=None):
    key = ("bilinear", fmt == RGB565)
    taps = None if plan is None else plan.get(key)
    if taps is None:
        x0, x1 = _pairs(ax[1] >> 16, roi[0], roi[2])
        y0, y1 = _pairs(ay[1] >> 16, roi[1], roi[3])
        if fmt == RGB565:
            fx, fy, one, bits = (ax[1] >> 11) & 0x1F, (ay[1] >> 11) & 0x1F, 32, 5
        else:
            fx, fy, one, bits = (ax[1] >> 8) & 0xFF, (ay[1] >> 8) & 0xFF, 256, 8
        taps = (x0, x1, y0, y1, fx, fy, one, bits)
        if plan is not None:
            plan[key] = taps
    x0, x1, y0, y1, fx, fy, one, bits = taps
    half = one >> 1
    fy = fy[:, None]
    out = []
    for c in _channels(src, fmt):
        top_l, top_r = c[y0[:, None], x0[None, :]], c[y0[:, None], x1[None, :]]
        bot_l, bot_r = c[y1[:, None], x0[None, :]], c[y1[:, None], x1[None, :]]
        left = ((one - fy) * top_l + fy * bot_l + half) >> bits
        right = ((one - fy) * top_r + fy * bot_r + half) >> bits
        out.append(((one - fx) * left + fx * right + half) >> bits)
    return _merge(out, fmt)


def _quads(idx, start, length, below=None):
    """Bicubic taps -1..+2 clamped as draw.c does. ``below``: the index under which all four
    taps go to the ROI's start (``start``; GRAYSCALE rows test ``src_y_index < 0``, so a row
    above a ROI that starts lower reads the image's rows there: draw.c@v4.4.2-v5.0.0)."""
    limit = start + length - 1
    taps = np.stack([idx - 1, idx, idx + 1, idx + 2], axis=0)
    low = idx < (start if below is None else below)
    first = idx == start
    pre_last = idx == limit - 1
    high = idx >= limit
    taps[:, low] = np.array([start, start, start, start + 1])[:, None]
    taps[:, first] = np.array([start, start, start + 1, start + 2])[:, None]
    taps[1:, pre_last] = np.array([limit - 1, limit, limit])[:, None]
    taps[1:, high] = limit
    return taps


def _cubic(p0, p1, p2, p3, t, t2, t3):
    a0 = p2 - p0
    a1 = (p0 << 1) + (p2 << 2) - 5 * p1 - p3
    a2 = 3 * (p1 - p2) + p3 - p0
    return t * a0 + t2 * a1 + t3 * a2 + ((p1 << 16) | 0x8000)


def _bicubic(src, fmt, ax, ay, roi):
    tx = _quads(ax[1] >> 16, roi[0], roi[2])
    ty = _quads(ay[1] >> 16, roi[1], roi[3], 0 if fmt == GRAYSCALE else None)
    dx = (ax[1] >> 1) & 0x7FFF
    dy = ((ay[1] >> 1) & 0x7FFF)[:, None]
    dx2, dy2 = (dx * dx) >> 15, (dy * dy) >> 15
    dx3, dy3 = (dx2 * dx) >> 15, (dy2 * dy) >> 15
    maxima = [31, 63, 31] if fmt == RGB565 else [255]
    out = []
    for c, top in zip(_channels(src, fmt), maxima):
        cols = []
        for z in range(4):
            rows = [c[ty[k][:, None], tx[z][None, :]] for k in range(4)]
            cols.append(_cubic(*rows, dy, dy2, dy3) >> 16)
        out.append(np.clip(_cubic(*cols, dx, dx2, dx3) >> 16, 0, top))
    return _merge(out, fmt)


def _area_fast_axis(accum, frac, start, length):
    """Fast AREA (integer ratio): rows [idx, end) with draw.c's ``end >= limit -> limit + 1``."""
    limit = start + length - 1
    lo = accum >> 16
    hi = lo + ((frac + 0xFFFF) >> 16)
    return lo, np.where(hi >= limit, limit + 1, hi)


def _area_slow_axis(accum, frac, start, length, bits):
    """Slow AREA: first/last (inclusive) source pixel and their ``bits``-bit edge weights, in
    draw.c's order: weights rounded up (``+ mask``), a zero last weight is a whole pixel only
    while the first is under the weight sum, chopped at the ROI's end, both + half when they
    sum under it ("discontinuities"), the last - 1 when over ("balanced")."""
    limit = start + length - 1
    one = 1 << bits
    mask, shift = one - 1, 16 - bits
    total = one + ((frac >> shift) & mask)
    first = accum >> 16
    last = first + ((frac + 0xFFFF) >> 16) - 1
    w_first = one - (((accum + mask) >> shift) & mask)
    w_last = ((accum + frac + mask) >> shift) & mask
    w_last = np.where((w_last == 0) & (w_first < total), one, w_last)
    chopped = last > limit
    last = np.where(chopped, limit, last)
    w_last = np.where(chopped, np.where(last == first, 0, one), w_last)
    gap = np.where(w_first + w_last < total, one >> 1, 0)
    w_first, w_last = w_first + gap, w_last + gap
    w_last = w_last - (w_first + w_last > total)
    return first, last, w_first, w_last


def _area(src, fmt, ax, ay, roi):
    """AREA shrink as draw.c computes it (sums via integral images, same integer rounding)."""
    fast = not (ax[2] & 0xFFFF) and not (ay[2] & 0xFFFF)
    bits = 7 if fmt == RGB565 else 8
    one = 1 << bits
    out = []
    for c in _channels(src, fmt):
        box = np.zeros((c.shape[0] + 1, c.shape[1] + 1), np.int64)
        box[1:, 1:] = c.cumsum(axis=0).cumsum(axis=1)

        def block(y0, y1, x0, x1):                  # sum of c[y0:y1, x0:x1]
            return box[y1, x1] - box[y0, x1] - box[y1, x0] + box[y0, x0]

        if fast:
            (y0, y1), (x0, x1) = _area_fast_axis(ay[1], ay[2], roi[1], roi[3]), \
                _area_fast_axis(ax[1], ax[2], roi[0], roi[2])
            y0, y1, x0, x1 = y0[:, None], y1[:, None], x0[None, :], x1[None, :]
            area = (y1 - y0) * (x1 - x0)
            out.append((block(y0, y1, x0, x1) + (area >> 1)) // area)
            continue
        ft, lt, wt, wb = (v[:, None] for v in _area_slow_axis(ay[1], ay[2], roi[1], roi[3], bits))
        fl, ll, wl, wr = (v[None, :] for v in _area_slow_axis(ax[1], ax[2], roi[0], roi[2], bits))
        xm, ym = ll - fl - 1, lt - ft - 1
        area = wt * wl + wt * wr + wb * wl + wb * wr
        acc = c[ft, fl] * wt * wl + c[ft, ll] * wt * wr + c[lt, fl] * wb * wl + c[lt, ll] * wb * wr
        area, acc = (area + one - 1) >> bits, (acc + (one >> 1)) >> bits
        xs, ys = xm > 0, ym > 0
        inner_x0, inner_y0 = np.minimum(fl + 1, ll), np.minimum(ft + 1, lt)
        area = area + np.where(xs, xm * (wt + wb), 0) + np.where(ys, ym * (wl + wr), 0)
        acc = acc + np.where(xs, block(ft, ft + 1, inner_x0, ll) * wt
                             + block(lt, lt + 1, inner_x0, ll) * wb, 0)
        acc = acc + np.where(ys, block(inner_y0, lt, fl, fl + 1) * wl
                             + block(inner_y0, lt, ll, ll + 1) * wr, 0)
        area, acc = (area + one - 1) >> bits, (acc + (one >> 1)) >> bits
        both = xs & ys
        area = area + np.where(both, xm * ym, 0)
        acc = acc + np.where(both, block(inner_y0, lt, inner_x0, ll), 0)
        out.append((acc + (area >> 1)) // area)
    return _merge(out, fmt)
