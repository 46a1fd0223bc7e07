"""The emulated ulab ``ndarray``: a numpy array in ulab's dtypes, with ulab's rules only.

Facts (``v923z/micropython-ulab`` ``code/`` at the commits the releases pin: 57de23c1 in v4.4.2,
20f7259a in v4.6.20, d1614433 in v5.0.0); the dtypes and their conversions are in ``_dtypes``,
the operators in ``_operators``, the print form in ``_print``:

- slices (steps included) are views; 1-D Boolean masks work; integer lists do not
  (``ndarray_subscr``: "indices must be integers, slices, or Boolean lists").
- methods: reshape, transpose, flatten, copy, tobytes, tolist, sort, byteswap; properties
  dtype, flat, itemsize, shape, size, strides, T (``ndarray_properties.c``). Anything else is an
  AttributeError, as on the board.

Every new array is registered on the device heap model (data plus a 48-byte header); a view
registers only its header. Work is charged to device time after it is done, so scheduled
callbacks run after the C call returns, as on the board.
"""

from operator import attrgetter

import numpy as _np

from host_emulator import runtime
from host_emulator.openmv.ulab import _operators as _ops
from host_emulator.openmv.ulab import _print
from host_emulator.openmv.ulab._dtypes import (  # noqa: F401  (the dtype facts, used as _nd.X)
    BOOL, CODE, COMPLEX, F32, FLOAT, HOST, INT8, INT16, INTS, NAME, UINT8, UINT16, UPCAST, cast,
    element, round_half_away, scalar_code, wrap_int)
from host_emulator.openmv.ulab._print import print_options  # noqa: F401  (used as _nd.X)

HEADER_BYTES = 48           # sizeof(ndarray_obj_t) on a 32-bit port, rounded to GC blocks
_F32 = F32


def device():
    return runtime.device()


def version(dev):
    """The profile's ulab version as a tuple, e.g. (6, 0, 12)."""
    return tuple(int(p) for p in dev.profile.ulab_version.split("-")[0].split("."))


def charge(dev, n, calls=1, kind="binary"):
    """Device time of a ulab call: ``calls`` fixed parts plus ``n`` units of ``kind``."""
    dev.charge(dev.cost.ulab(n, calls, kind))


def check_dims(ndim, dev):
    limit = dev.profile.ulab_max_dims
    if ndim > limit:
        raise ValueError("maximum number of dimensions is %d" % limit)


def new(host, dev):
    """Wrap ``host`` (a numpy array in a ulab storage dtype, owned) as a new heap array."""
    if host.ndim > dev.profile.ulab_max_dims:
        check_dims(host.ndim, dev)
    obj = object.__new__(ndarray)
    obj._a = host
    obj._base = None
    data = -(-max(host.nbytes, host.itemsize) // 16) * 16     # m_new0: at least one item
    dev.heap.alloc(data + HEADER_BYTES, "ndarray", owner=obj)
    return obj


def fresh(host, dev=None, work=None, kind="binary"):
    """A new heap array over ``host`` (owned); its work (``work`` units, default its size)
    charged as ``kind`` (``runtime.CostModel.ulab``) once it is made."""
    dev = dev or device()
    res = new(host, dev)
    charge(dev, host.size if work is None else work, kind=kind)
    return res


def view(host, base, dev):
    """A view on ``base``'s data: only the header lands on the heap."""
    obj = object.__new__(ndarray)
    obj._a = host
    obj._base = base
    dev.heap.alloc(HEADER_BYTES, "ndarray view", owner=obj)
    return obj


def to_numpy(arr):
    """Host side: the numpy array behind an emulated ndarray (shared memory, not a copy)."""
    if type(arr) is not ndarray:
        raise TypeError("expected a ulab ndarray, got %s" % type(arr).__name__)
    return arr._a


def from_numpy(host, dtype=FLOAT):
    """Host side: a new emulated ndarray holding a copy of ``host`` in ulab ``dtype``."""
    return new(_np.array(host, dtype=HOST[dtype]), device())


def _index_error():
    return IndexError("indices must be integers, slices, or Boolean lists")


def _check_index(a, idx):
    """Validate an index the board would accept; returns (numpy index, gives_scalar)."""
    t = type(idx)
    if t is int or t is bool:
        if idx >= a.shape[0] or idx < -a.shape[0]:
            raise IndexError("index is out of bounds")
        return int(idx), a.ndim == 1
    if t is slice:
        return idx, False
    if t is tuple:
        if len(idx) > a.ndim:
            raise IndexError("too many indices")
        for axis, part in enumerate(idx):
            if type(part) is int:
                if part >= a.shape[axis] or part < -a.shape[axis]:
                    raise IndexError("index is out of bounds")
            elif type(part) is not slice:
                raise _index_error()
        scalar = len(idx) == a.ndim and all(type(p) is int for p in idx)
        return idx, scalar
    if t is ndarray:
        if a.ndim != 1 or idx._a.ndim != 1 or idx._a.dtype != _np.bool_:
            raise NotImplementedError("operation is implemented for 1D Boolean arrays only")
        if idx._a.shape[0] != a.shape[0]:
            raise ValueError("array and index length must be equal")
        return idx._a, None
    raise _index_error()


class ndarray:
    """ulab's ndarray (see the module docstring for the rules it follows)."""

    __slots__ = ("_a", "_base", "__weakref__")

    def __init__(self, *args, **kwargs):
        raise TypeError("cannot create 'ndarray' instances")

    # properties --------------------------------------------------------
    @property
    def dtype(self):
        return CODE[self._a.dtype]

    shape, size, itemsize, strides = (property(attrgetter("_a." + name))
                                      for name in ("shape", "size", "itemsize", "strides"))

    @property
    def flat(self):
        return iter(self._a.ravel().tolist())

    @property
    def T(self):
        return self.transpose()

    # methods ----------------------------------------------------------
    def reshape(self, shape):
        if type(shape) is not tuple:
            raise TypeError("shape must be a tuple")
        dev = device()
        check_dims(len(shape), dev)
        size = 1
        for n in shape:
            if type(n) is not int or n < 0:
                raise ValueError("input and output shapes are not compatible")
            size *= n
        if size != self._a.size:
            raise ValueError("input and output shapes are not compatible")
        a = self._a
        if a.flags.c_contiguous:
            return self._view_of(a.reshape(shape), dev)
        return fresh(a.reshape(shape).copy(), dev, kind="copy")

    def transpose(self):
        if self._a.ndim == 1:
            return self
        return self._view_of(self._a.T)

    def flatten(self, *, order="C"):
        if order not in ("C", "F"):
            raise ValueError("flattening order must be either 'C', or 'F'")
        return fresh(self._a.flatten(order), kind="copy")

    def copy(self):
        return fresh(self._a.copy(), kind="copy")

    def tobytes(self):
        """The array's own bytes, shared (ulab returns a bytearray by reference; here a
        memoryview of the same memory, so writes through it reach the array)."""
        if not self._a.flags.c_contiguous:
            raise ValueError("tobytes can be invoked for dense arrays only")
        dev = device()
        charge(dev, 0, kind="view")
        return memoryview(self._a).cast("B")

    def tolist(self):
        dev = device()
        charge(dev, self._a.size, kind="tolist")
        return self._a.tolist()

    def sort(self, *, axis=-1):
        if axis is None:
            raise TypeError("axis must be specified")
        self._a.sort(axis=axis)
        dev = device()
        charge(dev, self._a.size, kind="median")

    def byteswap(self, *, inplace=False):
        """A byte-swapped copy, or (``inplace=True``) swap in place and return a view."""
        dev = device()
        charge(dev, self._a.size, kind="copy")
        if inplace:
            self._a.byteswap(inplace=True)
            return view(self._a, self._root(), dev)
        return new(self._a.byteswap(), dev)

    def _root(self):
        return self._base if self._base is not None else self

    def _view_of(self, host, dev=None):
        """A view on this array's data (``host``: a numpy view of it): only a header."""
        dev = dev or device()
        res = view(host, self._root(), dev)
        charge(dev, 0, kind="view")
        return res

    # container protocol ------------------------------------------------
    def __len__(self):
        return self._a.shape[0]

    def __iter__(self):
        a = self._a
        if a.ndim == 1:
            return iter(a.tolist())
        return (self[i] for i in range(a.shape[0]))

    def __getitem__(self, idx):
        a = self._a
        key, scalar = _check_index(a, idx)
        if scalar:
            dev = device()
            dev.charge(dev.cost.item_get_us)
            return a[key].item()
        if scalar is None:      # Boolean mask: a new array
            return fresh(a[key], work=a.size, kind="copy")
        return self._view_of(a[key])

    def __setitem__(self, idx, value):
        a = self._a
        key, _ = _check_index(a, idx)
        code = CODE[a.dtype]
        if type(value) is ndarray:
            src = value._a
        elif type(value) in (int, float, bool):
            src = _np.asarray(value, dtype=_F32 if type(value) is float else _np.int64)
        else:
            src = _np.asarray(list(value), dtype=_F32)
        if src.dtype != a.dtype:
            src = cast(src, code)           # ndarray_assign_view converts like this
        try:
            a[key] = src
        except ValueError:
            raise ValueError("operands could not be broadcast together") from None
        dev = device()
        if src.ndim == 0 and (type(idx) is int or type(idx) is tuple):
            dev.charge(dev.cost.item_set_us)
        else:
            # ndarray_assign_view copies the values, converted to the target's dtype, into a
            # new array before it writes them (ndarray_copy_view_convert_type, code/ndarray.c
            # at 57de23c1, 20f7259a and d1614433), into a view of the target made for the
            # call: both are on the heap until the next collection, so the copy needs a hole
            # of its size (a MemoryError on the board when none is left)
            heap = dev.heap
            view = heap.alloc(HEADER_BYTES, "ndarray view (slice assignment)")
            try:
                heap.free(heap.alloc(src.size * a.itemsize + HEADER_BYTES,
                                     "ndarray (slice assignment: the values' copy)"))
            finally:
                heap.free(view)
            charge(dev, src.size, kind="assign")

    # printing ----------------------------------------------------------
    def __repr__(self):
        return _print.array_repr(self._a)

    __str__ = __repr__

    # operators: set below from _operators' table ------------------------
    __hash__ = None

    def __neg__(self):
        return self._unary(_np.negative)

    def __pos__(self):
        return self._unary(_np.copy)

    def __abs__(self):
        return self._unary(_np.abs)

    def __invert__(self):
        if CODE[self._a.dtype] == FLOAT:
            raise ValueError("operation is not supported for given type")
        return self._unary(_np.invert)

    def _unary(self, fn):
        a = self._a
        if a.dtype == _np.bool_ and fn is not _np.invert:
            a = a.view(_np.uint8)
        return fresh(fn(a), kind="unary")


_OPERATORS = _ops.methods()
for _name, _method in _OPERATORS.items():
    setattr(ndarray, _name, _method)
# host-only work, run untraced under the line tracer (runtime.host_work; an index or value
# that is a board object, e.g. a generator, runs traced): the methods and every operator
runtime.host_work_table(ndarray, "reshape transpose flatten copy tobytes tolist sort byteswap "
                        "__getitem__ __setitem__ __neg__ __pos__ __abs__ __invert__ "
                        + " ".join(_OPERATORS))
