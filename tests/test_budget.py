"""tools.budget: the heap run on the real MicroPython interpreter, its failure messages, the
leak slope, and the compile / frame-buffer / flash rows, on small fixture boards."""
import json
from pathlib import Path

import pytest

from tools import budget, deploy

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"

# A fixture firmware: camera + microphone like board/main.py, holding KEEP bytes for good and
# LEAK bytes more every frame; counts audio callbacks and sends them when the run ends.
MAIN = """
import sensor, audio, gc
KEEP = bytearray(%d)
held = []
calls = [0]
def cb(pcm):
    calls[0] += 1
sensor.reset()
sensor.set_pixformat(sensor.GRAYSCALE)
sensor.set_framesize(sensor.HQVGA)
audio.init(channels=1, frequency=16000, gain_db=24, highpass=0.9883)
audio.start_streaming(cb)
while True:
    img = sensor.snapshot()
    img.scale(x_size=45, y_size=30)
    if %d:
        held.append(bytearray(%d))
"""


def fixture_flash(tmp_path, keep=0, leak=0, extra=""):
    board = tmp_path / "board"
    (board / "lib").mkdir(parents=True)
    (board / "main.py").write_text(MAIN % (keep, leak, leak) + extra)
    flash = tmp_path / "flash"
    deploy.stage(flash, board=board, chosen={})
    return board, flash


@pytest.fixture(scope="module")
def stubs(tmp_path_factory):
    return budget.compile_stubs(tmp_path_factory.mktemp("stubs"))


def _peak(tmp_path, keep, stubs):
    _, flash = fixture_flash(tmp_path, keep=keep)
    b = budget.Budget()
    run = budget.check_heap(b, flash, tmp_path, "4.4", 60, {}, stubs)
    assert run.clean and run.report["frames"] == 60
    (_, item, value, limit, state, note), = b.rows
    assert limit == "183.0 kB" and "stand-ins" in note
    return float(value.split()[0]) * 1024, state


def test_heap_peak_counts_what_board_code_keeps(tmp_path, stubs):
    small, state = _peak(tmp_path / "a", 1_000, stubs)
    big, _ = _peak(tmp_path / "b", 50_000, stubs)
    assert state == "ok"
    # the 1 KiB steps of the bisection bound the difference; the PCM buffer (1 KiB) is in both
    assert 49_000 - 1024 <= big - small <= 49_000 + 2048
    assert 1_000 + 1024 <= small <= 16 * 1024


def test_oversized_buffer_fails_naming_the_allocation(tmp_path, stubs):
    _, flash = fixture_flash(tmp_path, extra="\n")
    (flash / "main.py").write_text("import sensor\nBIG = bytearray(200_000)\n"
                                   + (flash / "main.py").read_text())
    b = budget.Budget()
    budget.check_heap(b, flash, tmp_path, "4.6", 20, {}, stubs)
    assert b.failed
    assert "allocating 200000 bytes at main.py:2" in b.failed[0]


def test_audio_blocks_and_impacts_follow_the_virtual_clock(tmp_path, stubs):
    _, flash = fixture_flash(tmp_path)
    run = budget.run_board(flash, "4.4", 400 * 1024, 430, {}, impact_blocks=20, stubs=stubs)
    # 430 frames at 43 FPS = 10 s = 312 blocks of 32 ms; an impact every 20 blocks
    assert run.clean
    assert 310 <= run.report["blocks"] <= 313
    assert run.report["impacts"] == run.report["blocks"] // 20


def test_leak_slope_sees_a_leak_and_flat_heap(tmp_path, stubs):
    _, flash = fixture_flash(tmp_path / "flat")
    slope, run = budget.leak_slope(flash, "4.4", 500, {}, stubs, samples=10)
    assert abs(slope) < 0.5
    _, leaky = fixture_flash(tmp_path / "leaky", leak=40)
    slope, run = budget.leak_slope(leaky, "4.4", 500, {}, stubs, samples=10)
    # 40 B bytearray + its object and list slot, in 32-byte blocks of the 64-bit port
    assert 40 <= slope <= 160


def test_positional_scale_is_rejected_on_46(tmp_path, stubs):
    _, flash = fixture_flash(tmp_path)
    run = budget.run_board(flash, "4.6", 400 * 1024, 5, {}, stubs=stubs)
    assert not run.clean
    assert "unexpected keyword argument 'x_size'" in run.failure()


def test_compile_row_fails_on_syntax_micropython_lacks(tmp_path):
    board, _ = fixture_flash(tmp_path)
    (board / "lib" / "bad.py").write_text("match 1:\n    case 1:\n        pass\n")
    b = budget.Budget()
    budget.check_compile(b, board, tmp_path)
    assert [r[1] for r in b.rows if r[4] == "OVER"] == ["lib/bad.py"]


@pytest.mark.skipif(not SHARED.is_dir(), reason="../shared (reference models) is absent")
def test_frame_buffer_rows_use_tflm_arena(tmp_path):
    flash = tmp_path / "flash"
    deploy.stage(flash, chosen={t: REPO / "models" / "reference" / ("%s.json" % t)
                                for t in ("force", "terrain")})
    facts = budget.model_facts(flash)
    force = facts["/models/Model_30x45_0.tflite"]
    assert force["input_shape"] == [1, 30, 45, 1] and 12_000 < force["arena"] < 13_500
    b = budget.Budget()
    budget.check_fb(b, "4.4", facts, flash / "models", loads_to_fb=True)
    budget.check_fb(b, "4.6", facts, flash / "models", loads_to_fb=True)
    rows = {r[1]: r for r in b.rows}
    stack44 = 45 * 30 + 99_224 + 3_128 + force["arena"] + 1024
    assert rows["fb_alloc, profile 4.4"][2] == budget.kb(stack44)
    assert rows["fb_alloc, profile 4.6"][2] == budget.kb(45 * 30 + 99_224 + 3_128)
    assert rows["fb_alloc, profile 4.6"][3] == budget.kb(76 * 1024 + 400 * 1024 - 38_400)
    assert not b.failed
    meta = json.loads((flash / "models" / "terrain.json").read_text())
    assert budget.acceptable_terrain(flash) and meta["features"]["sample_rate"] == 22050
