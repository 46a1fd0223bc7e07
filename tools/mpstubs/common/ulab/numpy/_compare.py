"""The stand-in's ``code/numpy/compare.c``: maximum, minimum, clip (the operator upcasting)."""
from ulab.numpy._ndarray import ndarray
from ulab.numpy._create import _as
from ulab.numpy._operators import binary

_bmax, _bmin = max, min


def maximum(a, b):
    return binary(_as(a), b, _bmax) if isinstance(a, ndarray) else binary(_as(b), a, _bmax)


def minimum(a, b):
    return binary(_as(a), b, _bmin) if isinstance(a, ndarray) else binary(_as(b), a, _bmin)


def clip(a, lo, hi):
    return minimum(maximum(a, lo), hi)

