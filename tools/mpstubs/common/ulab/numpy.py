"""Pure-MicroPython subset of ulab's ``numpy`` for heap measurements on the unix port.

An ndarray keeps its elements in one typed buffer (``array.array``, or a ``uctypes`` view for
``frombuffer``, which shares memory like ulab's), so an array of n float32 costs 4n bytes of
heap as on the board, plus a Python object that is larger than ulab's C header. Semantics
follow ulab 6.x as documented in ``openmv_api.md`` section 6: dtype codes are ints, same-dtype
integer arithmetic wraps, slices are views, ``fft.fft`` returns ``(re, im)``, reductions
without ``axis`` return Python numbers, only ``axis=None`` or one int axis, ``+=``/``-=``
write in place. A new array is one allocation of its elements, as ulab's.
Numbers are computed in the unix port's double precision and stored as float32.
"""
from array import array as _typed
import math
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
pi = math.pi
e = math.e
inf = math.inf
nan = math.nan
_pyfloat = type(1.0)
_bmax, _bmin, _bsum = max, min, sum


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

    # -- arithmetic ---------------------------------------------------------
    def _binary(self, other, op, reverse=False):
        if isinstance(other, ndarray):
            dtype = _result(self.dtype, other.dtype)
            a, b = (other, self) if reverse else (self, other)
            return _broadcast(a, b, op, dtype)
        dtype = float if isinstance(other, _pyfloat) or self.dtype == float \
            or op is _div else self.dtype
        out = _buffer(dtype, self.size)
        d = self._d
        i = 0
        if reverse:
            for k in self._offsets():
                out[i] = op(other, d[k])
                i += 1
        else:
            for k in self._offsets():
                out[i] = op(d[k], other)
                i += 1
        return ndarray(out, 0, self.shape, _contig(self.shape), dtype)

    def __add__(self, o):
        return self._binary(o, _add)

    def __radd__(self, o):
        return self._binary(o, _add, True)

    def __sub__(self, o):
        return self._binary(o, _sub)

    def __rsub__(self, o):
        return self._binary(o, _sub, True)

    def __mul__(self, o):
        return self._binary(o, _mul)

    def __rmul__(self, o):
        return self._binary(o, _mul, True)

    def __truediv__(self, o):
        return self._binary(o, _div)

    def __rtruediv__(self, o):
        return self._binary(o, _div, True)

    def __pow__(self, o):
        return self._binary(o, _pow)

    def _inplace(self, other, op):
        """``a += b``, ``a -= b``: written into ``a`` in its dtype, nothing allocated (as ulab).
        The unix port dispatches only ``__iadd__``/``__isub__`` to Python classes
        (``MICROPY_PY_ALL_INPLACE_SPECIAL_METHODS`` is off), so ``*=`` and ``/=`` fall back to
        a new array here: more heap than ulab, never less."""
        if self.dtype != float and (isinstance(other, _pyfloat) or
                                    isinstance(other, ndarray) and other.dtype == float):
            raise TypeError("cannot cast output with casting rule")
        d = self._d
        if isinstance(other, ndarray):
            if other.shape != self.shape:
                raise ValueError("operands could not be broadcast together")
            src = other._d
            for k, j in zip(self._offsets(), other._offsets()):
                d[k] = op(d[k], src[j])
        else:
            for k in self._offsets():
                d[k] = op(d[k], other)
        return self

    def __iadd__(self, o):
        return self._inplace(o, _add)

    def __isub__(self, o):
        return self._inplace(o, _sub)

    def __neg__(self):
        return self._binary(-1, _mul)

    def __abs__(self):
        return _map(self, abs, self.dtype)

    def __lt__(self, o):
        return self._binary(o, _lt)

    def __gt__(self, o):
        return self._binary(o, _gt)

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


def _add(x, y):
    return x + y


def _sub(x, y):
    return x - y


def _mul(x, y):
    return x * y


def _div(x, y):
    return x / y


def _pow(x, y):
    return x ** y


def _lt(x, y):
    return x < y


def _gt(x, y):
    return x > y


def _result(a, b):
    """ulab's upcasting table (ulab-ndarray.rst, "Upcasting")."""
    if a == b:
        return a
    if float in (a, b) or {a, b} == {uint16, int16}:
        return float
    if {a, b} == {uint8, int8}:
        return int16
    if uint16 in (a, b):
        return uint16
    return int16


def _broadcast(a, b, op, dtype):
    if a.shape == b.shape:
        shape = a.shape
        pairs = zip(a._offsets(), b._offsets())
    elif len(b.shape) == 1 and a.shape[-1] == b.shape[0] or \
            len(a.shape) == 1 and b.shape[-1] == a.shape[0]:
        big, small = (a, b) if len(a.shape) > len(b.shape) else (b, a)
        shape = big.shape
        n = small.shape[0]
        so = list(small._offsets())
        inner = (so[i % n] for i in range(big.size))
        pairs = zip(big._offsets(), inner) if big is a else zip(inner, big._offsets())
    else:
        raise ValueError("operands could not be broadcast together")
    out = _buffer(dtype, a.size if a.shape == shape else b.size)
    da, db = a._d, b._d
    i = 0
    for ka, kb in pairs:
        out[i] = op(da[ka], db[kb])
        i += 1
    return ndarray(out, 0, shape, _contig(shape), dtype)


def _map(a, fn, dtype=float):
    out = _buffer(dtype, a.size)
    d = a._d
    i = 0
    for k in a._offsets():
        out[i] = fn(d[k])
        i += 1
    return ndarray(out, 0, a.shape, _contig(a.shape), dtype)


def _as(x):
    return x if isinstance(x, ndarray) else array(x)


# -- constructors -------------------------------------------------------------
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
    n = (len(buf) - offset) // size if count < 0 else count
    if count < 0 and (len(buf) - offset) % size:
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


# -- maths --------------------------------------------------------------------
def _elementwise(fn):
    def f(x):
        if isinstance(x, ndarray):
            return _map(x, fn)
        return fn(x)
    return f


exp = _elementwise(math.exp)
log = _elementwise(math.log)
log10 = _elementwise(math.log10)
log2 = _elementwise(math.log2)
sqrt = _elementwise(math.sqrt)
sin = _elementwise(math.sin)
cos = _elementwise(math.cos)
tan = _elementwise(math.tan)
floor = _elementwise(math.floor)
ceil = _elementwise(math.ceil)


def maximum(a, b):
    return _as(a)._binary(b, _bmax) if isinstance(a, ndarray) else _as(b)._binary(a, _bmax)


def minimum(a, b):
    return _as(a)._binary(b, _bmin) if isinstance(a, ndarray) else _as(b)._binary(a, _bmin)


def clip(a, lo, hi):
    return minimum(maximum(a, lo), hi)


def dot(a, b):
    if len(a.shape) == 1 and len(b.shape) == 1:
        if a.shape[0] != b.shape[0]:
            raise ValueError("dimensions do not match")
        da, db = a._d, b._d
        acc = 0.0
        for ka, kb in zip(a._offsets(), b._offsets()):
            acc += da[ka] * db[kb]
        return acc
    rows = a.shape[0] if len(a.shape) == 2 else 1
    inner = a.shape[-1]
    cols = b.shape[1] if len(b.shape) == 2 else 1
    if b.shape[0] != inner:
        raise ValueError("dimensions do not match")
    shape = (rows, cols) if len(b.shape) == 2 else (rows,)
    out = zeros(shape)
    da, db = a._d, b._d
    sa0, sa1 = (a.strides_e if len(a.shape) == 2 else (0, a.strides_e[0]))
    sb0 = b.strides_e[0]
    sb1 = b.strides_e[1] if len(b.shape) == 2 else 0
    o = out._d
    for r in range(rows):
        for c in range(cols):
            acc = 0.0
            ka = a._o + r * sa0
            kb = b._o + c * sb1
            for _ in range(inner):
                acc += da[ka] * db[kb]
                ka += sa1
                kb += sb0
            o[r * cols + c] = acc
    return out


def _reduce(a, axis, fn, dtype=float):
    a = _as(a)
    if axis is None:
        return fn(a, a.size)
    if axis < 0:
        axis += len(a.shape)
    shape = tuple(s for d, s in enumerate(a.shape) if d != axis)
    out = zeros(shape or (1,), dtype)
    n = a.shape[axis]
    others = [d for d in range(len(a.shape)) if d != axis]
    for i in range(out.size):
        off = a._o
        rest = i
        for d in reversed(others):
            off += (rest % a.shape[d]) * a.strides_e[d]
            rest //= a.shape[d]
        out._d[i] = fn(ndarray(a._d, off, (n,), (a.strides_e[axis],), a.dtype), n)
    return out


def _sum(a, n):
    d = a._d
    acc = 0.0
    for k in a._offsets():
        acc += d[k]
    return acc


def _max(a, n):
    d = a._d
    return _bmax(d[k] for k in a._offsets())


def _min(a, n):
    d = a._d
    return _bmin(d[k] for k in a._offsets())


def _argmax(a, n):
    d = a._d
    best, at, i = None, 0, 0
    for k in a._offsets():
        if best is None or d[k] > best:
            best, at = d[k], i
        i += 1
    return at


def _argmin(a, n):
    d = a._d
    best, at, i = None, 0, 0
    for k in a._offsets():
        if best is None or d[k] < best:
            best, at = d[k], i
        i += 1
    return at


def _std(a, n):
    m = _sum(a, n) / n
    d = a._d
    acc = 0.0
    for k in a._offsets():
        acc += (d[k] - m) ** 2
    return math.sqrt(acc / n)


def sum(a, axis=None):
    return _reduce(a, axis, _sum)


def mean(a, axis=None):
    return _reduce(a, axis, lambda x, n: _sum(x, n) / n)


def std(a, axis=None):
    return _reduce(a, axis, _std)


def max(a, axis=None):  # noqa: A001 - ulab's name
    return _reduce(a, axis, _max)


def min(a, axis=None):  # noqa: A001
    return _reduce(a, axis, _min)


def _median(a, n):
    d = a._d
    v = sorted(d[k] for k in a._offsets())
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2


def median(a, axis=None):
    return _reduce(a, axis, _median)


def argmax(a, axis=None):
    return _reduce(a, axis, _argmax, int16)


def argmin(a, axis=None):
    return _reduce(a, axis, _argmin, int16)


# -- fft --------------------------------------------------------------------------
def _fft(re, im=None):
    """Iterative radix-2 FFT; ulab returns the tuple (real, imaginary), both new float arrays."""
    n = re.shape[0]
    if len(re.shape) != 1 or n & (n - 1) or n == 0:
        raise ValueError("input array length must be power of 2")
    xr = array(re, float)
    xi = zeros((n,)) if im is None else array(im, float)
    r, i = xr._d, xi._d
    j = 0
    for k in range(1, n):
        bit = n >> 1
        while j & bit:
            j ^= bit
            bit >>= 1
        j |= bit
        if k < j:
            r[k], r[j] = r[j], r[k]
            i[k], i[j] = i[j], i[k]
    size = 2
    while size <= n:
        half = size >> 1
        ang = -2.0 * math.pi / size
        for m in range(half):
            wr = math.cos(ang * m)
            wi = math.sin(ang * m)
            for s in range(m, n, size):
                t = s + half
                tr = wr * r[t] - wi * i[t]
                ti = wr * i[t] + wi * r[t]
                r[t] = r[s] - tr
                i[t] = i[s] - ti
                r[s] += tr
                i[s] += ti
        size <<= 1
    return xr, xi


class fft:
    fft = staticmethod(_fft)
