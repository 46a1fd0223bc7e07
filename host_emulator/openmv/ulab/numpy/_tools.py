"""What the ``ulab.numpy`` functions share (``code/ulab_tools.c``): dtype and argument checks,
the numpy view of an operand, and a new result array with its work charged."""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd

ndarray = _nd.ndarray
FLOAT_T = _nd.HOST[_nd.FLOAT]
pyfloat = type(1.0)
pybool = type(True)
#: A new array with its work charged: ``out(host, dev, work=None, kind="binary")``.
out = _nd.fresh


def dtype_of(dtype):
    """The numpy dtype of ulab dtype code ``dtype``."""
    if dtype == 99:
        raise NotImplementedError("complex ndarrays are not emulated")
    try:
        return _nd.HOST[dtype]
    except (KeyError, TypeError):
        raise TypeError("data type not understood") from None


def host(x):
    """numpy view of an ndarray, or a float32 numpy array from an iterable."""
    if type(x) is ndarray:
        return x._a
    if isinstance(x, (list, tuple, range)):
        return _np.array(x, dtype=FLOAT_T)
    raise TypeError("input must be tuple, list, range, or ndarray")


def axis_of(axis, ndim):
    """``axis`` checked as ulab does: None or one int within the array's dimensions."""
    if axis is None:
        return None
    if type(axis) is not int:
        raise TypeError("axis must be None, or an integer")
    if axis < -ndim or axis >= ndim:
        raise ValueError("axis is out of bounds")
    return axis


def scalar_or_array(result, dev, work=None, kind="binary"):
    """A 0-d result as a Python number, anything else as a new array; work charged."""
    if result.ndim == 0:
        _nd.charge(dev, result.size if work is None else work, kind=kind)
        return result.item()
    return out(result, dev, work, kind)


def not_emulated(name):
    """A function the board has and the emulator does not model: NotImplementedError."""
    def function(*args, **kwargs):
        raise NotImplementedError("ulab.numpy.%s exists on the board but is not emulated"
                                  % name)
    function.__name__ = name
    return function
