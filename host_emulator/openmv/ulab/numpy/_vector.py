"""``code/numpy/vector.c``: the elementwise math functions always give float arrays (a float
for a scalar argument); ``around`` gives float; arctan2, vectorize.
"""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t
from host_emulator.openmv.ulab.numpy._create import array


def _math_function(name, fn):
    def function(x):
        if type(x) in (int, _t.pyfloat, _t.pybool):
            with _np.errstate(all="ignore"):
                return _t.pyfloat(fn(_np.float32(x)))
        a = _t.host(x)
        with _np.errstate(all="ignore"):
            host = fn(a.astype(_t.FLOAT_T, copy=False))
        return _t.out(host.astype(_t.FLOAT_T, copy=False), _nd.device(), kind="math")
    function.__name__ = name
    function.__doc__ = "Elementwise %s; always float (ulab vector.c)." % name
    return function



for _name, _fn in {
        "acos": _np.arccos, "acosh": _np.arccosh, "asin": _np.arcsin, "asinh": _np.arcsinh,
        "atan": _np.arctan, "atanh": _np.arctanh, "ceil": _np.ceil, "cos": _np.cos,
        "cosh": _np.cosh, "degrees": _np.degrees, "exp": _np.exp, "expm1": _np.expm1,
        "floor": _np.floor, "log": _np.log, "log10": _np.log10, "log2": _np.log2,
        "radians": _np.radians, "sin": _np.sin, "sinh": _np.sinh, "sqrt": _np.sqrt,
        "tan": _np.tan, "tanh": _np.tanh}.items():
    globals()[_name] = _math_function(_name, _fn)
arccos, arccosh, arcsin, arcsinh = acos, acosh, asin, asinh        # noqa: F821
arctan, arctanh = atan, atanh                                       # noqa: F821


def arctan2(ya, xa):
    y = ya if type(ya) in (int, _t.pyfloat) else _t.host(ya)
    x = xa if type(xa) in (int, _t.pyfloat) else _t.host(xa)
    host = _np.arctan2(_np.asarray(y, _t.FLOAT_T), _np.asarray(x, _t.FLOAT_T))
    if host.ndim == 0:
        return _t.pyfloat(host)
    return _t.out(host, _nd.device(), kind="math")


def around(x, *, decimals=0):
    a = _t.host(x)
    return _t.out(_np.around(a.astype(_t.FLOAT_T), decimals), _nd.device(), kind="math")


def vectorize(f, otypes=None):
    """A callable applying ``f`` to every element; float result unless ``otypes`` says."""
    dtype = _nd.FLOAT if otypes is None else otypes

    def vectorized(x):
        values = [f(v) for v in (_t.host(x).ravel().tolist() if type(x) is _t.ndarray else x)]
        shape = x.shape if type(x) is _t.ndarray else (len(values),)
        return array(values, dtype=dtype).reshape(shape)
    return vectorized
