"""Time-block split and force metrics (tools.train.split, tools.train.metrics)."""
import numpy as np
import pytest

from tools.train.metrics import force_errors, normalised_mae
from tools.train.split import block_split, runs


def test_block_split_is_disjoint_contiguous_and_80_10_10():
    n = 10_000
    tr, va, te = block_split(n, n_blocks=40, gap=5, seed=3)
    assert not set(tr) & set(va) and not set(tr) & set(te) and not set(va) & set(te)
    kept = len(tr) + len(va) + len(te)
    assert n - kept <= 2 * 5 * 39                       # only the boundary gaps are dropped
    assert len(tr) / kept == pytest.approx(0.8, abs=0.02)
    assert len(va) / kept == pytest.approx(0.1, abs=0.02)
    assert len(te) / kept == pytest.approx(0.1, abs=0.02)
    # whole blocks: each run is at least a block minus its gaps, never a scatter of frames
    for part in (tr, va, te):
        assert min(b - a for a, b in runs(part)) >= n // 40 - 10


def test_block_split_leaves_a_gap_between_sets():
    tr, va, te = block_split(4000, n_blocks=20, gap=7, seed=1)
    owner = np.full(4000, -1)
    for k, part in enumerate((tr, va, te)):
        owner[part] = k
    labelled = np.flatnonzero(owner >= 0)
    for a, b in zip(labelled[:-1], labelled[1:]):
        if owner[a] != owner[b]:
            assert b - a > 2 * 7 - 1                    # 7 frames dropped on each side


def test_block_split_is_seeded():
    a = block_split(2000, seed=5)
    b = block_split(2000, seed=5)
    c = block_split(2000, seed=6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_block_split_rejects_bad_arguments():
    with pytest.raises(ValueError, match="sum to 1"):
        block_split(1000, fractions=(0.8, 0.3, 0.1))
    with pytest.raises(ValueError, match="need at least 150 samples for a 3-way split"):
        block_split(30)


def test_runs():
    assert runs([1, 2, 3, 7, 8, 10]) == [(1, 4), (7, 9), (10, 11)]
    assert runs([]) == []


def test_force_errors_figures():
    y = np.array([[0.0, 0.0, 10.0], [10.0, -20.0, 110.0], [5.0, 5.0, 50.0]])
    p = y + np.array([[1.0, -2.0, 0.0], [-1.0, 2.0, 4.0], [1.0, 0.0, -4.0]])
    e = force_errors(y, p)
    assert e["mae_fx"] == pytest.approx(1.0)
    assert e["mae_fy"] == pytest.approx(4.0 / 3)
    assert e["mae_fz"] == pytest.approx(8.0 / 3)
    assert e["pct_fx"] == pytest.approx(100.0 * 1.0 / 10.0)         # span of fx is 10 N
    assert e["pct_fz"] == pytest.approx(100.0 * (8.0 / 3) / 100.0)   # span of fz is 100 N
    mags = np.abs(np.linalg.norm(p, axis=1) - np.linalg.norm(y, axis=1))
    assert e["mae_mag"] == pytest.approx(mags.mean())
    assert e["std_mag"] == pytest.approx(mags.std())
    assert e["mae_vec"] == pytest.approx(np.linalg.norm(p - y, axis=1).mean())
    assert e["n"] == 3


def test_force_errors_with_a_given_span_and_bad_shapes():
    y = np.zeros((4, 3))
    e = force_errors(y, y + 2.0, span=[141.0, 172.0, 131.0])        # the published ranges
    assert e["pct_fy"] == pytest.approx(100 * 2.0 / 172.0)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        force_errors(np.zeros((4, 2)), np.zeros((4, 2)))


def test_normalised_mae_matches_the_published_definition():
    lo, hi = np.array([-66.0, -92.0, 2.0]), np.array([75.0, 80.0, 133.0])
    y = np.zeros((2, 3))
    p = y + (hi - lo) * 0.013
    assert normalised_mae(y, p, lo, hi) == pytest.approx([0.013] * 3)


def test_standardiser_floors_the_spread_and_centres_the_inputs():
    from tools.train.force import Standardiser
    x = np.zeros((10, 2, 3), dtype=np.float32)
    x[:, 0, 0] = np.arange(10)
    s = Standardiser.fit(x, floor=0.01)
    z = s.transform(x)
    np.testing.assert_allclose(z.mean(0), 0, atol=1e-6)
    np.testing.assert_allclose(z[:, 0, 0].std(), 1, rtol=1e-6)
    assert s.std[1, 2] == np.float32(0.01)                        # constant pixel: floored, not 0
    with pytest.raises(ValueError, match="shapes differ"):
        Standardiser(np.zeros(3), np.ones(4))


def test_block_errors_scores_each_contiguous_test_run():
    from tools.train.pipeline import block_errors
    index = np.array([3, 4, 5, 10, 11])
    y = np.zeros((5, 3))
    pred = np.array([[1.0, 0, 0]] * 3 + [[0, 2.0, 0]] * 2)
    blocks = block_errors(y, pred, index, np.ones(3))
    assert [(b["start"], b["stop"], b["n"]) for b in blocks] == [(3, 6, 3), (10, 12, 2)]
    assert blocks[0]["mae_fx"] == 1.0 and blocks[0]["mae_fy"] == 0.0 and blocks[1]["mae_fy"] == 2.0


def test_a_small_recording_keeps_frames_in_every_set():
    """A few hundred rig frames: fewer, longer blocks, so the gaps do not empty val or test."""
    tr, va, te = block_split(300, n_blocks=40, gap=5, seed=0)
    assert len(tr) > 150 and len(va) >= 20 and len(te) >= 20
    assert not set(tr) & set(va) and not set(va) & set(te)
