"""The stand-in ulab ``ndarray`` (``code/ndarray.c``): storage, layout, indexing, methods.

An ndarray keeps its elements in one typed buffer (``array.array``, or a ``uctypes`` view for
``frombuffer``, which shares memory like ulab's), so an array of n float32 costs 4n bytes of
heap as on the board, plus a Python object that is larger than ulab's C header. dtype codes are
ints (``code/ndarray.h``); slices are views. A new array is one allocation of its elements, as
ulab's. Its operators are ``_operators``'.
"""
from array import array as _typed
import uctypes
import _profile

uint8 = 66
int8 = 98
uint16 = 72
int16 = 104
float = 102
bool = 63
_CODE = {uint8: "B", int8: "b", uint16: "H", int16: "h", float: "f", bool: "B"}
_SIZE = {uint8: 1, int8: 1, uint16: 2, int16: 2, float: 4, bool: 1}
_UCT = {uint8: uctypes.UINT8, int8: uctypes.INT8, uint16: uctypes.UINT16,
        int16: uctypes.INT16, float: uctypes.FLOAT32, bool: uctypes.UINT8}
_bmax, _bmin = max, min


#: Zero arrays to slice new storage from: ``array(code, bytearray(k))`` would hold a second,
#: temporary k-byte copy, where ulab's ``m_new0`` makes one buffer. Made once, at import, so
#: they count with the stand-ins.
_ZERO_BYTES = 2048
_ZERO_SOURCE = bytearray(_ZERO_BYTES)           # kept: no hole is left behind
_ZEROS = {}
for _c in ("B", "b", "H", "h", "f"):
    _ZEROS[_c] = _typed(_c)
    _ZEROS[_c].extend(_ZERO_SOURCE)             # the bytes, reinterpreted: no temporary
del _c


def _buffer(dtype, n):
    """Zeroed typed storage of n elements, one heap allocation of n items (as ulab)."""
    code = _CODE[dtype]
    if _SIZE[dtype] * n <= _ZERO_BYTES:
        return _ZEROS[code][:n]
    return _typed(code, bytearray(_SIZE[dtype] * n))


def _contig(shape):
    strides = [1] * len(shape)
    for k in range(len(shape) - 2, -1, -1):
        strides[k] = strides[k + 1] * shape[k + 1]
    return tuple(strides)


def _check_dims(shape):
    if len(shape) > _profile.ULAB_MAX_DIMS:
        raise ValueError("maximum number of dimensions is %d" % _profile.ULAB_MAX_DIMS)


class ndarray:
    def __init__(self, data, offset, shape, strides, dtype):
        _check_dims(shape)
        self._d = data
        self._o = offset
        self.shape = shape
        self.strides_e = strides
        self.dtype = dtype

    # -- layout -----------------------------------------------------------
    @property
    def size(self):
        n = 1
        for s in self.shape:
            n *= s
        return n

    @property
    def itemsize(self):
        return _SIZE[self.dtype]

    @property
    def ndim(self):
        return len(self.shape)

    @property
    def strides(self):
        return tuple(s * _SIZE[self.dtype] for s in self.strides_e)

    def _dense(self):
        return self.strides_e == _contig(self.shape)

    def _offsets(self):
        """Storage index of each element in C order."""
        shape, st = self.shape, self.strides_e
        if self._dense():
            for k in range(self._o, self._o + self.size):
                yield k
            return
        if len(shape) == 1:
            for i in range(shape[0]):
                yield self._o + i * st[0]
            return
        idx = [0] * len(shape)
        n = self.size
        for _ in range(n):
            k = self._o
            for d in range(len(shape)):
                k += idx[d] * st[d]
            yield k
            d = len(shape) - 1
            while d >= 0:
                idx[d] += 1
                if idx[d] < shape[d]:
                    break
                idx[d] = 0
                d -= 1

    def __len__(self):
        return self.shape[0]

    def __iter__(self):
        for i in range(self.shape[0]):
            yield self[i]

    # -- indexing ---------------------------------------------------------
    def _view(self, index):
        if not isinstance(index, tuple):
            index = (index,)
        if len(index) > len(self.shape):
            raise IndexError("too many indices")
        off = self._o
        shape = []
        strides = []
        for d in range(len(self.shape)):
            n, st = self.shape[d], self.strides_e[d]
            if d >= len(index):
                shape.append(n)
                strides.append(st)
                continue
            ix = index[d]
            if isinstance(ix, int):
                if ix < 0:
                    ix += n
                if not 0 <= ix < n:
                    raise IndexError("index is out of bounds")
                off += ix * st
            elif isinstance(ix, slice):
                start, stop, step = _indices(ix, n)
                count = _bmax(0, (stop - start + (step - (1 if step > 0 else -1))) // step)
                off += start * st
                shape.append(count)
                strides.append(st * step)
            else:
                raise IndexError("indices must be integers, slices, or Boolean lists")
        return off, tuple(shape), tuple(strides)

    def __getitem__(self, index):
        off, shape, strides = self._view(index)
        if not shape:
            return self._d[off]
        return ndarray(self._d, off, shape, strides, self.dtype)

    def __setitem__(self, index, value):
        off, shape, strides = self._view(index)
        if not shape:
            self._d[off] = value
            return
        dst = ndarray(self._d, off, shape, strides, self.dtype)
        d = self._d
        if isinstance(value, ndarray):
            src = value._d
            if value.size != dst.size:
                raise ValueError("could not broadcast input array")
            if value.dtype == float and self.dtype != float:    # C round(), as ulab converts
                for k, j in zip(dst._offsets(), value._offsets()):
                    v = src[j]
                    d[k] = int(v + 0.5) if v >= 0 else -int(0.5 - v)
                return
            for k, j in zip(dst._offsets(), value._offsets()):
                d[k] = src[j]
        else:
            for k in dst._offsets():
                d[k] = value

    # -- methods ulab has ---------------------------------------------------
    def reshape(self, shape):
        if isinstance(shape, int):
            shape = (shape,)
        shape = tuple(shape)
        if -1 in shape:
            known = 1
            for s in shape:
                if s != -1:
                    known *= s
            shape = tuple(self.size // known if s == -1 else s for s in shape)
        n = 1
        for s in shape:
            n *= s
        if n != self.size:
            raise ValueError("cannot reshape array (incompatible input/output shape)")
        src = self if self._dense() else self.copy()
        return ndarray(src._d, src._o, shape, _contig(shape), self.dtype)

    def flatten(self):
        return self.copy().reshape((self.size,))

    def copy(self):
        out = _buffer(self.dtype, self.size)
        d = self._d
        i = 0
        for k in self._offsets():
            out[i] = d[k]
            i += 1
        return ndarray(out, 0, self.shape, _contig(self.shape), self.dtype)

    def transpose(self):
        return ndarray(self._d, self._o, tuple(reversed(self.shape)),
                       tuple(reversed(self.strides_e)), self.dtype)

    @property
    def T(self):
        return self.transpose()

    def tolist(self):
        if len(self.shape) == 1:
            d = self._d
            return [d[k] for k in self._offsets()]
        return [self[i].tolist() for i in range(self.shape[0])]

    def tobytes(self):
        dense = self._dense() and isinstance(self._d, _typed)
        src = self if dense else self.copy()
        return bytes(memoryview(src._d)[src._o:src._o + src.size])


    def __repr__(self):
        return "array(%r, dtype=%s)" % (self.tolist(), _CODE[self.dtype])


def _indices(ix, n):
    step = 1 if ix.step is None else ix.step
    if step > 0:
        lo, hi, dstart, dstop = 0, n, 0, n
    else:
        lo, hi, dstart, dstop = -1, n - 1, n - 1, -1
    bounds = []
    for v, dv in ((ix.start, dstart), (ix.stop, dstop)):
        if v is None:
            bounds.append(dv)
        else:
            v = v + n if v < 0 else v
            bounds.append(_bmin(_bmax(v, lo), hi))
    return bounds[0], bounds[1], step


def _map(a, fn, dtype=float):
    """A new array of ``fn`` of each element of ``a``."""
    out = _buffer(dtype, a.size)
    d = a._d
    i = 0
    for k in a._offsets():
        out[i] = fn(d[k])
        i += 1
    return ndarray(out, 0, a.shape, _contig(a.shape), dtype)

