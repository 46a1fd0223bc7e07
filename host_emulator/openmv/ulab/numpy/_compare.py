"""``code/numpy/compare.c``: clip/maximum/minimum follow the operator upcasting; equal/not_equal
give bool arrays; where, nonzero, isfinite, isinf.
"""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab import _operators as _ops
from host_emulator.openmv.ulab.numpy import _tools as _t
from host_emulator.openmv.ulab.numpy._create import array, asarray


def maximum(x1, x2):
    return _pairwise(_np.maximum, x1, x2)


def minimum(x1, x2):
    return _pairwise(_np.minimum, x1, x2)


def _pairwise(fn, x1, x2):
    """A two-operand function with the operator upcasting (compare.c)."""
    x1, x2 = (array(x) if isinstance(x, (list, tuple, range)) else x for x in (x1, x2))
    if type(x1) is not _t.ndarray and type(x2) is not _t.ndarray:
        return fn(x1, x2).item()
    left = _ops.operand(x1)
    right = _ops.operand(x2, left[1] if left is not None else None)
    if left is None or right is None:
        raise TypeError("unsupported types for operation")
    code = _nd.UPCAST[left[1], right[1]]
    dt = _nd.HOST[code]
    a = _np.asarray(left[0]).astype(dt)
    b = _np.asarray(right[0]).astype(dt)
    host = _ops.broadcast(fn, (a, b))
    return _t.out(_np.asarray(host), _nd.device(), kind="maximum")


def clip(x, x_min, x_max):
    return minimum(maximum(x, x_min), x_max)


def equal(x1, x2):
    return _ops.arith(x1 if type(x1) is _t.ndarray else asarray(x1), x2, "==")


def not_equal(x1, x2):
    return _ops.arith(x1 if type(x1) is _t.ndarray else asarray(x1), x2, "!=")


def where(condition, x, y):
    x, y = (array(v) if isinstance(v, (list, tuple, range)) else v for v in (x, y))
    c = _t.host(condition)
    xs = [(_t.host(v) if type(v) is _t.ndarray else v) for v in (x, y)]
    codes = [_ops.operand(v)[1] for v in (x, y)]
    code = _nd.UPCAST[codes[0], codes[1]]
    host = _np.where(c, xs[0], xs[1]).astype(_nd.HOST[code])
    return _t.out(host, _nd.device())


def nonzero(x):
    dev = _nd.device()
    return tuple(_t.out(idx.astype(_np.uint16), dev) for idx in _np.nonzero(_t.host(x)))


def isfinite(x):
    return _test(_np.isfinite, x)


def isinf(x):
    return _test(_np.isinf, x)


def _test(fn, x):
    if type(x) in (int, _t.pyfloat):
        return _t.pybool(fn(x))
    return _t.out(fn(_t.host(x)), _nd.device())
