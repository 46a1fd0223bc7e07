"""A tile-flow force model through the whole firmware under the emulator, on every profile: the
virtual walk with ``tests/data/tile_flow_force.tflite`` (96-64-64-3, fixed weights; written by
``tests/data/make_tile_flow_model.py``) under a tile-flow sidecar. Each frame's features
(what the model got) must equal ``tools/train/tile_flow.single`` (numpy) on the frame the
firmware resized, against the integer mean of the first K frames, and each force the model's
output (TFLM on the host) scaled by ``output.scaling``; a tare in mid-walk makes the next K
frames the reference (the sidecar's ``still`` at 255 here: every frame is still), the old one
in use meanwhile."""
import hashlib
import json
import os

import numpy as np
import pytest

from tools.benchmarks import firmware as bench
from tools.benchmarks import tile_flow as tfb
from tools.tflm_reference import TFLM
from tools.train import tile_flow as numpy_flow

PROFILES = ("4.4", "4.6", "5.0")
K = 8
TARE_AT = 40            # the estimate call at which the host-side hook sends the tare


def still_models(models):
    """``models`` with the force sidecar's ``input.reference.still`` at 255 DN: every frame of
    a take is still, so the takes are the K frames after boot and after the tare (the take's
    stillness: tests/test_fw_take.py, tests/test_fw_tare_app.py); returns the folder."""
    path = os.path.join(models, "force.json")
    with open(path) as f:
        side = json.load(f)
    side["input"]["reference"]["still"] = 255
    with open(path, "w") as f:
        json.dump(side, f)
    return models


def run(profile, seconds=2.6):
    """Per estimate call: (60x40 frame as the firmware resized it, the model's input vector,
    the force sent, reference_ready after the call)."""
    calls = []

    def setup(board):
        est = board.module("tile_flow").TileFlowEstimator
        estimate = est.estimate

        def wrapped(self, img):
            if len(calls) == TARE_AT:
                assert self.tare() is True
                assert self.reference_ready() is False
            out = estimate(self, img)
            frame = np.frombuffer(bytes(img.bytearray()), np.uint8)
            calls.append((frame.reshape(40, 60).copy(), np.array(self.flow.vector.tolist()),
                          list(out), self.reference_ready()))
            return out
        est.estimate = wrapped

    import tempfile
    with tempfile.TemporaryDirectory(prefix="paw-tf-run-") as tmp:
        models = still_models(tfb.stage_models(os.path.join(tmp, "models"), frames=K))
        busy, kind, notes, dropped, audio = bench.frame_costs(profile, seconds, models=models,
                                                              setup=setup)
    assert dropped == 0 and audio == 0
    assert any("force: trained model" in n for n in notes), notes
    return calls


@pytest.fixture(scope="module")
def tflm():
    with open(tfb.FIXTURE, "rb") as f:
        return TFLM(f.read())


def test_the_fixture_is_the_committed_model():
    with open(tfb.FIXTURE, "rb") as f:
        data = f.read()
    # written by tests/data/make_tile_flow_model.py (its --check regenerates and compares)
    assert hashlib.sha256(data).hexdigest() == (
        "9cd436a565cbfca10483ae280a28b612e4a2fbc37338858357640bc46023ea69")


@pytest.mark.train     # the script needs TensorFlow: make test-train's .venv-train runs it
def test_the_fixture_is_what_its_script_writes():
    import subprocess
    import sys
    script = os.path.join(os.path.dirname(tfb.FIXTURE), "make_tile_flow_model.py")
    out = subprocess.run([sys.executable, script, "--check"], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr[-2000:]


@pytest.mark.parametrize("profile", PROFILES)
def test_the_firmware_feeds_the_model_the_numpy_features_and_sends_its_forces(profile, tflm):
    calls = run(profile)
    assert len(calls) > TARE_AT + K + 10
    frames = np.array([c[0] for c in calls])
    vectors = np.array([c[1] for c in calls])
    forces = np.array([c[2] for c in calls])
    ready = [c[3] for c in calls]
    # boot: the first K frames are the reference, their features zero (no reference yet)
    assert ready[:K] == [False] * (K - 1) + [True]
    assert not np.any(vectors[:K])
    # the tare: the next K frames are the reference again; the boot one in use meanwhile,
    # the take's last frame zero
    assert ready[TARE_AT:TARE_AT + K] == [False] * (K - 1) + [True]
    assert not np.any(vectors[TARE_AT + K - 1])
    assert all(ready[K:TARE_AT]) and all(ready[TARE_AT + K:])
    for first, last in ((K, TARE_AT + K - 1), (TARE_AT + K, len(calls))):
        take = frames[first - K:first] if first == K else frames[TARE_AT:TARE_AT + K]
        mean = (take.astype(np.int64).sum(axis=0) + K // 2) // K
        prep = numpy_flow.prepare(mean.astype(np.uint8), tiles=(6, 8), margin=2)
        want = np.array([numpy_flow.features(*numpy_flow.single(f, prep))
                         for f in frames[first:last]])
        assert np.max(np.abs(want)) > 0.05          # the walk's loads move the dots
        np.testing.assert_allclose(vectors[first:last], want, rtol=1e-4, atol=1e-5)
    # the forces: the model's outputs on what it got, scaled as output.scaling says
    side = tfb.sidecar(b"")["output"]["scaling"]
    lo, hi = np.array(side["min"]), np.array(side["max"])
    y = tflm.predict(vectors.astype(np.float32))
    np.testing.assert_allclose(forces, y * (hi - lo) + lo, rtol=1e-5, atol=1e-4)
    assert np.ptp(forces[TARE_AT + K:], axis=0).max() > 0.1     # the forces follow the walk


@pytest.mark.parametrize("profile", PROFILES)
def test_req_tare_retakes_the_tile_flow_reference_and_the_status_says_so(profile, tmp_path):
    """REQ_TARE from the host through the firmware (app -> status.tare -> the estimator's
    tare): the answer says "taking", later statuses "ready", no loop error."""
    from tools import emulate
    from tools.pawlink.protocol import P, request_frame
    flash = tmp_path / "flash"
    flash.mkdir()
    emulate.stage(str(flash), models=tfb.stage_models(str(tmp_path / "models"), frames=K))
    t_tare = 1_500_000
    result, rec, _ = emulate.run(profile, seconds=2.6, flash=str(flash),
                                 rx=[(t_tare, request_frame(P.REQ_TARE, 0)[0])],
                                 stimulus="constant:120")   # still: the take completes
    assert result.error is None
    status = rec.of("status")
    answer = [m for m in status if m.t_device_us >= t_tare][0]
    assert answer.reference == "taking" and answer.tares == 1
    later = [m for m in status if m.t_device_us > t_tare + (K + 2) * 1e6 / 43]
    assert later and all(m.reference == "ready" and m.tares == 1 for m in later)
    assert status[-1].loop_errors == 0 and status[-1].faults == 0
    assert result.summary["frames_dropped"] == 0
