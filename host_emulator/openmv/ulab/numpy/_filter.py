"""``code/numpy/filter.c``: convolve (full discrete convolution, float)."""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def convolve(a, v):
    """Full discrete convolution, float result (filter.c)."""
    x, k = _t.host(a), _t.host(v)
    if x.ndim != 1 or k.ndim != 1 or not x.size or not k.size:
        raise ValueError("convolve arguments must be linear arrays")
    host = _np.convolve(x.astype(_np.float64), k.astype(_np.float64)).astype(_t.FLOAT_T)
    return _t.out(host, _nd.device(), x.size * k.size, "dot")
