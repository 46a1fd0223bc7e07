"""The firmware loop under the emulator: long walks, faults, requests.

Models: the shipped ones of ``models/`` (force: the tile-flow model, whose reference the robot
has the paw retake in the first long swing, REQ_TARE: ``tools.emulate.run(tare=K)``), else the
published force model, and for terrain the published audio model under a probe sidecar with
this project's features (``tools.emulate.probe_terrain_contract``; its labels are meaningless,
only the terrain path is exercised).
"""
import json
import os
from pathlib import Path

import pytest

from host_emulator import boardlib, runtime, stimulus
from host_emulator.profiles import NAMES as PROFILES
from tools import emulate

from tests.helpers import run_on_device
from tools.benchmarks import firmware as bench
from tools.benchmarks import tile_flow

FRAME_US = 1e6 / 43
# the robot's walk: seed 0's gait has swings of 204-448 ms, room for the tare (the shipped
# model's K = 8 reference frames + 3 frame periods, 256 ms; tools.swing_tare.SwingTare); seed 4's
# (106-174 ms) has none, so a robot on it could not tare in a swing
WALK = "virtual:walk,seed=0"


def _tare_frames():
    """K of the shipped force sidecar's input.reference (None without one: no tare)."""
    with open(os.path.join(emulate.MODELS, "force.json")) as f:
        spec = json.load(f)["input"].get("reference")
    return None if spec is None else spec["frames"]


def _tared(rec):
    """The tare went out in a swing of the walk (when the shipped model has a reference)."""
    if _tare_frames() is not None:
        t = rec.tare
        assert t.sent_us is not None and t.swing[0] < t.sent_us < t.swing[1], (t.sent_us,
                                                                                 t.swing)

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
BOARD = str(REPO / "board")
pytestmark = pytest.mark.skipif(not (SHARED / "reference_models").exists(),
                                reason="../shared/reference_models is absent")


def _faults():
    return boardlib.load("faults", flash=BOARD, device=runtime.Device("4.4"))


def _protocol():
    return boardlib.load("protocol", flash=BOARD, device=runtime.Device("4.4"))


@pytest.mark.parametrize("profile, seconds", [("4.4", 60), ("4.6", 30), ("5.0", 30)])
def test_long_walk_drops_nothing_and_reports_every_impact_in_time(profile, seconds):
    result, rec, _ = emulate.run(profile, seconds=seconds, stimulus=WALK, tare=_tare_frames())
    assert result.error is None
    _tared(rec)
    fig = emulate.score(result, rec)
    assert result.summary["frames_dropped"] == 0
    assert result.summary["callbacks_dropped"] == 0
    status = rec.of("status")
    assert len(status) >= seconds - 2
    last = status[-1]
    assert last.frames_dropped == 0 and last.audio_dropped == 0 and last.loop_errors == 0
    assert last.faults == 0, last.fault_text
    assert abs(last.fps - 43.0) < 0.5
    assert fig["force_messages"] >= 43 * (seconds - 1)
    assert fig["impacts_detected"] >= 0.98 * fig["impacts_true"]
    assert fig["impacts_false"] <= 0.01 * fig["impacts_true"]
    # impact onset -> terrain message: the window starts pre_trigger (15 ms) before the onset,
    # so its last sample is 47 ms after it; its block is in RAM up to one block later (16 ms
    # where the release takes samples=, 32 ms on 4.4), then 2-5 ms of MFCC and model
    # (docs/firmware.md "Terrain latency"): within 90 ms on every release
    assert fig["latency_ms_max"] <= 90.0
    # what the robot gets, against the walk's truth. The shipped tile-flow model, tared in the
    # walk's first long swing (0.73 s), measured at 1a6478f on seed 0: force MAE per axis
    # 2.02 / 2.16 / 5.15 N, magnitude 5.81 N (4.4, 60 s), 2.11 / 2.14 / 5.33 and 5.94 N (4.6,
    # 5.0, 30 s); terrain 0.974 / 1.00 / 1.00 with the terrain model on both acoustics (measured
    # at f460484: 76 of 78, 34 of 34; the default-acoustics one gave 0.96 / 0.94 / 0.94).
    # Bounds: 6.0 N per axis and 6.6 N magnitude, 11-12 %
    # over the worst. Without the tare (the boot reference, taken under load) the same 4.4
    # walk gives 27.6 / 8.1 / 42.7 and 37.6 N. (The pixel model on seed 4 at 10128bb: terrain
    # 0.85 / 0.89 / 0.89 and 3.24 N; a standardisation by '* std' in terrain.py once gave
    # 0.67 / 0.57.)
    assert fig["terrain_accuracy"] >= 0.8, fig["terrain_accuracy"]
    assert max(fig["force_mae_n"]) < 6.0 and fig["force_mag_mae_n"] < 6.6, (
        fig["force_mae_n"], fig["force_mag_mae_n"])
    # heap flat: free heap after start-up varies by less than 1 kB
    heap = [m.heap_free for m in status[3:]]
    assert max(heap) - min(heap) < 1024, (min(heap), max(heap))
    assert rec.decoder.stats.crc_errors == 0 and rec.decoder.stats.lost == 0


def test_the_status_holds_no_collection_and_the_idle_one_fits_before_the_next_frame():
    # 5.0: ml.Model puts the weights on the GC heap, so a collection takes ~10 ms; it used to
    # run in the status, on the frame's critical path (10-12 ms status frames)
    busy, kind, _, dropped, audio = bench.frame_costs("5.0", 8)
    status, collect = busy[kind == "status"], busy[kind == "collect"]
    assert len(status) >= 6 and len(collect) >= 6     # about once a second each
    assert status.max() < 3000, status.max()
    assert collect.min() > 6000                        # the collection is there...
    assert collect.max() < FRAME_US - 1500             # ...and ends before the next frame
    assert (kind == "impact").sum() >= 20 and busy[kind == "impact"].max() < FRAME_US / 2
    assert dropped == 0 and audio == 0


def test_the_force_path_allocates_no_result_per_frame():
    """``ForceEstimator.estimate`` writes the newtons into one list made at start-up: its
    bytecode builds no tuple or list, and every call returns that same list."""
    import dis
    force = boardlib.load("force", flash=BOARD, device=runtime.Device("4.4"))
    code = force.ForceEstimator.estimate.__code__
    assert [i.opname for i in dis.get_instructions(code) if i.opname.startswith("BUILD_")] == []

    class Model:
        def predict_image(self, img):
            return [0.5, 0.25, 1.0]

    contract = {"input": {"resize": {"width": 240, "height": 160, "method": "nearest"}},
                "output": {"scaling": {"min": [-10, -10, 0], "max": [10, 10, 40]}}}
    est = force.ForceEstimator(contract, Model())
    image = boardlib.load("image", flash=BOARD, device=runtime.Device("4.4"))
    img = image.Image(240, 160, image.GRAYSCALE)
    first = est.estimate(img)
    assert first == [0.0, -5.0, 40.0] and est.estimate(img) is first


# the plain frame's ceiling under the pessimistic costs (device us). 3 ms held for the pixel
# model (max 2.28 / 2.18 / 2.21 ms); the shipped tile-flow model, measured at 1a6478f: max
# 3.086 / 2.640 / 2.657 ms (mean 2.24 / 2.44 / 2.45) on 4.4 / 4.6 / 5.0, so on 4.4 it no
# longer holds (a finding, reported: +0.8 ms of tile flow on v4.4.2's 32 ms audio blocks'
# frames); 4.4 is pinned at 3.2 ms, the others keep 3 ms. The deadline (half a period) holds.
PLAIN_MAX_US = {"4.4": 3200, "4.6": 3000, "5.0": 3000}


@pytest.mark.parametrize("profile", list(PROFILES))
def test_pessimistic_costs_keep_every_deadline(profile):
    """Under the pessimistic cost set: every impact frame, and the reference's frames of a
    tare, within half a period, nothing dropped, and impact -> terrain message within 90 ms on
    every release (on 4.4 the 32 ms blocks leave 47 + 32 ms + compute, since the window starts
    15 ms before the onset). The walks: seed 0 with the robot's tare in a swing, and seed 4
    (denser impacts, swings too short for a tare: the boot reference is kept)."""
    import shutil
    import tempfile
    from tests.test_fw_tile_flow_run import still_models
    with tempfile.TemporaryDirectory(prefix="paw-loop-") as tmp:   # every take frame still:
        models = os.path.join(tmp, "models")                        # the takes complete
        shutil.copytree(emulate.MODELS, models)
        busy, kind, _, dropped, audio = bench.frame_costs(
            profile, 10, "pessimistic", marked=tile_flow.MARKED, setup=tile_flow.retare(86),
            models=still_models(models) if _tare_frames() is not None else models)
    impact = busy[kind == "impact"]
    assert len(impact) >= 20 and impact.max() <= FRAME_US / 2, impact.max()
    if _tare_frames() is not None:          # the retare every 86 frames: 4 in 10 s
        ref = busy[(kind == "prepare") | (kind == "taking")]
        assert (kind == "prepare").sum() >= 3 and ref.max() <= FRAME_US / 2, ref.max()
    plain = busy[kind == "plain"].max()
    assert plain < PLAIN_MAX_US[profile] and dropped == 0 and audio == 0, plain
    for walk, tare in ((WALK, _tare_frames()), ("virtual:walk,seed=4", None)):
        result, rec, _ = emulate.run(profile, seconds=20, stimulus=walk, costs="pessimistic",
                                     tare=tare)
        if tare is not None:
            _tared(rec)
        fig = emulate.score(result, rec)
        assert result.summary["frames_dropped"] == 0
        assert result.summary["callbacks_dropped"] == 0
        # seed 4: one of the 49 may go: at 1.29 s on 5.0, the detector's first block after
        # start-up fell in an impact's tail, and its floor (the median of that block) keeps the
        # next one under the threshold (the same rule segments the training clips on the host)
        assert fig["impacts_detected"] >= fig["impacts_true"] - 1, (walk, fig)
        assert fig["impacts_false"] == 0, (walk, fig)
        assert fig["latency_ms_max"] <= 90.0, (walk, fig)


STALLS = """
import sys
sys.path.append("lib")
import app, time
a = app.App()
for i in range(160):
    a.step()
    if i % 40 == 39:
        time.sleep_ms({stall})     # a pass that overruns: frames wait in their buffers or drop
print("DROPS", a.camera.dropped, "FRAMES", a.camera.frames)
"""


@pytest.mark.parametrize("profile", ["4.4", "4.6", "5.0"])
@pytest.mark.parametrize("stall", [12, 30, 50, 75])
def test_the_firmware_counts_the_frames_the_camera_dropped(tmp_path, profile, stall):
    # With three buffers a snapshot after a long pass returns the newest frame at once (stale):
    # the firmware must time it on the frame grid, not by its return, to count the drops.
    dev = runtime.Device(profile, stimulus=stimulus.parse("virtual:walk"), seconds=30)
    out = []
    dev.serial.sinks.append(lambda data, t: out.append(bytes(data)))
    run_on_device(tmp_path, dev, main=STALLS.format(stall=stall))
    text = b"".join(out).decode("latin-1")
    words = text[text.index("DROPS"):].split()
    drops, frames = int(words[1]), int(words[3])
    assert frames == 160
    assert drops == dev.stats["frames_dropped"], (drops, dev.stats["frames_dropped"])
    if stall == 12:
        assert drops == 0           # under a period: the buffered frame covers it
    if stall >= 50:
        assert drops >= 4


def test_missing_force_model_keeps_terrain_running(tmp_path):
    F = _faults()
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=6)
    flash, _ = emulate.stage(str(tmp_path))
    os.remove(os.path.join(flash, "models", "force.json"))
    rec = run_on_device(tmp_path, dev, staged=True)
    assert rec.of("force") == []
    assert len(rec.of("terrain")) >= 4
    last = rec.of("status")[-1]
    assert last.faults == F.FORCE_MODEL and last.fault_text == "force.json: missing"


def test_corrupt_force_model_is_a_fault(tmp_path):
    F = _faults()
    dev = runtime.Device("4.6", stimulus=stimulus.parse("virtual:walk"), seconds=3)
    flash, _ = emulate.stage(str(tmp_path))
    with open(os.path.join(flash, "models", "force.json")) as f:
        model = json.load(f)["model"]
    with open(os.path.join(flash, "models", model), "r+b") as f:
        f.seek(5000)
        f.write(b"\x00\x01\x02")
    rec = run_on_device(tmp_path, dev, staged=True)
    last = rec.of("status")[-1]
    assert last.faults == F.FORCE_MODEL
    assert "differs from sidecar" in last.fault_text
    assert rec.of("hello")[0].models.keys() == {"terrain"}


def test_absent_camera_keeps_terrain_running(tmp_path):
    F = _faults()
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=6)
    dev.camera_fault = "absent"
    rec = run_on_device(tmp_path, dev)
    assert rec.of("force") == []
    assert len(rec.of("terrain")) >= 4
    last = rec.of("status")[-1]
    assert last.faults == F.CAMERA
    assert last.fault_text.startswith("camera: RuntimeError Failed to detect")


def test_camera_timeouts_are_reported_and_audio_goes_on(tmp_path):
    F = _faults()
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=8)
    dev.camera_fault = "timeout"
    rec = run_on_device(tmp_path, dev, config={"tasks": {"force": True, "terrain": True}})
    status = rec.of("status")
    assert status and all(m.faults & F.CAMERA for m in status)
    assert "Frame capture has timed out" in status[-1].fault_text
    assert rec.of("force") == []
    # after the first 3-second timeout the camera is left alone and terrain works on
    late = [m for m in rec.of("terrain") if m.t_device_us > 4_500_000]
    assert len(late) >= 3


def test_malformed_config_uses_defaults_and_reports_it(tmp_path):
    F = _faults()
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=3)
    flash, _ = emulate.stage(str(tmp_path))
    (tmp_path / "config.json").write_text('{"mode": "run", "detector": {"ratio": }')
    rec = run_on_device(tmp_path, dev, staged=True)
    last = rec.of("status")[-1]
    assert last.faults == F.CONFIG and last.fault_text == "config.json: not valid JSON"
    assert len(rec.of("force")) > 80


INJECT = """import app
a = app.App()
estimate = a.force.estimate
calls = [0]
def flaky(img):
    calls[0] += 1
    if calls[0] % 40 == 0:
        raise ValueError("injected")
    return estimate(img)
a.force.estimate = flaky
a.run()
"""


def test_exception_in_the_loop_is_counted_and_the_loop_goes_on(tmp_path):
    F = _faults()
    dev = runtime.Device("4.6", stimulus=stimulus.parse("virtual:walk"), seconds=5)
    rec = run_on_device(tmp_path, dev, main=INJECT)
    status = rec.of("status")
    last = status[-1]
    errors = last.frames // 40
    assert errors >= 4 and last.loop_errors == errors
    assert any(m.faults & F.LOOP and m.fault_text == "force: ValueError injected" for m in status)
    sent = [m for m in rec.of("force") if m.t_device_us < last.t_device_us]
    assert len(sent) == last.frames - errors
    assert len(rec.of("terrain")) >= 3


def test_hello_and_status_on_request():
    from tools.pawlink.protocol import encode
    P = _protocol()
    req = [(2_000_000, encode(P.REQUEST, 0, 0, bytes([P.REQ_HELLO]))),
           (2_500_000, encode(P.REQUEST, 1, 0, bytes([P.REQ_STATUS])))]
    result, rec, _ = emulate.run("4.4", seconds=3, rx=req)
    hellos = rec.of("hello")
    # the hello answers the hello request (within a pass or two), and the status request
    # gets a status, not a hello
    assert len(hellos) == 2 and 2_000_000 <= hellos[1].t_device_us < 2_100_000
    assert hellos[0].profile == "4.4.2 tf" and set(hellos[0].models) == {"force", "terrain"}
    status = [m.t_device_us for m in rec.of("status")]
    # one with the hello at boot, then one a second (status_ms) after the previous one, and
    # the one asked for at 2.5 s (the periodic timer restarts from it)
    assert sum(2_500_000 <= t < 2_600_000 for t in status) == 1
    assert status[0] - hellos[0].t_device_us < 100_000
    asked = next(t for t in status if 2_500_000 <= t < 2_600_000)
    periodic = [t for t in status if t != asked]
    assert len(periodic) >= 2
    assert all(990_000 <= b - a <= 1_100_000 for a, b in zip(periodic, periodic[1:]) if b < asked)


LOW_HEAP = """import sys
sys.path.append("lib")
import app, gc
from ulab import numpy as np
a = app.App()
gc.collect()
# leave ~9 kB: under the 16 kB mark after the loop's collections (a ulab array: the emulator's
# heap model sees those; a bytearray made by board code it does not, docs/emulator.md)
hog = np.zeros((gc.mem_free() - 9000) // 4)
a.run()
"""


def test_a_low_heap_is_a_heap_fault_naming_the_free_bytes(tmp_path):
    F = _faults()
    dev = runtime.Device("4.4", stimulus=stimulus.parse("virtual:walk"), seconds=4)
    rec = run_on_device(tmp_path, dev, main=LOW_HEAP)
    last = rec.of("status")[-1]
    assert last.faults == F.HEAP and last.loop_errors == 0
    assert last.fault_text == "heap: %d B free" % last.heap_free
    assert 0 < last.heap_free < 16 * 1024
    assert len(rec.of("force")) > 100        # the loop goes on


def test_uart_link_and_fallback_to_usb(tmp_path):
    F = _faults()
    result, rec, _ = emulate.run("4.4", seconds=2, config={"link": "uart",
                                                           "uart": {"id": "LP1", "baud": 921600}})
    assert len(rec.of("force")) > 40 and rec.of("status")[-1].faults == 0
    result, rec, _ = emulate.run("4.4", seconds=2, config={"link": "uart", "uart": {"id": 7}})
    last = rec.of("status")[-1]
    assert last.faults == F.CONFIG and last.fault_text == "uart: ValueError UART(7) doesn't exist"
    assert len(rec.of("force")) > 40
