"""The tile-flow force input of training (tools/train/tile_flow_data.py): the frames the
dataset generator writes, the firmware's area resize and displacement code, the reference as
the design rounds it, the thinning of set C', and the command's one-line errors."""
import json
import os

import numpy as np
import pytest

from tools.train import tile_flow, tile_flow_data as tfd, tile_flow_run
from tools.train.__main__ import main


@pytest.fixture(scope="module")
def paw(tmp_path_factory):
    """A 60-frame dataset of unit 5 (seed 5) with the calibrated camera, as a lab would have."""
    from tools.virtual_paw.generate import generate
    root = str(tmp_path_factory.mktemp("paw") / "unit5")
    generate(root, frames=60, clips_per_class=0, unit=5, seed=5, progress=False, camera="paper")
    return root


def test_rendered_units_are_the_generators_frames_thinned(paw):
    from tools import dataset
    ds = dataset.load(paw)
    idx = tfd.kept(60, 20)
    assert idx.tolist() == list(range(0, 60, 3))
    imgs, poses, t_us, refs = tfd.render(5, 60, 5, "paper", idx)
    assert np.array_equal(imgs, ds.read_frames()[idx])
    assert np.array_equal(t_us, np.asarray(ds.frames["t_us"])[idx])
    truth = np.stack([ds.frames[a] for a in ("fx", "fy", "fz")], 1)[idx]
    assert np.allclose(poses[:, :3], truth, atol=1e-4)      # frames.csv keeps 4 decimals
    from tools.train import reference
    assert np.array_equal(refs, reference.load_frames(paw))


def test_dataset_features_equal_the_rendered_ones(paw, tmp_path, monkeypatch):
    from tools import dataset
    monkeypatch.setattr(tfd, "CACHE", str(tmp_path / "cache"))
    x, y, ref = tfd.dataset_features(dataset.load(paw), paw)
    u = tfd.unit(5, 60, 60, 5, "paper")
    assert x.shape == (60, tfd.N_FEATURES) and x.dtype == np.float32
    assert np.array_equal(x, u["x"]) and np.array_equal(ref, u["ref"])
    assert np.allclose(y, u["y"], atol=1e-4)
    assert len(os.listdir(tmp_path / "cache")) == 2           # both cached
    again = tfd.unit(5, 60, 60, 5, "paper")                  # from the cache
    assert np.array_equal(again["x"], u["x"])


def test_the_resize_is_the_firmwares_area_scale():
    frame = np.full((160, 240), 77, np.uint8)
    frame[:, 120:] = 201
    small = tfd.shrink(frame[None])[0]
    assert small.shape == (40, 60) and small.dtype == np.uint8
    assert (small[:, :30] == 77).all() and (small[:, 30:] == 201).all()
    # an area mean: a 4x4 block of 0 and 255 halves comes out mid-grey (nearest gives 0 or 255)
    frame = np.zeros((160, 240), np.uint8)
    frame[:, 1::2] = 255
    assert abs(int(tfd.shrink(frame[None])[0, 10, 10]) - 128) <= 1


def test_reference_is_the_rounded_integer_mean():
    frames = np.array([[[0, 1, 2]], [[1, 1, 3]], [[1, 2, 3]], [[1, 2, 4]]], np.uint8)
    # sums 3, 6, 12 over K = 4: (3 + 2) // 4 = 1, (6 + 2) // 4 = 2, (12 + 2) // 4 = 3
    assert tfd.reference(frames).tolist() == [[1, 2, 3]]
    with pytest.raises(ValueError, match="no frames"):
        tfd.reference(np.zeros((0, 1, 3), np.uint8))


def test_the_firmwares_displacement_is_the_host_experiments_on_its_reference():
    """board/lib/tile_flow.py (on the emulated ulab, reference taken from K frames as the
    board takes it) against tools/train/tile_flow.py on R = (sum + K // 2) // K."""
    assert tfd.backend() == "board"
    imgs, _, _, refs = tfd.render(7, 600, 7, "paper", tfd.kept(600, 20))
    small, small_refs = tfd.shrink(imgs), tfd.shrink(refs)
    got = tfd.features(small, small_refs)
    prep = tile_flow.prepare(tfd.reference(small_refs), tiles=tfd.TILES, margin=tfd.MARGIN)
    want = np.array([tile_flow.features(*tile_flow.single(s, prep)) for s in small])
    assert np.abs(want).max() > 0.2                             # the sole moved
    assert np.allclose(got, want, atol=1e-5)


def test_features_are_zero_for_the_unloaded_sole_and_signed_for_a_shift():
    imgs, _, _, refs = tfd.render(2, 60, 2, "paper", [0])
    small_refs = tfd.shrink(refs)
    ref = tfd.reference(small_refs)
    x = tfd.features(ref[None], small_refs)[0]
    assert np.abs(x).max() < 1e-4
    shifted = np.roll(ref, 1, axis=1)                           # the pattern one column right
    x = tfd.features(shifted[None], small_refs)[0]
    dx, dy = x[:48], x[48:]
    assert np.median(dx) > 0.5 and abs(np.median(dy)) < 0.2


def test_set_c_prime_and_the_thinning():
    assert len(tfd.TRAIN_UNITS) == 96
    assert not set(tfd.TRAIN_UNITS) & set(tfd.EVAL_UNITS)
    assert not set(tfd.TRAIN_UNITS) & {u + 100 for u in tfd.CONTROL_UNITS}
    assert set(tfd.CONTROL_UNITS) <= set(tfd.TRAIN_UNITS)
    assert tfd.kept(2400, 400)[:3].tolist() == [0, 6, 12] and len(tfd.kept(2400, 400)) == 400
    with pytest.raises(ValueError, match="do not thin"):
        tfd.kept(2400, 700)
    assert tile_flow_run.parse_units("0-2,5", "--units") == [0, 1, 2, 5]
    with pytest.raises(ValueError, match="--units 3-1"):
        tile_flow_run.parse_units("3-1", "--units")


def test_pitch_units_redraw_the_pitch_only_and_keep_clear_of_the_other_sets():
    from tools.virtual_paw.unit import Unit
    seeds, pitch = tile_flow_run.parse_pitch_units("32:10.3-11.2")
    assert pitch == (10.3, 11.2) and len(seeds) == 32
    assert not set(seeds) & (set(tfd.TRAIN_UNITS) | set(tfd.EVAL_UNITS)
                             | {u + 100 for u in tfd.CONTROL_UNITS})
    assert tile_flow_run.parse_pitch_units("") == ((), None)
    for s in seeds[:8]:
        drawn, moved = Unit(s), tfd.pitch_unit(s, pitch)
        assert 10.3 <= moved.lattice_pitch <= 11.2
        assert moved.dot_radius / moved.lattice_pitch == pytest.approx(
            drawn.dot_radius / drawn.lattice_pitch)
        assert moved.stiffness == drawn.stiffness and moved.pattern_seed == drawn.pattern_seed
    assert tfd.pitch_unit(5, None).describe() == Unit(5).describe()


def test_the_sidecar_input_is_the_designs():
    inp = tfd.spec()
    assert inp == {"kind": "tile_flow", "shape": [1, 96], "dtype": "float32",
                   "resize": {"method": "area", "width": 60, "height": 40},
                   "tile_flow": {"tiles": [6, 8], "margin": 2, "ridge": 0.001},
                   "reference": {"frames": 8, "still": 1.7}}


@pytest.mark.parametrize("argv, message", [
    (["--frames", "100", "--trajectory-frames", "400"], "at least 150"),
    (["--frames", "300", "--trajectory-frames", "400"], "do not thin a trajectory"),
    (["--units", "5-2"], "--units 5-2: unit seeds"),
    (["--eval-units", ""], "--eval-units: give at least one"),
    (["--finetune", "100,1950"], "--finetune 100,1950: each N must be 20..1880"),
    (["--finetune", "x"], "--finetune x: not a frame count"),
    (["--pitch-units", "32"], "--pitch-units 32: give N:LO-HI"),
    (["--pitch-units", "4:11-10"], "--pitch-units 4:11-10: give N:LO-HI"),
])
def test_tile_flow_command_errors_are_one_line(argv, message, tmp_path, capsys):
    assert main(["tile-flow", "--models", str(tmp_path / "m")] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_calibrating_a_tile_flow_model_without_its_replay_frames_is_named(paw, tmp_path, capsys):
    models = tmp_path / "m"
    models.mkdir()
    (models / "force.tflite").write_bytes(b"\0" * 8)
    (models / "force.json").write_text(json.dumps({"input": tfd.spec()}))
    assert main(["calibrate", "--model", str(models / "force.tflite"), "--data", paw,
                 "--frames", "20"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "force_replay.npz" in err[0] and "tile-flow" in err[0], err
