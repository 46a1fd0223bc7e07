"""The budget's stand-in ``image`` module (tools/mpstubs/common/image.py, MicroPython: it cannot
import the emulator) sizes its pixel buffers as imlib's ``image_size`` does, the emulator's
``_pixfmt.image_size``: checked here rather than shared. Its constants are held to the
emulator's by tests/test_stub_constants.py."""
import ast
from pathlib import Path

import pytest

from host_emulator.openmv import _pixfmt

STUB = Path(__file__).resolve().parents[1] / "tools" / "mpstubs" / "common" / "image.py"


def stub_nbytes():
    """The stand-in's ``_nbytes`` with the module-level constants it reads, compiled alone (its
    module imports ``_paw`` and ``_profile``, which exist only on the unix port)."""
    tree = ast.parse(STUB.read_text())
    keep = [node for node in tree.body
            if isinstance(node, ast.Assign) or (isinstance(node, ast.FunctionDef)
                                                and node.name == "_nbytes")]
    space = {}
    exec(compile(ast.Module(body=keep, type_ignores=[]), str(STUB), "exec"), space)
    return space["_nbytes"], space["_BPP"]


@pytest.mark.parametrize("fmt", ["BINARY", "GRAYSCALE", "RGB565"])
def test_the_stand_in_sizes_images_as_imlib_image_size(fmt):
    nbytes, formats = stub_nbytes()
    code = getattr(_pixfmt, fmt)
    assert code in formats
    for w, h in ((1, 1), (7, 5), (31, 2), (32, 3), (33, 4), (45, 30), (240, 160), (320, 240)):
        assert nbytes(w, h, code) == _pixfmt.image_size(w, h, code), (fmt, w, h)


def test_the_stand_in_knows_the_emulated_formats_only():
    _, formats = stub_nbytes()
    assert sorted(formats) == sorted(_pixfmt.EMULATED)
