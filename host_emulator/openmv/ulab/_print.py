"""How an ndarray prints (``ndarray_print`` of ``code/ndarray.c``) and the print options
(``set_printoptions``/``get_printoptions``/``ndinfo``, ``ulab.numpy`` names defined there).

The form is ``array([1.0, 2.0], dtype=float32)`` with MicroPython's 7-digit single-precision
float repr and ulab's threshold/edgeitems elision; rows of a matrix are never elided. The
options are per board, so per emulated Device.
"""

from host_emulator import runtime
from host_emulator.openmv.ulab._dtypes import CODE, FLOAT, NAME

PRINT_DEFAULTS = {"threshold": 10, "edgeitems": 3}     # NDARRAY_PRINT_THRESHOLD/EDGEITEMS


def print_options(dev=None):
    """The device's print options (set_printoptions is per board, so per Device)."""
    dev = dev or runtime.device()
    return dev.state.setdefault("ulab_print", dict(PRINT_DEFAULTS))


def format_float(value):
    """MicroPython's repr of a single-precision float (py/objfloat.c: %.7g, then '.0')."""
    text = "%.7g" % value
    if "." not in text and "e" not in text and "n" not in text:
        text += ".0"
    return text


def _format_items(items, code):
    if code == FLOAT:
        return [format_float(v) for v in items]
    return [repr(v) for v in items]


def _format_row(row, code):
    options = print_options()
    threshold, edge = options["threshold"], options["edgeitems"]
    n = row.shape[0]
    if n <= threshold or n <= 2 * edge:
        parts = _format_items(row.tolist(), code)
    else:
        parts = (_format_items(row[:edge].tolist(), code) + ["..."]
                 + _format_items(row[n - edge:].tolist(), code))
    return "[" + ", ".join(parts) + "]"


def _format(a, code):
    """Nested rows as ``ndarray_print`` writes them (rows of a matrix are never elided)."""
    if a.ndim == 1:
        return _format_row(a, code)
    if a.ndim == 2:
        return "[" + ",\n       ".join(_format_row(row, code) for row in a) + "]"
    return "[" + ",\n\n       ".join(_format(block, code) for block in a) + "]"


def array_repr(a):
    """``repr`` of the ulab array whose numpy storage is ``a``."""
    code = CODE[a.dtype]
    if a.size == 0:
        body = "[]"
        if a.ndim > 1:
            body += ", shape=(%s)" % ",".join(str(n) for n in a.shape)
    else:
        body = _format(a, code)
    return "array(%s, dtype=%s)" % (body, NAME[code])


def set_printoptions(*, threshold=None, edgeitems=None):
    options = print_options()
    if threshold is not None:
        options["threshold"] = int(threshold)
    if edgeitems is not None:
        options["edgeitems"] = int(edgeitems)


def get_printoptions():
    return dict(print_options())


def ndinfo(a):
    from host_emulator.openmv.ulab._ndarray import ndarray

    if type(a) is not ndarray:
        raise TypeError("function is defined for ndarrays only")
    h = a._a
    print("class: ndarray")
    print("shape: ", h.shape)
    print("strides: ", h.strides)
    print("itemsize: ", h.itemsize)
    print("data pointer: 0x%x" % h.ctypes.data)
    print("type: ", "float" if a.dtype == FLOAT else NAME[a.dtype])
