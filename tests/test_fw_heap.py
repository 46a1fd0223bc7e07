"""Heap use of board code and of the stand-ins on the real MicroPython interpreter (unix port,
tools/mpstubs/<profile>), on every profile: what the budget's heap run (docs/budget.md) is made
of, piece by piece. ``new``: bytes allocated with the collector off (garbage included);
``live``: bytes still held after a collection."""
import json
import subprocess
from pathlib import Path

import pytest

from tools import budget, budget_inplace

REPO = Path(__file__).resolve().parents[1]
PROFILES = budget.PROFILES

SCRIPT = """
import gc, json, sys
import _paw
_paw.configure("./control.json")
from ulab import numpy as np
import mfcc
out = {}

def new(fn):
    gc.collect()
    gc.disable()
    m = gc.mem_alloc()
    keep = fn()
    n = gc.mem_alloc() - m
    gc.enable()
    return n

def live(fn):
    gc.collect()
    m = gc.mem_alloc()
    keep = fn()
    gc.collect()
    n = gc.mem_alloc() - m
    return n, keep

out["zeros512"] = new(lambda: np.zeros(512))
a = np.zeros(512)
b = np.zeros(512)
b[3] = 2.0
ident = a
a += b
out["iadd_same"] = a is ident and a[3] == 2.0
i16 = np.zeros(4, dtype=np.int16)
try:
    i16 += 0.5
    out["int_iadd_float"] = "no error"
except TypeError as e:
    out["int_iadd_float"] = str(e)
out["mfcc_live"] = live(lambda: mfcc.MFCC())[0]

# in place as ulab (ndarray_inplace_ams / ndarray_inplace_divide): *= and /= as the budget
# stages them (tools/budget_inplace.py), through a strided 2-D view, a uint8 right operand
base = np.zeros((4, 6))
base += 2.0
view = base[1:3, ::2]
px = np.frombuffer(bytearray(b"\x01\x02\x03\x04\x05\x06"), dtype=np.uint8).reshape((2, 3))
view *= px
view /= 4.0
out["imul_view"] = base.tolist()
f512 = np.zeros(512)
f512 += 3.0
def square():
    global f512
    f512 *= f512
out["imul_garbage"] = new(square)
out["imul_value"] = f512[7]
out["imul_live"] = live(square)[0]
row = np.zeros((2, 3))
row += 1.0
row *= np.array([1.0, 2.0, 3.0])
out["imul_broadcast"] = row.tolist()
try:
    i16 *= 0.5
    out["int_imul_float"] = "no error"
except TypeError as e:
    out["int_imul_float"] = str(e)
try:
    i16 /= 2
    out["int_idiv"] = "no error"
except TypeError as e:
    out["int_idiv"] = str(e)
n = 6
n *= 7
out["int_imul"] = n
small = np.zeros(100)
small += 3.0
def clear():
    global small
    small -= small
def scale():
    global small
    small *= 0.5
out["clear_garbage"] = new(clear)
out["clear_value"] = small[5]
out["small_garbage"] = new(scale)

import backend, sidecar, image
contract = {"model_path": "models/force.tflite", "task": "force",
            "sha256": sidecar.file_sha256("models/force.tflite"),
            "input": {"shape": [1, 30, 45, 1]}}
out["model_live"], model = live(lambda: backend.Model(contract))
out["generation"] = backend.GENERATION
img = image.Image(45, 30, image.GRAYSCALE, copy_to_fb=True)
model.predict_image(img)
out["predict_live"] = live(lambda: model.predict_image(img))[0]
print(json.dumps(out))
"""


def run(folder, profile, heap="1M"):
    """SCRIPT on the unix port with board/lib and the stand-ins of ``profile``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "script.py").write_text(budget_inplace.rewrite(SCRIPT))     # as the budget
    (folder / "models").mkdir(exist_ok=True)
    (folder / "models" / "force.tflite").write_bytes(
        (REPO / "models" / "pixels" / "force.tflite").read_bytes())   # the pixel model
    facts = budget.model_facts(folder)
    (folder / "control.json").write_text(json.dumps({"models": facts}))
    stubs = REPO / "tools" / "mpstubs"
    path = ":".join(str(p) for p in (stubs / profile, stubs / "common", REPO / "board" / "lib"))
    proc = subprocess.run([str(budget.MICROPYTHON), "-X", "heapsize=" + heap, "script.py"],
                          cwd=folder, env={"MICROPYPATH": path}, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def costs(tmp_path_factory):
    root = tmp_path_factory.mktemp("heap")
    return {p: run(root / p, p) for p in PROFILES}


@pytest.mark.parametrize("profile", PROFILES)
def test_stand_in_array_is_one_allocation_of_its_elements(costs, profile):
    # 512 float32 = 2048 B; array(code, bytearray(n)) would also leave an n-byte temporary
    assert 2048 <= costs[profile]["zeros512"] < 2048 + 1024


@pytest.mark.parametrize("profile", PROFILES)
def test_stand_in_in_place_add_writes_into_the_array(costs, profile):
    assert costs[profile]["iadd_same"] is True
    assert costs[profile]["int_iadd_float"] == "cannot cast output with casting rule"


@pytest.mark.parametrize("profile", PROFILES)
def test_stand_in_in_place_multiply_and_divide_write_into_the_arrays_storage(costs, profile):
    # ulab 5.1.1 / 6.7.3 / 6.12 ndarray_inplace_ams, ndarray_inplace_divide: into the view's
    # base, the uint8 operand read as is; nothing allocated for the result (the old stand-in's
    # ``*=`` made a new 2,048-byte array and left ``base`` as it was)
    c = costs[profile]
    assert c["imul_view"] == [[2.0] * 6, [0.5, 2.0, 1.0, 2.0, 1.5, 2.0],
                              [2.0, 2.0, 2.5, 2.0, 3.0, 2.0], [2.0] * 6]
    assert c["imul_value"] == 9.0
    assert c["imul_live"] < 256
    # the unix port boxes each float read or made (32-byte blocks): 3 per element (both
    # operands, the product), about 2 x 32 B for a scalar operand; an operation on 256 float
    # elements or more collects them at once (the board's C loop makes none); ``a -= a``
    # clears without reading (the old stand-in's zip left a tuple per element too)
    assert c["imul_garbage"] < 1024
    assert 100 * 32 <= c["small_garbage"] <= 100 * 3 * 32 + 512
    assert c["clear_garbage"] < 512 and c["clear_value"] == 0.0
    assert c["imul_broadcast"] == [[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]
    assert c["int_imul_float"] == "cannot cast output with casting rule"
    assert c["int_idiv"] == "results cannot be cast to specified type"
    assert c["int_imul"] == 42


def test_staging_rewrites_only_multiply_and_divide_augmented_assignments():
    src = "a += 1\nself.p[1:2, ::3] *= x / 2  # c\nv /= d\nn //= 2\n"
    assert budget_inplace.rewrite(src) == (
        "a += 1\nself.p[1:2, ::3] = _paw_imul(self.p[1:2, ::3], x / 2)  # c\n"
        "v = _paw_idiv(v, d)\nn //= 2\n")
    with pytest.raises(ValueError, match="x.py:1: a multi-line augmented assignment"):
        budget_inplace.rewrite("a *= (1 +\n     2)\n", "x.py")


@pytest.mark.parametrize("profile", PROFILES)
def test_mfcc_tables_hold_only_their_buffers(costs, profile):
    # window 512 + a pair's two frame buffers 1,024 + the window's power spectra 255 x 4 + mel
    # blocks 680 (10 dense blocks of neighbouring bands) + DCT 13x20 = 13,984 B of elements,
    # plus the stand-in ndarray objects (and the 14 views on the buffers)
    assert 13984 <= costs[profile]["mfcc_live"] < 22 * 1024


def test_force_model_heap_per_release(costs):
    # what backend.Model keeps on the GC heap: 4.4 tf.load(load_to_fb=True) nothing but its
    # object; 4.6 ml.Model(load_to_fb=True) the arena (align16(12,384) + 512) and the TFLM
    # resolver + interpreter (4,352 B); 5.0 ml.Model(path) also the weights, align32 + 31
    arena, resolver, weights = 12_384 + 512, 4_352, 99_256 + 8 + 31
    live = {p: costs[p]["model_live"] for p in PROFILES}
    assert [costs[p]["generation"] for p in PROFILES] == ["tf", "ml", "ml"]
    assert live["4.4"] < 2 * 1024
    assert arena + resolver <= live["4.6"] < arena + resolver + 3 * 1024
    assert weights <= live["5.0"] - live["4.6"] < weights + 1024


@pytest.mark.parametrize("profile", PROFILES)
def test_one_inference_keeps_only_its_output(costs, profile):
    # ml: the callable input gets a bytearray over the tensor (by reference), to_ndarray a view
    # of it, and the output is one small ndarray; tf: classify's list and result object. (The
    # stand-in's ``t *= k`` makes a new array and boxed floats: garbage the board does not
    # make, collected here; the unix port does not dispatch ``*=`` to a Python class.)
    assert costs[profile]["predict_live"] < 1024
