"""``python -m tools.train gain`` (tools/train/gain.py): one force gain from a paw standing.

The fit through the origin, the sidecar it writes (output.scaling times g, the rest identical,
read by the firmware's own parser), the recording path on a pawlink CSV, the one-line errors,
and the virtual paw end to end through the firmware's estimator (no TensorFlow: core suite)."""
import csv
import json
import os

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from tools.pawlink.csvout import columns
from tools.train import gain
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
    poses, load = gain.standing([60.0, 120.0], 43, seed=0)
    assert poses.shape == (86, 6) and load.tolist() == [60.0] * 43 + [120.0] * 43
    assert np.all(np.abs(poses[:, 3:5]) <= gain.SWAY_DEG) and np.all(poses[:, 5] == 0)
    assert np.all(np.abs(poses[:, :2]) <= gain.SHEAR * load[:, None] + 1e-9)
    assert np.all(np.abs(poses[:, 2] / load - 1) < gain.FLUCT + 5 * gain.NOISE)
    assert np.abs(poses[:, 3:5]).max() > 0.5 * gain.SWAY_DEG      # it does sway
    again, _ = gain.standing([60.0, 120.0], 43, seed=0)
    assert np.array_equal(poses, again)
    assert not np.array_equal(poses, gain.standing([60.0, 120.0], 43, seed=1)[0])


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
    poses, _ = gain.standing([90.0], 4)
    imgs, refs = gain.render(25, poses, gain.reference_frames(side))
    old = gain.estimates(tfl, side, imgs, refs)
    assert gain.estimates(tfl, new, imgs, refs) == pytest.approx(prov["gain"] * old, rel=1e-5,
                                                                 abs=1e-3)


def test_the_gain_follows_the_soles_stiffness(shipped):
    """The same paw cast softer and harder: the image depends on F / k only, so the model reads
    the harder sole low and the gain rises with k."""
    from tools.virtual_paw.unit import Unit
    tfl, side = shipped
    poses, load = gain.standing(gain.LOADS, 6)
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
    assert new["provenance"]["gain"]["gain"] == 1.2     # the row of 999 N before ready left out
    assert new["provenance"]["gain"]["frames"] == 4
    assert "gain g = 1.2000 from 4 standing frames" in capsys.readouterr().out
    # a column of known loads: rows with an empty cell are not standing ones
    path = _recording(tmp_path / "col.csv", [10.0, 100.0, 100.0], extra="known_fz")
    assert main(["gain", "--model", MODEL, "--csv", path, "--fz-column", "known_fz",
                 "--out", str(out)]) == 0
    assert json.loads((out / "force.json").read_text())["provenance"]["gain"]["gain"] == 0.8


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
         "%s: the fz estimates are all zero (2 frames)" % (tmp_path / "z.csv")),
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
