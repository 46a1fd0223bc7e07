"""``code/numpy/bitwise.c`` (ulab 6.5 on): bitwise_and/or/xor, left_shift, right_shift on
integer arrays, in the operator upcasting; a float operand is a ValueError."""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def _bitwise(fn):
    """A bitwise function of two integer arrays (``fn``: the numpy one)."""
    def function(x1, x2):
        a, b = _t.host(x1), _t.host(x2)
        if a.dtype == _t.FLOAT_T or b.dtype == _t.FLOAT_T:
            raise ValueError("results cannot be cast to specified type")
        code = _nd.UPCAST[_nd.CODE[a.dtype], _nd.CODE[b.dtype]]
        return _t.out(fn(a.astype(_nd.HOST[code]), b.astype(_nd.HOST[code])), _nd.device())
    return function


for _name in ("bitwise_and", "bitwise_or", "bitwise_xor", "left_shift", "right_shift"):
    globals()[_name] = _bitwise(getattr(_np, _name))
