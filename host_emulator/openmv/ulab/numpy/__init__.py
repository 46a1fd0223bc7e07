"""``ulab.numpy`` as shipped on the Nicla Vision: only the names ulab has, with ulab's results.

Function list: ``code/numpy/numpy.c`` of ``v923z/micropython-ulab`` at the commits the releases
pin (57de23c1 in v4.4.2, 20f7259a in v4.6.20, d1614433 in v5.0.0). Behaviour lives in one
module per ulab source file, each saying what it follows:

- ``_create`` (``code/numpy/create.c``): array ... frombuffer, take;
- ``_numerical`` (``numerical.c``): all/any, the reductions, sort/argsort, diff/flip/roll;
- ``_vector`` (``vector.c``): the elementwise math functions, around, arctan2, vectorize;
- ``_compare`` (``compare.c``): clip/maximum/minimum, equal/not_equal, where, nonzero,
  isfinite/isinf;
- ``_poly``, ``_approx``, ``_filter``, ``_transform``, ``_stats``, ``_bitwise`` (the files of
  those names): polyfit/polyval, interp/trapz, convolve, dot/size, trace, the bitwise functions;
- ``fft``, ``linalg``, ``_random`` (``code/numpy/fft``, ``linalg``, ``random``); the print
  options and ``ndinfo`` are ``ndarray.c``'s (``ulab/_print.py``); shared checks ``_tools``
  (``ulab_tools.c``).

Not in ulab, so AttributeError here as on the board: ``abs`` (use the built-in), ``reshape``,
``round``, ``float32``, ``int32``, ``newaxis``, and before ulab 6.5 ``random``, ``take`` and the
bitwise functions. Names the board has but the emulator does not model (file I/O, ``cross``,
``compress``, ``delete``) raise NotImplementedError naming the function.
"""

import math as _math

from host_emulator import runtime as _runtime
from host_emulator.openmv.ulab import _ndarray as _nd
from host_emulator.openmv.ulab._print import (  # noqa: F401  (ulab.numpy names)
    get_printoptions, ndinfo, set_printoptions)
from host_emulator.openmv.ulab.numpy import _bitwise, _create, _random
from host_emulator.openmv.ulab.numpy import fft, linalg  # noqa: F401  (ulab.numpy names)
from host_emulator.openmv.ulab.numpy._approx import interp, trapz  # noqa: F401
from host_emulator.openmv.ulab.numpy._compare import (  # noqa: F401
    clip, equal, isfinite, isinf, maximum, minimum, nonzero, not_equal, where)
from host_emulator.openmv.ulab.numpy._create import (  # noqa: F401
    arange, array, asarray, concatenate, diag, empty, eye, frombuffer, full, linspace, logspace,
    ones, zeros)
from host_emulator.openmv.ulab.numpy._filter import convolve  # noqa: F401
from host_emulator.openmv.ulab.numpy._numerical import (  # noqa: F401
    all, any, argmax, argmin, argsort, diff, flip, max, mean, median, min, roll, sort, std, sum)
from host_emulator.openmv.ulab.numpy._poly import polyfit, polyval  # noqa: F401
from host_emulator.openmv.ulab.numpy._stats import trace  # noqa: F401
from host_emulator.openmv.ulab.numpy._tools import not_emulated as _not_emulated
from host_emulator.openmv.ulab.numpy._transform import dot, size  # noqa: F401
from host_emulator.openmv.ulab.numpy._vector import (  # noqa: F401
    acos, acosh, arccos, arccosh, arcsin, arcsinh, arctan, arctan2, arctanh, around, asin, asinh,
    atan, atanh, ceil, cos, cosh, degrees, exp, expm1, floor, log, log2, log10, radians, sin, sinh,
    sqrt, tan, tanh, vectorize)

ndarray = _nd.ndarray
uint8, int8, uint16, int16 = _nd.UINT8, _nd.INT8, _nd.UINT16, _nd.INT16
float = _nd.FLOAT           # noqa: A001  (ulab's name)
bool = _nd.BOOL             # noqa: A001
pi = _math.pi
e = _math.e
inf = _math.inf
nan = _math.nan

for _name in ("load", "save", "loadtxt", "savetxt", "cross", "compress", "delete"):
    globals()[_name] = _not_emulated(_name)

#: Names from ulab 6.5 on (``__getattr__``).
_LATER = {"take": _create.take, "random": _random, "bitwise_and": _bitwise.bitwise_and,
          "bitwise_or": _bitwise.bitwise_or, "bitwise_xor": _bitwise.bitwise_xor,
          "left_shift": _bitwise.left_shift, "right_shift": _bitwise.right_shift}

# host-only work, run untraced under the line tracer (runtime.host_work; a call given a board
# object, e.g. vectorize's function, runs traced): every function of the module's table
for _table in (globals(), _LATER, vars(fft), vars(linalg)):
    _runtime.host_work_table(_table)


def __getattr__(name):
    """Profile-dependent names: ``complex`` with complex support (5.1.1-2D-c), and
    ``random``/``take``/bitwise from ulab 6.5 on; anything else is absent, as on the board."""
    dev = _nd.device()
    if name == "complex" and dev.profile.ulab_complex:
        return 99
    if _nd.version(dev) >= (6, 5) and not name.startswith("__") and name in _LATER:
        return _LATER[name]
    raise AttributeError("'module' object has no attribute '%s'" % name)
