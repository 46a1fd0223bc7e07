"""The nine published terrain classifiers, their searches, cross-validation and deployed size.

Protocol (as published): a stratified 80/20 split; on the 80% each method's hyper-parameters
are chosen by stratified 5-fold cross-validation (grid search) and the chosen configuration's
5-fold mean and standard deviation of accuracy are reported; the refitted model is then scored
once on the held-out 20%. Features are the 13 mean MFCCs of :func:`tools.features.audio_features`,
standardised with the training statistics (for scikit-learn models a ``StandardScaler`` inside
the pipeline; for the network the statistics go into the sidecar, as the firmware applies them).

The published notebook's protocol (``protocol="paper"``, :func:`paper_methods`; facts from
``NeuralNetwork/audioClassification.ipynb`` of ntnu-arl/trace_paw@667beef, docs/calibration.md):
the same stratified 80/20 split and 5-fold search on the 80 %, but no feature scaling, the
notebook's estimators and grids, and the figure reported as the "CV mean" of the seven
scikit-learn methods is a 5-fold cross-validation of the chosen configuration *on the held-out
20 %* (each fold trains on about 45 clips); template matching and the network are
cross-validated on the 80 %.

Size as deployed: ``pickle`` bytes of the fitted scikit-learn pipeline (scaler included) for the
eight classical methods, ``.tflite`` bytes (float32) for the network.
"""
import functools
import pickle
import time

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.discriminant_analysis import QuadraticDiscriminantAnalysis
from sklearn.ensemble import AdaBoostClassifier, RandomForestClassifier
from sklearn.model_selection import (GridSearchCV, StratifiedKFold, cross_val_score,
                                     train_test_split)
from sklearn.naive_bayes import GaussianNB
from sklearn.neighbors import KNeighborsClassifier, NearestCentroid
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.svm import SVC
from sklearn.tree import DecisionTreeClassifier

NETWORK = "Neural network"


class TerrainNet(ClassifierMixin, BaseEstimator):
    """13 -> Dense 16 + BN + ReLU -> Dense 16 + BN + ReLU -> Dense 6 softmax, as a scikit-learn
    classifier (so the same search and CV apply). Inputs are raw MFCCs; ``fit`` standardises
    them with the training mean/std (``mean_``, ``std_``) which the sidecar carries."""

    def __init__(self, hidden=16, lr=1e-2, epochs=150, batch=32, seed=0, batchnorm=True,
                 scale=True, decay=None, shift=None):
        self.hidden = hidden
        self.lr = lr
        self.epochs = epochs
        self.batch = batch
        self.seed = seed
        self.batchnorm = batchnorm      # BatchNormalization after each hidden Dense
        self.scale = scale              # standardise inputs (else mean_ 0, std_ 1: raw MFCCs)
        self.decay = decay              # (steps, rate): staircase exponential decay of lr
        self.shift = shift              # with scale False: subtract this (mean_), std_ 1

    def build(self, n_in, n_out, batch_size=None):
        import keras
        x = inp = keras.Input((n_in,), batch_size=batch_size, name="mfcc")
        for _ in range(2):
            x = keras.layers.Dense(self.hidden)(x)
            if self.batchnorm:
                x = keras.layers.BatchNormalization()(x)
            x = keras.layers.ReLU()(x)
        return keras.Model(inp, keras.layers.Dense(n_out, activation="softmax", name="terrain")(x))

    def fit(self, x, y):
        import keras
        keras.utils.set_random_seed(self.seed)
        self.classes_ = np.unique(y)
        x = np.asarray(x, dtype=np.float64)
        if self.scale:
            self.mean_ = x.mean(axis=0)
            self.std_ = np.where(x.std(axis=0) > 0, x.std(axis=0), 1.0)
        else:
            self.mean_ = np.zeros(x.shape[1]) if self.shift is None else np.array(
                self.shift, dtype=np.float64)
            self.std_ = np.ones(x.shape[1])
        self.model_ = self.build(x.shape[1], len(self.classes_))
        lr = self.lr if self.decay is None else keras.optimizers.schedules.ExponentialDecay(
            self.lr, decay_steps=self.decay[0], decay_rate=self.decay[1], staircase=True)
        self.model_.compile(optimizer=keras.optimizers.Adam(lr),
                            loss="sparse_categorical_crossentropy", steps_per_execution=64)
        # ``epochs`` shuffled passes laid end to end and run as one Keras epoch: the same
        # mini-batch updates without Keras' per-epoch overhead (which dominates at this size)
        rng = np.random.default_rng(self.seed)
        order = np.concatenate([rng.permutation(len(x)) for _ in range(self.epochs)])
        target = np.searchsorted(self.classes_, y)
        self.model_.fit(self.standardise(x)[order], target[order], epochs=1, batch_size=self.batch,
                        shuffle=False, verbose=0)
        return self

    def standardise(self, x):
        return ((np.asarray(x, dtype=np.float64) - self.mean_) / self.std_).astype(np.float32)

    def predict_proba(self, x):
        return np.asarray(self.model_.predict(self.standardise(x), batch_size=1024, verbose=0))

    def predict(self, x):
        return self.classes_[np.argmax(self.predict_proba(x), axis=1)]


class PublishedQDA(ClassifierMixin, BaseEstimator):
    """Quadratic discriminant analysis as the published run's scikit-learn fitted it, without
    regularisation: each class's covariance from the SVD of its centred samples (only as many
    directions as samples), variances ``s^2 / (n - 1)``, log posterior
    ``-0.5 (|(x - m) R S^-1/2|^2 + sum log S) + log prior``. A class with fewer samples than
    features has a near-zero variance and is fitted anyway (the notebook's output shows
    scikit-learn's "Variables are collinear" warning); the scikit-learn installed here (1.9)
    refuses such a fit, which is why this is not ``QuadraticDiscriminantAnalysis``."""

    def fit(self, x, y):
        x = np.asarray(x, dtype=np.float64)
        self.classes_, idx = np.unique(y, return_inverse=True)
        self.priors_ = np.bincount(idx) / len(idx)
        self.means_, self.rotations_, self.scalings_ = [], [], []
        for k in range(len(self.classes_)):
            xk = x[idx == k]
            if len(xk) < 2:
                raise ValueError("QDA: class %s has %d sample(s); a covariance needs 2"
                                 % (self.classes_[k], len(xk)))
            m = xk.mean(axis=0)
            _, sv, vt = np.linalg.svd(xk - m, full_matrices=False)
            self.means_.append(m)
            self.rotations_.append(vt.T)
            self.scalings_.append(sv ** 2 / (len(xk) - 1))
        return self

    def decision_function(self, x):
        x = np.asarray(x, dtype=np.float64)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            cols = []
            for m, r, s2 in zip(self.means_, self.rotations_, self.scalings_):
                z = (x - m) @ (r * s2 ** -0.5)
                cols.append(-0.5 * ((z ** 2).sum(axis=1) + np.log(s2).sum()))
        return np.stack(cols, axis=1) + np.log(self.priors_)

    def predict(self, x):
        return self.classes_[np.argmax(self.decision_function(x), axis=1)]


def _pipe(clf):
    return Pipeline([("scale", StandardScaler()), ("clf", clf)])


def methods(seed=0, full=False):
    """name -> (estimator, parameter grid); ``full`` widens the grids (``make grid``)."""
    w = (lambda small, big: big) if full else (lambda small, big: small)
    return {
        "SVM": (_pipe(SVC(random_state=seed)),
                {"clf__C": w([1, 10, 100], [0.1, 1, 3, 10, 30, 100, 300]),
                 "clf__gamma": w(["scale", 0.02], ["scale", 0.005, 0.02, 0.05, 0.1])}),
        "k-NN": (_pipe(KNeighborsClassifier()),
                 {"clf__n_neighbors": w([3, 5, 9], [1, 3, 5, 7, 9, 15]),
                  "clf__weights": ["uniform", "distance"]}),
        "Random forest": (_pipe(RandomForestClassifier(random_state=seed)),
                          {"clf__n_estimators": w([50, 100], [25, 50, 100, 200]),
                           "clf__max_depth": w([None, 8], [None, 4, 8, 16])}),
        "AdaBoost": (_pipe(AdaBoostClassifier(random_state=seed)),
                     {"clf__n_estimators": w([50, 100], [25, 50, 100, 200]),
                      "clf__learning_rate": w([0.5, 1.0], [0.1, 0.3, 0.5, 1.0])}),
        "Decision tree": (_pipe(DecisionTreeClassifier(random_state=seed)),
                          {"clf__max_depth": w([4, 8, None], [2, 4, 6, 8, 12, None]),
                           "clf__min_samples_leaf": w([1, 4], [1, 2, 4, 8])}),
        "Gaussian naive Bayes": (_pipe(GaussianNB()),
                                 {"clf__var_smoothing": w([1e-9, 1e-3],
                                                          [1e-9, 1e-6, 1e-3, 1e-2, 1e-1])}),
        "QDA": (_pipe(QuadraticDiscriminantAnalysis()),
                {"clf__reg_param": w([0.0, 0.1, 0.5], [0.0, 0.01, 0.05, 0.1, 0.3, 0.5, 0.9])}),
        "Template matching": (_pipe(NearestCentroid()),
                              {"clf__metric": ["euclidean", "manhattan"]}),
        NETWORK: (TerrainNet(seed=seed),
                  {"lr": w([1e-2, 3e-3], [3e-2, 1e-2, 3e-3, 1e-3]),
                   "epochs": w([150], [100, 150, 300])}),
    }


@functools.lru_cache(maxsize=1)
def full_scale_shift():
    """What :func:`full_scale` subtracts, one value per MFCC. dB re one LSB of int16 (the
    firmware) -> dB re full scale (librosa's float audio, as published): every mel band's log
    power drops by 20 log10(32768); the orthonormal DCT puts all of it into c0 (sqrt(n_mels)
    times), none into the other coefficients. ``n_mels`` and ``n_mfcc`` are the firmware's
    (``tools.features.mfcc_parameters``)."""
    from tools import features
    p = features.mfcc_parameters()
    return tuple([float(np.sqrt(p["n_mels"]) * 20.0 * np.log10(32768.0))]
                 + [0.0] * (p["n_mfcc"] - 1))


def full_scale(x):
    """Firmware MFCCs (N, 13) in the published notebook's units (dB re full scale)."""
    return np.asarray(x, dtype=np.float64) - np.asarray(full_scale_shift())


def _fs(clf):
    return Pipeline([("dbfs", FunctionTransformer(full_scale)), ("clf", clf)])


# the seven scikit-learn methods whose published "CV mean" is a CV on the held-out 20 %
CV_ON_TEST = ("SVM", "k-NN", "Random forest", "AdaBoost", "Decision tree",
              "Gaussian naive Bayes", "QDA")


def paper_methods(seed=0):
    """name -> (estimator, grid) as in the published notebook (audioClassification.ipynb of
    ntnu-arl/trace_paw@667beef, cell 34 for the seven scikit-learn methods, cell 7 template
    matching, cells 29-30 the network): MFCCs in dB re full scale (:func:`full_scale`), no
    scaler, QDA and GNB unregularised."""
    return {
        "SVM": (_fs(SVC()), {"clf__C": [10, 1, 0.1, 0.01, 0.001],
                             "clf__gamma": [0.01, 0.001, 1e-4, 1e-5],
                             "clf__kernel": ["rbf", "poly", "sigmoid"]}),
        "k-NN": (_fs(KNeighborsClassifier()), {"clf__n_neighbors": list(range(1, 10))}),
        "Random forest": (_fs(RandomForestClassifier(random_state=seed)),
                          {"clf__max_depth": list(range(1, 5)),
                           "clf__n_estimators": list(range(1, 30))}),
        # published with algorithm="SAMME", the only one scikit-learn >= 1.8 has
        "AdaBoost": (_fs(AdaBoostClassifier(DecisionTreeClassifier(max_depth=2),
                                            random_state=seed)),
                     {"clf__n_estimators": list(range(80, 85))}),
        "Decision tree": (_fs(DecisionTreeClassifier(random_state=seed)),
                          {"clf__max_depth": list(range(1, 10))}),
        "Gaussian naive Bayes": (_fs(GaussianNB()), {}),
        "QDA": (_fs(PublishedQDA()), {}),
        "Template matching": (_fs(NearestCentroid()), {}),
        NETWORK: (TerrainNet(hidden=8, lr=1e-2, decay=(25, 0.98), epochs=50, batch=32, seed=seed,
                             batchnorm=False, scale=False, shift=full_scale_shift()), {}),
    }


def holdout(y, test_size=0.2, seed=0):
    """Stratified (train, test) index arrays."""
    idx = np.arange(len(y))
    return train_test_split(idx, test_size=test_size, stratify=y, random_state=seed)


def search(estimator, grid, x, y, folds=5, seed=0):
    """Grid search by stratified k-fold CV; returns the fitted ``GridSearchCV``."""
    cv = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed)
    return GridSearchCV(estimator, grid, cv=cv, scoring="accuracy", n_jobs=1, refit=True).fit(x, y)


def deployed_size(name, estimator, tflite_bytes=None):
    """(bytes, kind) of a fitted model as deployed."""
    if name == NETWORK:
        return len(tflite_bytes), "tflite float32"
    return len(pickle.dumps(estimator)), "pickle"


def compare(x, y, seed=0, full=False, names=None, tflite=None, progress=True, protocol="ours"):
    """Search, cross-validate and test every method; list of result dicts.

    ``protocol`` "ours" (the module's grids, scaled) or "paper" (:func:`paper_methods`, and the
    CV mean of :data:`CV_ON_TEST` taken on the held-out 20 %; ``cv_on`` says which, and
    ``search_cv_mean`` keeps the search's CV mean on the 80 %).

    ``tflite(fitted TerrainNet) -> bytes`` exports the network for its size (required when the
    network is among ``names``). Each result: name, params, cv_mean, cv_std, test_acc,
    size_bytes, size_kind, search_s, n_configs, estimator, y_test, y_pred; a method whose every
    configuration fails to fit gets NaN figures and ``error``."""
    from tqdm.auto import tqdm
    if protocol not in ("ours", "paper"):
        raise ValueError("terrain protocol %r: expected 'ours' or 'paper'" % (protocol,))
    table = paper_methods(seed=seed) if protocol == "paper" else methods(seed=seed, full=full)
    names = list(table) if names is None else list(names)
    tr, te = holdout(y, seed=seed)
    results = []
    for name in tqdm(names, desc="terrain methods", unit="method", disable=not progress):
        estimator, grid = table[name]
        t0 = time.perf_counter()
        try:
            gs = search(estimator, grid, x[tr], y[tr], seed=seed)
        except ValueError as e:         # every configuration failed (e.g. QDA on tiny classes)
            results.append({"name": name, "params": {}, "cv_mean": float("nan"),
                            "cv_std": float("nan"),
                            "test_acc": float("nan"), "size_bytes": 0, "size_kind": "-",
                            "search_s": time.perf_counter() - t0, "n_configs": 0, "estimator": None,
                            "y_test": y[te], "y_pred": None,
                            "error": str(e).strip().splitlines()[-1][:200]})
            continue
        best = gs.best_estimator_
        y_pred = best.predict(x[te])
        size, kind = deployed_size(name, best, tflite(best) if name == NETWORK else None)
        cv_mean = float(gs.cv_results_["mean_test_score"][gs.best_index_])
        cv_std = float(gs.cv_results_["std_test_score"][gs.best_index_])
        search_cv_mean, cv_on = cv_mean, "train"
        if protocol == "paper" and name in CV_ON_TEST:
            scores = cross_val_score(clone(best), x[te], y[te], cv=StratifiedKFold(
                n_splits=5, shuffle=True, random_state=seed))
            cv_mean, cv_std, cv_on = float(np.mean(scores)), float(np.std(scores)), "test"
        results.append({
            "name": name, "params": gs.best_params_, "cv_on": cv_on,
            "search_cv_mean": search_cv_mean,
            "cv_mean": cv_mean, "cv_std": cv_std,
            "test_acc": float(np.mean(y_pred == y[te])),
            "size_bytes": int(size), "size_kind": kind,
            "search_s": time.perf_counter() - t0, "n_configs": len(gs.cv_results_["params"]),
            "estimator": best, "y_test": y[te], "y_pred": y_pred,
        })
    return results


def compare_splits(x, y, seed=0, splits=1, tflite=None, progress=True, protocol="ours",
                   names=None):
    """:func:`compare` on ``splits`` random 80/20 splits (seeds ``seed`` .. ``seed + splits -
    1``): the first split's results (estimator, test accuracy, size) with ``cv_mean`` the mean
    of the splits' CV means, ``cv_std`` the mean of their fold standard deviations and
    ``cv_means`` each split's. One split of 57 held-out clips gives a CV mean whose spread from
    split to split (0.05-0.1, docs/calibration.md) is as large as the tolerance it is judged by."""
    first = compare(x, y, seed=seed, tflite=tflite, progress=progress, protocol=protocol,
                    names=names)
    if splits <= 1:
        return first
    runs = [first] + [compare(x, y, seed=seed + k, tflite=lambda net: b"", progress=progress,
                              protocol=protocol, names=names) for k in range(1, splits)]
    for i, r in enumerate(first):
        r["cv_means"] = [run[i]["cv_mean"] for run in runs]
        r["cv_mean"] = float(np.mean(r["cv_means"]))
        r["cv_std"] = float(np.mean([run[i]["cv_std"] for run in runs]))
        r["split_seeds"] = list(range(seed, seed + splits))
    return first
