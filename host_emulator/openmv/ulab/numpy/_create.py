"""``code/numpy/create.c``: array/asarray/zeros/ones/full/empty/eye/diag/arange/linspace/
logspace/concatenate/frombuffer, and ``take`` (ulab 6.5 on). The default dtype is float;
``arange`` of ints is int16; ``frombuffer`` is a view on the buffer (no copy).
"""

import builtins as _builtins

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab.numpy import _tools as _t


def _flat_values(obj):
    if isinstance(obj, (list, tuple, range)):
        for item in obj:
            yield from _flat_values(item)
    else:
        yield obj


def array(values, *, dtype=_nd.FLOAT):
    """New array from an iterable (nested lists for 2-D+) or an _t.ndarray (always a copy)."""
    dev = _nd.device()
    dt = _t.dtype_of(dtype)
    if type(values) is _t.ndarray:
        host = _nd.cast(values._a, dtype)
    elif isinstance(values, (list, tuple, range)):
        if dtype in _nd.INTS:
            flat = list(_flat_values(values))
            if _builtins.any(type(v) is _t.pyfloat for v in flat):
                raise TypeError("can't convert float to int")
            host = _np.array(values, dtype=_np.int64).astype(dt)
        else:
            try:
                host = _np.array(values, dtype=dt)
            except ValueError:
                raise ValueError("iterables are not of the same length") from None
    elif hasattr(values, "__iter__"):
        return array(list(values), dtype=dtype)
    else:
        raise TypeError("input data must be an iterable")
    _nd.check_dims(host.ndim, dev)
    return _t.out(host, dev, kind="copy" if type(values) is _t.ndarray else "from_list")


def asarray(values, *, dtype=None):
    """The same object when it already is an _t.ndarray of ``dtype`` (or a scalar); otherwise
    ``array``."""
    if type(values) in (int, _t.pyfloat, _t.pybool):
        return values
    if type(values) is _t.ndarray and (dtype is None or values.dtype == dtype):
        return values
    if dtype is None:
        dtype = values.dtype if type(values) is _t.ndarray else _nd.FLOAT
    return array(values, dtype=dtype)


def _shape(shape, dev):
    if type(shape) is int:
        return (shape,)
    if type(shape) in (tuple, list) and _builtins.all(type(n) is int for n in shape):
        if len(shape) > dev.profile.ulab_max_dims:
            raise TypeError("too many dimensions")
        return tuple(shape)
    raise TypeError("input argument must be an integer, a tuple, or a list")


def full(shape, fill_value, *, dtype=_nd.FLOAT):
    dev = _nd.device()
    shape = _shape(shape, dev)
    dt = _t.dtype_of(dtype)
    value = _nd.element(dtype, fill_value) if dtype != _nd.FLOAT else _t.pyfloat(fill_value)
    return _t.out(_np.full(shape, value, dtype=dt), dev, kind="create")


def zeros(shape, *, dtype=_nd.FLOAT):
    return full(shape, 0, dtype=dtype)


def ones(shape, *, dtype=_nd.FLOAT):
    return full(shape, 1, dtype=dtype)


def empty(shape, *, dtype=_nd.FLOAT):
    """ulab's empty is an alias of zeros (create.c)."""
    return full(shape, 0, dtype=dtype)


def eye(N, *, M=None, k=0, dtype=_nd.FLOAT):
    dev = _nd.device()
    return _t.out(_np.eye(N, M, k, dtype=_t.dtype_of(dtype)), dev, kind="create")


def diag(a, *, k=0):
    dev = _nd.device()
    return _t.out(_np.diag(_t.host(a), k).copy(), dev, kind="create")


def arange(*args, dtype=None):
    """arange(stop) / arange(start, stop[, step]); int16 when every argument is an int of
    magnitude at most 32768, float otherwise (create.c)."""
    if not 1 <= len(args) <= 3:
        raise TypeError("wrong number of arguments")
    if dtype is None:
        small = _builtins.all(type(v) is int and -32768 <= v <= 32768 for v in args)
        dtype = _nd.INT16 if small else _nd.FLOAT
    dev = _nd.device()
    host = _np.arange(*args, dtype=_np.float64).astype(_t.dtype_of(dtype))
    return _t.out(host, dev, kind="create")


def linspace(start, stop, num=50, *, endpoint=True, retstep=False, dtype=_nd.FLOAT):
    if num < 2:
        raise ValueError("number of points must be at least 2")
    dev = _nd.device()
    host, step = _np.linspace(start, stop, num, endpoint=endpoint, retstep=True)
    res = _t.out(host.astype(_t.dtype_of(dtype)), dev, kind="create")
    return (res, _t.pyfloat(_np.float32(step))) if retstep else res


def logspace(start, stop, num=50, *, base=10.0, endpoint=True, dtype=_nd.FLOAT):
    if num < 2:
        raise ValueError("number of points must be at least 2")
    dev = _nd.device()
    host = _np.logspace(start, stop, num, endpoint=endpoint, base=base)
    return _t.out(host.astype(_t.dtype_of(dtype)), dev, kind="create")


def frombuffer(buffer, *, dtype=_nd.FLOAT, count=-1, offset=0):
    """A view on ``buffer`` (bytearray, array.array, memoryview): writes show both ways."""
    dt = _t.dtype_of(dtype)
    try:
        raw = memoryview(buffer).cast("B")
    except TypeError:
        raise TypeError("object with buffer protocol required") from None
    length = raw.nbytes
    if offset < 0 or offset > length:
        raise ValueError("offset must be non-negative and no greater than buffer length")
    n = (length - offset) // dt.itemsize
    if n * dt.itemsize != length - offset:
        raise ValueError("buffer size must be a multiple of element size")
    if count > 0:
        if count > n:
            raise ValueError("buffer is smaller than requested size")
        n = count
    dev = _nd.device()
    host = _np.frombuffer(raw, dtype=dt, count=n, offset=offset)
    res = _nd.view(host, buffer, dev)
    _nd.charge(dev, 0, kind="frombuffer")
    return res


def concatenate(arrays, *, axis=0):
    """Join a tuple of ndarrays of one dtype and rank along an existing axis (create.c)."""
    if type(arrays) is not tuple or not _builtins.all(type(a) is _t.ndarray for a in arrays):
        raise TypeError("first argument must be a tuple of ndarrays")
    hosts = [a._a for a in arrays]
    first = hosts[0]
    if not -first.ndim <= axis < first.ndim:
        raise ValueError("wrong axis specified")
    if _builtins.any(h.dtype != first.dtype or h.ndim != first.ndim for h in hosts):
        raise ValueError("input arrays are not compatible")
    try:
        host = _np.concatenate(hosts, axis=axis)
    except ValueError:
        raise ValueError("input arrays are not compatible") from None
    return _t.out(host, _nd.device(), kind="concatenate")


def take(a, indices, axis=None):
    """ulab 6.5 on (``ulab.numpy`` names it by version)."""
    host = _t.host(a)
    idx = _t.host(indices).astype(_np.int64)
    return _t.out(_np.take(host, idx, axis=axis), _nd.device())
