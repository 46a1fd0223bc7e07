"""Issue 14: the calibration table against the paper, the published split, the per-paw
calibration command's errors, and the reference frames of a virtual dataset (no TensorFlow)."""
import json

import numpy as np
import pytest

from tools.train import calibration, reference
from tools.train.__main__ import main
from tools.train.reports import PUBLISHED_TABLE_II
from tools.train.split import paper_split


def _metrics(val=0.0147, mae=(1.86, 1.92, 2.05), order=1.0, cv=None, net=0.779):
    from tools.train.force import PUBLISHED_TABLE_I
    table = []
    for k, (size, first, hidden, params, pub, us) in enumerate(PUBLISHED_TABLE_I):
        v = pub if order > 0 else PUBLISHED_TABLE_I[-1 - k][4]
        table.append({"structure": "s%d" % k, "val_nmae": v, "published": [pub, us, params]})
    methods = [{"name": n, "cv_mean": (cv if cv is not None else m)}
               for n, (_, m, _) in PUBLISHED_TABLE_II.items()]
    for r in methods:
        if r["name"] == "Neural network":
            r["cv_mean"] = net
    return {"dataset": {"frames": 18000, "clips": 282}, "host": "test",
            "force": {"val_nmae": val,
                      "test": {"mae_fx": mae[0], "mae_fy": mae[1], "mae_fz": mae[2]},
                      "table_i": table, "split": {"method": "paper"}},
            "terrain": {"methods": methods}}


def test_the_paper_itself_passes_every_row():
    text, ok = calibration.render([("virtual paw", _metrics())])
    assert ok, text
    assert "15 of 15 judged rows within tolerance" in text


@pytest.mark.parametrize("change, row", [
    (dict(val=0.0147 * 1.26), "validation MAE, normalised | 0.0147 | 0.0185"),
    (dict(mae=(1.86, 1.92, 2.05 * 0.74)), "test MAE fz (N) | 2.050 | 1.517"),
    (dict(order=-1), "Spearman rho"),
    (dict(net=0.69), "Table II Neural network: CV mean | 0.779 | 0.690"),
    (dict(net=0.70), "Table II: best CV mean minus the network's | 0.000 | 0.0360"),
])
def test_one_figure_out_of_tolerance_fails_its_row_and_the_table(change, row):
    text, ok = calibration.render([("virtual paw", _metrics(**change))])
    assert not ok
    line = next(ln for ln in text.splitlines() if row in ln)
    assert line.endswith("**no** |"), line


def test_the_network_within_003_of_the_best_passes():
    # GNB 0.736 best
    text, ok = calibration.render([("virtual paw", _metrics(net=0.736 - 0.029))])
    assert ok, text
    assert not calibration.render([("virtual paw", _metrics(net=0.736 - 0.031))])[1]


def test_spearman_of_reversed_order_is_minus_one():
    assert calibration.spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert calibration.spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)


def test_before_and_after_columns_and_cli(tmp_path, capsys):
    before, after = tmp_path / "b.json", tmp_path / "a.json"
    before.write_text(json.dumps(_metrics(val=0.059)))
    after.write_text(json.dumps(_metrics()))
    out = tmp_path / "cal.md"
    assert main(["calibration-table", "--before", str(before), "--metrics", str(after),
                 "--out", str(out)]) == 0
    text = out.read_text()
    assert "| figure | paper | before | virtual paw | tolerance | virtual paw within? |" in text
    assert "| 0.0147 | 0.0590 | 0.0147 |" in text
    assert main(["calibration-table", "--metrics", str(tmp_path / "missing.json"),
                 "--out", str(out)]) == 2
    assert "no such metrics file" in capsys.readouterr().err


def test_paper_split_is_the_notebooks_10_and_10_of_the_rest_at_random():
    tr, va, te = paper_split(17975)
    assert len(te) == 1798 and len(va) == 1618 and len(tr) == 17975 - 1798 - 1618
    assert not set(tr) & set(va) and not set(tr) & set(te) and not set(va) & set(te)
    # random frames, not blocks: most test frames have a training neighbour
    trs = set(tr.tolist())
    assert np.mean([(i - 1 in trs) or (i + 1 in trs) for i in te]) > 0.9
    assert np.array_equal(paper_split(17975)[2], te)


def test_calibrate_command_names_a_missing_sidecar_and_too_many_frames(tmp_path, capsys):
    model = tmp_path / "force.tflite"
    model.write_bytes(b"x")
    data = tmp_path / "paw"
    data.mkdir()
    assert main(["calibrate", "--model", str(model), "--data", str(data)]) == 2
    assert "its sidecar" in capsys.readouterr().err


def test_the_calibration_gain_is_per_axis_and_guarded():
    """The per-axis gain of a tile-flow calibration (reports/transfer.md, "The 400-frame
    recipe, chosen on validation paws"): least squares through the origin per axis; a quiet
    axis (label RMS under 5 N) or a gain outside 0.5..2 keeps 1."""
    from tools.train.calibrate import axis_gain
    rng = np.random.default_rng(0)
    pred = rng.normal(0.0, 30.0, (400, 3))
    y = pred * [1.2, 0.8, 1.1] + rng.normal(0.0, 1.0, (400, 3))
    assert np.allclose(axis_gain(pred, y), [1.2, 0.8, 1.1], atol=0.01)
    quiet = y.copy()
    quiet[:, 1] = pred[:, 1] * 0.04             # RMS 1.2 N: too quiet to fit a gain on
    assert axis_gain(pred, quiet)[1] == 1.0
    wild = y * [1.0, 1.0, 3.0]                  # a gain of 3.3 is a fault, not a sole
    assert np.allclose(axis_gain(pred, wild), [1.2, 0.8, 1.0], atol=0.01)
    assert np.allclose(axis_gain(pred, -y), [1.0, 1.0, 1.0])


def test_virtual_dataset_has_reference_frames_of_the_unloaded_sole(tmp_path):
    from tools.virtual_paw.camera import Camera
    from tools.virtual_paw.generate import generate
    root = str(tmp_path / "d")
    generate(root, frames=30, clips_per_class=0, unit=3, seed=1, progress=False)
    frames = reference.load_frames(root)
    assert frames.shape == (8, 160, 240) and frames.dtype == np.uint8
    rest = Camera(3).render()
    assert np.abs(frames.astype(int) - rest).mean() < 4        # noise only: no load
    r = reference.load_reference(root, (30, 45))
    assert r.shape[:2] == (30, 45)


def test_a_dataset_without_reference_frames_is_named(tmp_path):
    from tools.dataset import DatasetError
    with pytest.raises(DatasetError, match="reference: no reference frames"):
        reference.load_frames(str(tmp_path))


def test_walk_and_unit_lists_are_checked_in_one_line(tmp_path, capsys):
    assert main(["walk", "--models", str(tmp_path), "--units", "0"]) == 2
    assert "no force.json there" in capsys.readouterr().err
    assert main(["walk", "--models", "models", "--units", "0,x"]) == 2
    assert "--units 0,x: unit seeds must be non-negative integers" in capsys.readouterr().err


def test_walk_runs_the_firmware_on_another_unit():
    from tools.train import walk
    rows = walk.walk("models", [5], seconds=1.5)
    assert rows[0]["unit"] == 5 and rows[0]["frames_dropped"] == 0
    assert rows[0]["force_messages"] >= 40 and rows[0]["force_mag_mae_n"] > 0


def test_the_table_says_when_table_ii_is_the_published_protocol_over_several_splits():
    m = _metrics()
    text, _ = calibration.render([("virtual paw", m)])
    assert "published notebook's protocol" not in text
    m["terrain"].update(protocol="paper", splits=5)
    text, _ = calibration.render([("virtual paw", m)])
    assert "Table II under the published notebook's protocol, CV means over 5 random" in text
