"""``imlib_draw_ellipse`` (``scratch_draw_rotated_ellipse`` / ``scratch_draw_sheared_ellipse``,
``draw.c``): the same in all three releases but for the rotation angle, which v5.0.0 computes
in float (``IM_DEG2RAD``) and v4.x in double. A rotated ellipse goes through libm's
``tanf``/``sinf``/``cosf``; the emulator's float32 results of those may differ from newlib's in
the last bit (inferred: not compared on hardware)."""

import math

import numpy as np

from host_emulator.openmv._draw import _fast_atanf, cdiv, f32, fast_floorf, point_fill, yline


def _shear_y(dx, shear_dx, shear_dy):
    return fast_floorf(f32(f32(f32(dx) * f32(shear_dy)) / f32(shear_dx)))


def _sheared_ellipse(cv, x0, y0, width, height, filled, shear_dx, shear_dy, c, thickness):
    t0, t1 = thickness // 2, (thickness - 1) // 2
    if not ((thickness > 0 or filled) and shear_dx != 0):
        return

    def pixel(dx, dy):
        point_fill(cv, x0 + dx, y0 + dy + _shear_y(dx, shear_dx, shear_dy), -t0, t1, c)

    def line(dx, dy0, dy1):
        yy = y0 + _shear_y(dx, shear_dx, shear_dy)
        yline(cv, x0 + dx, yy + dy0, yy + dy1, c)

    def plot(x, y):
        if filled:
            line(x, -y, y)
            line(-x, -y, y)
        else:
            pixel(x, y)
            pixel(-x, y)
            pixel(x, -y)
            pixel(-x, -y)

    a2, b2 = width * width, height * height
    _midpoint_region(plot, a2, b2, height, False)
    _midpoint_region(plot, b2, a2, width, True)


def _midpoint_region(plot, p2, q2, r, swap):
    """One region of the midpoint ellipse walk of ``scratch_draw_sheared_ellipse``: from
    (0, r) along ``u`` while the slope is under 1 (``p2``, ``q2``: the squared semi-axes along
    ``v`` and ``u``). draw.c writes it twice; ``swap`` is the second region, from (width, 0)
    along y, with x and y exchanged."""
    u, v = 0, r
    sigma = 2 * q2 + p2 * (1 - 2 * r)
    while q2 * u <= p2 * v:
        plot(*((v, u) if swap else (u, v)))
        if sigma >= 0:
            sigma += 4 * p2 * (1 - v)
            v -= 1
        sigma += q2 * (4 * u + 6)
        u += 1


def _rotated_ellipse(cv, x, y, x_axis, y_axis, rotation, filled, c, thickness, tag):
    if x_axis <= 0 or y_axis <= 0:
        return
    if x_axis == y_axis or rotation == 0:
        _sheared_ellipse(cv, x, y, x_axis // 2, y_axis // 2, filled, 1, 0, c, thickness)
    elif rotation == 90:
        _sheared_ellipse(cv, x, y, y_axis // 2, x_axis // 2, filled, 1, 0, c, thickness)
    else:
        if rotation > 90:
            rotation -= 90
            x_axis, y_axis = y_axis, x_axis
        if rotation > 45:
            rotation -= 90
            x_axis, y_axis = y_axis, x_axis
        if tag == "v5.0.0":     # IM_DEG2RAD: float IMLIB_PI / 180.0f
            rad = f32(f32(f32(rotation) * f32(math.pi)) / f32(180.0))
        else:                   # (x * M_PI) / 180 in double, passed to the float libm calls
            rad = f32(rotation * math.pi / 180)
        tan = f32(np.tan(rad))
        # IM_DIV(y_axis, x_axis) on two ints is an integer division
        theta = _fast_atanf(f32(f32(cdiv(y_axis, x_axis)) * f32(-tan)))
        ct, st = f32(np.cos(theta)), f32(np.sin(theta))
        cr, sr = f32(np.cos(rad)), f32(np.sin(rad))
        shear_dx = f32(f32(f32(f32(x_axis) * ct) * cr) - f32(f32(f32(y_axis) * st) * sr))
        shear_dy = f32(f32(f32(f32(x_axis) * ct) * sr) + f32(f32(f32(y_axis) * st) * cr))
        shear_x_axis = f32(abs(shear_dx))
        shear_y_axis = f32(f32(y_axis * x_axis) / shear_x_axis) if shear_x_axis else f32(0)
        _sheared_ellipse(cv, x, y, fast_floorf(shear_x_axis / f32(2)),
                         fast_floorf(shear_y_axis / f32(2)), filled, shear_dx, shear_dy, c,
                         thickness)


def draw_ellipse(cv, cx, cy, rx, ry, rotation, c, thickness, fill, tag):
    r = rotation % 180          # C: r = rotation % 180; if (r < 0) r += 180
    _rotated_ellipse(cv, cx, cy, rx * 2, ry * 2, r, fill, c, thickness, tag)
