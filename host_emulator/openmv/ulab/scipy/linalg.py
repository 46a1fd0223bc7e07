"""``ulab.scipy.linalg`` (``code/scipy/linalg/linalg.c``): ``solve_triangular(A, b, lower=False)``
and ``cho_solve(L, b)`` (``L`` lower-triangular from ``numpy.linalg.cholesky``). Float out."""
import importlib  # scipy is imported on first use: it costs seconds at start-up


import numpy as _np

from host_emulator import runtime as _runtime
from host_emulator.openmv.ulab import _ndarray as _nd


def _matrix(a):
    if type(a) is not _nd.ndarray or a._a.ndim != 2 or a._a.shape[0] != a._a.shape[1]:
        raise ValueError("input matrix must be a square ndarray")
    return a._a.astype(_np.float64)


def _out(host, n):
    dev = _nd.device()
    res = _nd.new(host.astype(_np.float32), dev)
    _nd.charge(dev, n * n)
    return res


def solve_triangular(A, b, lower=False):
    a = _matrix(A)
    if _np.any(_np.abs(_np.diag(a)) < 1.2e-7):
        raise ValueError("input matrix is singular")
    rhs = b._a.astype(_np.float64)
    if rhs.shape[0] != a.shape[0]:
        raise ValueError("shapes do not match")
    solve = importlib.import_module('scipy.linalg').solve_triangular
    return _out(solve(a, rhs, lower=lower), a.shape[0])


def cho_solve(L, b):
    a = _matrix(L)
    rhs = b._a.astype(_np.float64)
    if rhs.shape[0] != a.shape[0]:
        raise ValueError("shapes do not match")
    return _out(importlib.import_module('scipy.linalg').cho_solve((a, True), rhs), a.shape[0])


# host-only work, run untraced under the line tracer (runtime.host_work)
_runtime.host_work_table(globals())
