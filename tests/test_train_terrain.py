"""Terrain comparison protocol of tools.train.terrain on small synthetic MFCC-like data."""
import pickle

import numpy as np
import pytest

from tools.train import terrain

CLASSICAL = [n for n in terrain.methods() if n != terrain.NETWORK]


def _data(sep, n_per=30, seed=0):
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(6), n_per)
    centres = rng.normal(0, 1, (6, 13)) * sep
    return centres[y] + rng.normal(0, 1, (len(y), 13)), y


def test_the_nine_published_methods_are_there():
    assert list(terrain.methods()) == ["SVM", "k-NN", "Random forest", "AdaBoost", "Decision tree",
                                       "Gaussian naive Bayes", "QDA", "Template matching",
                                       "Neural network"]


def test_holdout_is_stratified_80_20():
    y = np.repeat(np.arange(6), 47)
    tr, te = terrain.holdout(y, seed=0)
    assert len(te) == pytest.approx(0.2 * len(y), abs=1)
    assert not set(tr) & set(te)
    counts = np.bincount(y[te], minlength=6)
    assert counts.max() - counts.min() <= 1


def test_compare_separable_classes_are_learned_and_noise_is_not():
    x, y = _data(sep=3.0)
    res = terrain.compare(x, y, names=CLASSICAL, progress=False)
    assert [r["name"] for r in res] == CLASSICAL
    for r in res:
        assert 0.0 <= r["cv_std"] < 0.5
        assert r["n_configs"] == np.prod([len(v) for v in terrain.methods()[r["name"]][1].values()])
        assert r["size_kind"] == "pickle"
        assert r["size_bytes"] == len(pickle.dumps(r["estimator"]))
        assert len(r["y_test"]) == 36
    best = {r["name"]: r for r in res}
    assert best["SVM"]["test_acc"] >= 0.9 and best["SVM"]["cv_mean"] >= 0.9
    assert best["Template matching"]["test_acc"] >= 0.9
    # labels carry no information: every method is near chance (1/6)
    xn, _ = _data(sep=0.0, seed=1)
    yn = np.random.default_rng(2).permutation(y)
    noise = terrain.compare(xn, yn, names=["SVM", "k-NN", "Gaussian naive Bayes"], progress=False)
    assert all(r["cv_mean"] < 0.4 for r in noise)


def test_search_chooses_by_cross_validation():
    x, y = _data(sep=2.0)
    est, grid = terrain.methods()["k-NN"]
    gs = terrain.search(est, grid, x, y)
    scores = gs.cv_results_["mean_test_score"]
    assert gs.best_index_ == int(np.argmax(scores))
    assert len(gs.cv_results_["split4_test_score"]) == len(gs.cv_results_["params"])   # 5 folds


def test_full_grids_are_wider():
    small, full = terrain.methods(), terrain.methods(full=True)
    for name in small:
        n_small = np.prod([len(v) for v in small[name][1].values()])
        n_full = np.prod([len(v) for v in full[name][1].values()])
        assert n_full >= n_small


def test_paper_protocol_cv_on_the_held_out_part_for_the_seven():
    x, y = _data(sep=2.0)
    names = ["k-NN", "Gaussian naive Bayes", "QDA", "Template matching"]
    res = {r["name"]: r for r in terrain.compare(x, y, names=names, progress=False,
                                                 protocol="paper")}
    assert [res[n]["cv_on"] for n in names] == ["test", "test", "test", "train"]
    # 36 held-out clips, 6 per class: each QDA fold fits ~5 samples per class in 13 dimensions
    # and the unregularised fit (as published) fails near chance where GNB does not
    assert res["QDA"]["cv_mean"] < 0.45 < 0.8 < res["Gaussian naive Bayes"]["cv_mean"]
    assert res["QDA"]["search_cv_mean"] > 0.8        # on 144 clips it is fine
    with pytest.raises(ValueError, match="protocol"):
        terrain.compare(x, y, names=names, progress=False, protocol="nope")


def test_full_scale_moves_c0_only_by_the_int16_reference():
    from tools import features
    assert len(terrain.full_scale_shift()) == features.mfcc_parameters()["n_mfcc"]
    x = np.zeros((1, 13))
    d = x - terrain.full_scale(x)
    assert d[0, 0] == pytest.approx(np.sqrt(20) * 20 * np.log10(32768))
    assert not d[0, 1:].any()


def test_published_qda_fits_rank_deficient_classes():
    rng = np.random.default_rng(0)
    x, y = rng.normal(0, 1, (24, 13)), np.repeat(np.arange(3), 8)
    q = terrain.PublishedQDA().fit(x, y)
    assert q.predict(x).shape == (24,)
    assert (q.predict(x) == y).all()          # its own samples sit on each class's subspace
    with pytest.raises(ValueError, match="class 2 has 1 sample"):
        terrain.PublishedQDA().fit(x[:17], y[:17])


def test_compare_splits_averages_the_cv_means_of_several_splits():
    x, y = _data(sep=1.0)
    names = ["Gaussian naive Bayes", "Template matching"]
    one = [terrain.compare(x, y, seed=s, names=names, progress=False, protocol="paper")
           for s in (3, 4, 5)]
    res = terrain.compare_splits(x, y, seed=3, splits=3, progress=False, protocol="paper",
                                 names=names)
    for i, r in enumerate(res):
        assert r["cv_means"] == [run[i]["cv_mean"] for run in one]
        assert r["cv_mean"] == pytest.approx(np.mean(r["cv_means"]))
        assert r["split_seeds"] == [3, 4, 5]
        assert r["test_acc"] == one[0][i]["test_acc"]
