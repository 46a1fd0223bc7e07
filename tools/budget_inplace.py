"""Board code staged for the budget's heap runs with ``x *= y`` and ``x /= y`` as calls that
the stand-in ulab can do in place (docs/budget.md, "In-place operators on the unix port").

On the board, ulab's ndarray handles ``MP_BINARY_OP_INPLACE_MULTIPLY`` and
``MP_BINARY_OP_INPLACE_TRUE_DIVIDE`` itself and writes into the array's own storage
(``ndarray_binary_op``, ``code/ndarray.c``; ``ndarray_inplace_ams`` /
``ndarray_inplace_divide``, ``code/ndarray_operators.c``, ulab 5.1.1 / 6.7.3 / 6.12). The unix
port's standard build dispatches only ``__iadd__`` / ``__isub__`` to a Python class
(``MICROPY_PY_ALL_INPLACE_SPECIAL_METHODS`` off), so for the stand-in's Python ndarray
``a *= b`` would be ``a = a * b``: a new array each time, which the board never makes, and the
old array keeps its values. Here each such statement ``T *= E`` (``T /= E``) of the staged
``.py`` files becomes ``T = _paw_imul(T, E)`` (``_paw_idiv``) on the same line: the stand-ins
put those two in ``builtins`` (``_paw``: ``a * b``; the ulab stand-in: in place for an
ndarray, ``a * b`` otherwise). The compiled code differs by a global load and a call per
statement (about 3 bytes of bytecode each), which the figure includes.
"""
import ast
from pathlib import Path

CALLS = {ast.Mult: "_paw_imul", ast.Div: "_paw_idiv"}


def rewrite(source, name="<board>"):
    """``source`` with every one-line ``T *= E`` / ``T /= E`` as ``T = _paw_i...(T, E)``;
    a multi-line one is a ValueError naming the file and line."""
    tree = ast.parse(source, name)
    lines = source.splitlines(keepends=True)
    nodes = [n for n in ast.walk(tree)
             if isinstance(n, ast.AugAssign) and type(n.op) in CALLS]
    for n in sorted(nodes, key=lambda n: (n.lineno, n.col_offset), reverse=True):
        if n.end_lineno != n.lineno:
            raise ValueError("%s:%d: a multi-line augmented assignment cannot be staged for "
                             "the heap run" % (name, n.lineno))
        line = lines[n.lineno - 1]
        # ast offsets are of UTF-8 bytes
        raw = line.encode()
        target = ast.get_source_segment(source, n.target)
        value = ast.get_source_segment(source, n.value)
        new = "%s = %s(%s, %s)" % (target, CALLS[type(n.op)], target, value)
        raw = raw[:n.col_offset] + new.encode() + raw[n.end_col_offset:]
        lines[n.lineno - 1] = raw.decode()
    out = "".join(lines)
    ast.parse(out, name)
    return out


def stage(flash):
    """Rewrite every ``.py`` under the staged ``flash`` folder in place; the count changed."""
    changed = 0
    for path in sorted(Path(flash).rglob("*.py")):
        src = path.read_text()
        new = rewrite(src, str(path.relative_to(flash)))
        if new != src:
            path.write_text(new)
            changed += 1
    return changed
