"""``python -m tools.train gain`` (tools/train/gain.py): one force gain from a paw standing.

The fit through the origin, the sidecar it writes (output.scaling times g, the rest identical,
read by the firmware's own parser), the recording path on a pawlink CSV, the one-line errors,
and the virtual paw end to end through the firmware's estimator (no TensorFlow: core suite)."""
import csv
import hashlib
import json
import os

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from tools.pawlink.csvout import columns
from tools.train import gain, gain_bias
from tools.virtual_paw import stand
from tools.train.__main__ import main

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = os.path.join(REPO, "models", "force.tflite")


@pytest.fixture(scope="module")
def shipped():
    with open(MODEL, "rb") as f:
        tfl = f.read()
    with open(os.path.splitext(MODEL)[0] + ".json") as f:
        return tfl, json.load(f)


def _error(capsys, argv):
    """(exit status, the stderr lines) of the command."""
    rc = main(argv)
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("[")]
    return rc, err


# -- the fit ------------------------------------------------------------------------------------

def test_the_fit_recovers_a_known_gain():
    rng = np.random.default_rng(0)
    known = np.repeat([60.0, 90.0, 120.0], 40)
    assert gain.fit(known, known / 1.23, "x") == pytest.approx(1.23, rel=1e-12)
    noisy = known / 0.87 + rng.normal(0.0, 2.0, len(known))
    assert gain.fit(known, noisy, "x") == pytest.approx(0.87, abs=0.005)
    # least squares through the origin, not the ratio of the means
    est = np.array([50.0, 100.0])
    assert gain.fit([60.0, 100.0], est, "x") == pytest.approx((3000 + 10000) / (2500 + 10000))


@pytest.mark.parametrize("known, est, words", [
    ([], [], "unit 7: no standing frames"),
    ([60.0, 90.0], [0.0, 0.0], "unit 7: the fz estimates are all zero (2 frames)"),
    ([60.0], [float("nan")], "unit 7: a force estimate or known load is not finite"),
])
def test_the_fit_refuses_what_has_no_gain(known, est, words):
    with pytest.raises(gain.GainError) as e:
        gain.fit(known, est, "unit 7")
    assert str(e.value).startswith(words)


def test_a_gain_outside_half_to_two_is_refused():
    assert gain.check(0.5, "f.csv") == 0.5 and gain.check(2.0, "f.csv") == 2.0
    for g in (0.49, 2.01):
        with pytest.raises(gain.GainError, match=r"^f\.csv: gain %.3f outside 0\.5\.\.2 " % g):
            gain.check(g, "f.csv")


def test_the_standing_frames_are_flat_and_at_their_loads():
    poses, load = stand.standing([60.0, 120.0], 43, seed=0)
    assert poses.shape == (86, 6) and load.tolist() == [60.0] * 43 + [120.0] * 43
    assert np.all(np.abs(poses[:, 3:5]) <= stand.SWAY_DEG) and np.all(poses[:, 5] == 0)
    assert np.all(np.abs(poses[:, :2]) <= stand.SHEAR * load[:, None] + 1e-9)
    assert np.all(np.abs(poses[:, 2] / load - 1) < stand.FLUCT + 5 * stand.NOISE)
    assert np.abs(poses[:, 3:5]).max() > 0.5 * stand.SWAY_DEG      # it does sway
    again, _ = stand.standing([60.0, 120.0], 43, seed=0)
    assert np.array_equal(poses, again)
    assert not np.array_equal(poses, stand.standing([60.0, 120.0], 43, seed=1)[0])


# -- the sidecar --------------------------------------------------------------------------------

def _without(side):
    out = json.loads(json.dumps(side))
    del out["output"]["scaling"]
    out["provenance"].pop("gain", None)
    return out


def test_the_sidecar_is_scaled_by_g_and_nothing_else_changes(shipped):
    _, side = shipped
    new = gain.scaled(side, 1.25, {"gain": 1.25, "unit": 25})
    s0, s1 = side["output"]["scaling"], new["output"]["scaling"]
    assert s1["min"] == pytest.approx([1.25 * v for v in s0["min"]], rel=1e-12)
    assert s1["max"] == pytest.approx([1.25 * v for v in s0["max"]], rel=1e-12)
    assert _without(new) == _without(side) and "gain" not in side["provenance"]
    twice = gain.scaled(new, 0.9, {"gain": 0.9})
    assert twice["provenance"]["gain"]["previous"] == {"gain": 1.25, "unit": 25}
    assert twice["output"]["scaling"]["max"][2] == pytest.approx(0.9 * 1.25 * s0["max"][2])


def test_the_virtual_paw_end_to_end_through_the_firmware(tmp_path, capsys, shipped):
    """Unit 25 (stiffness 1.17, the stiffest unseen sole: the model reads it low): the gain is
    above 1 and the standing fz error shrinks; the firmware's parser takes the new sidecar and
    its estimates are g times the old ones."""
    tfl, side = shipped
    out = tmp_path / "flash" / "models"
    assert main(["gain", "--model", MODEL, "--unit", "25", "--out", str(out),
                 "--frames", "10"]) == 0
    text = capsys.readouterr().out
    g = float(text.split("gain g = ")[1].split()[0])
    assert 1.15 < g < 1.45 and "unit 25: gain g = %.4f from 30 standing frames" % g in text
    assert (out / "force.tflite").read_bytes() == tfl
    new = json.loads((out / "force.json").read_text())
    assert new["output"]["scaling"]["max"] == pytest.approx(
        [g * v for v in side["output"]["scaling"]["max"]], rel=1e-4)
    prov = new["provenance"]["gain"]
    assert prov["unit"] == 25 and prov["loads"] == [60.0, 90.0, 120.0] and prov["frames"] == 30
    assert prov["gain"] == pytest.approx(g, abs=1e-4)
    assert prov["stiffness"] == pytest.approx(1.174, abs=1e-3)
    assert prov["fz_mae_before"] > 12.0 and prov["fz_mae_after"] < 0.3 * prov["fz_mae_before"]
    os.symlink(os.path.join(REPO, "board", "lib"), tmp_path / "flash" / "lib")
    sc = boardlib.load("sidecar", flash=str(tmp_path / "flash"), device=runtime.Device("4.4"))
    contract = sc.read("models/force.json", "force")
    assert contract["output"]["scaling"] == new["output"]["scaling"]
    poses, _ = stand.standing([90.0], 4)
    imgs, refs = gain.render(25, poses, gain.reference_frames(side))
    old = gain.estimates(tfl, side, imgs, refs)
    assert gain.estimates(tfl, new, imgs, refs) == pytest.approx(prov["gain"] * old, rel=1e-5,
                                                                 abs=1e-3)


def test_the_gain_follows_the_soles_stiffness(shipped):
    """The same paw cast softer and harder: the image depends on F / k only, so the model reads
    the harder sole low and the gain rises with k."""
    from tools.virtual_paw.unit import Unit
    tfl, side = shipped
    poses, load = stand.standing(gain.LOADS, 6)
    gains = []
    for k in (0.8, 1.0, 1.2):
        u = Unit(0)
        u.stiffness = k
        imgs, refs = gain.render(u, poses, gain.reference_frames(side))
        gains.append(gain.fit(load, gain.estimates(tfl, side, imgs, refs)[:, 2], "u"))
    assert gains[0] < gains[1] < gains[2]
    assert gains[2] / gains[0] > 1.25           # 1.5 if the gain were k itself


# -- a recording of a real paw --------------------------------------------------------------------

def _recording(path, fz_values, ready=True, extra=None):
    """A pawlink CSV (tools/pawlink/csvout.py columns): a status row, then force rows."""
    names = columns(["gravel", "sand"]) + ([extra] if extra else [])
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, names)
        w.writeheader()
        w.writerow({"type": "hello", "seq": 0})
        w.writerow({"type": "force", "seq": 1, "fx": 0, "fy": 0, "fz": 999.0})   # before ready
        w.writerow({"type": "status", "seq": 2, "reference": "ready" if ready else "taking"})
        for i, v in enumerate(fz_values):
            row = {"type": "force", "seq": 3 + i, "fx": 1.0, "fy": -1.0, "fz": v}
            if extra:
                row[extra] = "" if i == 0 else 80.0
            w.writerow(row)
    return str(path)


def test_a_recording_gives_its_gain(tmp_path, capsys, shipped):
    path = _recording(tmp_path / "stand.csv", [65.0, 65.0, 65.0, 65.0])
    out = tmp_path / "paw"
    assert main(["gain", "--model", MODEL, "--csv", path, "--fz", "78", "--out", str(out)]) == 0
    new = json.loads((out / "force.json").read_text())
    prov = new["provenance"]["gain"]
    assert prov["standing_gain"] == 1.2     # the row of 999 N before ready left out
    b = gain.read_bias(MODEL, shipped[0])[0]
    assert prov["standing_bias"] == b and prov["gain"] == round(1.2 / b, 6)
    assert prov["frames"] == 4
    assert ("gain g = %.4f from 4 standing frames (standing fit 1.2000 / standing bias %.4f"
            % (1.2 / b, b)) in capsys.readouterr().out
    # a column of known loads: rows with an empty cell are not standing ones
    path = _recording(tmp_path / "col.csv", [10.0, 100.0, 100.0], extra="known_fz")
    assert main(["gain", "--model", MODEL, "--csv", path, "--fz-column", "known_fz",
                 "--out", str(out), "--no-bias"]) == 0
    prov = json.loads((out / "force.json").read_text())["provenance"]["gain"]
    assert prov["gain"] == 0.8 and prov["standing_bias"] == 1.0 and prov["bias_file"] is None


def test_bad_input_is_one_line_naming_the_problem_and_the_place(tmp_path, capsys):
    out = str(tmp_path / "o")
    good = _recording(tmp_path / "ok.csv", [65.0])
    cases = [
        (["--csv", str(tmp_path / "none.csv"), "--fz", "60"], "--csv %s: no such file"
         % (tmp_path / "none.csv")),
        (["--csv", good], "--csv %s: give the known load, --fz N or --fz-column NAME" % good),
        (["--csv", good, "--fz", "-3"], "--fz -3: the known load must be > 0 N"),
        (["--csv", good, "--fz-column", "load"], "%s: no column 'load'" % good),
        (["--csv", _recording(tmp_path / "z.csv", [0.0, 0.0]), "--fz", "60"],
         "%s: no force rows with a known load after the reference was ready (2 read under 25 %% "
         "of it: is the paw standing on the load?)" % (tmp_path / "z.csv")),
        (["--csv", _recording(tmp_path / "n.csv", []), "--fz", "60"],
         "%s: no force rows with a known load after the reference was ready"
         % (tmp_path / "n.csv")),
        (["--csv", _recording(tmp_path / "t.csv", [60.0], ready=False), "--fz", "60"],
         "%s: no status row says the reference is ready" % (tmp_path / "t.csv")),
        (["--csv", _recording(tmp_path / "b.csv", ["abc"]), "--fz", "60"],
         "%s line 5: fz 'abc' is not a number" % (tmp_path / "b.csv")),
        (["--csv", good, "--fz", "200"], "%s: gain 3.077 outside 0.5..2" % good),
        (["--unit", "3", "--fz", "60"], "--fz / --fz-column: the known load of a recording"),
        (["--unit", "3", "--loads", "60,x"], "--loads 60,x: give known loads in N"),
        (["--unit", "3", "--frames", "0"], "--frames 0: give at least 1 standing frame"),
        (["--unit", "-1"], "--unit -1: unit seeds are non-negative integers"),
    ]
    for args, words in cases:
        rc, err = _error(capsys, ["gain", "--model", MODEL, "--out", out] + args)
        assert rc == 2 and len(err) == 1 and err[0].startswith("error: " + words), (args, err)
    no_fz = tmp_path / "nofz.csv"
    no_fz.write_text("type,seq,fx\nforce,1,2\n")
    rc, err = _error(capsys, ["gain", "--model", MODEL, "--out", out, "--csv", str(no_fz),
                              "--fz", "60"])
    assert rc == 2 and err == ["error: %s: no column 'fz' (a pawlink CSV: pawlink record --csv)"
                               % no_fz]
    rc, err = _error(capsys, ["gain", "--model", str(tmp_path / "m.tflite"), "--out", out,
                              "--unit", "3"])
    assert rc == 2 and err == ["error: --model %s: no such model file" % (tmp_path / "m.tflite")]
    rc, err = _error(capsys, ["gain", "--model", MODEL, "--out", os.path.dirname(MODEL),
                              "--unit", "3"])
    assert rc == 2 and err[0].startswith("error: --out %s: the model's own folder"
                                         % os.path.dirname(MODEL))
    assert not os.path.exists(out)


# -- the model's standing bias (tools/train/gain_bias.py, models/force_gain.json) ---------------

def _model_copy(tmp_path, shipped, bias=None, sha=None):
    """models/force.tflite + .json copied into tmp_path/m, with a force_gain.json of ``bias``."""
    tfl, side = shipped
    m = tmp_path / "m"
    m.mkdir(parents=True)
    (m / "force.tflite").write_bytes(tfl)
    (m / "force.json").write_text(json.dumps(side))
    if bias is not None:
        (m / "force_gain.json").write_text(json.dumps(
            {"standing_bias": bias, "model_sha256": sha or hashlib.sha256(tfl).hexdigest()}))
    return str(m / "force.tflite")


def test_the_shipped_bias_is_of_the_shipped_model(shipped):
    """A retrained models/force.tflite without a remade force_gain.json fails here (and the
    gain command refuses it): the remake is its file's ``command``."""
    with open(gain_bias.bias_path(MODEL)) as f:
        spec = json.load(f)
    assert spec["model_sha256"] == hashlib.sha256(shipped[0]).hexdigest()
    assert gain.read_bias(MODEL, shipped[0]) == (spec["standing_bias"],
                                                 gain_bias.bias_path(MODEL))
    assert 0.95 < spec["standing_bias"] < 1.08 and len(spec["units"]) >= 8
    trained = gain_bias.training_units(shipped[1])
    assert set(spec["units"]) <= trained and not trained & set(range(20, 28))
    ratios = [r["ratio"] for r in spec["per_unit"].values()]
    assert spec["standing_bias"] == pytest.approx(np.exp(np.mean(np.log(ratios))), abs=1e-4)
    assert spec["command"].startswith("python -m tools.train gain --bias ")


def test_the_gain_is_the_standing_fit_over_the_bias(tmp_path, capsys, shipped):
    model = _model_copy(tmp_path, shipped, bias=1.2)
    runs = {}
    for extra in ([], ["--no-bias"]):
        out = tmp_path / ("o%d" % len(extra))
        assert main(["gain", "--model", model, "--unit", "25", "--frames", "3",
                     "--out", str(out)] + extra) == 0
        runs[len(extra)] = (json.loads((out / "force.json").read_text())["provenance"]["gain"],
                            capsys.readouterr().out)
    (cor, text), (raw, raw_text) = runs[0], runs[1]
    assert cor["standing_gain"] == raw["standing_gain"] == raw["gain"]
    assert cor["gain"] == pytest.approx(raw["gain"] / 1.2, abs=2e-6)
    assert cor["standing_bias"] == 1.2 and raw["standing_bias"] == 1.0
    assert cor["bias_file"] == os.path.join(os.path.dirname(model), "force_gain.json")
    assert ("gain g = %.4f from 9 standing frames (standing fit %.4f / standing bias 1.2000, %s)"
            % (cor["gain"], raw["gain"], cor["bias_file"])) in text
    assert "/ standing bias 1.0000, none)" in raw_text


def test_a_bias_file_of_another_model_is_refused(tmp_path, capsys, shipped):
    for sub, spec, words in [
            ("sha", dict(bias=1.02, sha="0" * 64), "measured on another model (sha256 "
                                                   "000000000000..."),
            ("big", dict(bias=1.6), "standing_bias 1.6 outside 0.8..1.25")]:
        model = _model_copy(tmp_path / sub, shipped, **spec)
        rc, err = _error(capsys, ["gain", "--model", model, "--unit", "3", "--out",
                                  str(tmp_path / "o")])
        assert rc == 2 and err[0].startswith("error: %s: %s" % (gain_bias.bias_path(model),
                                                                words)), err
        assert len(err) == 1 and not os.path.exists(tmp_path / "o")
    bad = tmp_path / "big" / "m" / "force_gain.json"
    bad.write_text('{"standing_bias": 1.0}')
    rc, err = _error(capsys, ["gain", "--model", str(bad.parent / "force.tflite"),
                              "--unit", "3", "--out", str(tmp_path / "o")])
    assert rc == 2 and err == ["error: %s: no standing_bias and model_sha256 ('model_sha256')"
                               % bad]
    rc, err = _error(capsys, ["gain", "--model", str(bad.parent / "force.tflite"),
                              "--unit", "3", "--out", str(tmp_path / "o"), "--no-bias",
                              "--frames", "0"])     # --no-bias: the file is not read at all
    assert rc == 2 and err == ["error: --frames 0: give at least 1 standing frame per load"]


def test_the_walks_best_gain_is_a_fit_on_its_stance_messages():
    t_truth = np.arange(0, 1000000, 1000)
    truth = np.zeros((len(t_truth), 3))
    truth[:, 2] = np.where(np.arange(len(t_truth)) % 400 < 250, 80.0, 0.0)
    truth[:, 0] = 0.1 * truth[:, 2]
    t_est = t_truth[::23] + 300                 # the nearest truth row, as tools.emulate.score
    est = truth[::23] / 1.25
    est[truth[::23, 2] == 0, 2] = 3.0          # swing: read as 3 N, left out of the fit
    g, mae_g, mae0 = gain_bias.walk_gain((t_est, est, t_truth, truth))
    assert g == pytest.approx(1.25, rel=1e-9)
    stance = truth[::23, 2] > 0
    assert mae0 == pytest.approx(np.mean(np.where(stance, 0.2 * np.hypot(80, 8), 3.0)))
    assert mae_g == pytest.approx(np.mean(np.where(stance, 0.0, 3.75)))


def test_the_bias_command_measures_and_writes_beside_the_model(tmp_path, capsys, shipped):
    model = _model_copy(tmp_path, shipped)
    rc, err = _error(capsys, ["gain", "--model", model, "--bias", "3,22"])
    assert rc == 2 and err == ["error: --bias 3,22: unit 22 is not one of the model's training "
                               "units (0-19,28-99,116-119): b is measured on training paws "
                               "only, the unseen ones check it"]
    assert main(["gain", "--model", model, "--bias", "3", "--frames", "3",
                 "--walk-seconds", "4"]) == 0
    assert "standing bias b = " in capsys.readouterr().out
    spec = json.loads((tmp_path / "m" / "force_gain.json").read_text())
    row = spec["per_unit"]["3"]
    assert spec["units"] == [3] and spec["model_sha256"] == hashlib.sha256(shipped[0]).hexdigest()
    assert spec["standing_bias"] == row["ratio"] == pytest.approx(
        row["standing_gain"] / row["walk_gain"], abs=1e-4)
    assert 0.8 < row["walk_gain"] < 1.3 and row["walk_mae_with_walk_gain_n"] <= row["walk_mae_n"]
    assert gain.read_bias(model, shipped[0])[0] == spec["standing_bias"]


def test_no_stage_of_the_board_carries_the_bias_file(tmp_path):
    """Host only: the firmware never sees force_gain.json (not a task sidecar), so the staged
    flash (deploy, the emulator) is the same with and without it."""
    from tools import flash
    assert os.path.isfile(os.path.join(REPO, "models", "force_gain.json"))
    staged = [p for p, _ in flash.stage(tmp_path / "a")]
    assert "models/force.json" in staged and not any("gain" in p for p in staged)
    assert not any("gain" in p for p in flash.tree(tmp_path / "a"))


def test_a_recording_keeps_only_the_first_ready_reference_and_the_loaded_rows(tmp_path, capsys,
                                                                             shipped):
    # after a later status (another tare, taken while standing: a reference under load) the
    # rows read ~0 N; rows under a quarter of the load are the foot in the air: both left out
    path = tmp_path / "later.csv"
    names = columns(["gravel", "sand"])
    rows = [dict(type="status", reference="ready", tares="1")]
    rows += [dict(type="force", fz="2.0")] * 3 + [dict(type="force", fz="65.0")] * 4
    rows += [dict(type="status", reference="ready", tares="2")]
    rows += [dict(type="force", fz="0.5")] * 6 + [dict(type="force", fz="30.0")] * 6
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, names)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in names})
    known, est = gain.read_recording(str(path), fz=78.0)
    assert list(est) == [65.0] * 4 and list(known) == [78.0] * 4
    err = capsys.readouterr().err
    assert "rows after line 10 left out (a status there: reference ready, tares 2)" in err
    assert "3 force row(s) read under 25 % of the known load" in err
