"""The stand-in's ``code/numpy/create.c``: zeros/empty/full/ones/array/asarray/frombuffer/
arange/linspace/concatenate. The default dtype is float; ``frombuffer`` shares the buffer."""
import math
import uctypes
from ulab.numpy._ndarray import (ndarray, _buffer, _contig, _map, _SIZE, _UCT, float, int16,
                                 uint8, bool)

_pyfloat = type(1.0)
_bmax, _bsum = max, sum


def _shape_of(shape):
    return (shape,) if isinstance(shape, int) else tuple(shape)


def zeros(shape, dtype=float):
    shape = _shape_of(shape)
    a = ndarray(None, 0, shape, _contig(shape), dtype)
    a._d = _buffer(dtype, a.size)
    return a


def empty(shape, dtype=float):
    return zeros(shape, dtype)


def full(shape, value, dtype=float):
    a = zeros(shape, dtype)
    d = a._d
    for k in range(a.size):
        d[k] = value
    return a


def ones(shape, dtype=float):
    return full(shape, 1, dtype)


def array(values, dtype=float):
    if isinstance(values, ndarray):
        return values.copy() if values.dtype == dtype else _map(values, _same, dtype)
    if values and isinstance(values[0], (list, tuple, ndarray)):
        rows = len(values)
        cols = len(values[0])
        a = zeros((rows, cols), dtype)
        for r in range(rows):
            if len(values[r]) != cols:
                raise ValueError("inconsistent array shape")
            for c in range(cols):
                a._d[r * cols + c] = values[r][c]
        return a
    a = zeros((len(values),), dtype)
    for i in range(len(values)):
        a._d[i] = values[i]
    return a


def _same(x):
    return x


asarray = array


def frombuffer(buf, dtype=float, count=-1, offset=0):
    size = _SIZE[dtype]
    nbytes = len(buf)
    if nbytes and not isinstance(buf, (bytes, bytearray)):   # array.array: len() is items
        nbytes *= len(bytes(memoryview(buf)[0:1]))
    n = (nbytes - offset) // size if count < 0 else count
    if count < 0 and (nbytes - offset) % size:
        raise ValueError("buffer size must be a multiple of element size")
    if dtype in (uint8, bool) and offset == 0 and isinstance(buf, (bytearray, memoryview)):
        data = buf
    else:
        layout = {"a": (uctypes.ARRAY | 0, _UCT[dtype] | _bmax(n, 1))}
        data = uctypes.struct(uctypes.addressof(buf) + offset, layout,
                              uctypes.LITTLE_ENDIAN).a
    return ndarray(data, 0, (n,), (1,), dtype)


def arange(start, stop=None, step=1, dtype=None):
    if stop is None:
        start, stop = 0, start
    n = _bmax(0, int(math.ceil((stop - start) / step)))
    if dtype is None:
        dtype = float if isinstance(start + step, _pyfloat) else int16
    a = zeros((n,), dtype)
    for i in range(n):
        a._d[i] = start + i * step
    return a


def linspace(start, stop, num=50, endpoint=True, dtype=float):
    a = zeros((num,), dtype)
    div = (num - 1) if endpoint else num
    step = (stop - start) / div if div else 0
    for i in range(num):
        a._d[i] = start + i * step
    return a


def concatenate(arrays, axis=0):
    total = _bsum(a.shape[0] for a in arrays)
    out = zeros((total,) + arrays[0].shape[1:], arrays[0].dtype)
    pos = 0
    for a in arrays:
        out[pos:pos + a.shape[0]] = a
        pos += a.shape[0]
    return out


def _as(x):
    return x if isinstance(x, ndarray) else array(x)

