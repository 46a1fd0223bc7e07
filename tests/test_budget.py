"""tools.budget: the heap run on the real MicroPython interpreter, its failure messages, the
leak slope, and the compile / frame-buffer / flash rows, on small fixture boards."""
import json
from pathlib import Path

import pytest

from tools import budget, deploy

REPO = Path(__file__).resolve().parents[1]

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


def _rows(b, profile):
    return {r[1].split(", profile")[0]: r for r in b.rows if r[1].endswith("profile " + profile)}


#: the fixtures' heap scans: every KiB within 4 KiB of the board's heap, every 8 KiB under it
#: (refined KiB by KiB at the failure), so that a fixture run is a few seconds
SCAN = {"margin": 4 * 1024, "step": 8, "workers": 2}


def _peak(tmp_path, keep, stubs, profile="4.4"):
    _, flash = fixture_flash(tmp_path, keep=keep)
    b = budget.Budget()
    run = budget.check_heap(b, flash, tmp_path, profile, 60, {}, stubs, **SCAN)
    assert run.clean and run.report["frames"] == 60
    (_, item, value, limit, state, note) = _rows(b, profile)["heap clean from"]
    assert limit == budget.kb(budget.limits(profile)["heap"]) and "stand-ins" in note
    assert "bisection" in note
    return float(value.split()[0]) * 1024, state


def _holes(*spans):
    """A heap predicate that passes from 100 KiB up except in ``spans`` (KiB, inclusive)."""
    bad = {k for lo, hi in spans for k in range(lo, hi + 1)}
    calls = []

    def passes(n):
        calls.append(n)
        return n >= 100 * 1024 and n // 1024 not in bad
    return passes, calls


def test_scan_reports_the_heap_from_which_every_kib_passes_where_bisection_does_not():
    kib = 1024
    top = 150 * kib + 768                       # the board's heap is no KiB multiple
    passes, calls = _holes((120, 121), (135, 135))
    low, fail = budget.clean_from(passes, top)
    assert (low, fail) == (136 * kib, 135 * kib)
    assert calls == [top] + [k * kib for k in range(150, 134, -1)]
    # bisection over the same predicate lands under both holes: 135 and 121 KiB fail above it
    assert budget.bisect(passes, 0, 150) == 100 * kib
    # two runs at a time: the same answer, at most one run past the failure
    passes, calls = _holes((120, 121), (135, 135))
    assert budget.clean_from(passes, top, workers=2) == (136 * kib, 135 * kib)
    assert len(calls) <= 17 + 1
    # a hole at the board's heap itself: no figure
    passes, _ = _holes((150, 150))
    assert budget.clean_from(passes, top) == (None, top)
    assert not budget.window_holds(None, top, top)
    # the gate's window: the board's heap and every KiB multiple down to 16 KiB under it
    assert budget.MARGIN == 16 * kib
    passes, _ = _holes((134, 134))          # 134 KiB is under 150.75 - 16 KiB: outside
    low, fail = budget.clean_from(passes, top)
    assert (low, fail) == (135 * kib, 134 * kib) and budget.window_holds(low, fail, top)
    passes, _ = _holes((135, 135))          # the lowest KiB inside the window
    assert not budget.window_holds(*budget.clean_from(passes, top), top)


def test_scan_strides_under_the_fine_window_find_wide_holes_and_can_miss_narrow_ones():
    kib = 1024
    top = 150 * kib + 768
    passes, calls = _holes((122, 127))      # 6 KiB wide: a stride of 4 lands in it
    assert budget.clean_from(passes, top, fine=8 * kib, step=4) == (128 * kib, 127 * kib)
    assert len(calls) < 1 + 150 - 127       # fewer runs than the KiB by KiB scan
    passes, _ = _holes((135, 135))          # 1 KiB wide, under the window: stepped over
    assert budget.clean_from(passes, top, fine=8 * kib, step=4) == (100 * kib, 99 * kib)
    passes, _ = _holes((145, 145))          # inside the window: found
    assert budget.clean_from(passes, top, fine=8 * kib, step=4) == (146 * kib, 145 * kib)


# A fixture whose run fails in a band of heap sizes just under the board's heap and passes
# above and below it, as a fragmentation hole does: -X heapsize read back from the GC total.
HOLE = """
import gc
_n = (gc.mem_free() + gc.mem_alloc()) * 256 // 253
if %d <= _n < %d:
    raise MemoryError("hole at heapsize %%d" %% _n)
"""


def test_a_hole_under_the_boards_heap_fails_the_gate_and_sets_the_figure(tmp_path, stubs):
    _, flash = fixture_flash(tmp_path)
    total = budget.limits("4.4")["heap"]
    first = budget.run_board(flash, "4.4", 4 * total, 2, {}, stubs=stubs)
    probe = budget.probe_flash(tmp_path, first.report["stubs"])
    stub_need, _ = budget.min_heap(probe, "4.4", 2, {}, total, stubs)
    board = total + stub_need
    # heaps board - 6.5 KiB .. board - 3.5 KiB fail: the KiB multiples 3, 4 and 5 KiB under
    # the board's 178.75 KiB (plus the stand-ins' share)
    (flash / "main.py").write_text(HOLE % (board - 6656, board - 3584)
                                   + (flash / "main.py").read_text())
    b = budget.Budget()
    run = budget.check_heap(b, flash, tmp_path, "4.4", 20, {}, stubs)
    assert run.clean                                    # the board's own heap passes
    rows = _rows(b, "4.4")
    clean = rows["heap clean from"]
    assert clean[2] == "176.0 kB" and clean[4] == "ok"
    assert "175.0 kB fails" in clean[5]
    bisected = float(clean[5].split("bisection ")[1].split()[0])
    assert bisected < 100                               # the bisection never saw the hole
    gate = rows["runs at every KiB of a 162.8-178.8 kB heap"]
    assert gate[4] == "OVER" and "at 175.0 kB (3.8 kB under the board's heap): MemoryError: " \
        "hole at heapsize" in gate[5]
    assert rows["runs in the 178.8 kB heap"][4] == "ok"
    verdict, = b.verdicts(["4.4"])
    assert "CANNOT SERVE" in verdict and "runs at every KiB" in verdict


def test_limits_come_from_the_profiles():
    # one source: host_emulator/profiles.py and the emulator's HeapModel / FrameBufferModel
    assert budget.PROFILES == ("4.4", "4.6", "5.0")
    assert [budget.limits(p)["heap"] for p in budget.PROFILES] == [183_040, 371_072, 369_024]
    assert [budget.limits(p)["largest"] for p in budget.PROFILES] == [183_040, 276_096, 276_096]
    assert budget.limits("5.0")["pool"] and budget.limits("5.0")["region"] == 476 * 1024 - 3196
    assert not hasattr(budget, "FB_ALLOC") and not hasattr(budget, "HEAP_LIMIT")


def test_heap_peak_counts_what_board_code_keeps(tmp_path, stubs):
    small, state = _peak(tmp_path / "a", 1_000, stubs)
    big, _ = _peak(tmp_path / "b", 50_000, stubs)
    assert state == "ok"
    # the 1 KiB steps of the bisection bound the difference; the PCM buffer (1 KiB) is in both
    assert 49_000 - 1024 <= big - small <= 49_000 + 2048
    assert 1_000 + 1024 <= small <= 16 * 1024


def test_buffer_within_the_split_heap_total_but_no_area_cannot_be_served(tmp_path, stubs):
    # 300 kB: less than the 371 kB of the 4.6 heap, more than its largest (276K) area
    _, flash = fixture_flash(tmp_path, extra="\n")
    main = (flash / "main.py").read_text().replace("x_size=45, y_size=30", "x_scale=0.1875")
    (flash / "main.py").write_text("import sensor\nBIG = bytearray(300_000)\n" + main)
    b = budget.Budget()
    budget.check_heap(b, flash, tmp_path, "4.6", 20, {}, stubs, **SCAN)
    rows = _rows(b, "4.6")
    assert rows["heap clean from"][4] == "ok"                      # the sum would hold it
    split = rows["runs in the 32K+63K+276K split heap"]
    assert split[4] == "OVER" and "allocating 300000 bytes at main.py:2" in split[5]
    assert rows["largest block needed"][4] == "OVER"
    verdict, = b.verdicts(["4.6"])
    assert verdict.startswith("profile 4.6 (OpenMV v4.5.6-v4.7.x") and "CANNOT SERVE" in verdict
    assert "allocating 300000 bytes" in verdict


def test_oversized_buffer_fails_naming_the_allocation(tmp_path, stubs):
    _, flash = fixture_flash(tmp_path, extra="\n")
    (flash / "main.py").write_text("import sensor\nBIG = bytearray(200_000)\n"
                                   + (flash / "main.py").read_text())
    b = budget.Budget()
    budget.check_heap(b, flash, tmp_path, "4.4", 20, {}, stubs, **SCAN)
    assert b.failed and set(b.unserved) == {"4.4"}
    assert "allocating 200000 bytes at main.py:2" in b.failed[0]


MODEL_MAIN = """
import omv, ml, sensor
if omv.version_major >= 5:
    M = ml.Model("models/force.tflite")                   # v5.0.0: no load_to_fb
else:
    M = ml.Model("models/force.tflite", load_to_fb=True)  # v4.5.6-v4.8.x
sensor.reset()
sensor.set_pixformat(sensor.GRAYSCALE)
sensor.set_framesize(sensor.HQVGA)
while True:
    sensor.snapshot()
"""


def test_force_model_weights_are_in_the_50_heap_figures(tmp_path, stubs):
    # the old assumption (models load to the frame buffer on every ml release) would give
    # 4.6 and 5.0 the same heap figure; on 5.0 the 99,256-byte weights are on the GC heap
    board = tmp_path / "board"
    (board / "lib").mkdir(parents=True)
    (board / "main.py").write_text(MODEL_MAIN)
    flash = tmp_path / "flash"
    deploy.stage(flash, board=board, chosen={})
    (flash / "models").mkdir(exist_ok=True)
    (flash / "models" / "force.tflite").write_bytes(        # the pixel model's 99,256 B
        (REPO / "models" / "pixels" / "force.tflite").read_bytes())
    facts = budget.model_facts(flash)
    peaks = {}
    for profile in ("4.6", "5.0"):
        b = budget.Budget()
        run = budget.check_heap(b, flash, tmp_path / profile, profile, 20, facts, stubs, **SCAN)
        assert run.clean and run.report["pool"] == {}
        rows = _rows(b, profile)
        peaks[profile] = float(rows["heap clean from"][2].split()[0]) * 1024
        if profile == "5.0":
            assert rows["model weights on the heap"][2] == budget.kb(99_256 + 31 + 8)
            assert float(rows["largest block needed"][2].split()[0]) * 1024 >= 99_295
        else:
            assert "model weights on the heap" not in rows
    # align32(99,256) + 31 in 16-byte blocks; 1 KiB bisection steps, and the 5.0 stand-in's
    # labels attempt (ml/model.py@v5.0.0 opens models/force.txt) on the 64-bit port
    weights = 99_296
    assert weights - 2048 <= peaks["5.0"] - peaks["4.6"] <= weights + 4096


def test_stand_in_facts_must_agree_with_the_profiles(tmp_path):
    budget.check_stub_profiles()
    copy = tmp_path / "mpstubs"
    for name in budget.PROFILES:
        (copy / name).mkdir(parents=True)
        (copy / name / "_profile.py").write_text(
            (budget.STUBS / name / "_profile.py").read_text())
    text = (copy / "5.0" / "_profile.py").read_text().replace("(5, 0, 0)", "(4, 8, 1)")
    (copy / "5.0" / "_profile.py").write_text(text)
    with pytest.raises(deploy.DeployError, match="5.0/_profile.py: VERSION = \\(4, 8, 1\\), "
                       "host_emulator/profiles.py 5.0.version = \\(5, 0, 0\\)"):
        budget.check_stub_profiles(copy)


def test_carved_areas_refuse_what_one_heap_takes(tmp_path, stubs):
    # boot.py carves the free heap into the 4.6 areas (run here with the 4.4 stand-ins, whose
    # Image.scale the fixture uses): a 70 kB buffer fits the 276K area, not a 60K one
    _, flash = fixture_flash(tmp_path)
    (flash / "main.py").write_text("import sensor\nBIG = bytearray(70_000)\n"
                                   + (flash / "main.py").read_text())
    heap = 1024 * 1024
    fits = budget.run_board(flash, "4.4", heap, 5, {}, stubs=stubs,
                            layout={"areas": [32_000, 62_976, 276_096]})
    assert fits.clean and fits.report["layout"] == {"areas": [32_000, 62_976, 276_096]}
    small = budget.run_board(flash, "4.4", heap, 5, {}, stubs=stubs,
                             layout={"areas": [32_000, 62_976, 60_000]})
    assert not small.clean and "allocating 70000 bytes" in small.failure()
    chopped = budget.run_board(flash, "4.4", heap, 5, {}, stubs=stubs, layout={"chop": 64_000})
    assert not chopped.clean and "allocating 70000 bytes" in chopped.failure()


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


def test_frame_buffer_and_pool_rows_per_release(tmp_path):
    flash = tmp_path / "flash"
    deploy.stage(flash)                                  # the shipped force + terrain models
    facts = budget.model_facts(flash)
    force = facts["/models/force.tflite"]
    # the shipped force model (the product): tile-flow, 96 inputs, 44,208 B (0fd88c8)
    assert force["input_shape"] == [1, 96] and force["len"] == 44_208
    models = sum(f["len"] for f in facts.values())
    frames3 = 3 * (240 * 160 * 2 + 32)
    b = budget.Budget()
    for profile in budget.PROFILES:
        budget.check_fb(b, profile, facts, loads_to_fb=True, buffers=3)
    budget.check_fb(b, "5.0", facts, loads_to_fb=True, buffers=3,
                    pooled={"/models/force.tflite": force["len"]})
    rows = [r for r in b.rows if r[0] == "frame buffer"]
    by = {r[1]: r for r in rows[:6]}
    assert by["3 x 240x160 buffers, profile 4.4"][2] == budget.kb(frames3)
    # 4.4: models on fb_alloc, the larger of the frame copy (38,400) and the tf arena per call
    scratch44 = max(240 * 160, force["arena"] + 1024)
    assert by["fb_alloc, profile 4.4"][2] == budget.kb(models + scratch44)
    assert by["fb_alloc, profile 4.4"][3] == budget.kb(500 * 1024 - frames3)
    assert by["fb_alloc, profile 4.6"][2] == budget.kb(models + 240 * 160)
    assert by["fb_alloc, profile 4.6"][3] == budget.kb(476 * 1024 - frames3)
    # 5.0: ml.Model(path) ignores load_to_fb; the pool holds the buffers (+ their queues)
    assert by["pool, profile 5.0"][2] == budget.kb(240 * 160)
    assert by["pool, profile 5.0"][3] == budget.kb(476 * 1024 - 3196 - frames3 - 56)
    assert rows[-1][2] == budget.kb(force["len"] + 240 * 160)     # weights pushed to the pool
    assert not b.failed


def test_frame_buffer_overrun_names_the_release(tmp_path):
    facts = {"/models/huge.tflite": {"len": 300_000, "arena": 10_000, "input_shape": [1, 13],
                                     "output_shape": [1, 3]}}
    b = budget.Budget()
    budget.check_fb(b, "4.4", facts, loads_to_fb=True, buffers=3)
    budget.check_fb(b, "4.6", facts, loads_to_fb=True, buffers=3)
    assert set(b.unserved) == {"4.4", "4.6"}
    assert any("does not fit" in why for why in b.unserved["4.6"])


def test_terrain_sidecar_made_acceptable_for_the_memory_run(tmp_path):
    flash = tmp_path / "flash"
    deploy.stage(flash)
    meta = json.loads((flash / "models" / "terrain.json").read_text())
    note = budget.acceptable_terrain(flash)
    if meta.get("features", {}).get("sample_rate") == 16000:
        assert note is None
    else:
        assert note and "contract-1 features" in note


def test_loop_failure_names_only_the_faults_that_have_a_text():
    # a status between faults carries loop_errors with an empty fault text: "8 loop error(s):
    # ; audio: MemoryError" read as two faults
    from types import SimpleNamespace as Msg
    status = [Msg(kind="status", loop_errors=3, faults=0, fault_text=""),
              Msg(kind="status", loop_errors=8, faults=0, fault_text="audio: MemoryError")]
    run = budget.Run(200 * 1024, 0, {"frames": 430}, "", status)
    assert not run.clean and run.failure() == "8 loop error(s): audio: MemoryError"


def test_split_heap_window_fails_a_block_that_fits_the_area_only_at_the_boards_size(
        tmp_path, stubs):
    # 266,000 B fit the 276K area (276,096 B usable) as the board has it, not 10 KiB less
    _, flash = fixture_flash(tmp_path, extra="\n")
    main = (flash / "main.py").read_text().replace("x_size=45, y_size=30", "x_scale=0.1875")
    (flash / "main.py").write_text("import sensor\nBIG = bytearray(266_000)\n" + main)
    b = budget.Budget()
    run = budget.check_heap(b, flash, tmp_path, "4.6", 5, {}, stubs, **SCAN)
    assert run.clean
    rows = _rows(b, "4.6")
    assert rows["runs in the 32K+63K+276K split heap"][4] == "ok"
    less = rows["runs in the 32K+63K+276K split heap with 1-4 KiB less in the 276K area"]
    assert less[4] == "ok"                      # SCAN's 4 KiB margin: still room
    b = budget.Budget()
    budget.check_heap(b, flash, tmp_path, "4.6", 5, {}, stubs, margin=16 * 1024, step=8,
                      workers=2)
    less = _rows(b, "4.6")["runs in the 32K+63K+276K split heap with 1-16 KiB less in the "
                           "276K area"]
    assert less[4] == "OVER" and "KiB less: MemoryError: memory allocation failed, " \
        "allocating 266000 bytes at main.py:2" in less[5]


def test_mpy_heap_runs_import_the_compiled_lib_and_not_the_source(tmp_path, stubs):
    # budget --mpy: the staged lib/*.py become .mpy, which the unix port imports as the board
    # does (bytecode only); a module that would fail as source runs from its .mpy
    _, flash = fixture_flash(tmp_path)
    main = flash / "main.py"
    main.write_text("import held_lib\n" + main.read_text())
    (flash / "lib" / "held_lib.py").write_text("X = bytearray(3000)\n")
    budget.compile_lib(flash)
    assert sorted(p.name for p in (flash / "lib").iterdir()) == ["held_lib.mpy"]
    assert (flash / "lib" / "held_lib.mpy").read_bytes()[:4] == b"M\x06\x00\x1f"
    run = budget.check_heap(budget.Budget(), flash, tmp_path, "4.4", 30, {}, stubs, **SCAN)
    assert run.clean and run.report["frames"] == 30
    (flash / "lib" / "held_lib.mpy").unlink()           # the import is what the run needs
    run = budget.check_heap(budget.Budget(), flash, tmp_path / "b", "4.4", 30, {}, stubs, **SCAN)
    assert not run.clean
