"""What one line event of board code executes, as counts of operation classes.

The emulator cannot run MicroPython's bytecode, but CPython's bytecode of the same source has
the same structure (loads, attribute lookups, binary operations, subscripts, calls, builds):
each class costs a number of Cortex-M7 instructions fitted to the instrument's measurements
of lines of each kind (``tools/armsim/derive.py``, ``host_emulator/costs/<profile>.json``).

A line event (``sys.settrace``) starts at ``frame.f_lasti``: the *run* it charges is the
instructions from there up to the next line start, an unconditional jump or a return
(conditional jumps are assumed to fall through). So a ``for`` line costs its ``range(...)``
call once, on entry, and ``FOR_ITER`` + the store on every iteration; the jump back at the end
of a loop body is charged with the body's last line.

Classes (``CLASSES``): ``load`` (fast/closure/constant loads and stores, stack shuffles),
``global`` (module/builtin name lookups and stores), ``attr`` (attribute and method lookups,
attribute stores), ``binop`` (binary and unary operators, augmented assignment), ``compare``
(``binop_float``/``compare_float`` when the run works on floats, see below),
``branch`` (jumps), ``subscr`` (item get/set/delete), ``call`` (a call: the callee's own work is
charged by the callee: its lines, or the shim of a C function), ``build`` (a new tuple/list/
dict/slice/string/function) plus ``build_item`` per element, ``iter`` (``FOR_ITER``,
``GET_ITER``), ``return``, ``other``. Unknown opnames (a newer CPython) count as ``other``.

Floats: with the frame of the run's first execution, a run is *float* when it loads a float
(a constant, a local, a global, or an attribute of a plain object holding one), divides
with ``/``, or subscripts an element that may be a float; its binary operators and
comparisons then count as the float classes. The run's cost is fixed from that first
execution on (types of board variables rarely change).

Subscripts (the harsher reading): on MicroPython ``y[0]`` of a float ndarray or a list of
floats is a float and arithmetic on it takes the float path (``mp_obj_float_binary_op``,
py/objfloat.c), as the attribute form does. A subscript is an int only when the line shows
it: the container, followed through a small model of the value stack, is a bytes/bytearray/
str, an int-typed ``array``/``memoryview``/ndarray, or a list/tuple/dict whose element at
the known index (or, index unknown, whose first elements) are not floats. Any other
subscript (container unknown: a call's result, a slotted object's attribute, an empty list)
counts as a float; inferred, since the emulator cannot see MicroPython's values.
"""

import array
import dis

CLASSES = ("load", "global", "attr", "binop", "binop_float", "compare", "compare_float",
           "branch", "subscr", "call", "build", "build_item", "iter", "return", "other")

_FREE = frozenset("""RESUME NOP CACHE PRECALL KW_NAMES COPY_FREE_VARS MAKE_CELL EXTENDED_ARG
    END_FOR PUSH_NULL""".split())
_GROUPS = {
    "load": """LOAD_FAST LOAD_FAST_CHECK LOAD_FAST_AND_CLEAR LOAD_DEREF LOAD_CLOSURE LOAD_CONST
        STORE_FAST DELETE_FAST STORE_DEREF DELETE_DEREF LOAD_CLASSDEREF COPY SWAP POP_TOP
        LOAD_FAST_LOAD_FAST STORE_FAST_LOAD_FAST STORE_FAST_STORE_FAST RETURN_GENERATOR
        LOAD_ASSERTION_ERROR""",
    "global": """LOAD_GLOBAL LOAD_NAME STORE_GLOBAL STORE_NAME DELETE_GLOBAL DELETE_NAME
        IMPORT_NAME IMPORT_FROM IMPORT_STAR""",
    "attr": "LOAD_ATTR LOAD_METHOD STORE_ATTR DELETE_ATTR LOAD_SUPER_ATTR",
    "binop": """BINARY_OP UNARY_NEGATIVE UNARY_INVERT UNARY_NOT UNARY_POSITIVE""",
    "compare": "COMPARE_OP IS_OP CONTAINS_OP",
    "branch": """JUMP_FORWARD JUMP_BACKWARD JUMP_BACKWARD_NO_INTERRUPT JUMP JUMP_NO_INTERRUPT
        JUMP_IF_FALSE_OR_POP JUMP_IF_TRUE_OR_POP POP_JUMP_FORWARD_IF_FALSE
        POP_JUMP_FORWARD_IF_TRUE POP_JUMP_FORWARD_IF_NONE POP_JUMP_FORWARD_IF_NOT_NONE
        POP_JUMP_BACKWARD_IF_FALSE POP_JUMP_BACKWARD_IF_TRUE POP_JUMP_BACKWARD_IF_NONE
        POP_JUMP_BACKWARD_IF_NOT_NONE POP_JUMP_IF_FALSE POP_JUMP_IF_TRUE POP_JUMP_IF_NONE
        POP_JUMP_IF_NOT_NONE""",
    "subscr": "BINARY_SUBSCR STORE_SUBSCR DELETE_SUBSCR BINARY_SLICE STORE_SLICE",
    "call": "CALL CALL_FUNCTION_EX CALL_INTRINSIC_1 CALL_INTRINSIC_2 CALL_KW",
    "build": """BUILD_TUPLE BUILD_LIST BUILD_SET BUILD_MAP BUILD_CONST_KEY_MAP BUILD_STRING
        BUILD_SLICE LIST_APPEND LIST_EXTEND SET_ADD MAP_ADD DICT_UPDATE DICT_MERGE
        LIST_TO_TUPLE FORMAT_VALUE UNPACK_SEQUENCE UNPACK_EX MAKE_FUNCTION""",
    "iter": "FOR_ITER GET_ITER",
    "return": "RETURN_VALUE RETURN_CONST YIELD_VALUE",
}
OP_CLASS = {name: cls for cls, names in _GROUPS.items() for name in names.split()}
# builds whose argument is the number of elements gathered from the stack
_SIZED = frozenset("BUILD_TUPLE BUILD_LIST BUILD_SET BUILD_STRING UNPACK_SEQUENCE".split())
_SIZED_PAIRS = frozenset(["BUILD_MAP"])
_ENDS_RUN = frozenset("""JUMP_FORWARD JUMP_BACKWARD JUMP_BACKWARD_NO_INTERRUPT JUMP
    JUMP_NO_INTERRUPT RETURN_VALUE RETURN_CONST RAISE_VARARGS RERAISE""".split())


def op_class(opname):
    """The class of one opname, or None for those that cost nothing."""
    if opname in _FREE:
        return None
    return OP_CLASS.get(opname, "other")


_DISASSEMBLED = {}              # code -> (ops, offset -> index): read-only once made
_DISASSEMBLED_MAX = 4096


class CodeRuns:
    """The runs of one code object, by start offset (computed on demand)."""

    __slots__ = ("_ops", "_index")

    def __init__(self, code):
        # disassembled once per distinct code object (code objects compare by their bytecode,
        # constants, names and line table, so every run's fresh compile of a board module
        # finds the first one's): dis is the slow part of a run's first line events
        cached = _DISASSEMBLED.get(code)
        if cached is None:
            ops = [(ins.offset, ins.opname, ins.arg, ins.argval, ins.starts_line)
                   for ins in dis.get_instructions(code)]
            if len(_DISASSEMBLED) >= _DISASSEMBLED_MAX:
                _DISASSEMBLED.clear()
            cached = _DISASSEMBLED[code] = (ops, {op[0]: i for i, op in enumerate(ops)})
        self._ops, self._index = cached

    def _run(self, offset):
        i = self._index.get(offset)
        if i is None:
            return []
        ops = self._ops
        run = []
        while i < len(ops):
            op = ops[i]
            if op[4] is not None and run:
                break
            run.append(op[:4])
            if op[1] in _ENDS_RUN:
                break
            i += 1
        return run

    def counts(self, offset, frame=None):
        """{class: count} of the run a line event at ``offset`` executes (``frame``: the
        executing frame, to tell float runs)."""
        out = {}
        run = self._run(offset)
        floats = frame is not None and _is_float_run(run, frame)
        for _off, name, arg, _argval in run:
            cls = op_class(name)
            if cls is None:
                continue
            if floats and cls in ("binop", "compare"):
                cls += "_float"
            out[cls] = out.get(cls, 0) + 1
            if name in _SIZED and arg:
                out["build_item"] = out.get("build_item", 0) + arg
            elif name in _SIZED_PAIRS and arg:
                out["build_item"] = out.get("build_item", 0) + 2 * arg
        return out


_FLOAT = type(1.0)
_DIVIDE = (11, 24)              # BINARY_OP arguments of / and /=
_LOCAL_LOADS = frozenset("LOAD_FAST LOAD_FAST_CHECK LOAD_DEREF LOAD_CLASSDEREF".split())
_NO_PUSH = frozenset(name for name in dis.opmap
                     if name.startswith(("STORE_", "DELETE_", "POP_JUMP_"))
                     or name in ("POP_TOP", "RETURN_VALUE", "PRINT_EXPR"))
_SAMPLE = 8                     # elements looked at when a list's index is unknown


def _is_float_run(run, frame):
    f_locals = None
    stack = []                  # a model of the value stack: the objects known, else _MISSING
    for _off, name, arg, argval in run:
        value = _MISSING
        if name == "LOAD_CONST":
            value = argval
        elif name in _LOCAL_LOADS:
            if f_locals is None:
                f_locals = frame.f_locals
            value = f_locals.get(argval, _MISSING)
        elif name in ("LOAD_GLOBAL", "LOAD_NAME"):
            value = frame.f_globals.get(argval, _MISSING)
            if name == "LOAD_GLOBAL" and arg & 1:
                stack.append(_MISSING)          # the NULL of a call
        elif name in ("LOAD_ATTR", "LOAD_METHOD"):
            owner = stack.pop() if stack else _MISSING
            if owner is not _MISSING:
                attrs = getattr(owner, "__dict__", None)
                value = attrs.get(argval, _MISSING) if type(attrs) is dict else _MISSING
            if name == "LOAD_METHOD":
                stack.append(_MISSING)
        elif name == "BINARY_SUBSCR":
            index = stack.pop() if stack else _MISSING
            container = stack.pop() if stack else _MISSING
            value = _element(container, index)
            if value is _FLOAT_ITEM:
                return True
        elif name == "BINARY_OP" and arg in _DIVIDE:
            return True
        elif name == "COPY":
            value = stack[-arg] if len(stack) >= arg else _MISSING
        elif name == "SWAP":
            if len(stack) >= arg:
                stack[-1], stack[-arg] = stack[-arg], stack[-1]
            continue
        else:
            _other(stack, name, arg)
            continue
        if type(value) is _FLOAT:
            return True
        stack.append(value)
    return False


def _other(stack, name, arg):
    """The stack effect of an instruction whose result the model does not know."""
    try:
        net = dis.stack_effect(dis.opmap[name], arg if dis.opmap[name] >= dis.HAVE_ARGUMENT
                               else None, jump=False)
    except (KeyError, ValueError):
        stack.clear()
        return
    if name in _NO_PUSH:
        if net < 0:
            del stack[net:]
        return
    pops = max(0, 1 - net)
    if pops:
        del stack[-pops:]
    stack.extend([_MISSING] * (net + pops))


def _element(container, index):
    """What ``container[index]`` gives as far as the frame shows: the element itself, an
    int or non-float marker, or :data:`_FLOAT_ITEM` (a float, or not known not to be)."""
    kind = type(container)
    if kind in (bytes, bytearray, str, range):
        return _INT_ITEM
    if kind in (list, tuple, dict):
        if index is not _MISSING:
            try:
                return container[index]
            except (IndexError, KeyError, TypeError):
                return _FLOAT_ITEM
        items = container.values() if kind is dict else container
        seen = 0
        for item in items:
            if type(item) is _FLOAT:
                return _FLOAT_ITEM
            seen += 1
            if seen >= _SAMPLE:
                break
        return _INT_ITEM if seen else _FLOAT_ITEM
    if kind is memoryview:
        return _FLOAT_ITEM if container.format in ("f", "d", "e") else _INT_ITEM
    if kind is array.array:
        return _FLOAT_ITEM if container.typecode in "fd" else _INT_ITEM
    if kind.__name__ == "ndarray":          # the ulab shim's: a numpy array in its slot _a
        dtype = getattr(getattr(container, "_a", None), "dtype", None)
        if getattr(dtype, "kind", None) is not None:
            return _FLOAT_ITEM if dtype.kind in "fc" else _INT_ITEM
    return _FLOAT_ITEM


_MISSING = object()
_FLOAT_ITEM = object()         # a subscript that may be a float
_INT_ITEM = object()           # a subscript known to be no float


def add_counts(total, counts, times=1):
    for cls, n in counts.items():
        total[cls] = total.get(cls, 0) + n * times
    return total
