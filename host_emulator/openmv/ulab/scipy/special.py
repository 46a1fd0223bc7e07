"""``ulab.scipy.special`` (``code/scipy/special/special.c``): erf, erfc, gamma, gammaln,
elementwise, float out (a float for a scalar argument)."""

import math as _math

import numpy as _np

from host_emulator import runtime as _runtime
from host_emulator.openmv.ulab import _ndarray as _nd


def _elementwise(fn):
    def function(x):
        if type(x) in (int, float):
            return float(_np.float32(fn(x)))
        values = x._a.ravel().tolist() if type(x) is _nd.ndarray else list(x)
        host = _np.array([fn(v) for v in values], dtype=_np.float32)
        if type(x) is _nd.ndarray:
            host = host.reshape(x._a.shape)
        dev = _nd.device()
        res = _nd.new(host, dev)
        _nd.charge(dev, host.size)
        return res
    function.__name__ = fn.__name__
    return function


erf = _elementwise(_math.erf)
erfc = _elementwise(_math.erfc)
gamma = _elementwise(_math.gamma)
gammaln = _elementwise(_math.lgamma)


# host-only work, run untraced under the line tracer (runtime.host_work)
_runtime.host_work_table(globals())
