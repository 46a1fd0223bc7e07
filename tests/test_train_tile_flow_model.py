"""The tile-flow force network (tools/train/tile_flow_model.py, tile_flow_run.py): the
standardisations folded into the exported weights and back, the export checked in TFLM and
through the firmware's estimator, and the commands end to end on a few units (needs
TensorFlow)."""
import json
import os

import numpy as np
import pytest

# TensorFlow is imported by the code under test: this module is collected in .venv too, where
# make test-core deselects it by its mark (see test_train_export.py)
pytestmark = pytest.mark.train

from tools.train import tile_flow_data as tfd  # noqa: E402
from tools.train import tile_flow_model as tfm  # noqa: E402
from tools.train import tile_flow_run  # noqa: E402
from tools.train.__main__ import main  # noqa: E402


@pytest.fixture(scope="module")
def net():
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 0.4, (2000, tfd.N_FEATURES)) + rng.normal(0, 0.1, tfd.N_FEATURES)
    y = np.stack([30 * x[:, 0] - 5, 20 * x[:, 50] + 3, 40 * (x[:, 10] + x[:, 60]) + 10], 1)
    n, _ = tfm.train(x[:1600], y[:1600], x[1600:1800], y[1600:1800], seed=0)
    return n, x, y


def test_training_learns_and_folding_keeps_the_function(net):
    n, x, y = net
    test = slice(1800, None)
    assert np.abs(n.predict(x[test]) - y[test]).mean() < 0.5 * np.abs(y[test] - y.mean(0)).mean()
    lo, hi = y.min(0) - 1, y.max(0) + 2
    folded = tfm.fold(n, lo, hi)
    y01 = np.asarray(folded(x.astype(np.float32)), np.float64)
    assert np.allclose(y01 * (hi - lo) + lo, n.predict(x), atol=1e-3)
    back = tfm.unfold(folded, lo, hi, n.mx, n.sx, n.my, n.sy)
    assert np.allclose(back.predict(x), n.predict(x), atol=1e-3)


def test_export_is_fully_connected_float32_and_checked_in_tflm(net):
    from tools.train import export
    n, x, y = net
    lo, hi = y.min(0), y.max(0)
    tfl, fig = tile_flow_run.export_model(n, lo, hi, x[:50].astype(np.float32))
    assert fig["ops"] == ["FULLY_CONNECTED"]
    ip = export.TFLM(tfl)
    assert list(ip.inp["shape"]) == [1, 96] and ip.inp["dtype"] == np.float32
    assert fig["tflm_vs_keras"] <= export.TOLERANCE and fig["fold_vs_unfolded"] < 1e-4
    got = ip.predict(x[:50].astype(np.float32)) * (hi - lo) + lo
    assert np.allclose(got, n.predict(x[:50]), atol=1e-2)


def test_fine_tuning_with_replay_keeps_or_improves_validation(net):
    n, x, y = net
    shifted = y * 1.2 + 4.0                   # a stiffer, offset paw
    tuned, info = tfm.finetune(n, x[:80], shifted[:80], x[80:100], shifted[80:100],
                               replay=(x[200:1600], y[200:1600]), seed=0)
    assert info["val_mae"] <= info["start_val_mae"]
    before = np.abs(n.predict(x[1800:]) - shifted[1800:]).mean()
    after = np.abs(tuned.predict(x[1800:]) - shifted[1800:]).mean()
    assert after < before


def test_calibration_fits_the_gain_first_then_fine_tunes_with_replay(net):
    """calibrate's recipe (gain, then (b)) on a paw that reads 1.3x: the gain is found on the
    fitting frames and it beats recipe (b) alone from the same start on later frames."""
    from tools.train import calibrate
    n, x, y = net
    stiff = y * [1.3, 1.3, 1.3]
    args = (x[:80], stiff[:80], x[80:100], stiff[80:100], (x[200:1600], y[200:1600]))
    tuned, info = calibrate.gain_then_replay(n, *args, seed=0)
    assert np.allclose(info["gain"], 1.3, atol=0.05)
    assert info["val_mae"] <= info["start_val_mae"]
    b, _ = tfm.finetune(n, *args, seed=0)
    err = {m: np.abs(f.predict(x[1800:]) - stiff[1800:]).mean() for m, f in
           (("zero", n), ("b", b), ("gain, b", tuned))}
    assert err["gain, b"] < err["b"] < err["zero"]


def test_train_export_and_calibrate_end_to_end(tmp_path, capsys, monkeypatch):
    """tile-flow on 2 units x 150 frames writes the model, its sidecar (read by the firmware's
    sidecar reader) and the replay frames; calibrate fine-tunes it on a dataset of unit 20."""
    from tools.virtual_paw.generate import generate
    monkeypatch.setattr(tfd, "CACHE", str(tmp_path / "features"))
    models, reports = tmp_path / "models", tmp_path / "reports"
    assert main(["tile-flow", "--models", str(models), "--reports", str(reports),
                 "--units", "0-1", "--frames", "150", "--trajectory-frames", "300",
                 "--eval-units", "20", "--control-units", "0", "--eval-frames", "300",
                 "--finetune", "100"]) in (0, None)
    out = capsys.readouterr().out
    assert "unseen 20" in out and "control 0" in out and "after 100 frames (b)" in out
    side = json.loads((models / "force.json").read_text())
    assert side["input"] == tfd.spec() and side["task"] == "force"
    m = json.loads((reports / "tile_flow.json").read_text())
    assert m["n_train"] > 60 and set(m["unseen"]) == {"20"}
    assert m["summary"]["x_control_zero_100"] == pytest.approx(
        m["unseen"]["20"]["zero_100"] / m["control"]["0"]["zero_100"])
    assert m["feature_code"] == "board" and m["export"]["firmware_path"] < 1e-3
    assert os.path.exists(models / "force_replay.npz")
    paw = str(tmp_path / "unit20")
    generate(paw, frames=300, clips_per_class=0, unit=20, seed=20, progress=False,
             camera="paper")
    out_dir = tmp_path / "paw20"
    assert main(["calibrate", "--model", str(models / "force.tflite"), "--data", paw,
                 "--frames", "100", "--out", str(out_dir)]) in (0, None)
    lines = capsys.readouterr().out.splitlines()
    lines = lines[[i for i, ln in enumerate(lines) if ln.startswith("held-out")][0]:]
    assert lines[0].startswith("held-out frames of this paw: 180")
    before, after = (float(ln.split("|F|")[1].split()[0]) for ln in lines[1:3])
    # the dataset's held-out frames are the training command's test frames of unit 20 (the
    # same rendering, features and model; frames.csv keeps 4 decimals)
    assert before == pytest.approx(m["unseen"]["20"]["zero_100"], abs=0.01)
    side2 = json.loads((out_dir / "force.json").read_text())
    assert side2["input"] == tfd.spec()
    assert side2["provenance"]["calibrated_from"]["frames"] == 100
    assert side2["provenance"]["calibrated_from"]["recipe"] == "per-axis gain, then b (replay 1:1)"
    assert after <= before + 1.0
