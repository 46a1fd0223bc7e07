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
# guest_bench.py's hand-written ulab cases that cases.py does not have in the guest's form
# (its factories take sizes: set-up and statement as the guest runs them at each size); its
# interpreted-line cases are read from its source (guest_line_cases)
HANDWRITTEN = {
    "ulab_imul_scalar_1350": ("a = np.linspace(0, 1, 1350)", "c = a\n            c *= 1.0"),
    "ulab_array_from_int16_slice_32": ("blk = np.zeros(512, dtype=np.int16); c = 3; size = 32",
                                       "x = np.array(blk[c * size:(c + 1) * size], "
                                       "dtype=np.float)"),
}
HANDWRITTEN.update(("ulab_band_power_%d" % n, (
    "a = np.linspace(0, 1, %d); b = np.linspace(1, 2, %d)" % (n, n), "c = (a * a + b * b) * a"))
    for n in (4, 16, 32))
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


def guest_line_cases():
    """guest_bench.py's interpreted-line cases (its ``@case`` factories named ``loop_*`` and
    ``line_*``) as ``{name: (setup, stmt)}`` in ``cases.source()`` form: the factory's set-up
    and ``run(n)``'s statements before its loop are the set-up, the loop's body the statement
    (``_Obj`` named ``Obj``). ``loop_while`` is :data:`LOOP_WHILE_SRC`."""
    with open(os.path.join(HERE, "guest_bench.py")) as f:
        src = f.read()
    out = {}
    for node in ast.parse(src).body:
        deco = node.decorator_list[0] if isinstance(node, ast.FunctionDef) \
            and node.decorator_list else None
        if not (isinstance(deco, ast.Call) and getattr(deco.func, "id", None) == "case"):
            continue
        name = deco.args[0].value
        run = next(n for n in node.body if isinstance(n, ast.FunctionDef) and n.name == "run")
        loop = next(n for n in run.body if isinstance(n, (ast.For, ast.While)))
        if not name.startswith(("loop_", "line_")) or isinstance(loop, ast.While):
            continue
        setup = [n for n in node.body if n is not run and not isinstance(n, ast.Return)]
        setup += run.body[:run.body.index(loop)]
        out[name] = ("; ".join(ast.get_source_segment(src, n) for n in setup).replace(
                         "_Obj()", "Obj()"),
                     "\n".join(ast.get_source_segment(src, n) for n in loop.body))
    return out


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
    ns = {"np": unp, "utils": utils, "math": math, "G": 12345, "MASK": 0x3FFFFFFF}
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
    hand = dict(guest_line_cases(), **HANDWRITTEN)
    out = {name: case_mod.source(setup, stmt) for name, (setup, stmt) in hand.items()}
    out["loop_while"] = LOOP_WHILE_SRC
    for name, _reps, setup, stmt in case_mod.CASES + case_mod.CLEAN_CASES:
        out.setdefault(name, case_mod.source(setup, stmt))
    return out
