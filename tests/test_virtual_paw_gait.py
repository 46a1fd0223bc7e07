"""Gait scenarios, the emulator stimulus and the dataset generator of the virtual paw."""
import os

import numpy as np
import pytest

from tools.dataset import TERRAINS, load
from tools.virtual_paw import stimulus
from tools.virtual_paw.camera import Camera
from tools.virtual_paw.gait import FRAME_US, RANGES, Gait, dataset_poses, to_paw_frame
from tools.virtual_paw.generate import generate


@pytest.fixture(scope="module")
def walk():
    g = Gait(4, "mixed")
    t = np.arange(0, 60e6, 5e3)
    pose, stance = g.pose(t)
    return g, t, pose, stance


def test_stance_and_swing_at_1_to_3_hz(walk):
    g, t, pose, stance = walk
    td = np.array([x[0] for x in g.touchdowns(60e6)])
    period = np.diff(td) / 1e6
    assert period.min() >= 1 / 3.0 - 1e-3 and period.max() <= 1.0 + 1e-3
    assert 0.5 < stance.mean() < 0.75
    assert np.all(np.linalg.norm(pose[~stance, :3], axis=1) == 0)     # no force in swing


def test_stance_force_profile(walk):
    g, t, pose, stance = walk
    steps = np.searchsorted(g.steps["t0"], t, side="right") - 1
    peaks = [np.linalg.norm(pose[(steps == k) & stance, :3], axis=1).max()
             for k in range(2, 40)]
    assert 55 < min(peaks) and max(peaks) < 135 and np.ptp(peaks) > 25
    # fore-aft shear in the heading frame: braking (-x) then propulsion (+x)
    k = 5
    idx = np.flatnonzero((steps == k) & stance)
    world = np.array([_to_world(p) for p in pose[idx]])
    early, late = world[: len(idx) // 4, 0].mean(), world[-len(idx) // 4:, 0].mean()
    assert early < -3 and late > 3


def _to_world(p):
    """Inverse of to_paw_frame for one pose row (R f_paw)."""
    basis = np.array([to_paw_frame(e, *p[3:]) for e in np.eye(3)])     # rows: R^T e_i
    return basis @ p[:3]


def test_orientation_changes_and_slips_happen():
    g = Gait(1)
    t = np.arange(0, 300e6, 20e3)
    pose, stance = g.pose(t)
    assert np.ptp(pose[stance, 4]) > 40 and np.ptp(pose[stance, 3]) > 20
    assert np.ptp(pose[:, 5]) > 90
    slips = np.flatnonzero(g.steps["slip"] < 1.5)
    assert 0.03 < len(slips) / len(g.steps["slip"]) < 0.15
    k = slips[0]
    t = g.steps["t0"][k] + (g.steps["slip"][k] + 0.1) * g.steps["stance"][k]
    slipping = _to_world(g.pose(t)[0])
    g.steps["slip"][k] = 2.0                            # the same step without its slip
    gripping = _to_world(g.pose(t)[0])
    assert slipping[2] == pytest.approx(gripping[2])
    assert np.hypot(*slipping[:2]) < 0.45 * np.hypot(*gripping[:2])    # the shear collapses


def test_yaw_turns_the_shear_seen_by_the_camera():
    cam = Camera(0)
    rest, _ = cam.dots()
    angles = []
    for yaw in (0.0, 90.0):
        f = to_paw_frame([50.0, 0.0, 30.0], 0.0, 0.0, yaw)
        moved, _ = cam.dots(*f, 0.0, 0.0, yaw)
        near = np.linalg.norm(rest - cam.contact_centre(0, 0), axis=1) < 30
        d = np.linalg.inv(cam.matrix) @ (moved - rest)[near].mean(0)
        angles.append(np.degrees(np.arctan2(d[1], d[0])))
    assert abs(((angles[1] - angles[0]) + 180) % 360 - 180 + 90) < 8   # paw frame turns by -yaw


def test_terrain_sequence():
    fixed = Gait(2, "snow")
    assert {x[1] for x in fixed.touchdowns(30e6)} == {"snow"}
    names = [x[1] for x in Gait(2, "mixed").touchdowns(200e6)]
    assert set(names) == set(TERRAINS)
    runs = np.diff(np.flatnonzero(np.r_[True, np.array(names[1:]) != names[:-1], True]))
    assert runs[:-1].min() >= 4 and runs.max() <= 12
    with pytest.raises(ValueError, match="terrain 'ice'"):
        Gait(0, "ice")


def test_stimulus_frames_audio_and_truth_agree():
    s = stimulus.make(unit=1, seed=3, terrain="mixed")
    n = 43 * 8
    rows = [s.truth_row(i, i * FRAME_US) for i in range(n)]
    onsets = [t for t, _ in s.impacts() if t <= (n - 1) * FRAME_US]
    flagged = [r["t_us"] for r in rows if r["impact"]]
    assert len(flagged) == len(onsets) >= 8
    for t, onset in zip(flagged, onsets):
        assert t - FRAME_US < onset <= t
    audio = np.concatenate([s.audio(k * 512, 512) for k in range(250)]).astype(float)
    for onset in onsets[:8]:
        o = int(round(onset * 16e-3))
        assert audio[o:o + 800].std() > 2 * audio[o - 1600:o - 100].std()
    stance = [r for r in rows if r["fz"] > 20]
    swing = [r for r in rows if r["fz"] == 0]
    frame_stance = s.frame(0, stance[0]["t_us"])
    frame_swing = s.frame(0, swing[0]["t_us"])
    assert frame_stance.shape == (160, 240) and frame_stance.dtype == np.uint8
    assert np.abs(frame_stance.astype(int) - frame_swing).mean() > 5
    assert all(r["terrain"] in TERRAINS for r in rows)


def test_stimulus_is_deterministic_and_runs_for_long():
    a, b = stimulus.make(0, 5), stimulus.make(0, 5)
    t = 600e6 + 17 * FRAME_US                       # ten minutes in, without the minutes before
    assert a.frame(25817, t).tobytes() == b.frame(25817, t).tobytes()
    assert np.array_equal(a.audio(9_600_000, 512), b.audio(9_600_000, 512))
    assert a.impacts()[-1][0] > 600e6 and a.impacts() == b.impacts()
    assert stimulus.make(0, 6).frame(3, 1e6).tobytes() != a.frame(3, 1e6).tobytes()


def test_dataset_poses_cover_the_published_ranges_in_time_order():
    t, poses = dataset_poses(18000, seed=0)
    assert len(t) == 18000 and np.all(np.diff(t) > 0)
    for c, name in enumerate(("fx", "fy", "fz", "roll", "pitch", "yaw")):
        lo, hi = RANGES[name]
        assert poses[:, c].min() >= lo and poses[:, c].max() <= hi
        assert poses[:, c].min() < lo + 0.05 * (hi - lo)
        assert poses[:, c].max() > hi - 0.05 * (hi - lo)
        # broad coverage: every fifth of the range holds at least 5 % of the frames
        hist, _ = np.histogram(poses[:, c], bins=5, range=(lo, hi))
        assert hist.min() > 0.05 * len(t)
    gaps = np.diff(t) > 2 * FRAME_US
    assert 15 < gaps.sum() < 60                      # contiguous recording segments


def test_an_audio_only_dataset_has_clips_and_no_frames(tmp_path):
    """``dataset --frames 0`` (the terrain half of the calibration alone) stopped in
    dataset_poses with numpy's "need at least one array to concatenate"."""
    t, poses = dataset_poses(0)
    assert t.shape == (0,) and poses.shape == (0, 6)
    generate(tmp_path / "a", frames=0, clips_per_class=2, unit=2, seed=1, progress=False)
    from tools import dataset_read
    ds = dataset_read.load(str(tmp_path / "a"))
    assert len(ds.clips) == 12 and len(ds) == 0


def test_the_paper_acoustics_preset_is_microphone_calibrated(tmp_path):
    """``dataset --acoustics paper`` (make calibration's CALAUDIO) makes the clips of
    microphone.CALIBRATED's spread and patches, the values the calibration's tests use, and
    says so in the manifest (which make calibration checks before reusing a dataset)."""
    from tools.virtual_paw import microphone
    spread, patches, octaves = microphone.CALIBRATED
    generate(tmp_path / "a", frames=0, clips_per_class=1, seed=1, progress=False,
             acoustics="paper")
    generate(tmp_path / "b", frames=0, clips_per_class=1, seed=1, progress=False,
             spread=spread, patches=patches, patch_octaves=octaves)
    a, b = (sorted((tmp_path / d / "clips").iterdir()) for d in ("a", "b"))
    assert [p.name for p in a] == [p.name for p in b] and len(a) == 6
    assert all(x.read_bytes() == y.read_bytes() for x, y in zip(a, b))
    assert '"acoustics": "paper"' in (tmp_path / "a" / "manifest.json").read_text()
    with pytest.raises(ValueError, match="sets spread"):
        generate(tmp_path / "c", frames=0, clips_per_class=1, progress=False,
                 acoustics="paper", spread=1.0)


def test_generated_dataset_loads_and_is_reproducible(tmp_path):
    generate(tmp_path / "a", frames=30, clips_per_class=2, unit=2, seed=1, progress=False)
    generate(tmp_path / "b", frames=30, clips_per_class=2, unit=2, seed=1, progress=False)
    generate(tmp_path / "c", frames=30, clips_per_class=2, unit=2, seed=2, progress=False)
    ds = load(tmp_path / "a")
    assert len(ds) == 30 and len(ds.clips) == 12
    assert ds.manifest["source"] == "virtual_paw" and ds.manifest["unit_seed"] == 2
    assert ds.manifest["seed"] == 1 and ds.manifest["counts"]["clips_per_terrain"]["sand"] == 2
    assert {c["terrain"] for c in ds.clips} == set(TERRAINS)
    assert all(3200 <= c["onset"] < 9600 for c in ds.clips)
    for rel in ["manifest.json", "frames.csv", "clips.csv",
                ds.frames["frame"][7], ds.clips[5]["clip"]]:
        same = (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes()
        assert same, rel
    a, b, c = (tmp_path / name for name in "abc")
    assert (a / "frames.csv").read_bytes() != (c / "frames.csv").read_bytes()
    assert sorted(os.listdir(a / "frames")) == sorted(os.listdir(b / "frames"))


def test_cli_writes_a_dataset(tmp_path):
    from tools.virtual_paw.__main__ import main
    assert main(["dataset", "--out", str(tmp_path / "d"), "--frames", "5", "--clips-per-class",
                 "1", "--unit", "3", "--seed", "4"]) == 0
    ds = load(tmp_path / "d")
    assert len(ds) == 5 and len(ds.clips) == 6 and ds.manifest["unit_seed"] == 3
