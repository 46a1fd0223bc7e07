"""Force from the firmware equals TFLM inference on the same preprocessed frames.

The pixel path: the firmware runs ``board/main.py`` on the virtual walk with the PIXEL force
model (models/pixels, staged by ``tests/pixel_models.py``; every profile: ``tf`` 4.4, ``ml``
4.6 and 5.0). Every force message is checked against TFLM (the
``tflite_micro`` Python runtime, outside the emulator) fed the same camera frame shrunk by
OpenMV's nearest-neighbour rule (16.16 fixed point: source index ``(i * floor(65536 /
scale)) >> 16``, e.g. scale 45/240 = 30/160 = 0.1875), scaled x/255, de-normalised with the
sidecar's output scaling.

The shipped force model (models/force.*, tile flow): what the firmware fed it equals
``tools/train/tile_flow`` (numpy) on the frames it resized, against the integer mean of its K
reference frames (retaken by a tare in mid-walk), and what it sent equals TFLM on those
features scaled by the sidecar's output scaling (test_fw_tile_flow_run.py does the same for
a fixture model of the same shape).
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from tests.pixel_models import stage_pixels
from tools import emulate
from tools.virtual_paw.stimulus import make
from host_emulator.profiles import NAMES as PROFILES

REPO = Path(__file__).resolve().parents[1]
FRAME_US = 1e6 / 43


def nearest(frame, w=45, h=30):
    frac_x = int(np.floor(np.float32(65536.0) / np.float32(w / frame.shape[1])))
    frac_y = int(np.floor(np.float32(65536.0) / np.float32(h / frame.shape[0])))
    xs = (np.arange(w) * frac_x) >> 16
    ys = (np.arange(h) * frac_y) >> 16
    return frame[ys[:, None], xs[None, :]]


class Reference:
    """TFLM on the flash's force model, with its sidecar's input size and output scaling."""

    def __init__(self, flash):
        from tflite_micro.python.tflite_micro import runtime as tflm
        contract = json.loads((flash / "models" / "force.json").read_text())
        model = flash / "models" / contract["model"]
        # models/force.tflite is shipped: a flash without it is a regression, not a skip
        assert model.exists(), "no force model on the staged flash: %s" % model
        self.ip = tflm.Interpreter.from_bytes(model.read_bytes())
        resize = contract["input"]["resize"]
        self.size = (resize["width"], resize["height"])
        scaling = contract["output"]["scaling"]
        self.lo = np.array(scaling["min"], np.float32)
        self.span = np.array(scaling["max"], np.float32) - self.lo

    def force(self, frame):
        w, h = self.size
        x = (nearest(frame, w, h).astype(np.float32) * (np.float32(1.0) / np.float32(255.0)))
        self.ip.set_input(x.reshape(1, h, w, 1), 0)
        self.ip.invoke()
        return np.asarray(self.ip.get_output(0)).reshape(3) * self.span + self.lo


@pytest.mark.parametrize("profile", list(PROFILES))
def test_force_messages_equal_tflm_on_the_same_frames(profile, tmp_path):
    flash, notes = stage_pixels(str(tmp_path))
    assert any("force: trained model" in n for n in notes), notes
    ref = Reference(tmp_path)
    result, rec, _ = emulate.run(profile, seconds=1.5, stimulus="virtual:walk,seed=2",
                                 flash=flash)
    assert result.error is None
    forces = rec.of("force")
    assert len(forces) >= 40
    walk = make(seed=2)
    worst = 0.0
    for m in forces:
        k = int(round(m.t_device_us / FRAME_US - 0.25))
        frame = walk.frame(k, int(k * FRAME_US))
        want = ref.force(frame)
        got = np.array([m.fx, m.fy, m.fz])
        worst = max(worst, float(np.max(np.abs(got - want))))
    assert worst < 1e-3, worst


def _shipped_run(profile, tare_at, seconds=2.6):
    """The shipped force model on the walk: per estimate call (the 60x40 frame the firmware
    resized, the model's input vector, the force sent, reference_ready after the call); the
    estimator is tared at call ``tare_at``."""
    from tools.benchmarks import firmware as bench
    calls = []

    def setup(board):
        est = board.module("tile_flow").TileFlowEstimator
        estimate = est.estimate

        def wrapped(self, img):
            if len(calls) == tare_at:
                assert self.tare() is True
            out = estimate(self, img)
            frame = np.frombuffer(bytes(img.bytearray()), np.uint8)
            calls.append((frame.copy(), np.array(self.flow.vector.tolist()), list(out),
                          self.reference_ready()))
            return out
        est.estimate = wrapped

    import tempfile
    from tests.test_fw_tile_flow_run import still_models
    with tempfile.TemporaryDirectory(prefix="paw-force-") as tmp:
        models = Path(tmp) / "models"       # the shipped models, every take frame still
        shutil.copytree(REPO / "models", models)
        busy, kind, notes, dropped, audio = bench.frame_costs(
            profile, seconds, setup=setup, models=still_models(str(models)))
    assert dropped == 0 and audio == 0
    assert "force: trained model models/force.tflite" in notes, notes
    return calls


@pytest.mark.parametrize("profile", list(PROFILES))
def test_the_shipped_tile_flow_model_gets_the_numpy_features_and_sends_tflm_forces(profile):
    from tools.tflm_reference import TFLM
    from tools.train import tile_flow as numpy_flow
    contract = json.loads((REPO / "models" / "force.json").read_text())
    inp = contract["input"]
    assert inp["kind"] == "tile_flow", "models/force.json is not the tile-flow model"
    assert inp["tile_flow"]["ridge"] == numpy_flow.RIDGE
    k, tare_at = inp["reference"]["frames"], 40
    w, h = inp["resize"]["width"], inp["resize"]["height"]
    calls = _shipped_run(profile, tare_at)
    assert len(calls) > tare_at + k + 10
    frames = np.array([c[0].reshape(h, w) for c in calls])
    vectors = np.array([c[1] for c in calls])
    forces = np.array([c[2] for c in calls])
    ready = [c[3] for c in calls]
    assert vectors.shape[1] == inp["shape"][1]
    assert not np.any(vectors[:k])              # boot: zero until the reference is taken
    assert not np.any(vectors[tare_at + k - 1])     # a take's last frame: zero
    for first, last in ((0, tare_at + k - 1), (tare_at, len(calls))):
        assert ready[first:first + k] == [False] * (k - 1) + [True]
        mean = (frames[first:first + k].astype(np.int64).sum(axis=0) + k // 2) // k
        prep = numpy_flow.prepare(mean.astype(np.uint8),
                                  tiles=tuple(inp["tile_flow"]["tiles"]),
                                  margin=inp["tile_flow"]["margin"])
        start = k if first == 0 else tare_at + k    # the old reference in use while a take runs
        want = np.array([numpy_flow.features(*numpy_flow.single(f, prep))
                         for f in frames[start:last]])
        assert np.max(np.abs(want)) > 0.05
        np.testing.assert_allclose(vectors[start:last], want, rtol=1e-4, atol=1e-5)
    scaling = contract["output"]["scaling"]
    lo, hi = np.array(scaling["min"]), np.array(scaling["max"])
    y = TFLM((REPO / "models" / contract["model"]).read_bytes()).predict(
        vectors.astype(np.float32))
    np.testing.assert_allclose(forces, y * (hi - lo) + lo, rtol=1e-5, atol=1e-4)
    assert np.ptp(forces[tare_at + k:], axis=0).max() > 1.0     # the forces follow the walk


@pytest.mark.parametrize("profile", list(PROFILES))
def test_prepare_is_openmv_nearest_neighbour_in_place(profile):
    dev = runtime.Device(profile)
    force = boardlib.load("force", flash=str(REPO / "board"), device=dev)
    from host_emulator.openmv import image
    frame = np.random.default_rng(0).integers(0, 256, (160, 240), dtype=np.uint8)
    img = image.Image(240, 160, image.GRAYSCALE, buffer=bytearray(frame.tobytes()))
    contract = {"input": {"resize": {"method": "nearest", "width": 45, "height": 30}}}
    small = force.prepare(img, contract)
    assert (small.width(), small.height()) == (45, 30)
    assert np.array_equal(image.pixels(small), nearest(frame))


class _OffByOne:
    """An image whose ``scale`` lands one column short (as a float ``x_scale`` could)."""

    def __init__(self, w, h):
        self.w, self.h = w, h

    def width(self):
        return self.w

    def height(self):
        return self.h

    def scale(self, x_size=None, y_size=None, x_scale=None, y_scale=None, hint=0):
        w = x_size if x_size is not None else int(x_scale * self.w)
        return _OffByOne(w - 1, y_size if y_size is not None else int(y_scale * self.h))


@pytest.mark.parametrize("profile", list(PROFILES))
def test_the_estimator_checks_the_resized_size_on_its_first_frame(profile):
    """``estimate`` scales the frame itself (no call into ``shrink`` per frame) and checks
    the result's size on the first frame, where ``shrink`` raises on every call."""
    dev = runtime.Device(profile)
    force = boardlib.load("force", flash=str(REPO / "board"), device=dev)

    class Model:
        def predict_image(self, img):
            return [0.5, 0.5, 0.5]

    contract = {"input": {"resize": {"width": 45, "height": 30, "method": "nearest"}},
                "output": {"scaling": {"min": [0, 0, 0], "max": [2, 2, 2]}}}
    est = force.ForceEstimator(contract, Model())
    with pytest.raises(ValueError, match="force: resize gave 44x30, wanted 45x30"):
        est.estimate(_OffByOne(240, 160))
    with pytest.raises(ValueError, match="force: resize gave 44x30, wanted 45x30"):
        force.shrink(_OffByOne(240, 160), 45, 30)
    from host_emulator.openmv import image
    ok = force.ForceEstimator(contract, Model())
    assert ok.estimate(image.Image(240, 160, image.GRAYSCALE)) == [1.0, 1.0, 1.0]
