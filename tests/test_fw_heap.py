"""Heap use of board code and of the ulab stand-in on the real MicroPython interpreter (unix
port, tools/mpstubs): what the budget's heap run (docs/budget.md) is made of, piece by piece.
``new``: bytes allocated with the collector off (garbage included); ``live``: bytes still held
after a collection."""
import pytest

from tests.helpers import run_board_micropython

SCRIPT = """
import gc, json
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
    return gc.mem_alloc() - m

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
out["mfcc_live"] = live(lambda: mfcc.MFCC())
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def costs(tmp_path_factory):
    return run_board_micropython(tmp_path_factory.mktemp("heap"), SCRIPT, heap="1M")


def test_stand_in_array_is_one_allocation_of_its_elements(costs):
    # 512 float32 = 2048 B; array(code, bytearray(n)) would also leave an n-byte temporary
    assert 2048 <= costs["zeros512"] < 2048 + 1024


def test_stand_in_in_place_add_writes_into_the_array(costs):
    assert costs["iadd_same"] is True
    assert costs["int_iadd_float"] == "cannot cast output with casting rule"


def test_mfcc_tables_hold_only_their_buffers(costs):
    # window 512 + mel weights 478 + DCT 13x20 + 2x20 floats = 5,160 B of elements, plus the
    # stand-in ndarray objects; 20 per-band weight arrays (as before) held 11 kB
    assert 5160 <= costs["mfcc_live"] < 8 * 1024
