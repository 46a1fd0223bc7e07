"""The tile-displacement input of the transfer experiment (tools/train/tile_flow.py,
tools/train/transfer_features.py): a known translation of a dot image comes out as that
(dx, dy), with the image's signs and axes, on numpy and on the emulated ulab of profile 4.4."""
import numpy as np
import pytest

from tools.train import tile_flow, transfer_features


def dot_image(shift, pitch=6.3, radius=1.6, blur=1.4, h=80, w=120, seed=1):
    """A triangular lattice of dark dots drawn at their (sub-pixel) centres moved by
    ``shift`` (dx columns, dy rows): a translation made by drawing, not by interpolation."""
    y, x = np.mgrid[0:h, 0:w].astype(float)
    img = np.full((h, w), 200.0)
    rng = np.random.default_rng(seed)
    for j in range(-2, int(h / (pitch * 0.866)) + 3):
        for i in range(-2, int(w / pitch) + 3):
            cx = (i + 0.5 * (j % 2)) * pitch + rng.normal(0, 0.3) + shift[0]
            cy = j * pitch * 0.866 + rng.normal(0, 0.3) + shift[1]
            img -= 120 * np.clip((radius - np.hypot(x - cx, y - cy)) / blur + 0.5, 0, 1)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


REF = dot_image((0.0, 0.0))


@pytest.mark.parametrize("shift", [(0.4, 0.0), (0.0, 0.4), (-0.3, 0.25), (0.3, -0.35)])
def test_one_step_gives_a_small_translation_with_its_sign_and_axis(shift):
    dx, dy = tile_flow.single(dot_image(shift), tile_flow.prepare(REF))
    assert dx.shape == dy.shape == tile_flow.TILES
    # one linearised step on sharp dots overshoots small motion by up to ~20 %
    assert np.median(dx) == pytest.approx(shift[0], abs=0.05 + 0.25 * abs(shift[0]))
    assert np.median(dy) == pytest.approx(shift[1], abs=0.05 + 0.25 * abs(shift[1]))
    assert np.all(np.abs(dx - shift[0]) < 0.2) and np.all(np.abs(dy - shift[1]) < 0.2)


@pytest.mark.parametrize("shift", [(2.6, -1.7), (-3.2, 0.6)])
def test_tracking_follows_a_translation_one_step_cannot(shift):
    prep = tile_flow.prepare(REF)
    frame = dot_image(shift)
    one = np.median(tile_flow.single(frame, prep)[0])
    assert abs(one - shift[0]) > 0.8                  # beyond one step's linear range
    # from the previous frame's estimate (a quarter of a pixel per frame at 43 FPS is a lot)
    start = tuple(np.full(tile_flow.TILES, s - 0.3 * np.sign(s)) for s in shift)
    dx, dy = tile_flow.tracked(frame, prep, start=start, iterations=2)
    assert np.median(dx) == pytest.approx(shift[0], abs=0.1)
    assert np.median(dy) == pytest.approx(shift[1], abs=0.1)


def test_blocks_of_tile_rows_give_the_same_displacements():
    frame = dot_image((0.35, -0.2))
    one = tile_flow.single(frame, tile_flow.prepare(REF, rows=1))
    for rows in (2, 3, 6):
        got = tile_flow.single(frame, tile_flow.prepare(REF, rows=rows))
        assert np.allclose(got, one, atol=1e-9)
    with pytest.raises(ValueError, match="rows=4 does not divide 6 tile rows"):
        tile_flow.prepare(REF, rows=4)


def test_features_are_dx_then_dy_row_by_row():
    dx = np.arange(48.0).reshape(tile_flow.TILES)
    v = tile_flow.features(dx, -dx)
    assert v.shape == (96,) and v[1] == 1.0 and v[8] == 8.0 and v[48 + 9] == -9.0


def test_halve_is_the_rounded_2x2_mean():
    f = np.array([[0, 1, 255, 255], [1, 1, 254, 255]], np.uint8)
    assert tile_flow.halve(f).tolist() == [[1, 255]]
    with pytest.raises(ValueError, match="even size"):
        tile_flow.halve(np.zeros((3, 4), np.uint8))


def test_the_same_code_runs_on_ulab_5_1_1(dev44, monkeypatch):
    """prepare/single/tracked with ``np`` bound to the emulated ulab of profile 4.4 (2-D, no
    out=, no fancy indexing) give numpy's displacements to float32 precision."""
    from host_emulator.openmv.ulab import numpy as unp
    frame = dot_image((0.3, -0.2))
    want_single = tile_flow.single(frame, tile_flow.prepare(REF))
    want_tracked = tile_flow.tracked(frame, tile_flow.prepare(REF), iterations=1)

    def board(a):
        return unp.frombuffer(bytearray(a.tobytes()), dtype=unp.uint8).reshape(a.shape)
    monkeypatch.setattr(tile_flow, "np", unp)
    prep = tile_flow.prepare(board(REF))
    got_single = tile_flow.single(board(frame), prep)
    got_tracked = tile_flow.tracked(board(frame), prep, iterations=1)
    got_block = tile_flow.single(board(frame), tile_flow.prepare(board(REF), rows=3))
    monkeypatch.undo()
    for got, want in zip(got_single + got_tracked + got_block,
                         want_single + want_tracked + want_single):
        assert np.allclose(np.array(got.tolist()), want, atol=1e-3)


def test_the_experiment_renders_what_the_dataset_generator_writes(tmp_path):
    from PIL import Image
    from tools import dataset
    from tools.virtual_paw.generate import generate
    generate(str(tmp_path / "ds"), frames=3, clips_per_class=0, unit=20, seed=20, progress=False)
    ds = dataset.load(str(tmp_path / "ds"))
    imgs, poses, t_us, ref, _ = transfer_features.render_unit(20, 3, 20)
    assert np.array_equal(imgs, ds.read_frames())
    assert np.array_equal(t_us, np.asarray(ds.frames["t_us"]))
    assert np.allclose(poses[:, :3], np.stack([ds.frames[a] for a in ("fx", "fy", "fz")], 1),
                       atol=1e-4)
    refs = [np.asarray(Image.open(tmp_path / "ds" / "reference" / ("%06d.png" % i)))
            for i in range(8)]
    assert np.array_equal(ref, np.floor(np.mean(refs, axis=0) + 0.5).astype(np.uint8))


def test_unit_lists_and_bad_ones():
    assert transfer_features.parse_units("0-3,9") == [0, 1, 2, 3, 9]
    with pytest.raises(SystemExit, match="bad unit list 'a-b'"):
        transfer_features.parse_units("a-b")


@pytest.mark.parametrize("shift", [(1.0, 0.0), (0.0, 1.0), (-1.0, 1.0)])
def test_phase_correlation_emulation_keeps_the_image_axes(shift):
    # 16x16 tiles need no padding; OpenMV's y-up translation is turned back to rows
    prep = {"tiles": (4, 7), "size": (16, 16), "margin": 8, "ref": REF}
    dx, dy = tile_flow.phase_correlation(dot_image(shift), prep)
    assert np.median(dx) == pytest.approx(shift[0], abs=0.25)
    assert np.median(dy) == pytest.approx(shift[1], abs=0.25)


def synthetic_unit(n, gain, offset, seed):
    """Features of a made-up paw in time order: smooth 6-D drifts and a load that depends on
    them non-linearly, scaled by the unit's ``gain`` and shifted by ``offset`` (N)."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.normal(0, 0.3, (n, 6)), 0)
    x = np.sin(x) + rng.normal(0, 0.05, (n, 6))
    w = np.random.default_rng(99).normal(0, 1, (6, 3))
    y = (np.tanh(x @ w) * [10.0, 10.0, 40.0] + [0.0, 0.0, 50.0]) * gain + offset
    return x.astype(np.float32), y


@pytest.fixture(scope="module")
def trained_mlp():
    from tools.train.split import block_split
    x, y = synthetic_unit(1500, 1.0, 0.0, seed=1)
    s = block_split(len(y), seed=1)
    return transfer_features.make_regressor("mlp", x[s[0]], y[s[0]], x[s[1]], y[s[1]]), x, y


def test_fine_tuning_on_a_shifted_paw_reduces_its_error(trained_mlp):
    from tools.train import transfer_finetune
    f, x_train, y_train = trained_mlp
    x, y = synthetic_unit(700, 1.3, np.array([3.0, -2.0, 8.0]), seed=2)
    res = transfer_finetune.finetune_unit(f, x, y, 100, ("a", "b", "c"), (x_train, y_train))
    assert res["test"][0] == 120 and res["test"][-1] == 699
    assert res["zero"] > 8.0                            # the shift is there to be fixed
    for r in ("gain", "a", "c"):
        assert res[r] < 0.7 * res["zero"], (r, res)
    # replay holds the network to the training paws' map: it corrects less, but it corrects
    assert res["b"] < res["zero"]


def test_fine_tuning_never_sees_a_label_past_its_frames(trained_mlp):
    """The gap and the test frames' labels replaced by nonsense: every fine-tuned predictor
    is the same, to the last bit (the 80/20 split of the first N frames is all it uses)."""
    from tools.train import transfer_finetune
    f, x_train, y_train = trained_mlp
    x, y = synthetic_unit(400, 1.2, 2.0, seed=3)
    bad = y.copy()
    bad[100:] = np.random.default_rng(4).normal(0, 500, bad[100:].shape)
    got = [transfer_finetune.finetune_unit(f, x, lab, 100, ("a", "b", "c"),
                                           (x_train, y_train))["predict"] for lab in (y, bad)]
    for r in ("a", "b", "c"):
        assert np.array_equal(got[0][r](x), got[1][r](x)), r
    # and the labels it does use matter: nonsense in the validation part changes recipe a
    bad[80:100] += 300.0
    moved = transfer_finetune.finetune_unit(f, x, bad, 100, ("a",), None)["predict"]["a"]
    assert not np.array_equal(moved(x), got[0]["a"](x))


def test_finetune_options_are_checked():
    with pytest.raises(SystemExit):
        transfer_features.main(["--finetune", "100,x"])
    with pytest.raises(SystemExit):
        transfer_features.main(["--finetune", "100", "--recipes", "a,z"])
    with pytest.raises(SystemExit):         # a training unit is unseen only on a fresh trajectory
        transfer_features.main(["--units", "0-3", "--eval-units", "2", "--finetune", "100"])


def test_finetune_table_has_a_row_per_unit_and_count():
    from tools.train import transfer_finetune
    res = {"zero": 12.0, "gain": 11.0, "a": 9.0}
    rows = [{"input": "lk60", "seed": 1, "own": 8.0,
             "finetune": [(21, 400, res), (20, 100, res), (20, 400, res)]}]
    lines = transfer_finetune.table(rows, ("a",)).splitlines()
    assert len(lines) == 5 and lines[0].startswith("| input | seed | own | unit | frames")
    assert lines[2] == "| lk60 | 1 | 8.00 | 20 | 100 | 12.0 (x1.50) | 11.0 (x1.38) | 9.0 (x1.12) |"
    assert lines[4].startswith("| lk60 | 1 | 8.00 | 21 | 400 |")


def test_a_small_budget_can_be_spread_over_a_whole_trajectory():
    d = {"y": np.arange(2400 * 3).reshape(2400, 3), "lk60": np.arange(2400)[:, None] * 1.0}
    got = transfer_features.thin(d, 400, 2400)
    assert got["y"].shape == (400, 3) and np.array_equal(got["lk60"][:, 0], np.arange(0, 2400, 6))
    assert np.array_equal(got["y"][1], d["y"][6])
    with pytest.raises(ValueError, match="do not divide"):
        transfer_features.thin(d, 700, 2400)
    with pytest.raises(SystemExit):
        transfer_features.main(["--frames", "800", "--trajectory-frames", "2000"])
