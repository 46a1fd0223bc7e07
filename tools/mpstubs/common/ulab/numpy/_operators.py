"""The stand-in ndarray's operators (``code/ndarray_operators.c``): ulab's upcasting table,
same-dtype integer arithmetic wraps, ``/`` gives float, ``+=``/``-=`` write in place.

The methods are made from one table and set on ``ndarray`` when this module is imported
(``ulab.numpy`` does). Numbers are computed in the unix port's double precision and stored in
the result's dtype.
"""
from ulab.numpy._ndarray import ndarray, _buffer, _contig, _map, float, int16, uint8, uint16, \
    int8

_pyfloat = type(1.0)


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


def binary(self, other, op, reverse=False):
    """``self op other`` (``other op self`` with ``reverse``) as a new array."""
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


def inplace(self, other, op):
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


def _binary_method(op, reverse):
    def method(self, other):
        return binary(self, other, op, reverse)
    return method


def _inplace_method(op):
    def method(self, other):
        return inplace(self, other, op)
    return method


def _neg(self):
    return binary(self, -1, _mul)


def _abs(self):
    return _map(self, abs, self.dtype)


for _name, _op, _reflected in (("add", _add, True), ("sub", _sub, True), ("mul", _mul, True),
                               ("truediv", _div, True), ("pow", _pow, False),
                               ("lt", _lt, False), ("gt", _gt, False)):
    setattr(ndarray, "__%s__" % _name, _binary_method(_op, False))
    if _reflected:
        setattr(ndarray, "__r%s__" % _name, _binary_method(_op, True))
setattr(ndarray, "__iadd__", _inplace_method(_add))
setattr(ndarray, "__isub__", _inplace_method(_sub))
setattr(ndarray, "__neg__", _neg)
setattr(ndarray, "__abs__", _abs)
