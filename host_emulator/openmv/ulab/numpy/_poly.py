"""``code/numpy/poly.c``: polyval, polyfit (float)."""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def polyval(p, x):
    coeffs = _t.host(p).astype(_np.float64)
    if type(x) in (int, _t.pyfloat):
        return _t.pyfloat(_np.float32(_np.polyval(coeffs, x)))
    xs = _t.host(x)
    return _t.out(_np.polyval(coeffs, xs).astype(_t.FLOAT_T), _nd.device(), xs.size * len(coeffs),
                "dot")


def polyfit(*args):
    """polyfit(x, y, deg) or polyfit(y, deg) (x = 0, 1, ...)."""
    if len(args) == 2:
        y, deg = _t.host(args[0]), args[1]
        x = _np.arange(y.size)
    elif len(args) == 3:
        x, y, deg = _t.host(args[0]), _t.host(args[1]), args[2]
        if x.size != y.size:
            raise ValueError("input vectors must be of equal length")
    else:
        raise ValueError("number of arguments must be 2, or 3")
    if deg >= y.size:
        raise ValueError("more degrees of freedom than data points")
    host = _np.polyfit(x.astype(_np.float64), y.astype(_np.float64), deg).astype(_t.FLOAT_T)
    return _t.out(host, _nd.device(), y.size * (deg + 1) ** 2)
