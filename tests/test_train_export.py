"""Keras builders, TFLite export, the TFLM check, sidecars and calibration (needs TensorFlow)."""
import json

import numpy as np
import pytest

# TensorFlow is imported by the code under test (tools.train), not here: this module is also
# collected in .venv, where make test-core deselects it by its mark (an import-time skip would
# count as a skip there), and in .venv-train a broken TensorFlow fails these tests, not skips.
pytestmark = pytest.mark.train

from host_emulator import boardlib, runtime  # noqa: E402
from tools import features  # noqa: E402
from tools.train import calibrate, export, force, pipeline, terrain  # noqa: E402


@pytest.fixture(scope="module")
def trained():
    """The published force network after a few epochs on a learnable synthetic task."""
    rng = np.random.default_rng(0)
    x = rng.random((256, 30, 45, 1), dtype=np.float32)
    y = np.stack([x[:, :15].mean((1, 2, 3)), x[:, 15:].mean((1, 2, 3)),
                  x[:, :, :20].mean((1, 2, 3))], 1)
    y = ((y - y.min(0)) / np.ptp(y, 0)).astype(np.float32)
    force.seed_everything(0)
    model = force.build()
    force.fit(model, x, y, x[:64], y[:64], epochs=4, batch=32)
    return model, x, export.to_tflite(model)


def test_published_parameter_counts():
    assert force.build().count_params() == 24_755 == force.n_params(force.CHOSEN)
    for size, first, hidden, params, *_ in force.PUBLISHED_TABLE_I[1:]:
        config = dict(force.CHOSEN, input=size, first=first, hidden=hidden)
        assert force.build(config).count_params() == force.n_params(config) == params
    assert terrain.TerrainNet().build(13, 6).count_params() == 726


def test_float32_export_is_batch1_bn_folded_and_matches_keras_in_tflm(trained):
    model, x, data = trained
    assert export.op_names(data) == ["FULLY_CONNECTED", "RESHAPE"]      # BN and ReLU folded
    ip = export.TFLM(data)
    assert list(ip.inp["shape"]) == [1, 30, 45, 1] and ip.inp["dtype"] == np.float32
    diff = export.check_tflm(data, force.predict(model, x[:50]), x[:50])
    assert diff <= export.TOLERANCE


def test_the_check_refuses_a_model_that_disagrees(trained):
    model, x, data = trained
    ref = force.predict(model, x[:10])
    ref[3, 1] += 1e-3
    with pytest.raises(export.ExportCheckError, match="differs from the reference"):
        export.check_tflm(data, ref, x[:10])


def test_int8_export_has_int8_io_and_stays_close(trained):
    model, x, _ = trained
    q = export.to_tflite(model, int8_representative=x[:100])
    ip = export.TFLM(q)
    assert ip.inp["dtype"] == np.int8 and ip.out["dtype"] == np.int8
    ref = force.predict(model, x[100:150])
    err = np.abs(ip.predict(x[100:150]) - ref) / np.ptp(ref, axis=0)
    assert err.mean() < 0.02 and np.percentile(err, 95) < 0.06      # of each output's range


def test_firmware_input_path_equals_training_inputs(trained):
    """The exported model run the firmware's way (tf on 4.4, ml on 4.6) on emulated images
    gives what TFLM gives on the training features of the same frames."""
    _, _, data = trained
    frames = np.random.default_rng(5).integers(0, 256, (4, 160, 240), dtype=np.uint8)
    res = features.firmware_force_check(data, frames,
                                        features.image_inputs(frames, progress=False), (30, 45))
    assert res["module"] == "tf/ml"
    assert res["max_abs_diff"] <= 1e-5


def _read_sidecar(tmp_path, name):
    """The firmware's own sidecar reader (board/lib/sidecar.py) on the written files."""
    flash = tmp_path / "flash"
    (flash / "models").mkdir(parents=True, exist_ok=True)
    for ext in ("tflite", "json"):
        (flash / "models" / ("%s.%s" % (name, ext))).write_bytes(
            (tmp_path / "m" / ("%s.%s" % (name, ext))).read_bytes())
    (flash / "lib").symlink_to(features.BOARD + "/lib")
    dev = runtime.Device("4.4")
    return boardlib.load("sidecar", flash=str(flash), device=dev).read("models/%s.json" % name,
                                                                        name)


def test_force_sidecar_is_accepted_by_the_firmware(trained, tmp_path):
    model, x, data = trained
    scaler = force.LabelScaler([-66.0, -92.0, 2.0], [75.0, 80.0, 133.0])
    side = pipeline.force_sidecar(data, scaler, (30, 45), {"dataset": "synthetic"})
    export.write_model(str(tmp_path / "m"), "force", data, side)
    contract = _read_sidecar(tmp_path, "force")
    assert contract["output"]["scaling"]["min"] == [-66.0, -92.0, 2.0]
    assert contract["input"]["resize"] == {"method": "nearest", "width": 45, "height": 30}
    written = json.loads((tmp_path / "m" / "force.json").read_text())
    assert written["sha256"] == export.sha256(data)


def test_terrain_network_exports_and_its_sidecar_is_accepted(tmp_path):
    rng = np.random.default_rng(1)
    y = np.repeat(np.arange(6), 20)
    x = rng.normal(0, 1, (120, 13)) + 3 * y[:, None] * np.linspace(-1, 1, 13) + 40
    net = terrain.TerrainNet(epochs=60).fit(x, y)
    assert np.mean(net.predict(x) == y) > 0.8
    data, fig = pipeline.export_terrain(net, x[:30])
    assert (fig["ops"] == ["FULLY_CONNECTED", "RESHAPE", "SOFTMAX"]
            or fig["ops"] == ["FULLY_CONNECTED", "SOFTMAX"])
    assert fig["tflm_vs_keras"] <= export.TOLERANCE
    labels = ["gravel", "concrete", "leaves", "snow", "sand", "grass"]
    export.write_model(str(tmp_path / "m"), "terrain", data,
                       pipeline.terrain_sidecar(data, net, labels, {}))
    contract = _read_sidecar(tmp_path, "terrain")
    assert contract["output"]["labels"] == labels
    np.testing.assert_allclose(contract["features"]["standardise"]["mean"], x.mean(0), rtol=1e-6)


def test_calibration_reads_the_tflite_back_and_fine_tuning_recovers_a_new_unit(trained):
    model, x, data = trained
    keras_copy = calibrate.keras_from_tflite(data)
    np.testing.assert_allclose(force.predict(keras_copy, x[:20]), force.predict(model, x[:20]),
                               atol=1e-5)
    # a "new unit" whose stiffer silicone gives 25% smaller images of the same force: labels x 1.25
    y = force.predict(model, x) * 1.25
    scaler = force.LabelScaler([0, 0, 0], [1, 1, 1])
    before = np.abs(force.predict(keras_copy, x[200:]) - y[200:]).mean()
    force.seed_everything(0)
    tuned = calibrate.fine_tune(data, scaler, x[:160], y[:160], x[160:200], y[160:200], epochs=30)
    after = np.abs(force.predict(tuned, x[200:]) - y[200:]).mean()
    assert after < 0.5 * before


def test_a_folded_input_standardisation_gives_the_same_outputs_and_the_same_graph(trained):
    model, x, _ = trained
    raw = (0.3 + 0.2 * x).astype(np.float32)              # pixel/255-like: positive, small spread
    std = force.Standardiser.fit(raw)
    folded = force.fold_standardiser(model, std)
    ref = force.predict(model, std.transform(raw[:64]))
    np.testing.assert_allclose(force.predict(folded, raw[:64]), ref, atol=export.TOLERANCE)
    assert not np.allclose(force.predict(model, raw[:64]), ref, atol=1e-2)   # the folding matters
    data = export.to_tflite(folded)
    assert export.op_names(data) == ["FULLY_CONNECTED", "RESHAPE"]
    assert export.check_tflm(data, ref, raw[:64]) <= export.TOLERANCE


def test_the_recipe_returns_a_model_on_raw_inputs_that_learns():
    rng = np.random.default_rng(1)                        # three "forces" shifting fixed patterns
    y = rng.random((512, 3)).astype(np.float32)
    x = 0.4 + 0.05 * (y @ rng.standard_normal((3, 1350))) + 0.01 * rng.standard_normal((512, 1350))
    x = x.reshape(512, 30, 45, 1).astype(np.float32)
    force.seed_everything(0)
    recipe = dict(force.RECIPE, epochs=8, batch=64)
    model, hist = force.train(force.CHOSEN, x[:384], y[:384], x[384:], y[384:], recipe)
    assert model.count_params() == 24_755 and len(hist.history["loss"]) == 8
    baseline = np.abs(y[384:] - y[:384].mean(0)).mean()
    assert np.abs(force.predict(model, x[384:]) - y[384:]).mean() < 0.8 * baseline


def test_the_published_recipe_decays_the_rate_and_takes_keras_default_l2():
    """--recipe paper (make calibration): forceEstimation.ipynb's batch 1,024, lr 0.01 x0.98
    every 25 steps, patience 200 / min_delta 1e-4, L2 0.01, raw pixel/255 inputs."""
    r = force.PAPER_RECIPE
    assert (r["batch"], r["lr"], r["decay"], r["epochs"], r["patience"], r["min_delta"],
            r["l2"], r["standardise"]) == (1024, 1e-2, (25, 0.98), 1000, 200, 1e-4, 1e-2, False)
    assert force.RECIPES["default"] is force.RECIPE
    rng = np.random.default_rng(1)
    y = rng.random((512, 3)).astype(np.float32)
    x = 0.4 + 0.05 * (y @ rng.standard_normal((3, 1350))) + 0.01 * rng.standard_normal((512, 1350))
    x = x.reshape(512, 30, 45, 1).astype(np.float32)
    force.seed_everything(0)
    model, hist = force.train(force.CHOSEN, x[:384], y[:384], x[384:], y[384:],
                              dict(r, epochs=60, batch=64))
    steps = int(model.optimizer.iterations)                 # 6 a epoch (384 / 64)
    assert steps == 6 * len(hist.history["loss"]) and steps >= 25
    assert float(model.optimizer.learning_rate) == pytest.approx(0.01 * 0.98 ** (steps // 25))
    dense = [ly for ly in model.layers if ly.__class__.__name__ == "Dense"]
    assert [float(ly.kernel_regularizer.l2) for ly in dense[:-1]] == pytest.approx([0.01, 0.01])
