"""imlib's drawing primitives, per release (``draw.c``).

``imlib_draw_line`` / ``imlib_draw_circle`` changed between the releases the profiles mirror:

- v4.4.2 (``src/omv/imlib/draw.c@v4.4.2``): Bresenham lines stamped with a ``point_fill``
  square-ish brush of the thickness, filled circles by ``point_fill``, no anti-aliasing;
- v4.6.20 (``src/omv/imlib/draw.c@v4.6.20``): lines clipped first (``lb_clip_line``,
  ``imlib.c``), then anti-aliased (thin: Wu-style Bresenham; thick: the "plot an anti-aliased
  line of width th" walk), circles with anti-aliased edges;
- v5.0.0 (``lib/imlib/draw.c@v5.0.0``): as v4.6.20, with the start error of a thick line
  clamped at 0 (``err = IM_MAX(err, 0)``).

Rectangles (``scratch_draw_rectangle``) are the same in all three; ellipses are in
``_ellipse``. Integer maths follows
C (division truncates toward zero); float maths is float32 (``fast_sqrtf`` is ``vsqrt.f32``,
``fast_floorf`` ``vcvtm``, ``fast_roundf`` ``vcvtr``: round half to even).
"""

import math

import numpy as np

from host_emulator.openmv._pixfmt import BINARY, RGB565, view_of

f32 = np.float32


def cdiv(a, b):
    """C integer division (truncates toward zero)."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b > 0) else -q


def fast_sqrtf(x):
    return f32(np.sqrt(f32(x)))


def fast_floorf(x):
    return int(math.floor(f32(x)))


def fast_roundf(x):
    return int(round(float(f32(x))))


# sincos_tab.c: tools/gen_sin_cos.py prints each value with "%9.6f"
SIN_TABLE = [f32(float("%9.6f" % math.sin(math.radians(i)))) for i in range(360)]
COS_TABLE = [f32(float("%9.6f" % math.cos(math.radians(i)))) for i in range(360)]


def _fast_atanf(xx):
    """``fast_atanf`` (fmath.c): Cephes single-precision arctangent."""
    xx = f32(xx)
    sign = -1 if xx < 0 else 1
    x = f32(-xx) if xx < 0 else xx
    if x > f32(2.414213562373095):
        y = f32(math.pi / 2)
        x = f32(-(f32(1.0) / x))
    elif x > f32(0.4142135623730950):
        y = f32(math.pi / 4)
        x = f32(f32(x - f32(1.0)) / f32(x + f32(1.0)))
    else:
        y = f32(0.0)
    z = f32(x * x)
    poly = f32(f32(f32(f32(f32(f32(f32(f32(8.05374449538e-2) * z) - f32(1.38776856032e-1)) * z)
                           + f32(1.99777106478e-1)) * z) - f32(3.33329491539e-1)) * z)
    y = f32(y + f32(f32(poly * x) + x))
    return f32(-y) if sign < 0 else y


class Canvas:
    """Pixel access to an image as imlib's macros do it (``imlib.h``)."""

    def __init__(self, img):
        self.w, self.h, self.fmt = img._w, img._h, img._fmt
        self.binary = self.fmt == BINARY
        self.rgb = self.fmt == RGB565
        self.pix = view_of(img)

    def set(self, x, y, c):
        """``imlib_set_pixel``: bounds-checked store of a raw value."""
        if 0 <= x < self.w and 0 <= y < self.h:
            if self.binary:
                row = self.pix[y]
                bit = 1 << (x & 31)
                word = int(row[x >> 5])
                row[x >> 5] = (word | bit) if c & 1 else (word & ~bit) & 0xFFFFFFFF
            elif self.rgb:
                self.pix[y, x] = c & 0xFFFF
            else:
                self.pix[y, x] = c & 0xFF

    def get(self, x, y):
        if self.binary:
            return (int(self.pix[y, x >> 5]) >> (x & 31)) & 1
        return int(self.pix[y, x])

    def set_aa(self, x, y, err, c):
        """``imlib_set_pixel_aa``: blend ``c`` over the pixel with weight ``256 - err``."""
        if not (0 <= x < self.w and 0 <= y < self.h):
            return
        old = self.get(x, y)
        if self.binary:
            new = (((old * 255 * err) + ((255 if c else 0) * (256 - err))) >> 8) > 127
            self.set(x, y, int(new))
        elif self.rgb:
            r = ((((old >> 11) & 0x1F) * err) + (((c >> 11) & 0x1F) * (256 - err))) >> 8
            g = ((((old >> 5) & 0x3F) * err) + (((c >> 5) & 0x3F) * (256 - err))) >> 8
            b = (((old & 0x1F) * err) + ((c & 0x1F) * (256 - err))) >> 8
            self.pix[y, x] = ((r << 11) | (g << 5) | b) & 0xFFFF
        else:
            self.pix[y, x] = ((old * err) + ((c & 0xFF) * (256 - err))) >> 8 & 0xFF


def point_fill(cv, cx, cy, r0, r1, c):
    for y in range(r0, r1 + 1):
        for x in range(r0, r1 + 1):
            if x * x + y * y <= r0 * r0:
                cv.set(cx + x, cy + y, c)


def xline(cv, x1, x2, y, c):
    while x1 <= x2:
        cv.set(x1, y, c)
        x1 += 1


def yline(cv, x, y1, y2, c):
    while y1 <= y2:
        cv.set(x, y1, c)
        y1 += 1


# --- lines ----------------------------------------------------------------------------------------
def lb_clip_line(x1, y1, x2, y2, x, y, w, h):
    """Liang-Barsky clip (``imlib.c``); None when nothing is left."""
    xdelta, ydelta = x2 - x1, y2 - y1
    p = (-xdelta, xdelta, -ydelta, ydelta)
    q = (x1 - x, (x + w - 1) - x1, y1 - y, (y + h - 1) - y1)
    umin, umax = f32(0), f32(1)
    for pi, qi in zip(p, q):
        if pi:
            u = f32(f32(qi) / f32(pi))
            if pi < 0:
                if u > umax:
                    return None
                if u > umin:
                    umin = u
            if pi > 0:
                if u < umin:
                    return None
                if u < umax:
                    umax = u
        elif qi < 0:
            return None
    if umax < umin:
        return None

    def at(a, d, u):
        return int(f32(f32(a) + f32(f32(d) * u)))
    return at(x1, xdelta, umin), at(y1, ydelta, umin), at(x1, xdelta, umax), at(y1, ydelta, umax)


def _thin_line(cv, x0, y0, x1, y1, c):
    dx, sx = abs(x1 - x0), 1 if x0 < x1 else -1
    dy, sy = abs(y1 - y0), 1 if y0 < y1 else -1
    err = dx - dy
    ed = 1 if dx + dy == 0 else fast_floorf(fast_sqrtf(dx * dx + dy * dy))
    while True:
        cv.set_aa(x0, y0, cdiv(256 * abs(err - dx + dy), ed), c)
        e2, x2 = err, x0
        if 2 * e2 >= -dx:
            if x0 == x1:
                break
            if e2 + dy < ed:
                cv.set_aa(x0, y0 + sy, cdiv(256 * (e2 + dy), ed), c)
            err -= dy
            x0 += sx
        if 2 * e2 <= dy:
            if y0 == y1:
                break
            if dx - e2 < ed:
                cv.set_aa(x2 + sx, y0, cdiv(256 * (dx - e2), ed), c)
            err += dx
            y0 += sy


def _thick_walk(cv, u0, v0, v1, su, sv, du, dv, e2, th, c, clamp, swap):
    """The thick anti-aliased walk of ``imlib_draw_line`` (draw.c@v4.6.20, @v5.0.0): one step
    along the major axis ``v`` a row, spread over the minor axis ``u``; ``du``/``dv`` are the
    minor/major deltas scaled to 256. draw.c writes it twice, once per axis; ``swap`` says that
    ``u`` is y (the line is more horizontal than vertical)."""
    def at(u, v):
        return (v, u) if swap else (u, v)
    u1 = cdiv(e2 + cdiv(th, 2), dv)
    err = u1 * dv - cdiv(th, 2)
    if clamp:
        err = max(err, 0)
    u0 -= u1 * su
    while True:
        u1 = u0
        cv.set_aa(*at(u1, v0), err, c)
        e2 = dv - err - th
        while e2 + dv < 256:
            u1 += su
            cv.set(*at(u1, v0), c)
            e2 += dv
        cv.set_aa(*at(u1 + su, v0), e2, c)
        if v0 == v1:
            break
        err += du
        if err > 256:
            err -= dv
            u0 += su
        v0 += sv


def _line_aa(cv, x0, y0, x1, y1, c, th, clamp):
    clipped = lb_clip_line(x0, y0, x1, y1, 0, 0, cv.w, cv.h)
    if clipped is None:
        return
    x0, y0, x1, y1 = clipped
    ex, sx = abs(x1 - x0), 1 if x0 < x1 else -1
    ey, sy = abs(y1 - y0), 1 if y0 < y1 else -1
    e2 = fast_floorf(fast_sqrtf(ex * ex + ey * ey))
    if th <= 1 or e2 == 0:
        _thin_line(cv, x0, y0, x1, y1, c)
        return
    dx = cdiv(ex * 256, e2)
    dy = cdiv(ey * 256, e2)
    th = 256 * (th - 1)
    if dx < dy:
        _thick_walk(cv, x0, y0, y1, sx, sy, dx, dy, e2, th, c, clamp, False)
    else:
        _thick_walk(cv, y0, x0, x1, sy, sx, dy, dx, e2, th, c, clamp, True)


def _line_44(cv, x0, y0, x1, y1, c, thickness):
    if thickness <= 0:
        return
    t0, t1 = thickness // 2, (thickness - 1) // 2
    dx, sx = abs(x1 - x0), 1 if x0 < x1 else -1
    dy, sy = abs(y1 - y0), 1 if y0 < y1 else -1
    err = cdiv(dx if dx > dy else -dy, 2)
    while True:
        point_fill(cv, x0, y0, -t0, t1, c)
        if x0 == x1 and y0 == y1:
            break
        e2 = err
        if e2 > -dx:
            err -= dy
            x0 += sx
        if e2 < dy:
            err += dx
            y0 += sy


def draw_line(cv, x0, y0, x1, y1, c, th, tag):
    if tag == "v4.4.2":
        _line_44(cv, x0, y0, x1, y1, c, th)
    else:
        _line_aa(cv, x0, y0, x1, y1, c, th, clamp=(tag == "v5.0.0"))


# --- rectangles -----------------------------------------------------------------------------------
def draw_rectangle(cv, rx, ry, rw, rh, c, thickness, fill):
    if fill:
        for y in range(ry, ry + rh):
            for x in range(rx, rx + rw):
                cv.set(x, y, c)
    elif thickness > 0:
        t0, t1 = thickness // 2, (thickness - 1) // 2
        k = ry + rh - 1
        for i in range(rx - t0, rx + rw + t1):
            yline(cv, i, ry - t0, ry + t1, c)
            yline(cv, i, k - t0, k + t1, c)
        k = rx + rw - 1
        for i in range(ry - t0, ry + rh + t1):
            xline(cv, rx - t0, rx + t1, i, c)
            xline(cv, k - t0, k + t1, i, c)


# --- circles --------------------------------------------------------------------------------------
def _circle_thin(cv, cx, cy, r, c, fill):
    x, y = r, 0
    err = 2 - 2 * r
    r = 1 - err
    while True:
        i = cdiv(256 * abs(err + 2 * (x + y) - 2), r)
        cv.set_aa(cx + x, cy - y, i, c)
        cv.set_aa(cx + y, cy + x, i, c)
        cv.set_aa(cx - x, cy + y, i, c)
        cv.set_aa(cx - y, cy - x, i, c)
        if fill:
            xline(cv, cx, cx + x - 1, cy - y, c)
            yline(cv, cx + y, cy, cy + x - 1, c)
            xline(cv, cx - x + 1, cx, cy + y, c)
            yline(cv, cx - y, cy - x + 1, cy, c)
        if x == 0:
            break
        e2, x2 = err, x
        if err > y:
            i = cdiv(256 * (err + 2 * x - 1), r)
            if i < 256:
                cv.set_aa(cx + x, cy - y + 1, i, c)
                cv.set_aa(cx + y - 1, cy + x, i, c)
                cv.set_aa(cx - x, cy + y - 1, i, c)
                cv.set_aa(cx - y + 1, cy - x, i, c)
            x -= 1
            err -= x * 2 - 1
        x2_before = x2
        x2 -= 1
        if e2 <= x2_before:
            if not fill:
                i = cdiv(256 * (1 - 2 * y - e2), r)
                if i < 256:
                    cv.set_aa(cx + x2, cy - y, i, c)
                    cv.set_aa(cx + y, cy + x2, i, c)
                    cv.set_aa(cx - x2, cy + y, i, c)
                    cv.set_aa(cx - y, cy - x2, i, c)
            y -= 1
            err -= y * 2 - 1


def _circle_ring(cv, cx, cy, r, c, thickness):
    t0, t1 = thickness // 2, (thickness - 1) // 2
    xo = r + t0
    xi = max(r - t1, 0)
    xi_tmp = xi
    y = 0
    erro, erri = 1 - xo, 1 - xi
    while xo >= y:
        xline(cv, cx + xi, cx + xo, cy + y, c)
        yline(cv, cx + y, cy + xi, cy + xo, c)
        xline(cv, cx - xo, cx - xi, cy + y, c)
        yline(cv, cx - y, cy + xi, cy + xo, c)
        xline(cv, cx - xo, cx - xi, cy - y, c)
        yline(cv, cx - y, cy - xo, cy - xi, c)
        xline(cv, cx + xi, cx + xo, cy - y, c)
        yline(cv, cx + y, cy - xo, cy - xi, c)
        y += 1
        if erro < 0:
            erro += 2 * y + 1
        else:
            xo -= 1
            erro += 2 * (y - xo + 1)
        if y > xi_tmp:
            xi = y
        else:
            if erri < 0:
                erri += 2 * y + 1
            else:
                xi -= 1
                erri += 2 * (y - xi + 1)
    return xi_tmp, t0


def draw_circle(cv, cx, cy, r, c, thickness, fill, tag):
    if tag == "v4.4.2":
        if fill:
            point_fill(cv, cx, cy, -r, r, c)
        elif thickness > 0:
            _circle_ring(cv, cx, cy, r, c, thickness)
        return
    if r == 0 and (fill or thickness > 0):
        cv.set(cx, cy, c)
    if r <= 0 or (not fill and thickness <= 0):
        return
    if thickness == 1 or fill:
        _circle_thin(cv, cx, cy, r + max(thickness, 0) // 2, c, fill)
    else:
        xi_tmp, t0 = _circle_ring(cv, cx, cy, r, c, thickness)
        _circle_thin(cv, cx, cy, r + t0, c, False)
        _circle_thin(cv, cx, cy, xi_tmp, c, False)
