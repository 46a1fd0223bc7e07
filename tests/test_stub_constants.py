"""The budget's MicroPython stand-ins (tools/mpstubs) name OpenMV's constants with the emulator's
values: one source (host_emulator/openmv, each value cited there from imlib.h / sensor.h).

They once drifted: the stand-in image module had ``BILINEAR=1, BICUBIC=2, AREA=4`` where imlib
has ``AREA=1<<0, BILINEAR=1<<1, BICUBIC=1<<2``, and the stand-in sensor ``QQVGA=4, QVGA=5,
VGA=6, HQVGA=12`` where OpenMV's framesize enum gives 9, 10, 11, 15."""
import ast
import importlib
from pathlib import Path

import pytest

from host_emulator.profiles import NAMES as PROFILES

STUBS = Path(__file__).resolve().parents[1] / "tools" / "mpstubs"


def _stub_constants(path):
    """Upper-case module-level names bound to an int literal (``NAME = 0x08020001``)."""
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            name = getattr(node.targets[0], "id", "")
            if name.isupper() and not name.startswith("_"):
                try:
                    value = ast.literal_eval(node.value)
                except ValueError:
                    continue            # derived (``image.GRAYSCALE``): checked at its source
                if isinstance(value, int) and not isinstance(value, bool):
                    out[name] = value
    return out


def _stub_files(profile):
    """(module name, file) of the stand-ins a profile's budget run sees, its own over common."""
    files = {p.stem: p for p in (STUBS / "common").glob("*.py") if not p.stem.startswith("_")}
    files.update({p.stem: p for p in (STUBS / profile).glob("*.py") if not p.stem.startswith("_")})
    return sorted(files.items())


@pytest.mark.parametrize("profile", PROFILES)
def test_every_stand_in_constant_has_the_emulators_value(profile, request):
    request.getfixturevalue("dev" + profile.replace(".", ""))
    checked = 0
    for module, path in _stub_files(profile):
        constants = _stub_constants(path)
        if not constants:
            continue
        emulated = importlib.import_module("host_emulator.openmv." + module)
        for name, value in constants.items():
            assert hasattr(emulated, name), "%s: %s.%s is not in the emulated module" % (
                path.relative_to(STUBS), module, name)
            assert getattr(emulated, name) == value, "%s: %s.%s = %r, the emulator has %r" % (
                path.relative_to(STUBS), module, name, value, getattr(emulated, name))
            checked += 1
    assert checked >= 10        # the image hints and pixel formats, the frame sizes at least


def _class_names(path):
    """{class: names it defines} of a stand-in file: methods and names bound in its body
    (``x, y, w, h = _getters(...)``)."""
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ClassDef):
            names = set()
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    names.add(item.name)
                elif isinstance(item, ast.Assign):
                    for target in item.targets:
                        elts = target.elts if isinstance(target, ast.Tuple) else [target]
                        names.update(e.id for e in elts if isinstance(e, ast.Name))
            out[node.name] = {n for n in names if not n.startswith("_")}
    return out


def test_the_stand_in_tf_has_only_names_the_emulated_tf_has(dev44):
    from host_emulator.openmv import tf

    path = STUBS / "4.4" / "tf.py"
    classes = _class_names(path)
    assert {"tf_model", "tf_classification"} <= set(classes)
    for cls, names in classes.items():
        emulated = getattr(tf, cls)
        missing = sorted(n for n in names if not hasattr(emulated, n))
        assert not missing, "4.4/tf.py: %s.%s not in the emulated tf" % (cls, missing)
    functions = {n.name for n in ast.parse(path.read_text()).body
                 if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")}
    assert functions and all(hasattr(tf, n) for n in functions), functions


def test_the_stand_in_ulab_dtype_codes_are_the_emulators(dev46):
    from host_emulator.openmv.ulab import numpy as np

    path = STUBS / "common" / "ulab" / "numpy" / "_ndarray.py"
    codes = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
            if name in ("uint8", "int8", "uint16", "int16", "float", "bool"):
                codes[name] = ast.literal_eval(node.value)
    assert len(codes) == 6
    for name, value in codes.items():
        assert getattr(np, name) == value, "ulab.numpy.%s: stand-in %r, emulator %r" % (
            name, value, getattr(np, name))


@pytest.mark.parametrize("profile", PROFILES)
def test_stand_in_functions_returning_a_constant_return_the_emulators(profile, request):
    """``omv.arch()``, ``omv.board_type()``: one literal in the stand-in, the emulator's value."""
    request.getfixturevalue("dev" + profile.replace(".", ""))
    checked = 0
    for module, path in _stub_files(profile):
        constant = {n.name: n.body[0].value.value for n in ast.parse(path.read_text()).body
                    if isinstance(n, ast.FunctionDef) and not n.args.args and len(n.body) == 1
                    and isinstance(n.body[0], ast.Return)
                    and isinstance(n.body[0].value, ast.Constant)}
        if not constant:
            continue
        emulated = importlib.import_module("host_emulator.openmv." + module)
        for name, value in constant.items():
            assert getattr(emulated, name)() == value, "%s: %s.%s() = %r, the emulator %r" % (
                path.relative_to(STUBS), module, name, value, getattr(emulated, name)())
            checked += 1
    assert checked >= 2
