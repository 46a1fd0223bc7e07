"""The paw never goes dark (issue 12, point 2): bad files at boot, failing tasks, the watchdog.

Each case runs the real firmware under the emulator on a staged flash that a test spoils; the
invariant is the issue's: the board keeps talking (hello, a status every second naming the
fault) and the task the fault does not touch keeps streaming. The parsing code also runs on the
real MicroPython unix port at the board's 183K heap, where a file too big for the heap raises
MemoryError (the emulator's heap model does not see board code's own objects).
"""
import json
from pathlib import Path

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from tests.helpers import MICROPYTHON, run_board_micropython
from tests.pixel_models import stage_pixels
from tools import emulate

REPO = Path(__file__).resolve().parents[1]
BOARD = str(REPO / "board")
SHARED = REPO.parent / "shared"
pytestmark = pytest.mark.skipif(not (SHARED / "reference_models").exists(),
                                reason="../shared/reference_models is absent")
PROFILES = ("4.4", "4.6", "5.0")


def _board(name):
    return boardlib.load(name, flash=BOARD, device=runtime.Device("4.4"))


F = _board("faults")


def staged(tmp_path, config=None, pixels=False):
    """The flash of ``tools.emulate.stage`` (``pixels``: with models/pixels' force model)."""
    (tmp_path / "flash").mkdir()
    flash, _ = (stage_pixels if pixels else emulate.stage)(str(tmp_path / "flash"), config)
    return Path(flash)


def sidecar(flash, task):
    return json.loads((flash / "models" / (task + ".json")).read_text())


INF = float("inf")


def write_sidecar(flash, task, contract):
    """As JSON, with infinities as 1e999 (what a number too big for a float parses to; JSON has
    no literal for them, and MicroPython's json refuses Python's "Infinity")."""
    text = json.dumps(contract).replace("-Infinity", "-1e999").replace("Infinity", "1e999")
    (flash / "models" / (task + ".json")).write_text(text)


def edit_sidecar(flash, task, edit):
    c = sidecar(flash, task)
    edit(c)
    write_sidecar(flash, task, c)


def run(flash, profile="4.4", seconds=3.0, rx=None):
    result, rec, _ = emulate.run(profile, seconds=seconds, flash=str(flash), rx=rx)
    assert result.exit_code == 0, result.error
    return result, rec


def talks(rec, seconds):
    """Hello at boot and a status every second from the first one on."""
    assert rec.of("hello"), "no hello"
    status = rec.of("status")
    assert len(status) >= int(seconds) - 1, [m.t_device_us for m in status]
    return status[-1]


# -- config.json ------------------------------------------------------------------------------

@pytest.mark.parametrize("raw, text", [
    (b'{"status_ms": 1000, "mode": "\xff\xfe"}', "config.json: not UTF-8"),
    (b"\x00\x9c\xff" * 100, "config.json: not UTF-8"),
    (b'{"status_ms": 1000000000000}', "config.json: status_ms must be in 100..10000"),
    (b'{"detector": {"ratio": 1e999}}', "config.json: detector.ratio must be in 1.0..1000.0"),
    (b'{"watchdog_ms": 40000}', "config.json: watchdog_ms must be in 1000..32000"),
    (b" " * 5000, "config.json: 5000 bytes, at most 4096"),
])
def test_a_bad_config_is_a_fault_and_both_tasks_run(tmp_path, raw, text):
    flash = staged(tmp_path)
    (flash / "config.json").write_bytes(raw)
    _, rec = run(flash, "4.6")
    last = talks(rec, 3)
    assert last.faults == F.CONFIG and last.fault_text == text
    assert len(rec.of("force")) > 80 and rec.of("terrain")


def test_config_ranges_cover_every_number():
    cfg = _board("paw_config")

    def numbers(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from numbers(v, prefix + k + ".")
            elif isinstance(v, (int, float)) and not isinstance(v, bool):
                yield prefix + k
    assert sorted(numbers(cfg.DEFAULTS)) == sorted(cfg.RANGES)
    for path, (lo, hi) in cfg.RANGES.items():
        keys = path.split(".")
        for value, ok in ((lo, True), (hi, True), (hi * 2, False), (lo - 1, path == "watchdog_ms"
                                                                    and lo - 1 == 0)):
            doc = value
            for k in reversed(keys):
                doc = {k: doc}
            c, problem = cfg.parse(json.dumps(doc))
            assert (problem is None) == ok, (path, value, problem)


# -- sidecars ---------------------------------------------------------------------------------

BAD_SIDECARS = [
    ("force", lambda c: c["input"].update(shape="1x30x45x1"), "input.shape must be a list"),
    ("force", lambda c: c["input"].update(shape=1350), "input.shape must be a list"),
    ("force", lambda c: c["input"].update(shape=[1, "30", 45, 1]), "input.shape must be a list"),
    # the pixel model's (models/pixels) input size follows input.resize; the shipped tile-flow
    # model's follows its tile grid
    ("force/pixels", lambda c: c["input"]["resize"].update(width=46),
     "input.shape must be [1, 30, 46"),
    ("force", lambda c: c["input"]["tile_flow"].update(tiles=[6, 7]),
     "input.shape must be [1, 84] (input.tile_flow"),
    ("force", lambda c: c["output"]["scaling"]["max"].__setitem__(0, INF),
     "output.scaling.max[0] is not finite"),
    ("force", lambda c: c.update(provenance=[]), "provenance must be an object"),
    ("force", lambda c: c.update(model_bytes=5), "force.tflite: "),
    ("terrain", lambda c: c["output"].update(labels=["x" * 20] * 8),
     "labels take 168 B, the hello has room for 120"),
    ("terrain", lambda c: c["output"].update(labels=[1, 2, 3, 4, 5, 6]),
     "output.labels must be strings"),
    ("terrain", lambda c: c["output"].update(labels=["a", "b", "c"]),
     "model has 6 outputs, sidecar 3"),
    ("terrain", lambda c: (c["features"].update(n_mfcc=12),
                           c["features"]["standardise"].update(mean=[0.0] * 12, std=[1.0] * 12)),
     "input.shape must be [1, 12] (features.n_mfcc)"),
    ("terrain", lambda c: (c["features"].update(n_mfcc=12), c["input"].update(shape=[1, 12]),
                           c["features"]["standardise"].update(mean=[0.0] * 12, std=[1.0] * 12)),
     "terrain.tflite: input has 13 values, sidecar says 12"),
    ("terrain", lambda c: c["features"].update(n_fft=1 << 20), "features.n_fft must be one of"),
    ("terrain", lambda c: c["features"]["standardise"]["mean"].__setitem__(3, -INF),
     "features.standardise.mean[3] is not finite"),
]


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
@pytest.mark.parametrize("task, edit, why", BAD_SIDECARS)
def test_a_bad_sidecar_is_a_model_fault_and_the_other_task_runs(tmp_path, profile, task, edit,
                                                                why):
    task, _, pixels = task.partition("/")
    flash = staged(tmp_path, pixels=bool(pixels))
    edit_sidecar(flash, task, edit)
    _, rec = run(flash, profile)
    last = talks(rec, 3)
    bit = F.FORCE_MODEL if task == "force" else F.TERRAIN_MODEL
    assert last.faults == bit, last.fault_text
    assert why in last.fault_text, last.fault_text
    hello = rec.of("hello")[0]
    assert task not in hello.models
    if task == "force":
        assert rec.of("force") == [] and rec.of("terrain")
    else:
        assert len(rec.of("force")) > 80 and rec.of("terrain") == []


def force_model_with_outputs(n):
    """The shipped force model with its last layer cut to ``n`` outputs (a flatbuffer edit)."""
    import flatbuffers
    from tflite_micro.python.tflite_micro import runtime as rt
    m = rt.convert_bytearray_to_object(bytearray((REPO / "models" / "force.tflite").read_bytes()))
    sub = m.subgraphs[0]
    last = sub.operators[-1]
    out, weights, bias = int(last.outputs[0]), int(last.inputs[1]), int(last.inputs[2])
    k = int(sub.tensors[weights].shape[1])
    sub.tensors[weights].shape = np.array([n, k], np.int32)
    m.buffers[sub.tensors[weights].buffer].data = m.buffers[sub.tensors[weights].buffer].data[
        :4 * n * k]
    sub.tensors[bias].shape = np.array([n], np.int32)
    m.buffers[sub.tensors[bias].buffer].data = m.buffers[sub.tensors[bias].buffer].data[:4 * n]
    sub.tensors[out].shape = np.array([1, n], np.int32)
    b = flatbuffers.Builder(0)
    b.Finish(m.Pack(b), file_identifier=b"TFL3")
    return bytes(b.Output())


def put_model(flash, task, data):
    import hashlib
    c = sidecar(flash, task)
    (flash / "models" / c["model"]).write_bytes(data)
    c["sha256"] = hashlib.sha256(data).hexdigest()
    c["model_bytes"] = len(data)
    write_sidecar(flash, task, c)


@pytest.mark.parametrize("profile", PROFILES)
def test_a_force_model_with_two_outputs_is_refused_and_terrain_and_status_go_on(tmp_path,
                                                                                 profile):
    if not (REPO / "models" / "force.tflite").exists():
        pytest.skip("no trained force model")
    flash = staged(tmp_path)
    put_model(flash, "force", force_model_with_outputs(2))
    _, rec = run(flash, profile, seconds=5)
    last = talks(rec, 5)
    assert last.faults == F.FORCE_MODEL
    assert last.fault_text == "force.json: model has 2 outputs, sidecar 3"
    assert rec.of("force") == [] and len(rec.of("terrain")) >= 3


@pytest.mark.parametrize("name, size", [("force.json", 300_000), ("terrain.json", 20_000)])
def test_an_oversized_sidecar_is_refused_unread(tmp_path, name, size):
    flash = staged(tmp_path)
    path = flash / "models" / name
    text = path.read_text()
    path.write_text(text[:-1] + ', "pad": "' + "x" * (size - len(text) - 12) + '"}')
    _, rec = run(flash, "4.4")
    last = talks(rec, 3)
    assert "%s: %d bytes, at most 16384" % (name, path.stat().st_size) in last.fault_text


def test_an_oversized_model_is_refused_unread(tmp_path):
    flash = staged(tmp_path)
    put_model(flash, "terrain", b"\x00" * (600 * 1024))
    edit_sidecar(flash, "terrain", lambda c: c.pop("model_bytes"))
    _, rec = run(flash, "4.6")
    last = talks(rec, 3)
    assert last.faults == F.TERRAIN_MODEL
    assert last.fault_text.endswith(": 614400 bytes, at most 524288")
    assert len(rec.of("force")) > 80


# -- the parsing code on the real interpreter, at the board's heap -----------------------------

PARSE = """
import json, sys
import paw_config, sidecar
out = {}
cfg, problem = paw_config.load("big.json")
out["config"] = problem
try:
    sidecar.read("models/big_force.json", "force")
except sidecar.SidecarError as e:
    out["sidecar"] = str(e)
cfg, problem = paw_config.load("latin1.json")
out["latin1"] = problem
print(json.dumps(out))
"""


def test_huge_files_do_not_raise_memoryerror_on_micropython_at_183k(tmp_path):
    if not MICROPYTHON.exists():
        pytest.skip("no MicroPython unix port")
    (tmp_path / "big.json").write_text('{"pad": "' + "x" * 400_000 + '"}')
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "big_force.json").write_text('{"pad": "' + "x" * 300_000 + '"}')
    (tmp_path / "latin1.json").write_bytes('{"mode": "r\xe9gl\xe9"}'.encode("latin-1"))
    out = run_board_micropython(tmp_path, PARSE)
    assert out == {"config": "config.json: 400011 bytes, at most 4096",
                   "sidecar": "big_force.json: 300011 bytes, at most 16384",
                   "latin1": "config.json: not UTF-8"}


# -- tasks that fail on every pass -----------------------------------------------------------

FAILING = """import sys
sys.path.append("lib")
import app
a = app.App()
def boom(*args):
    raise {exc}
{patch}
a.run()
"""


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("patch, exc, task", [
    ("a.force.estimate = boom", "ValueError('every pass')", "force"),
    ("a.terrain.step = boom", "MemoryError()", "audio"),
    ("a.detector.process = boom", "OSError(5)", "audio"),
    ("a.link.poll_request = boom", "RuntimeError('rx')", "requests"),
])
def test_a_task_failing_on_every_pass_starves_no_other(tmp_path, profile, patch, exc, task):
    flash = staged(tmp_path)
    (flash / "main.py").write_text(FAILING.format(patch=patch, exc=exc))
    _, rec = run(flash, profile, seconds=4)
    status = rec.of("status")
    assert len(status) >= 3
    times = [m.t_device_us for m in status]
    assert max(np.diff(times)) < 1.1e6          # on time, every second
    last = status[-1]
    assert last.faults & F.LOOP and last.loop_errors > 40
    assert last.fault_text.startswith(task + ": "), last.fault_text
    if task != "force":
        assert len(rec.of("force")) >= 43 * 3
    if task == "force":
        assert len(rec.of("terrain")) >= 2
    assert rec.of("hello")[0].fw_version == "1.1.0"


def test_a_failing_status_still_sends_a_status(tmp_path):
    flash = staged(tmp_path)
    main = FAILING.format(patch="a.microphone.check = boom", exc="KeyError('x')")
    (flash / "main.py").write_text(main)
    _, rec = run(flash, "4.4", seconds=4)
    status = rec.of("status")
    assert len(status) >= 3
    assert status[-1].faults & F.LOOP and status[-1].fault_text.startswith("status: KeyError")
    assert len(rec.of("force")) >= 43 * 3


def test_two_failing_tasks_are_both_named(tmp_path):
    flash = staged(tmp_path)
    main = FAILING.format(patch="a.force.estimate = boom\na.detector.process = boom",
                          exc="ValueError('x')")
    (flash / "main.py").write_text(main)
    _, rec = run(flash, "4.6", seconds=3)
    text = rec.of("status")[-1].fault_text
    assert "force: ValueError x" in text and "audio: ValueError x" in text


# -- the watchdog ------------------------------------------------------------------------------

STALL = """import sys, os, time
sys.path.append("lib")
import app
a = app.App()
estimate = a.force.estimate
def stall(img):
    if a.camera.frames == 60:
        try:
            os.stat("stalled")
        except OSError:
            open("stalled", "w").close()
            while True:             # stuck: a C call that never returns, say
                time.sleep_ms(100)
    return estimate(img)
a.force.estimate = stall
a.run()
"""


@pytest.mark.parametrize("profile", PROFILES)
def test_a_stalled_board_is_reset_by_the_watchdog_and_says_why(tmp_path, profile):
    flash = staged(tmp_path)
    (flash / "main.py").write_text(STALL)
    result, rec = run(flash, profile, seconds=12)
    hellos = rec.of("hello")
    assert [h.reset_cause for h in hellos] == ["power-on", "watchdog"]
    dev = result.device
    assert [(cause, why) for _, cause, why in dev.resets] == [(3, "watchdog: not fed for 4992 ms")]
    # the stall began at frame 60 (about 1.6 s after boot): 4.992 s later the board reset
    t_reset = dev.resets[0][0]
    assert 6.0e6 < t_reset < 7.5e6
    after = [m for m in rec.of("status") if m.session == hellos[1].session]
    assert after and after[0].faults & F.WATCHDOG
    assert after[0].fault_text.startswith("restart: watchdog reset")
    assert len([m for m in rec.of("force") if m.session == hellos[1].session]) > 43 * 3
    # ticks restart at 0 after the reset: the new session's device time starts near 0
    assert hellos[1].t_device_us < 2_000_000


def test_a_crash_out_of_main_py_is_reset_by_the_watchdog(tmp_path):
    flash = staged(tmp_path)
    (flash / "main.py").write_text("""import sys, os
sys.path.append("lib")
import app
a = app.App()
try:
    os.stat("crashed")
except OSError:
    open("crashed", "w").close()
    raise RuntimeError("a bug")
a.run()
""")
    result, rec = run(flash, "4.4", seconds=10)
    assert [h.reset_cause for h in rec.of("hello")] == ["watchdog"]
    assert len(result.device.resets) == 1 and rec.of("force")


def test_watchdog_off_in_the_config(tmp_path):
    flash = staged(tmp_path, {"watchdog_ms": 0})
    (flash / "main.py").write_text(STALL)
    result, rec = run(flash, "4.4", seconds=8)
    assert result.device.resets == [] and len(rec.of("hello")) == 1


@pytest.mark.parametrize("timeout, period_ms, error", [
    (5000, 4992, None), (1000, 1000, None), (2500, 2496, None), (511, 511, None),
    (32767, 32704, None),
    (0, None, "WDT timeout too short"), (-5, None, "WDT timeout too short"),
    (32768, None, "WDT timeout too long"),
])
def test_emulated_wdt_follows_the_stm32_prescaler(dev, timeout, period_ms, error):
    from host_emulator.openmv import machine
    if error:
        with pytest.raises(ValueError, match=error):
            machine.WDT(timeout=timeout)
        assert dev.watchdog is None
        return
    machine.WDT(timeout=timeout)
    assert dev.watchdog[0] == period_ms * 1000
    with pytest.raises(ValueError, match=r"WDT\(1\) doesn't exist"):
        machine.WDT(1, 1000)
    assert machine.reset_cause() == machine.PWRON_RESET == 1 and machine.SOFT_RESET == 0
