"""The stand-in's ``code/numpy/vector.c``: elementwise math, a float array out (a float for a
scalar argument)."""
import math
from ulab.numpy._ndarray import ndarray, _map


def _elementwise(fn):
    def f(x):
        if isinstance(x, ndarray):
            return _map(x, fn)
        return fn(x)
    return f



for _name in ("exp", "log", "log10", "log2", "sqrt", "sin", "cos", "tan", "floor", "ceil"):
    globals()[_name] = _elementwise(getattr(math, _name))
