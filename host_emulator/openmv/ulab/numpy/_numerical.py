"""``code/numpy/numerical.c``: all/any/sum/mean/std/min/max/argmin/argmax/median/sort/argsort/
diff/flip/roll. ``sum`` without ``axis`` over an integer array is a float32 running mean times
the length, truncated to int (precision loss); with an integer ``axis`` it keeps the dtype and
wraps. mean/std are float. ``axis`` must be None or one int.
"""

import builtins as _builtins

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def all(x, axis=None):      # noqa: A001
    return _logical(_np.all, x, axis)


def any(x, axis=None):      # noqa: A001
    return _logical(_np.any, x, axis)


def _logical(fn, x, axis):
    a = _t.host(x)
    axis = _t.axis_of(axis, a.ndim)
    dev = _nd.device()
    if axis is None:
        _nd.charge(dev, a.size, kind="reduce")
        return _t.pybool(fn(a))
    return _t.scalar_or_array(fn(a, axis=axis), dev, a.size, "reduce")


def _running_mean_sum(a):
    """sum() of an integer array on the board: float32 running mean * len, then int32."""
    mean = _np.float32(0.0)
    for count, value in enumerate(a.ravel().tolist(), 1):
        mean = _np.float32(mean + (_np.float32(value) - mean) / _np.float32(count))
    return int(_np.float32(mean * _np.float32(a.size)))


def sum(x, axis=None):      # noqa: A001
    a = _t.host(x)
    axis = _t.axis_of(axis, a.ndim)
    dev = _nd.device()
    if axis is None:
        _nd.charge(dev, a.size, kind="reduce")
        if a.dtype == _t.FLOAT_T:
            return _t.pyfloat(_np.float32(a.mean(dtype=_np.float64) * a.size))
        return _running_mean_sum(a)
    if a.dtype == _np.bool_:
        a = a.view(_np.uint8)
    host = a.sum(axis=axis, dtype=a.dtype)
    return _t.scalar_or_array(_np.asarray(host), dev, a.size, "reduce")


def mean(x, axis=None):
    a = _t.host(x)
    axis = _t.axis_of(axis, a.ndim)
    dev = _nd.device()
    host = a.mean(axis=axis, dtype=_np.float64).astype(_t.FLOAT_T)
    if axis is None:
        _nd.charge(dev, a.size, kind="reduce")
        return _t.pyfloat(host)
    return _t.scalar_or_array(host, dev, a.size, "reduce")


def std(x, *, axis=None, ddof=0):
    a = _t.host(x)
    axis = _t.axis_of(axis, a.ndim)
    dev = _nd.device()
    n = a.size if axis is None else a.shape[axis]
    if n <= ddof:
        host = _np.zeros(() if axis is None else _np.delete(a.shape, axis), _t.FLOAT_T)
    else:
        host = a.std(axis=axis, ddof=ddof, dtype=_np.float64).astype(_t.FLOAT_T)
    if axis is None:
        _nd.charge(dev, 2 * a.size, kind="reduce")
        return _t.pyfloat(host)
    return _t.scalar_or_array(host, dev, 2 * a.size, "reduce")


def median(x, *, axis=None):
    a = _t.host(x)
    axis = _t.axis_of(axis, a.ndim)
    host = _np.median(a, axis=axis).astype(_t.FLOAT_T)
    dev = _nd.device()
    if axis is None:
        _nd.charge(dev, a.size, kind="median")
        return _t.pyfloat(host)
    return _t.scalar_or_array(host, dev, a.size, "median")


def _extreme(fn, x, axis, index):
    if type(x) in (list, tuple, range):     # numerical.c: the item itself, or its index
        if not len(x):
            raise ValueError("attempt to get argmin/argmax of an empty sequence")
        best = (_builtins.max if fn in (_np.max, _np.argmax) else _builtins.min)(
            range(len(x)), key=lambda i: x[i])
        return best if index else x[best]
    a = _t.host(x)
    if a.size == 0:
        raise ValueError("attempt to get (arg)min/(arg)max of empty sequence")
    axis = _t.axis_of(axis, a.ndim)
    dev = _nd.device()
    if axis is None:
        _nd.charge(dev, a.size, kind="reduce")
        return fn(a).item()
    host = _np.asarray(fn(a, axis=axis))
    if index:
        host = host.astype(_np.int16)
    if host.size == 1:                      # numerical.c: a one-element result is a scalar
        _nd.charge(dev, a.size, kind="reduce")
        return host.ravel()[0].item()
    return _t.out(host, dev, a.size, "reduce")


def max(x, axis=None):      # noqa: A001
    return _extreme(_np.max, x, axis, False)


def min(x, axis=None):      # noqa: A001
    return _extreme(_np.min, x, axis, False)


def argmax(x, axis=None):
    return _extreme(_np.argmax, x, axis, True)


def argmin(x, axis=None):
    return _extreme(_np.argmin, x, axis, True)


def sort(x, *, axis=-1):
    a = _t.host(x)
    dev = _nd.device()
    host = _np.sort(a, axis=_t.axis_of(axis, a.ndim))
    return _t.out(host, dev, a.size, "median")


def argsort(x, *, axis=-1):
    a = _t.host(x)
    if axis is None:
        raise NotImplementedError("argsort is not implemented for flattened arrays")
    dev = _nd.device()
    host = _np.argsort(a, axis=_t.axis_of(axis, a.ndim), kind="stable").astype(_np.uint16)
    return _t.out(host, dev, a.size, "median")


def diff(x, *, n=1, axis=-1):
    a = _t.host(x)
    if not 0 <= n <= 9:
        raise ValueError("differentiation order out of range")
    return _t.out(_np.diff(a, n=n, axis=_t.axis_of(axis, a.ndim)).astype(a.dtype), _nd.device(),
                kind="copy")


def flip(x, *, axis=None):
    a = _t.host(x)
    return _t.out(_np.flip(a, axis=_t.axis_of(axis, a.ndim)).copy(), _nd.device(), kind="copy")


def roll(x, shift, *, axis=None):
    a = _t.host(x)
    return _t.out(_np.roll(a, shift, axis=_t.axis_of(axis, a.ndim)), _nd.device(), kind="copy")
