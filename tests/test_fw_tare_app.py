"""REQ_TARE through the whole firmware under the emulator (profile 4.4): the request decoded and
acted on, the answer and the reference fields of the status (absent until a tare, so older
hosts get the status they know), a tare without a reference harmless and visible, no frame
without its force message, a take of moving frames waiting (``waiting`` in the status), and
the virtual walk's host sending the tare in swing: the K still frames of the take that
completes are all unloaded by the stimulus's truth.

Each test stages its force model explicitly (``_models``): ``"tile_flow"`` is the shipped one
(models/force.*, input.kind "tile_flow", a reference of K = 8 frames), ``"pixels"`` the pixel
model (models/pixels/force.*, no reference of its own), given ``input.reference`` when the test
needs a pixel model with one. The models' outputs are no measure here, only which frames the
reference takes."""
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from tools import emulate, swing_tare
from tools.pawlink.protocol import P, request_frame

REPO = Path(__file__).resolve().parents[1]
FRAME_US = 1e6 / 43
K = 8

# the firmware itself says which frames it adds to a take of the reference (the camera's frame
# time): take.Take.add of the estimator's take (pixels: Reference._take, tile flow:
# TileFlow._take), called by Take.offer for the anchor and every still frame
LOGGED = """import sys
sys.path.append("lib")
import app
a = app.App()
ref = getattr(a.force, "reference", None) or a.force.flow
t = ref._take
add = t.add
def logged(px):
    print("REF %d" % a.camera.last_frame)
    return add(px)
t.add = logged
a.run()
"""

SHIPPED = "tile_flow"           # models/force.*: the shipped force model has a reference
MODEL_DIRS = {"tile_flow": REPO / "models", "pixels": REPO / "models" / "pixels"}
# a force model with a reference of K frames: the shipped one, and the pixel model given one
WITH_REFERENCE = [("tile_flow", None), ("pixels", True)]


def _models(tmp, kind=SHIPPED, reference=None):
    """A models folder with one force model: ``kind`` "tile_flow" (the shipped models/force.*)
    or "pixels" (models/pixels/force.*); ``reference`` True gives the pixel model
    ``input.reference`` of K frames (still 8 DN), None keeps the sidecar as it is."""
    src = MODEL_DIRS[kind]
    out = tmp / "models"
    out.mkdir()
    side = json.loads((src / "force.json").read_text())
    assert side["input"].get("kind", "pixels") == kind, (src, side["input"].get("kind"))
    if reference:
        assert kind == "pixels", "only the pixel model takes a reference from the test"
        # still 8 DN: its nearest-neighbour 45x30 frames keep the camera's noise, 3.3-4.7 DN
        # RMS between two unloaded frames of the virtual paw (area 60x40: 1-3.4)
        side["input"]["reference"] = {"frames": K, "offset": 128, "still": 8.0}
    (out / "force.json").write_text(json.dumps(side))
    shutil.copy(src / side["model"], out / side["model"])
    return str(out)


def _flash(tmp, kind=SHIPPED, reference=None, logged=False, config=None):
    flash = tmp / "flash"
    flash.mkdir()
    models = _models(tmp, kind, reference)
    spec = json.loads((Path(models) / "force.json").read_text())["input"].get("reference")
    assert (spec or {}).get("frames", K) == K, spec     # the tests count K frames
    emulate.stage(str(flash), config=config, models=models)
    if logged:
        (flash / "main.py").write_text(LOGGED)
    return str(flash)


def _tare_at(t_us):
    return [(t_us, request_frame(P.REQ_TARE, 0)[0])]


pytestmark = pytest.mark.skipif(
    not all((d / "force.tflite").exists() for d in MODEL_DIRS.values()),
    reason="no models/force.tflite (tile-flow) or models/pixels/force.tflite")


def _ref_frames(out):
    return [int(t) for t in re.findall(r"^REF (\d+)", out, re.M)]


@pytest.mark.parametrize("kind, reference", WITH_REFERENCE)
def test_a_tare_retakes_the_reference_and_the_status_says_so(tmp_path, capsys, kind, reference):
    """On still frames (a constant scene: every frame of a take is still) the boot take is the
    first K frames, and a tare's the K after its request."""
    flash = _flash(tmp_path, kind, reference, logged=True)
    result, rec, _ = emulate.run("4.4", seconds=3.2, flash=flash, rx=_tare_at(1_500_000),
                                 stimulus="constant:120")
    assert result.error is None
    taken = _ref_frames(capsys.readouterr().out)
    # the boot reference (its first frames), then K more after the request, none between
    assert len(taken) == 2 * K and taken[K] > 1_500_000 > taken[K - 1]
    status = rec.of("status")
    before = [m for m in status if m.t_device_us < 1_500_000]
    assert before and all(m.reference is None and m.tares is None for m in before)
    answer = [m for m in status if 1_500_000 <= m.t_device_us < 1_500_000 + 2 * FRAME_US]
    assert len(answer) == 1 and answer[0].reference == "taking" and answer[0].tares == 1
    # the reference frames: the K camera frames after the answer
    forces = [m.t_device_us for m in rec.of("force")]
    after = [t for t in forces if t > answer[0].t_device_us][:K]
    assert after == taken[K:]
    later = [m for m in status if m.t_device_us > taken[-1]]
    assert later and all(m.reference == "ready" and m.tares == 1 for m in later)
    assert status[-1].loop_errors == 0 and status[-1].faults == 0
    # never dark: a force message for every frame around the tare
    near = np.diff([t for t in forces if 1_300_000 <= t <= 2_000_000])
    assert result.summary["frames_dropped"] == 0 and near.max() < 1.5 * FRAME_US


@pytest.mark.parametrize("kind, reference", WITH_REFERENCE)
def test_a_take_of_moving_frames_waits_and_the_status_says_waiting(tmp_path, capsys, kind,
                                                                   reference):
    """Frames that alternate between two scenes, a ramp of 60-200 DN and the same ramp the
    other way (a move, not a gain: two flat levels are one gain apart, still to the check):
    every take stops at its second frame (not still against the anchor) and waits; a tare
    resumes it (``taking``), and the status after the next moved frame says ``waiting``."""
    from PIL import Image
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    ramp = np.tile(np.linspace(60, 200, 240), (160, 1)).astype(np.uint8)
    for name, img in (("a.png", ramp), ("b.png", ramp[:, ::-1])):
        Image.fromarray(np.ascontiguousarray(img)).save(scenes / name)
    flash = _flash(tmp_path, kind, reference, logged=True)
    result, rec, _ = emulate.run("4.4", seconds=3.8, flash=flash,
                                 rx=_tare_at(1_500_000) + _tare_at(1_800_000),
                                 stimulus="png:%s" % scenes)
    assert result.error is None
    taken = _ref_frames(capsys.readouterr().out)
    # the boot anchor, then one frame after each tare: a start-over on the moved first frame
    # after a resume, or the still one added (the scenes alternate frame by frame)
    assert len(taken) == 3 and taken[0] < 1_500_000 < taken[1] < 1_800_000 < taken[2]
    status = rec.of("status")
    answers = [m for m in status if m.t_device_us >= 1_500_000][:2]
    assert [(m.reference, m.tares) for m in answers] == [("taking", 1), ("taking", 2)]
    later = [m for m in status if m.t_device_us > taken[2] + 2 * FRAME_US]
    assert later and all(m.reference == "waiting" and m.tares == 2 for m in later)
    assert status[-1].loop_errors == 0 and status[-1].faults == 0


def test_before_any_tare_the_status_is_the_old_layout_byte_for_byte(tmp_path):
    """An older decoder takes 40 bytes, the fault text's str8 and nothing after: so is every
    status on the wire until a host sends a tare, and 3 bytes longer after it."""
    from host_emulator import runner
    flash = _flash(tmp_path)
    log = tmp_path / "serial.bin"
    result = runner.run(str(Path(flash) / "main.py"), flash=flash, seconds=3.2,
                        stimulus="virtual:walk", serial_log=str(log), rx=_tare_at(1_500_000))
    assert result.exit_code == 0
    data = log.read_bytes()
    lengths = []                        # (t_us, payload length, fault text length)
    for m in re.finditer(re.escape(P.SYNC), data):
        i = m.start()
        if data[i + 2:i + 4] == bytes([P.VERSION, P.STATUS]):
            t_us = int.from_bytes(data[i + 6:i + 10], "little")
            n = int.from_bytes(data[i + 10:i + 12], "little")
            lengths.append((t_us, n, data[i + 12 + P.STATUS_SIZE]))
    old = [(n, k) for t, n, k in lengths if t < 1_500_000]
    new = [(n, k) for t, n, k in lengths if t >= 1_500_000]
    assert old and all(n == P.STATUS_SIZE + 1 + k for n, k in old)
    assert new and all(n == P.STATUS_SIZE + 1 + k + P.STATUS_REF_SIZE for n, k in new)


@pytest.mark.parametrize("kind, config", [("pixels", None),        # a model without a reference
                                          ("tile_flow", {"tasks": {"force": False}})])  # none
def test_a_tare_without_a_reference_is_harmless_and_answered_none(tmp_path, kind, config):
    flash = _flash(tmp_path, kind, config=config)
    base, rec0, _ = emulate.run("4.4", seconds=2.2, flash=flash)
    result, rec, _ = emulate.run("4.4", seconds=2.2, flash=flash, rx=_tare_at(1_200_000))
    assert result.error is None
    status = rec.of("status")
    answer = [m for m in status if m.t_device_us >= 1_200_000]
    assert answer and all(m.reference == "none" and m.tares == 0 for m in answer)
    assert status[-1].loop_errors == 0 and status[-1].faults == 0
    # the force stream is the run's without the tare, message for message
    assert ([(m.t_device_us, m.fx, m.fy, m.fz) for m in rec.of("force")]
            == [(m.t_device_us, m.fx, m.fy, m.fz) for m in rec0.of("force")])


@pytest.mark.parametrize("kind, reference", WITH_REFERENCE)
def test_the_walk_host_tares_in_a_swing_and_the_reference_frames_are_unloaded(tmp_path, capsys,
                                                                                kind, reference):
    """The robot's tares in swing (``swing_tare.SwingTare``): the take that completes is K frames
    of the foot in the air, whatever the boot take held (this walk loads the paw at boot)."""
    flash = _flash(tmp_path, kind, reference, logged=True)
    result, rec, _ = emulate.run("4.4", seconds=4.0, flash=flash, tare=K,
                                 stimulus="virtual:walk,unit=0,seed=0")
    assert result.error is None
    taken = np.array(_ref_frames(capsys.readouterr().out), np.float64)
    sent = rec.tare.sent_us
    hello = rec.of("hello")[0].t_device_us
    assert hello < sent
    gait = result.device.stimulus.gait
    status = rec.of("status")
    ready = [m.t_device_us for m in status if m.tares and m.reference == "ready"]
    assert ready, [(m.reference, m.tares) for m in status]
    # the completed take: the last K frames added before the status said ready
    final = taken[taken < ready[0]][-K:]
    assert len(final) == K and final[0] > sent
    poses, stance = gait.pose(final)
    assert not stance.any() and np.all(poses[:, :3] == 0.0)     # the tare's: unloaded
    _, boot = gait.pose(taken[taken < sent])
    assert boot.any()                   # the boot take's: under load on this walk
    answer = [m for m in status if m.tares == 1]
    assert answer and answer[0].reference == "taking"


def test_the_walk_host_skips_a_swing_too_short_for_the_reference():
    from tools.virtual_paw.stimulus import make
    source = make(unit=0, seed=0)
    gait = source.gait
    gait.touchdowns(30e6)
    t0, stance = gait.steps["t0"], gait.steps["stance"]
    swings = [(t0[k] + stance[k], t0[k + 1]) for k in range(len(t0) - 1)]
    for frames in (8, 12):         # 12: the first swings (321, 242, 246 ms) are too short
        lift, down = swing_tare.SwingTare(frames).first_swing(source, 0.5e6)
        need = (frames + 3) * FRAME_US
        assert down - lift >= need
        earlier = [s for s in swings if s[0] >= 0.5e6 and s[0] < lift]
        assert all(d - max(a, 0.5e6) < need for a, d in earlier)
        assert len(earlier) == (0 if frames == 8 else 3)
    # 64 frames need 67 periods (1.56 s): no swing of this walk is that long (at most 45 %
    # of a step of 1 s)
    assert swing_tare.SwingTare(64).first_swing(source, 0.5e6, within_us=20e6) is None
    with pytest.raises(ValueError, match="tare: frames=0, wanted an integer in 1..64"):
        swing_tare.SwingTare(0)
    with pytest.raises(ValueError, match="has no contact schedule"):
        swing_tare.SwingTare(8).first_swing(object(), 0)
