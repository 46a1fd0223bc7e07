"""``code/numpy/approx.c``: interp, trapz (float)."""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def interp(x, xp, fp, left=None, right=None):
    xs, xps, fps = _t.host(x), _t.host(xp), _t.host(fp)
    if xps.ndim != 1 or fps.ndim != 1 or xps.size != fps.size:
        raise ValueError("interp is defined for 1D iterables of equal length")
    host = _np.interp(xs, xps, fps, left=left, right=right).astype(_t.FLOAT_T)
    return _t.out(host, _nd.device())


def trapz(y, x=None, dx=1.0):
    ys = _t.host(y)
    xs = None if x is None else _t.host(x)
    if xs is not None and xs.size != ys.size:
        raise ValueError("trapz is defined for 1D iterables of equal length")
    _nd.charge(_nd.device(), ys.size)
    value = _np.trapezoid(ys.astype(_np.float64), None if xs is None else xs, dx=dx)
    return _t.pyfloat(_np.float32(value))
