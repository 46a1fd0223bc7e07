"""The standing gain on what the real chain writes: the firmware under the emulator on
``virtual:stand`` (tools/virtual_paw/stand.py), the robot's tare in the air, the link's bytes
through pawlink's decoder into pawlink's recorder (``tools.emulate_record``: the MCAP and CSV
writers of ``pawlink record --csv``), then ``python -m tools.train gain --csv``.

Unit 25 (sole stiffness 1.17: the shipped model reads it ~20 % low) booted standing at 90 N
(``before=1``: its boot reference is taken under load, so the frames before the tare read
about 0 N standing and far below 0 in the air), lifted, tared, put down and standing: the gain
from the recording agrees with the ``--unit`` path's on the same poses within 3 %, and the
rows before the ``ready`` status are left out (with them g would be 13 % lower)."""
import csv
import json
import os
import shutil

import numpy as np
import pytest

from host_emulator import stimulus
from tools import emulate_record
from tools.pawlink.csvout import columns
from tools.pawlink.protocol import P
from tools.pawlink.record import read_mcap
from tools.swing_tare import SwingTare
from tools.train import gain
from tools.train.__main__ import main
from tools.virtual_paw import stand
from tools.virtual_paw.gait import FRAME_US

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = os.path.join(REPO, "models", "force.tflite")
FZ = 90.0
SPEC = "virtual:stand,unit=25,fz=90,before=1"
SECONDS = 4.7           # touch-down at 2.55 s, then 2 s (86 frames) standing
STANDING = 86           # the --unit path's frames: the stand's first 86 after the touch-down
pytestmark = pytest.mark.skipif(not os.path.exists(MODEL), reason="no models/force.tflite")


# -- the stimulus, on its own (no emulator) -------------------------------------------------------

def test_the_stand_is_loaded_then_in_the_air_then_standing_on_gains_poses():
    src = stimulus.parse(SPEC)
    g = src.gait
    assert isinstance(src, stand.Stimulus) and g.off_us == 1e6 + stand.TOUCH_US
    assert g.down_us == g.off_us + stand.AIR_S * 1e6
    t = np.arange(0, 4.5e6, FRAME_US)
    poses, stance = g.pose(t)
    air = (t >= g.off_us) & (t < g.down_us)
    assert np.all(poses[air] == 0) and not stance[air].any()
    boot = t < 1e6
    assert np.all(np.abs(poses[boot, 2] / FZ - 1) < stand.FLUCT + 5 * stand.NOISE)
    # after the touch-down's two frame periods: exactly stand.standing's frames, from frame 0
    later = t >= g.down_us + stand.TOUCH_US
    k = np.floor((t[later] - g.down_us) / FRAME_US).astype(int)
    ref, _ = stand.standing([FZ], 200, 0)
    assert np.array_equal(poses[later], ref[k])
    rise = poses[(t >= g.down_us) & ~later, 2]
    assert len(rise) == 2 and 0 < rise[0] < rise[1] < 1.05 * FZ    # the load comes in 2 frames
    # lazily generated: the same poses whatever was asked first
    assert np.array_equal(stimulus.parse(SPEC).gait.pose(t[::-1])[0][::-1], poses)
    # one impact, at the touch-down; the truth says so in that frame only
    assert src.impacts() == [(int(g.down_us), src.terrain)]
    hits = [i for i in range(200) if src.truth_row(i, int(i * FRAME_US))["impact"]]
    assert hits == [int(g.down_us // FRAME_US) + 1]
    # the robot's tare finds the one swing (tools.swing_tare on the walk's Gait interface)
    assert SwingTare(8).next_swing(src, 0.54e6) == (g.off_us, g.down_us)
    assert SwingTare(8).next_swing(src, g.down_us) is None


@pytest.mark.parametrize("spec, words", [
    ("virtual:stand,fz=-3", "fz=-3: the load in N, > 0"),
    ("virtual:stand,fz=abc", "fz=abc: the load in N, > 0"),
    ("virtual:stand,air=0", "air=0: seconds in the air, > 0"),
    ("virtual:stand,before=-1", "before=-1: seconds standing before, >= 0"),
    ("virtual:stand,unit=1.5", "unit=1.5: a non-negative integer"),
    ("virtual:stand,terrain=mud", "terrain=mud: one of gravel, concrete"),
    ("virtual:stand,speed=2", "unknown option(s) speed (known: unit, seed, terrain, camera, "
                              "acoustics, fz, air, before)"),
    ("virtual:stand,camera=x", "unknown camera preset 'x'"),
    ("virtual:walk,fz=90", "unknown option(s) fz"),
])
def test_a_bad_stand_parameter_is_one_line_naming_it(spec, words):
    with pytest.raises(stimulus.StimulusError) as e:
        stimulus.parse(spec)
    assert str(e.value).startswith("stimulus %r: %s" % (spec, words))
    assert "\n" not in str(e.value)


# -- the chain ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """(csv rows, the CSV path, the MCAP path, the model copy, stderr of the recording)."""
    tmp = tmp_path_factory.mktemp("stand")
    model = tmp / "model" / "force.tflite"      # a copy: no standing-bias file beside it
    model.parent.mkdir()
    shutil.copy(MODEL, model)
    shutil.copy(os.path.splitext(MODEL)[0] + ".json", model.with_suffix(".json"))
    out, csv_path = tmp / "stand.mcap", tmp / "stand.csv"
    assert emulate_record.main(["--stimulus", SPEC, "--seconds", str(SECONDS), "--out",
                                str(out), "--csv", str(csv_path)]) == 0
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows, str(csv_path), str(out), str(model)


def _forces(rows):
    return [(i, int(r["t_device_us"]), float(r["fz"])) for i, r in enumerate(rows)
            if r["type"] == "force"]


def test_the_recording_is_pawlink_records_csv_and_mcap(recording):
    rows, csv_path, mcap, _ = recording
    with open(csv_path, newline="") as f:
        header = next(csv.reader(f))
    hello = rows[0]
    assert hello["type"] == "hello" and header == columns(P.TERRAIN_LABELS)
    kinds = [r["type"] for r in rows]
    assert set(kinds) == {"hello", "force", "status", "terrain"}
    assert kinds.count("terrain") == 1          # the touch-down's impact
    status = [(r["reference"], r["tares"]) for r in rows if r["type"] == "status"]
    # no reference fields before the first tare; the answer says taking; then ready
    assert status[0] == ("", "") and status[1] == ("taking", "1")
    assert set(status[2:]) == {("ready", "1")}
    topics = {}
    for topic, _, _ in read_mcap(mcap):
        topics[topic] = topics.get(topic, 0) + 1
    assert topics["/paw/force"] == kinds.count("force") > 150
    assert topics["/diagnostics"] == kinds.count("status")


def test_the_gain_from_the_recording_is_the_unit_paths(recording, tmp_path):
    """g from the CSV within 3 % of ``--unit 25 --loads 90 --frames 86`` (the same poses; only
    the camera noise and the reference's 8 frames differ). The bound: g of the --unit path
    itself moves with the noise draw of its 8 reference frames (8 draws on these poses and
    frames: 1.252-1.273, sd 0.57 %), so two independent draws differ by ~0.8 % sd, and the
    recording keeps the touch-down's rising frames that read over a quarter of the load;
    measured 1.8 % (1.2683 from the CSV, 1.2459 from --unit, whose seed-0 reference is below
    all 8 draws)."""
    rows, csv_path, _, model = recording
    src = stimulus.parse(SPEC)
    forces = _forces(rows)
    first_ready = next(i for i, r in enumerate(rows)
                       if r["type"] == "status" and r["reference"] == "ready")
    after = [(t, fz) for i, t, fz in forces if i > first_ready]
    kept = [fz for _, fz in after if fz >= gain.STANDING_SHARE * FZ]
    # the take completes in the air and its first ready status comes up to a second later:
    # the air rows after it read ~0 N and are left out (under a quarter of the load)
    light = [t for t, fz in after if fz < gain.STANDING_SHARE * FZ]
    assert len(light) >= 10 and max(light) <= src.gait.down_us + 2 * FRAME_US
    # before the tare the paw reads its load as nothing (a boot reference under load) and the
    # air as a pull: rows that would pull g down by far more than the bound
    boot = [fz for _, t, fz in forces if t < 1e6]
    lifted = [fz for i, t, fz in forces if src.gait.off_us <= t and i < first_ready]
    assert max(abs(v) for v in boot) < 5.0 and min(lifted) < -30.0
    out = tmp_path / "csv"
    assert main(["gain", "--model", model, "--csv", csv_path, "--fz", "90",
                 "--out", str(out)]) == 0
    side = json.loads((out / "force.json").read_text())
    prov = side["provenance"]["gain"]
    g = prov["gain"]
    assert prov["frames"] == len(kept) > 80
    assert g == pytest.approx(gain.fit(np.full(len(kept), FZ), kept, "x"), abs=1e-6)
    g_all = gain.fit(np.full(len(forces), FZ), [fz for _, _, fz in forces], "x")
    assert g_all < 0.9 * g                      # what the rows before ready would have done
    with open(os.path.splitext(model)[0] + ".json") as f:
        shipped = json.load(f)["output"]["scaling"]
    for key in ("min", "max"):
        assert side["output"]["scaling"][key] == pytest.approx([g * v for v in shipped[key]],
                                                               rel=1e-5)
    unit = tmp_path / "unit"
    assert main(["gain", "--model", model, "--unit", "25", "--loads", "90", "--frames",
                 str(STANDING), "--out", str(unit)]) == 0
    g_unit = json.loads((unit / "force.json").read_text())["provenance"]["gain"]["gain"]
    assert 1.15 < g_unit < 1.45                 # the stiff sole: read low, g above 1
    assert abs(g / g_unit - 1) < 0.03, (g, g_unit)
