"""The MicroPython subset board code sees: builtins, stdlib modules and ``sys``.

:class:`host_emulator.boardlib.Board` gives each board module a ``__builtins__`` of
:data:`MP_BUILTINS` (with :data:`BUILTIN_OVERRIDES`), stdlib modules cut down to MicroPython's
members (:func:`mp_module`, :data:`MP_MEMBERS`: a CPython-only name raises AttributeError as on
the board) with MicroPython's behaviour where CPython's differs (struct and array typecodes,
json keywords and constants, hashlib without ``hexdigest``), and a MicroPython-like ``sys``
(:func:`make_sys`).
"""

import array
import hashlib
import importlib
import json
import struct
import sys
import types

# What MicroPython itself offers, from ``dir()`` on the MicroPython unix port (v1.29, the
# project's .venv/bin/micropython; the stm32 builds may have fewer). Board code sees only
# these names, so a CPython-only builtin (``format``, ``vars``, ``FileNotFoundError``...) or
# module member (``collections.defaultdict``, ``struct.Struct``, ``math.prod``...) raises
# NameError / AttributeError here as it does on the board.
MP_BUILTINS = frozenset("""
    ArithmeticError AssertionError AttributeError BaseException EOFError Ellipsis Exception
    GeneratorExit ImportError IndentationError IndexError KeyError KeyboardInterrupt LookupError
    MemoryError NameError NotImplemented NotImplementedError OSError OverflowError RuntimeError
    StopAsyncIteration StopIteration SyntaxError SystemExit TypeError UnicodeError ValueError
    ZeroDivisionError abs all any bin bool bytearray bytes callable chr classmethod compile
    complex delattr dict dir divmod enumerate eval exec filter float frozenset getattr globals
    hasattr hash hex id int isinstance issubclass iter len list locals map max memoryview min
    next object oct open ord pow print property range repr reversed round set setattr slice
    sorted staticmethod str sum super tuple type zip""".split())
MP_MEMBERS = {
    "struct": "calcsize pack pack_into unpack unpack_from",
    "json": "dump dumps load loads",
    "array": "array",
    "math": "acos acosh asin asinh atan atan2 atanh ceil copysign cos cosh degrees e erf erfc "
            "exp expm1 fabs factorial floor fmod frexp gamma inf isclose isfinite isinf isnan "
            "ldexp lgamma log log10 log2 modf nan pi pow radians sin sinh sqrt tan tanh tau trunc",
    "cmath": "cos e exp log log10 phase pi polar rect sin sqrt",
    "binascii": "a2b_base64 b2a_base64 crc32 hexlify unhexlify",
    "hashlib": "md5 sha1 sha256",
    "collections": "OrderedDict deque namedtuple",
    "io": "BytesIO IOBase StringIO open",
    "re": "compile match search sub",
    "errno": "EACCES EADDRINUSE EAGAIN EALREADY EBADF ECONNABORTED ECONNREFUSED ECONNRESET "
             "EEXIST EHOSTUNREACH EINPROGRESS EINVAL EIO EISDIR ENOBUFS ENODEV ENOENT ENOMEM "
             "ENOTCONN EOPNOTSUPP EPERM ETIMEDOUT errorcode",
    "select": "POLLERR POLLHUP POLLIN POLLOUT poll",
    "heapq": "heapify heappop heappush",
    "random": "choice getrandbits randint random randrange seed uniform",
}
# struct/array type codes MicroPython rejects with ValueError "bad typecode" (CPython takes them)
_STRUCT_CPYTHON_ONLY = "?cpnN"
_ARRAY_TYPECODES = "bBhHiIlLqQfd"
# array.array members MicroPython has besides the operators: append, extend
_ARRAY_HIDDEN = (frozenset(n for n in dir(array.array) if not n.startswith("__"))
                 - {"append", "extend"})


_STRUCT_REJECTED = frozenset(_STRUCT_CPYTHON_ONLY)
_STRUCT_CHECKED = set()         # str formats that passed (board code reuses a few)


def _check_struct_format(fmt):
    text = fmt.decode() if isinstance(fmt, (bytes, bytearray)) else fmt
    if isinstance(text, str) and not _STRUCT_REJECTED.isdisjoint(text):
        raise ValueError("bad typecode")


def _mp_struct_call(fn):
    checked = _STRUCT_CHECKED

    def call(fmt, *args):
        if type(fmt) is not str or fmt not in checked:
            _check_struct_format(fmt)
            if type(fmt) is str:
                checked.add(fmt)
        return fn(fmt, *args)
    call.__name__ = fn.__name__
    return call


class _MPArray(array.array):
    """array.array as MicroPython has it: numeric typecodes, methods append/extend only."""

    __slots__ = ()

    def __new__(cls, typecode, *args):
        if typecode not in _ARRAY_TYPECODES:
            raise ValueError("bad typecode")
        return super().__new__(cls, typecode, *args)

    def __getattribute__(self, name):
        if name in _ARRAY_HIDDEN:
            raise AttributeError("'array' object has no attribute '%s'" % name)
        return object.__getattribute__(self, name)


def _json_reject_constant(name):
    raise ValueError("syntax error in JSON")


def _json_loads(text):
    """MicroPython json.loads: no NaN/Infinity, no keyword arguments."""
    return json.loads(text, parse_constant=_json_reject_constant)


def _json_load(stream):
    return _json_loads(stream.read())


def _json_dumps(obj, *, separators=None):
    """MicroPython json.dumps: only ``separators``, keyword-only (MP_ARG_KW_ONLY,
    extmod/modujson.c@v1.19, modjson.c@v1.24.0); no indent, sort_keys..."""
    return json.dumps(obj, separators=separators)


def _json_dump(obj, stream, *, separators=None):
    stream.write(_json_dumps(obj, separators=separators))


def _positional_only(fn, most):
    """A builtin as MicroPython has it: no keyword arguments (``round(x, ndigits=1)``,
    ``pow(b, e, mod=m)``, ``sum(xs, start=0)`` raise TypeError), at most ``most`` arguments
    (``iter(f, sentinel)`` is CPython-only)."""
    def call(*args, **kwargs):
        if kwargs:
            raise TypeError("function doesn't take keyword arguments")
        if len(args) > most:
            raise TypeError("function takes %d positional arguments but %d were given"
                            % (most, len(args)))
        return fn(*args)
    call.__name__ = fn.__name__
    return call


class _SliceType(type):
    def __instancecheck__(cls, obj):
        return isinstance(obj, slice)


class _MPSlice(metaclass=_SliceType):
    """MicroPython's ``slice``: the type exists, but calling it raises TypeError on every
    supported release (``py/objslice.c`` has no make_new; checked on the unix port)."""

    def __new__(cls, *args):
        raise TypeError("can't create 'slice' instances")


BUILTIN_OVERRIDES = {"round": _positional_only(round, 2), "pow": _positional_only(pow, 3),
                         "sum": _positional_only(sum, 2), "iter": _positional_only(iter, 1),
                         "slice": _MPSlice}


class _MPHash:
    """A MicroPython hashlib object: ``update`` and ``digest`` only (no ``hexdigest``)."""

    __slots__ = ("_h",)

    def __init__(self, algorithm, data=None):
        self._h = hashlib.new(algorithm)
        if data is not None:
            self._h.update(data)

    def update(self, data):
        self._h.update(data)

    def digest(self):
        return self._h.digest()


def _mp_hash(algorithm):
    def make(data=None):
        return _MPHash(algorithm, data)
    make.__name__ = algorithm
    return make


_MP_OVERRIDES = {
    "hashlib": {name: _mp_hash(name) for name in ("md5", "sha1", "sha256")},
    "json": {"loads": _json_loads, "load": _json_load, "dumps": _json_dumps, "dump": _json_dump},
    "struct": {name: _mp_struct_call(getattr(struct, name))
               for name in ("calcsize", "pack", "pack_into", "unpack", "unpack_from")},
    "array": {"array": _MPArray},
}


def mp_module(name):
    """CPython module ``name`` cut down to MicroPython's members (``MP_MEMBERS``)."""
    real = importlib.import_module(name)
    mod = types.ModuleType(name)
    overrides = _MP_OVERRIDES.get(name, {})
    for member in MP_MEMBERS[name].split():
        value = overrides.get(member)
        if value is None:
            value = getattr(real, member, None)
        if value is not None:
            setattr(mod, member, value)
    return mod


class BoardStdout:
    """The board's sys.stdout: host stdout plus the serial stream."""

    def __init__(self, board):
        self._board = board

    def write(self, text):
        sys.stdout.write(text)
        self._board.serial_text(text)
        return len(text)

    def flush(self):
        sys.stdout.flush()


def make_sys(board, profile):
    mod = types.ModuleType("sys")
    mp = profile.micropython
    mod.implementation = types.SimpleNamespace(
        name="micropython", version=mp + ("",), _machine="NICLAV with STM32H747", _mpy=0x0506)
    mod.version = "3.4.0; MicroPython v%d.%d.%d" % mp
    mod.version_info = (3, 4, 0)
    mod.platform = "pyboard"
    mod.byteorder = "little"
    mod.maxsize = 2 ** 31 - 1
    mod.path = list(profile.sys_path)
    mod.argv = []
    mod.modules = board.modules
    mod.stdout = BoardStdout(board)
    mod.stderr = mod.stdout
    mod.stdin = sys.stdin

    def exit(retval=0):
        raise SystemExit(retval)

    def print_exception(exc, file=None):
        (file or mod.stdout).write(board.format_exception(exc))

    mod.exit = exit
    mod.print_exception = print_exception
    return mod
