"""Subscripted floats in arithmetic cost float operations (host_emulator/bytecode_cost.py).

On MicroPython, ``y[0]`` of a float ndarray or of a list of floats is a float object (an
immediate one under the Nicla's ``MICROPY_OBJ_REPR_C``): ``y[0] * span[0] + lo[0]`` takes
``mp_binary_op``'s float path (``mp_obj_float_binary_op``, py/objfloat.c) twice, exactly as
``y.a * span.b + lo.c`` does, not the small-int fast path (py/runtime.c). A line's
arithmetic on a subscript of unknown type is therefore charged as float; an element the line
shows to be an int (a bytearray, an int list, an int-typed array) stays integer arithmetic.
"""
import array
import dis

import pytest

from host_emulator import bytecode_cost, runtime
from host_emulator.openmv.ulab import numpy as np

SRC = """
def by_subscript(out, y, span, lo):
    out[0] = y[0] * span[0] + lo[0]

def by_attribute(out, y, span, lo):
    out.v = y.a * span.b + lo.c

def by_index(buf, i):
    x = buf[i + 1] + len(buf) - 1
"""


class Frame:            # what the tracer passes: the frame of the run's first execution
    f_globals = {}

    def __init__(self, **kw):
        self.f_locals = kw


class Plain:
    def __init__(self, **kw):
        self.__dict__.update(kw)


def _line(cost, ns, name, frame):
    code = ns[name].__code__
    first = code.co_firstlineno + 1
    offset = next(i.offset for i in dis.get_instructions(code) if i.starts_line == first)
    table = cost.line_costs(code)
    counts = bytecode_cost.CodeRuns(code).counts(offset, frame)
    return table(offset, frame), counts


@pytest.fixture()
def dev():
    d = runtime.Device("4.4", costs="central")
    runtime.set_device(d)
    return d


def _ns():
    ns = {}
    exec(compile(SRC, "<board>", "exec"), ns)
    return ns


@pytest.mark.parametrize("container", ["ndarray", "list", "unknown"])
def test_subscript_float_arithmetic_costs_what_the_attribute_form_costs(dev, container):
    ns = _ns()
    if container == "ndarray":
        y, span, lo = (np.array([v]) for v in (0.5, 2.0, 1.0))
    elif container == "list":
        y, span, lo = [0.5], [2.0], [1.0]
    out = [0.0]
    if container == "unknown":      # the frame shows nothing of the containers
        frame = Frame(out=out)
    else:
        frame = Frame(out=out, y=y, span=span, lo=lo)
    sub_us, sub = _line(dev.cost, ns, "by_subscript", frame)
    attr_us, attr = _line(dev.cost, ns, "by_attribute",
                          Frame(out=Plain(v=0.0), y=Plain(a=0.5), span=Plain(b=2.0),
                                lo=Plain(c=1.0)))
    assert attr.get("binop_float") == 2
    assert sub.get("binop_float") == 2 and "binop" not in sub, sub
    assert sub_us >= attr_us, (sub_us, attr_us)
    c = dev.cost.class_us
    assert sub_us >= 2 * c["binop_float"] + 4 * c["subscr"]


@pytest.mark.parametrize("buf", [bytearray(8), [1, 2, 3, 4], array.array("h", [1, 2, 3]),
                                 "ndarray_int16"])
def test_a_subscript_the_line_shows_to_be_an_int_stays_integer(dev, buf):
    if buf == "ndarray_int16":
        buf = np.array([1, 2, 3], dtype=np.int16)
    _, counts = _line(dev.cost, _ns(), "by_index", Frame(buf=buf, i=0))
    assert counts.get("binop") == 3 and "binop_float" not in counts, counts


def test_a_float_typed_array_subscript_is_float(dev):
    _, counts = _line(dev.cost, _ns(), "by_index", Frame(buf=array.array("f", [1.0, 2.0]), i=0))
    assert counts.get("binop_float") == 3, counts
