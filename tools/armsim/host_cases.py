"""The instrument's cases as CPython runs them (``tools/armsim/derive.py``, step 1): the
source of each case's factory, and the operation classes the emulator's line tracer
(``host_emulator.bytecode_cost``) charges per iteration of its loop."""
import ast
import math
import os
import sys

from host_emulator import bytecode_cost
from tools.armsim import cases as case_mod

HERE = os.path.dirname(os.path.abspath(__file__))
# guest_bench.py's hand-written cases in cases.source() form, as (setup, stmt), where
# cases.py does not have them (cases.ULAB_HANDWRITTEN) or has them in guest_clean's form
HANDWRITTEN = {
    "loop_for": ("", "pass"),
    "line_int_arith": ("a = 5; b = 7", "c = a * b + a"),
    "line_float_arith": ("x = 1.5; y = 2.5; w = 0.25", "z = x * y + w"),
    "line_float_math_call": ("x = 2.5", "z = math.sqrt(x)"),
    "line_attr_rw": ("o = Obj()", "o.count += 1"),
    "line_attr_float_update": ("o = Obj(); level = 12.0",
                               "o.floor += o.alpha * (level - o.floor)"),
    "line_method_call": ("o = Obj()", "o.meth(1)"),
    "line_method_call_threshold": ("o = Obj()", "t = o.threshold()"),
    "line_func_call_c": ("b = bytearray(10)", "k = len(b)"),
    "line_subscript_list": ("v = [0.0] * 16; s = [1.0] * 16; i = 3", "v[i] = s[i]"),
    "line_alloc_bytearray64": ("", "b = bytearray(64)"),
    "line_alloc_list3": ("a = 1; b = 2; c = 3", "l = [a, b, c]"),
    "line_alloc_tuple2": ("a = 1; b = 2", "t = (a, b)"),
    "line_if_compare": ("s = 5; q = 3", "if s < q:\n                pass"),
    "line_global_load": ("", "g = G"),
    "line_int16_item_abs": ("a = np.zeros(512, dtype=np.int16); j = 7; thr = 100.0",
                            "k = abs(int(a[j])) <= thr"),
    "ulab_imul_scalar_1350": ("a = np.linspace(0, 1, 1350)", "c = a\n            c *= 1.0"),
    "ulab_array_from_int16_slice_32": ("blk = np.zeros(512, dtype=np.int16); c = 3; size = 32",
                                       "x = np.array(blk[c * size:(c + 1) * size], "
                                       "dtype=np.float)"),
    "ulab_band_power_4": ("a = np.linspace(0, 1, 4); b = np.linspace(1, 2, 4)",
                          "c = (a * a + b * b) * a"),
    "ulab_band_power_16": ("a = np.linspace(0, 1, 16); b = np.linspace(1, 2, 16)",
                           "c = (a * a + b * b) * a"),
    "ulab_band_power_32": ("a = np.linspace(0, 1, 32); b = np.linspace(1, 2, 32)",
                           "c = (a * a + b * b) * a"),
}
LOOP_WHILE_SRC = "def _mk():\n    def run(n):\n        j = 0\n        while j < n:\n" \
                 "            j += 1\n    return run\n"


def _guest_obj_source():
    """guest_bench.py's ``_Obj`` (the class of its attribute and method cases), named ``Obj``:
    the host counts the bytecode of the very methods the guest runs."""
    with open(os.path.join(HERE, "guest_bench.py")) as f:
        src = f.read()
    node = next(n for n in ast.parse(src).body
                if isinstance(n, ast.ClassDef) and n.name == "_Obj")
    return ast.get_source_segment(src, node).replace("class _Obj:", "class Obj:", 1)


FILENAME = "<armsim case>"


class NullCost:
    """Costs nothing: the cases run here only to count their bytecode."""

    def __getattr__(self, name):
        if name.endswith("_us"):
            return 0.0
        return lambda *args, **kwargs: 0.0


class _Counter:
    """What the emulator's tracer charges: classes per line-event run, one pycall per call."""

    def __init__(self):
        self.total = {}
        self.runs = {}

    def __call__(self, frame, event, arg):
        if frame.f_code.co_filename != FILENAME:
            return None
        self.total["pycall"] = self.total.get("pycall", 0) + 1
        return self._line

    def _line(self, frame, event, arg):
        if event == "line":
            runs = self.runs.get(frame.f_code)
            if runs is None:
                runs = self.runs[frame.f_code] = bytecode_cost.CodeRuns(frame.f_code)
            bytecode_cost.add_counts(self.total, runs.counts(frame.f_lasti, frame))
        return self._line


def _namespace():
    """The guest's globals; Obj's methods are case code (the guest interprets them too)."""
    from host_emulator.openmv.ulab import numpy as unp, utils
    ns = {"np": unp, "utils": utils, "math": math, "G": 12345}
    exec(compile(_guest_obj_source(), FILENAME, "exec"), ns)
    return ns


def per_iteration(src):
    """Class counts per loop iteration of the case whose factory source is ``src``."""
    ns = _namespace()
    exec(compile(src, FILENAME, "exec"), ns)
    run = ns["_mk"]()
    counts = []
    for n in (1, 3):
        c = _Counter()
        sys.settrace(c)
        try:
            run(n)
        finally:
            sys.settrace(None)
        counts.append(c.total)
    keys = set(counts[0]) | set(counts[1])
    return {k: (counts[1].get(k, 0) - counts[0].get(k, 0)) / 2 for k in keys}


def case_sources():
    out = {name: case_mod.source(setup, stmt) for name, (setup, stmt) in HANDWRITTEN.items()}
    out["loop_while"] = LOOP_WHILE_SRC
    for name, _reps, setup, stmt in case_mod.CASES + case_mod.CLEAN_CASES:
        out.setdefault(name, case_mod.source(setup, stmt))
    return out
