"""ulab's dtypes, the result dtype of a binary operator, and how values convert between them.

Sources (``v923z/micropython-ulab`` ``code/`` at 57de23c1 / 20f7259a / d1614433):

- dtypes are the int codes ``'B' 'b' 'H' 'h' 'f' '?'`` (``code/ndarray.h`` ``enum NDARRAY_TYPE``);
  float is single precision on the board, so float arrays are numpy float32 here.
- the upcasting table of ``code/ndarray_operators.c``: identical dtypes keep their dtype and
  wrap; ``uint8+int8 -> int16``, ``uint8+int16 -> int16``, ``uint8+uint16 -> uint16``,
  ``int8+int16 -> int16``, ``uint16+int16 -> float``, anything with a float is float.
  ``int8+uint16`` is int16 in the C code (``ndarray_binary_add``), although the comment at the top
  of that file and the manual say uint16: the emulator follows the code, which is what runs.
- a Python int operand becomes the smallest ulab dtype that holds it (``ndarray_from_mp_obj``),
  so ``uint8_array + 1`` stays uint8 and wraps, and ``int8_array + 1`` is int16.
- floats become integers by C ``round()`` then truncation to the item's bits
  (``ndarray_copy_view_convert_type``, ``mp_binary_set_val_array``).
"""

import numpy as _np

UINT8, INT8, UINT16, INT16, FLOAT, BOOL, COMPLEX = 66, 98, 72, 104, 102, 63, 99

HOST = {UINT8: _np.dtype(_np.uint8), INT8: _np.dtype(_np.int8), UINT16: _np.dtype(_np.uint16),
        INT16: _np.dtype(_np.int16), FLOAT: _np.dtype(_np.float32), BOOL: _np.dtype(_np.bool_)}
CODE = {v: k for k, v in HOST.items()}
NAME = {UINT8: "uint8", INT8: "int8", UINT16: "uint16", INT16: "int16", FLOAT: "float32",
        BOOL: "bool"}
INTS = (UINT8, INT8, UINT16, INT16)
F32 = HOST[FLOAT]

# result dtype of a binary arithmetic operator (ndarray_operators.c); bool counts as uint8
UPCAST = {}
for _c in INTS + (FLOAT,):
    UPCAST[_c, _c] = _c
    UPCAST[_c, FLOAT] = UPCAST[FLOAT, _c] = FLOAT
for (_l, _r), _res in {(UINT8, INT8): INT16, (UINT8, INT16): INT16, (UINT8, UINT16): UINT16,
                       (INT8, INT16): INT16, (INT8, UINT16): INT16,
                       (UINT16, INT16): FLOAT}.items():
    UPCAST[_l, _r] = UPCAST[_r, _l] = _res


def scalar_code(value, other=None):
    """The dtype ulab gives a Python scalar operand (``ndarray_from_mp_obj``): the smallest
    that holds it, signed when the array operand is signed."""
    if type(value) is float:
        return FLOAT
    value = int(value)
    if value < -32767 or value > 32767:
        return FLOAT
    if value < 0:
        return INT8 if value > -128 else INT16
    if other == INT8 or other == INT16:
        return INT8 if value < 128 else INT16
    return UINT8 if value < 256 else UINT16


def round_half_away(values):
    """C ``round()``, which ulab uses to turn floats into integers."""
    return _np.trunc(values + _np.copysign(0.5, values))


def cast(host, code):
    """Convert a numpy array to ulab dtype ``code`` as ``ndarray_copy_view_convert_type``
    does: floats are rounded, then integers are truncated to the item's bits."""
    dt = HOST[code]
    if host.dtype == dt:
        return host.copy()
    if host.dtype == F32 and code in INTS:
        return round_half_away(host).astype(_np.int64).astype(dt)
    return host.astype(dt)


def wrap_int(value, code):
    """Store an int the way mp_binary_set_val_array does: truncated to the item's bits."""
    if code == UINT8:
        return value & 0xFF
    if code == INT8:
        return ((value + 0x80) & 0xFF) - 0x80
    if code == UINT16:
        return value & 0xFFFF
    return ((value + 0x8000) & 0xFFFF) - 0x8000


def element(code, value):
    """Convert a Python scalar as ``mp_binary_set_val_array`` does (array construction,
    ``full``): a float into an integer dtype is a TypeError."""
    if code == FLOAT:
        return float(value)
    if code == BOOL:
        return bool(value)
    if type(value) is float:
        raise TypeError("can't convert float to int")
    return wrap_int(int(value), code)
