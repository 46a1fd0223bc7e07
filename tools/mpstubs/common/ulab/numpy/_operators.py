"""The stand-in ndarray's operators (``code/ndarray_operators.c``): ulab's upcasting table,
same-dtype integer arithmetic wraps, ``/`` gives float, ``+= -= *= /=`` write in place.

The methods are made from one table and set on ``ndarray`` when this module is imported
(``ulab.numpy`` does). Numbers are computed in the unix port's double precision and stored in
the result's dtype.
"""
import gc as _gc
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


def _inplace_strides(self, other):
    """The right operand's element strides over ``self``'s shape, or a ValueError: ulab's
    ``ndarray_can_broadcast_inplace`` (``code/ndarray.c``): the shapes aligned at the right,
    each of the right operand's dimensions equal to the left one's or 1 (stride 0)."""
    ls, rs = self.shape, other.shape
    if len(rs) > len(ls):
        raise ValueError("operands could not be broadcast together")
    pad = len(ls) - len(rs)
    st = [0] * len(ls)
    for d in range(len(rs)):
        if rs[d] == ls[pad + d]:
            st[pad + d] = other.strides_e[d]
        elif rs[d] != 1:
            raise ValueError("operands could not be broadcast together")
    return st


def _rhs_offsets(self, other):
    """Storage index of the right operand's element for each of ``self``'s, in C order."""
    if other.shape == self.shape:
        return other._offsets()
    st = _inplace_strides(self, other)
    return ndarray(other._d, other._o, self.shape, tuple(st), other.dtype)._offsets()


def inplace(self, other, op):
    """``a += b``, ``a -= b``, ``a *= b``, ``a /= b``: written into ``a``'s own storage in its
    dtype, through its strides (a view writes into its base), ``b`` broadcast to ``a``'s
    shape; nothing allocated for the result (ulab's ``ndarray_inplace_ams`` and
    ``ndarray_inplace_divide``, ``code/ndarray_operators.c``, dispatched from
    ``ndarray_binary_op``, ``code/ndarray.c``, at 5.1.1, 6.7.3 and 6.12). ``a`` integer and
    ``b`` float: TypeError "cannot cast output with casting rule"; ``/=`` into an integer
    array: TypeError "results cannot be cast to specified type".

    The unix port dispatches only ``__iadd__``/``__isub__`` to a Python class
    (``MICROPY_PY_ALL_INPLACE_SPECIAL_METHODS`` is off in its standard build): for ``*=``
    and ``/=`` the budget's heap runs stage board code with ``x *= y`` written as
    ``x = _paw_imul(x, y)`` (``tools/budget_inplace.py``), which comes here for an ndarray."""
    if op is _div:
        if self.dtype != float:
            raise TypeError("results cannot be cast to specified type")
    elif self.dtype != float and (isinstance(other, _pyfloat) or
                                  isinstance(other, ndarray) and other.dtype == float):
        raise TypeError("cannot cast output with casting rule")
    d = self._d
    if isinstance(other, ndarray):
        src = other._d
        if op is _sub and src is d and other._o == self._o and \
                other.strides_e == self.strides_e and other.shape == self.shape:
            for k in self._offsets():       # a -= a (values finite): zeros, no float boxed
                d[k] = 0
            return self
        if self.shape == other.shape and self._dense() and other._dense():
            _dense_loop(d, self._o, src, other._o, self.size, op)
            _collect(self)
            return self
        for k, j in zip(self._offsets(), _rhs_offsets(self, other)):
            d[k] = op(d[k], src[j])
    elif self._dense():
        _scalar_loop(d, self._o, other, self.size, op)
    else:
        for k in self._offsets():
            d[k] = op(d[k], other)
    _collect(self)
    return self


#: An in-place operation on this many float elements or more collects its garbage at once
#: (docs/budget.md, "Boxed floats"): ulab's C loop makes none, so the heap after it is the
#: heap before it; here it would leave ~96 B of boxed floats per element for the allocator
#: to fill the lowest holes with until the next collection.
COLLECT_AT = 256


def _collect(a):
    if a.dtype == float and a.size >= COLLECT_AT:
        _gc.collect()


def _dense_loop(d, o, src, j, n, op):
    """Dense storage, element by element, the operator inline: no tuple per element (the
    garbage left is the boxed floats of the unix port, docs/budget.md)."""
    if op is _add:
        for k in range(o, o + n):
            d[k] += src[j]
            j += 1
    elif op is _sub:
        for k in range(o, o + n):
            d[k] -= src[j]
            j += 1
    elif op is _mul:
        for k in range(o, o + n):
            d[k] *= src[j]
            j += 1
    else:
        for k in range(o, o + n):
            d[k] = op(d[k], src[j])
            j += 1


def _scalar_loop(d, o, v, n, op):
    if op is _add:
        for k in range(o, o + n):
            d[k] += v
    elif op is _sub:
        for k in range(o, o + n):
            d[k] -= v
    elif op is _mul:
        for k in range(o, o + n):
            d[k] *= v
    else:
        for k in range(o, o + n):
            d[k] = op(d[k], v)


def imul(a, b):
    """``a *= b`` as the budget's heap runs stage it (``_paw_imul``): in place for an
    ndarray, ``a * b`` for anything else (ints, floats, as Python does)."""
    return inplace(a, b, _mul) if isinstance(a, ndarray) else a * b


def idiv(a, b):
    """``a /= b`` as staged (``_paw_idiv``): in place for an ndarray, else ``a / b``."""
    return inplace(a, b, _div) if isinstance(a, ndarray) else a / b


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
setattr(ndarray, "__imul__", _inplace_method(_mul))      # used where the port dispatches them
setattr(ndarray, "__itruediv__", _inplace_method(_div))
try:                    # the staged board code's ``*=`` / ``/=`` (tools/budget_inplace.py)
    import builtins
    builtins._paw_imul = imul
    builtins._paw_idiv = idiv
    del builtins
except (ImportError, AttributeError):
    pass
setattr(ndarray, "__neg__", _neg)
setattr(ndarray, "__abs__", _abs)
