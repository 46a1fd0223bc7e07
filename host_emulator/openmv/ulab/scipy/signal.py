"""``ulab.scipy.signal`` (``code/scipy/signal/signal.c``): ``sosfilt(sos, x[, zi])``, a cascade
of second-order sections, each row ``b0 b1 b2 a0 a1 a2`` (a0 is taken as 1). Returns ``y``, or
``(y, zf)`` when ``zi`` (shape (n_sections, 2)) is given. Computed in float64 here; the board
works in float32, so results agree to float32 rounding.
"""
import importlib  # scipy is imported on first use: it costs seconds at start-up

import numpy as _np

from host_emulator import runtime as _runtime
from host_emulator.openmv.ulab import _ndarray as _nd


def _host(x):
    if type(x) is _nd.ndarray:
        return x._a.astype(_np.float64)
    if isinstance(x, (list, tuple)):
        return _np.asarray(x, dtype=_np.float64)
    raise TypeError("sosfilt requires iterable arguments")


def sosfilt(sos, x, *, zi=None):
    coeffs = _host(sos)
    if coeffs.ndim != 2 or coeffs.shape[1] != 6:
        raise ValueError("sos array must be of shape (n_section, 6)")
    signal = _host(x)
    if signal.ndim != 1:
        raise ValueError("input must be a 1D array")
    coeffs = coeffs.copy()
    coeffs[:, 3] = 1.0
    dev = _nd.device()
    if zi is None:
        y = importlib.import_module('scipy.signal').sosfilt(coeffs, signal)
        res = _nd.new(y.astype(_np.float32), dev)
    else:
        state = _host(zi)
        if state.shape != (coeffs.shape[0], 2):
            raise ValueError("zi must be an ndarray of shape (n_section, 2)")
        y, zf = importlib.import_module('scipy.signal').sosfilt(coeffs, signal, zi=state)
        res = (_nd.new(y.astype(_np.float32), dev), _nd.new(zf.astype(_np.float32), dev))
    _nd.charge(dev, 5 * signal.size * coeffs.shape[0])
    return res


# host-only work, run untraced under the line tracer (runtime.host_work)
_runtime.host_work_table(globals())
