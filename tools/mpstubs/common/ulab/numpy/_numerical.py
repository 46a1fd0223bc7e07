"""The stand-in's ``code/numpy/numerical.c``: sum/mean/std/max/min/median/argmax/argmin,
over the whole array (a Python number) or one int axis (a new array)."""
import math
from ulab.numpy._ndarray import ndarray, float, int16
from ulab.numpy._create import _as, zeros

_bmax, _bmin = max, min


def _reduce(a, axis, fn, dtype=float):
    a = _as(a)
    if axis is None:
        return fn(a, a.size)
    if axis < 0:
        axis += len(a.shape)
    shape = tuple(s for d, s in enumerate(a.shape) if d != axis)
    out = zeros(shape or (1,), dtype)
    n = a.shape[axis]
    others = [d for d in range(len(a.shape)) if d != axis]
    for i in range(out.size):
        off = a._o
        rest = i
        for d in reversed(others):
            off += (rest % a.shape[d]) * a.strides_e[d]
            rest //= a.shape[d]
        out._d[i] = fn(ndarray(a._d, off, (n,), (a.strides_e[axis],), a.dtype), n)
    return out


def _sum(a, n):
    d = a._d
    acc = 0.0
    for k in a._offsets():
        acc += d[k]
    return acc


def _max(a, n):
    d = a._d
    return _bmax(d[k] for k in a._offsets())


def _min(a, n):
    d = a._d
    return _bmin(d[k] for k in a._offsets())


def _argbest(a, larger):
    """Index of the first largest (``larger``) or smallest element, in C order."""
    d = a._d
    best, at, i = None, 0, 0
    for k in a._offsets():
        if best is None or (d[k] > best if larger else d[k] < best):
            best, at = d[k], i
        i += 1
    return at


def _argmax(a, n):
    return _argbest(a, True)


def _argmin(a, n):
    return _argbest(a, False)


def _std(a, n):
    m = _sum(a, n) / n
    d = a._d
    acc = 0.0
    for k in a._offsets():
        acc += (d[k] - m) ** 2
    return math.sqrt(acc / n)


def sum(a, axis=None):
    return _reduce(a, axis, _sum)


def mean(a, axis=None):
    return _reduce(a, axis, lambda x, n: _sum(x, n) / n)


def std(a, axis=None):
    return _reduce(a, axis, _std)


def max(a, axis=None):  # noqa: A001 - ulab's name
    return _reduce(a, axis, _max)


def min(a, axis=None):  # noqa: A001
    return _reduce(a, axis, _min)


def _median(a, n):
    d = a._d
    v = sorted(d[k] for k in a._offsets())
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2


def median(a, axis=None):
    return _reduce(a, axis, _median)


def argmax(a, axis=None):
    return _reduce(a, axis, _argmax, int16)


def argmin(a, axis=None):
    return _reduce(a, axis, _argmin, int16)
