"""Issue 14, Table I order: the published pipeline's force inputs (a quality-95 JPEG of the
camera's 45x30 frame, resized bicubic by TensorFlow to each structure's size) and the command
that trains Table I on them into a run's metrics (tools/train/published_inputs.py,
tools/train/table_i_inputs.py)."""
import json

import numpy as np
import pytest

from tools.train import calibration

pytestmark = pytest.mark.train


def _frames(n=6, seed=0):
    rng = np.random.default_rng(seed)
    u8 = rng.integers(0, 256, (n, 30, 45, 1)).astype(np.uint8)
    u8[:, 10:20, 10:30] = 200                     # some flat area, as the sole has
    return u8.astype(np.float32) / 255.0


def test_jpeg_is_opencv_quality_95_read_back_by_tensorflow():
    cv2 = pytest.importorskip("cv2")
    tf = pytest.importorskip("tensorflow")
    from tools.train import published_inputs
    x = _frames()
    got = published_inputs.jpeg(x)
    assert got.shape == x.shape and got.dtype == np.float32
    u8 = np.rint(x[0, ..., 0] * 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpeg", u8)           # imwrite's default quality, as published
    want = tf.image.decode_jpeg(buf.tobytes(), channels=1, dct_method="INTEGER_ACCURATE")
    assert np.array_equal(np.rint(got[0] * 255).astype(np.uint8), want.numpy())
    assert 0 < np.abs(got - x).mean() * 255 < 8   # lossy, but close at quality 95
    assert np.array_equal(published_inputs.jpeg(x, quality=100)[..., 0].shape, (6, 30, 45))


def test_bicubic_resize_is_the_identity_at_30x45_and_tensorflows_at_60x90():
    tf = pytest.importorskip("tensorflow")
    from tools.train import published_inputs
    x = _frames()
    assert np.array_equal(published_inputs.resize(x, (30, 45)), x)
    assert np.array_equal(tf.image.resize(x, [30, 45], method="bicubic").numpy(), x)
    up = published_inputs.resize(x, (60, 90))
    assert up.shape == (6, 60, 90, 1)
    assert np.allclose(up, tf.image.resize(x, [60, 90], method="bicubic").numpy())
    flat = published_inputs.resize(np.full((2, 30, 45, 1), 0.5, np.float32), (60, 90))
    assert np.allclose(flat, 0.5, atol=1e-6)


def test_published_inputs_need_the_stored_30x45_frames():
    from tools.train import published_inputs
    with pytest.raises(ValueError, match="stored 30x45"):
        published_inputs.published(np.zeros((2, 60, 90, 1), np.float32), (60, 90))
    with pytest.raises(ValueError, match=r"\(N, H, W, 1\)"):
        published_inputs.jpeg(np.zeros((2, 30, 45), np.float32))


def test_published_60x90_inputs_are_the_30x45_jpeg_upsampled():
    """The published 60x90 structures saw the stored 45x30 JPEG resized bicubic: two frames
    whose 45x30 inputs agree give the same 60x90 input, whatever else their frames hold."""
    pytest.importorskip("cv2")
    from tools.train import published_inputs
    x = _frames()
    big = published_inputs.published(x, (60, 90))
    assert big.shape == (6, 60, 90, 1)
    assert np.array_equal(big, published_inputs.resize(published_inputs.jpeg(x), (60, 90)))
    assert np.array_equal(published_inputs.published(x, (30, 45)), published_inputs.jpeg(x))
    raw = published_inputs.published(x, (60, 90), quality=None)
    assert np.array_equal(raw, published_inputs.resize(x, (60, 90)))


@pytest.mark.parametrize("argv, message", [
    ([], "give --metrics"),
    (["--json", "x.json", "--only", "1,9"], "rows 1-8"),
    (["--json", "x.json", "--only", "a"], "row numbers"),
    (["--json", "x.json", "--only", "1,2", "--chosen"], "row 8"),
    (["--metrics", "nowhere.json"], "no such file"),
])
def test_table_i_inputs_arguments_are_checked_in_one_line(argv, message, capsys, tmp_path,
                                                          monkeypatch):
    from tools.train import table_i_inputs
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        table_i_inputs.main(["--data", str(tmp_path)] + argv)
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def test_the_table_names_the_published_input_path():
    from tests.test_train_calibration import _metrics
    m = _metrics()
    m["force"]["table_i_inputs"] = {"inputs": "published", "quality": 95, "method": "bicubic",
                                    "chosen": True}
    text, ok = calibration.render([("virtual paw", json.loads(json.dumps(m)))])
    assert ok
    assert "Table I on the published input path" in text and "JPEG quality 95" in text
    assert "#8 as well" in text


def test_rows_of_an_earlier_run_fill_a_runs_metrics_and_chosen_replaces_8(tmp_path):
    from tests.test_train_calibration import _metrics
    from tools.train import table_i_inputs
    from tools.train.force import PUBLISHED_TABLE_I
    rows = [{"structure": "s%d" % i, "params": 1, "val_nmae": pub, "test": {}, "est_us": 1,
             "epochs": 300, "published": [pub, us, params]}
            for i, (_, _, _, params, pub, us) in enumerate(PUBLISHED_TABLE_I, 1)]
    eight = {"val_nmae": 0.0140, "test": {"mae_fx": 1.8, "mae_fy": 1.9, "mae_fz": 2.1},
             "train": {}}
    (tmp_path / "rows.json").write_text(json.dumps({
        "table_i": rows, "chosen": eight,
        "table_i_inputs": {"inputs": "published", "epochs": 300, "rows": list(range(1, 9)),
                           "quality": 95, "method": "bicubic"}}))
    m = _metrics(val=0.0127, mae=(1.34, 1.74, 2.48))
    m["force"]["table_i"] = m["force"]["table_i"][::-1]
    (tmp_path / "metrics.json").write_text(json.dumps(m))
    assert table_i_inputs.main(["--data", str(tmp_path), "--metrics",
                                str(tmp_path / "metrics.json"), "--rows",
                                str(tmp_path / "rows.json"), "--chosen"]) == 0
    got = json.loads((tmp_path / "metrics.json").read_text())["force"]
    # rows 1-7 as given, row 8 is #8 (the chosen figures of the same run)
    assert [r["val_nmae"] for r in got["table_i"]] == [r[4] for r in PUBLISHED_TABLE_I[:7]] + [
        0.0140]
    assert got["val_nmae"] == 0.0140 and got["test"]["mae_fx"] == 1.8
    assert got["firmware_path"]["val_nmae"] == 0.0127
    assert got["table_i_inputs"]["chosen"] is True
    text, ok = calibration.render([("virtual paw", {**m, "force": got})])
    assert ok, text
