"""Issue 14, force #8's per-axis error: the virtual rig's labels (tools/virtual_paw/rig.py,
``python -m tools.virtual_paw dataset --rig paper``): the published rig rotates each F/T
reading by that frame's measured orientation, so a pose error mixes Fx and Fy in the label
while the frame shows the true force."""
import json

import numpy as np
import pytest

from tools import dataset as dataset_mod
from tools.virtual_paw import rig
from tools.virtual_paw.__main__ import main


def _poses(n=2000, seed=1):
    rng = np.random.default_rng(seed)
    p = np.zeros((n, 6))
    p[:, 0] = rng.uniform(-60, 60, n)
    p[:, 1] = rng.uniform(-80, 80, n)
    p[:, 2] = rng.uniform(2, 130, n)
    p[:, 3:] = rng.uniform(-20, 20, (n, 3))
    return p


def test_default_rig_records_the_true_force():
    p = _poses()
    assert np.array_equal(rig.measured(p, 0), p)
    assert rig.measured(p, 0) is not p


def test_paper_rig_rotates_fx_and_fy_by_a_yaw_error_and_leaves_fz():
    p = _poses()
    m = rig.measured(p, 0, "paper")
    assert np.array_equal(m[:, 2], p[:, 2]) and np.array_equal(m[:, 3:5], p[:, 3:5])
    err = m[:, 5] - p[:, 5]                                  # the yaw label carries the error
    assert abs(err.std() - rig.PRESETS["paper"]["yaw_error_deg"]) < 0.1
    assert abs(err.mean()) < 0.1
    a = np.radians(err)
    assert np.allclose(m[:, 0], np.cos(a) * p[:, 0] - np.sin(a) * p[:, 1])
    assert np.allclose(m[:, 1], np.sin(a) * p[:, 0] + np.cos(a) * p[:, 1])
    assert np.allclose(np.hypot(m[:, 0], m[:, 1]), np.hypot(p[:, 0], p[:, 1]))
    # of the order of a newton on each shear axis at the published load ranges
    assert 0.5 < np.abs(m[:, 0] - p[:, 0]).mean() < 2.0
    assert 0.5 < np.abs(m[:, 1] - p[:, 1]).mean() < 2.0


def test_rig_errors_are_their_own_stream_and_a_prefix_for_fewer_frames():
    p = _poses()
    long, short = rig.measured(p, 7, "paper"), rig.measured(p[:300], 7, "paper")
    assert np.array_equal(long[:300], short)
    assert not np.array_equal(rig.measured(p, 8, "paper"), long)


def test_an_unknown_rig_is_named():
    with pytest.raises(ValueError, match="rig preset 'lab'"):
        rig.measured(_poses(5), 0, "lab")


def test_dataset_with_the_paper_rig_has_the_same_frames_and_clips_and_says_so(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["dataset", "--out", str(a), "--frames", "40", "--clips-per-class", "1"]) == 0
    assert main(["dataset", "--out", str(b), "--frames", "40", "--clips-per-class", "1",
                 "--rig", "paper"]) == 0
    da, db = dataset_mod.load(str(a)), dataset_mod.load(str(b))
    assert np.array_equal(np.stack(da.read_frames()), np.stack(db.read_frames()))
    assert np.array_equal(da.read_clip(0), db.read_clip(0))
    assert np.array_equal(np.asarray(da.frames["fz"]), np.asarray(db.frames["fz"]))
    assert not np.allclose(np.asarray(da.frames["fx"]), np.asarray(db.frames["fx"]))
    manifest = json.loads((b / "manifest.json").read_text())
    assert manifest["provenance"]["rig"] == {"preset": "paper", "yaw_error_deg": 2.0}
    assert "rig" not in json.loads((a / "manifest.json").read_text())["provenance"]



def test_make_calibration_can_tell_a_dataset_made_with_other_presets(tmp_path):
    from tools.virtual_paw import provenance
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["dataset", "--out", str(a), "--frames", "5", "--clips-per-class", "0"]) == 0
    assert main(["dataset", "--out", str(b), "--frames", "5", "--clips-per-class", "0",
                 "--rig", "paper", "--camera", "paper-rig", "--acoustics", "paper"]) == 0
    want = dict(acoustics="paper", camera="paper-rig", rig="paper")
    assert provenance.main([str(b)] + ["%s=%s" % kv for kv in want.items()]) == 0
    assert provenance.main([str(a)] + ["%s=%s" % kv for kv in want.items()]) == 1
    assert provenance.matches(str(a), acoustics="default", camera="default", rig="default")
    assert not provenance.matches(str(b), camera="paper")      # another gain: not the same
    assert not provenance.matches(str(tmp_path / "none"), rig="default")
    assert provenance.main([str(b), "lens=paper"]) == 2
    manifest = json.loads((b / "manifest.json").read_text())
    manifest["provenance"]["rig"]["yaw_error_deg"] = 1.0         # values changed since
    (b / "manifest.json").write_text(json.dumps(manifest))
    assert not provenance.matches(str(b), rig="paper")
