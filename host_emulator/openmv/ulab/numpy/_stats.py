"""``code/numpy/stats.c``: trace."""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def trace(m):
    a = _t.host(m)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError("input must be square matrix")
    _nd.charge(_nd.device(), a.shape[0], kind="reduce")
    value = _np.trace(a)
    return value.item() if a.dtype != _t.FLOAT_T else _t.pyfloat(_np.float32(value))
