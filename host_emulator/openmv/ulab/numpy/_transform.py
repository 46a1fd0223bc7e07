"""``code/numpy/transform.c``: dot (always float) and size; compress and delete are not
emulated (``ulab.numpy`` names them)."""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def dot(m1, m2):
    """Matrix product in float; 1-D . 1-D is a float (transform.c / linalg.c)."""
    a, b = _t.host(m1), _t.host(m2)
    if a.shape[-1] != b.shape[0]:
        raise ValueError("matrix dimensions do not match")
    host = _np.dot(a.astype(_t.FLOAT_T), b.astype(_t.FLOAT_T))
    dev = _nd.device()
    work = a.size * (b.shape[-1] if b.ndim == 2 else 1)
    if _np.ndim(host) == 0:
        _nd.charge(dev, work, kind="dot")
        return _t.pyfloat(host)
    return _t.out(_np.asarray(host), dev, work, "dot")


def size(x, axis=None):
    a = _t.host(x)
    return a.size if axis is None else a.shape[_t.axis_of(axis, a.ndim)]
