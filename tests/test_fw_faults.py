"""The fault set (board/lib/faults.py, docs/firmware.md "Faults"): bits, one text per bit or
per key, newest first, cut to the status field's 60 characters."""
import os

import pytest

from host_emulator import boardlib, runtime
from tools.pawlink.protocol import FAULT_BITS, fault_names

BOARD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "board")


@pytest.fixture(scope="module")
def F():
    return boardlib.load("faults", flash=BOARD, device=runtime.Device("4.6"))


def test_the_bits_and_names_are_the_documented_ones(F):
    """The host names a bit by its constant in board/lib/faults.py (no table on the board)."""
    assert list(FAULT_BITS) == [
        (0x001, "config"), (0x002, "force_model"), (0x004, "terrain_model"), (0x008, "camera"),
        (0x010, "microphone"), (0x020, "loop"), (0x040, "audio_overrun"), (0x080, "heap"),
        (0x100, "firmware"), (0x200, "watchdog")]
    assert (F.CONFIG, F.FORCE_MODEL, F.TERRAIN_MODEL, F.CAMERA, F.MICROPHONE, F.LOOP,
            F.AUDIO_OVERRUN, F.HEAP, F.FIRMWARE, F.WATCHDOG) == tuple(1 << i for i in range(10))
    assert fault_names(0) == [] and fault_names(0x3FF) == [n for _, n in FAULT_BITS]
    assert fault_names(F.HEAP | F.CONFIG | 0x400) == ["config", "heap"]
    assert not hasattr(F, "NAMES") and not hasattr(F, "names")     # host-only: off the board


def test_the_newest_text_comes_first_and_the_same_text_again_changes_nothing(F):
    f = F.Faults()
    assert f.bits == 0 and f.text() == ""
    f.set(F.CAMERA, "camera: timeout")
    f.set(F.HEAP, "heap: 9000 B free")
    assert f.text() == "heap: 9000 B free; camera: timeout"
    f.set(F.CAMERA, "camera: timeout")          # unchanged: stays where it is
    assert f.text() == "heap: 9000 B free; camera: timeout"
    f.set(F.CAMERA, "camera: no sensor")        # a new text is news
    assert f.text() == "camera: no sensor; heap: 9000 B free"
    assert f.bits == F.CAMERA | F.HEAP


def test_a_text_set_again_after_its_bit_cleared_comes_back(F):
    f = F.Faults()
    f.set(F.CAMERA, "camera: timeout")
    f.set(F.HEAP, "heap: low")
    f.clear(F.CAMERA)
    assert f.bits == F.HEAP and f.text() == "heap: low"
    f.set(F.CAMERA, "camera: timeout")
    assert f.bits == F.CAMERA | F.HEAP and f.text() == "camera: timeout; heap: low"


def test_a_bit_with_keys_stays_set_until_its_last_key_clears(F):
    f = F.Faults()
    f.set(F.LOOP, "force: ValueError x", "force")
    f.set(F.LOOP, "terrain: OSError 5", "terrain")
    f.set(F.CONFIG, "config.json: not valid JSON")
    assert f.text(100) == "config.json: not valid JSON; terrain: OSError 5; force: ValueError x"
    f.clear(F.LOOP, "terrain")
    assert f.bits == F.LOOP | F.CONFIG
    assert f.text() == "config.json: not valid JSON; force: ValueError x"
    f.clear(F.LOOP, "status")                   # a key it does not have: nothing changes
    assert f.bits == F.LOOP | F.CONFIG
    f.clear(F.LOOP, "force")
    assert f.bits == F.CONFIG and f.text() == "config.json: not valid JSON"
    f.set(F.LOOP, "a", "force")
    f.set(F.LOOP, "b", "terrain")
    f.clear(F.LOOP)                              # no key: every text of the bit
    assert f.bits == F.CONFIG and f.text() == "config.json: not valid JSON"


def test_clearing_one_bit_leaves_the_others_and_an_unset_bit_is_a_no_op(F):
    f = F.Faults()
    f.set(F.HEAP, "heap: low")
    f.set(F.CAMERA, "camera: timeout")
    f.clear(F.MICROPHONE)
    f.clear(F.MICROPHONE, "x")
    assert f.bits == F.HEAP | F.CAMERA and f.text() == "camera: timeout; heap: low"
    f.clear(F.HEAP, "x")                         # a bit set without keys has none to match
    assert f.bits == F.HEAP | F.CAMERA and f.text() == "camera: timeout; heap: low"
    f.clear(F.HEAP)
    assert f.bits == F.CAMERA and f.text() == "camera: timeout"


def test_the_text_is_cut_to_60_characters_or_the_limit(F):
    f = F.Faults()
    f.set(F.CONFIG, "c" * 40)
    f.set(F.CAMERA, "k" * 40)
    assert f.text() == "k" * 40 + "; " + "c" * 18
    assert len(f.text()) == 60
    assert f.text(5) == "kkkkk" and f.text(200) == "k" * 40 + "; " + "c" * 40
