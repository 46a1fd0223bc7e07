"""The published force network, its hyper-parameter grid, training and the ridge baseline.

Network (Vangen et al., ICAR 2023, Table I row 8): Flatten(30x45) -> Dense 16 + batch norm + ReLU
-> Dense 128 + batch norm + ReLU -> Dense 3 (linear): 24,755 parameters. Labels are min-max
normalised to [0, 1] per axis on the training set (as published); the sidecar carries the
inverse scaling so the firmware outputs newtons. MAE loss, Adam, early stopping on validation
loss, best weights restored.

Training recipe (:data:`RECIPE`, chosen on the validation blocks of the virtual paw, see
docs/training.md): inputs standardised per pixel on the training frames (:class:`Standardiser`)
and the standardisation folded exactly into the first Dense layer afterwards
(:func:`fold_standardiser`), so the deployed graph still takes ``pixel/255`` and stays RESHAPE +
FULLY_CONNECTED; L2 1e-3 on the hidden Dense kernels; Adam at lr 3e-3 with batches of 256.

:data:`PAPER_RECIPE` (``--recipe paper``, used by ``make calibration`` only) is the published
notebook's: ``NeuralNetwork/forceEstimation.ipynb`` cells 5 and 14 of
ntnu-arl/trace_paw@667beef (docs/calibration.md, "The published recipe").
"""
import numpy as np

from host_emulator.runtime import CostModel

CHOSEN = {"input": (30, 45), "first": 16, "hidden": (128,), "dropout": 0.0, "l2": 1e-3}
RECIPE = {"lr": 3e-3, "batch": 256, "epochs": 120, "patience": 12, "standardise": True}
# The published training (facts of the notebook cited above): inputs pixel/255 (no
# standardisation), batches of 1,024, Adam from lr 0.01 decayed x0.98 every 25 steps
# (staircase), up to 1,000 epochs, early stopping on validation loss with patience 200 and
# min_delta 1e-4, Keras' "L2" regulariser (factor 0.01) on the hidden Dense kernels, MAE loss.
PAPER_RECIPE = {"lr": 1e-2, "decay": (25, 0.98), "batch": 1024, "epochs": 1000,
                "patience": 200, "min_delta": 1e-4, "standardise": False, "l2": 1e-2}
RECIPES = {"default": RECIPE, "paper": PAPER_RECIPE}

# Table I as published (validation MAE on normalised labels, on-board time in us, 1,000 runs).
PUBLISHED_TABLE_I = [
    ((60, 90), 4, (128, 128), 40138, 0.0227, 1930),
    ((60, 90), 4, (64, 64), 26807, 0.0207, 1663),
    ((30, 45), 8, (64,), 11867, 0.0206, 630),
    ((30, 45), 4, (128, 128), 23983, 0.0163, 883),
    ((30, 45), 8, (256,), 14939, 0.0162, 688),
    ((30, 45), 8, (64, 64), 16283, 0.0154, 735),
    ((30, 45), 16, (32, 32), 23635, 0.0152, 892),
    ((30, 45), 16, (128,), 24755, 0.0147, 901),
]


def grid(quick=False):
    """The search space of ``make grid`` (like the published one) as a list of configs.

    Inputs 30x45 and 60x90; first layer 4, 8, 16; hidden widths 32-256 in one or two layers;
    dropout 0 / 0.2; L2 0 / 1e-3. ``quick`` keeps the published Table I structures only.
    """
    if quick:
        return [dict(CHOSEN, input=i, first=f, hidden=h) for i, f, h, *_ in PUBLISHED_TABLE_I]
    out = []
    for size in ((30, 45), (60, 90)):
        for first in (4, 8, 16):
            for width in (32, 64, 128, 256):
                for depth in (1, 2):
                    for dropout in (0.0, 0.2):
                        for l2 in (0.0, 1e-3):
                            out.append({"input": size, "first": first, "hidden": (width,) * depth,
                                        "dropout": dropout, "l2": l2})
    return out


def widths(config):
    """Layer widths from input to output, e.g. [1350, 16, 128, 3]."""
    h, w = config["input"]
    return [h * w, config["first"], *config["hidden"], 3]


def n_params(config):
    """Trainable plus batch-norm parameters, counted as Keras does (BN has 4 per unit)."""
    sizes = widths(config)
    dense = sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:]))
    return dense + 4 * sum(sizes[1:-1])


def macs(config):
    """Multiply-accumulates of one inference (BN folded into the dense layers)."""
    sizes = widths(config)
    return sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))


def estimated_us(config):
    """Estimated TFLM invoke time on the Cortex-M7 from the emulator's cost model."""
    return CostModel().tflm(macs(config))


def describe(config):
    h, w = config["input"]
    return "%dx%d, %s" % (h, w, ", ".join(str(n) for n in [config["first"], *config["hidden"]]))


class LabelScaler:
    """Per-axis min-max scaling of forces to [0, 1]; ``lo``/``hi`` go into the sidecar."""

    def __init__(self, lo, hi):
        self.lo = np.asarray(lo, dtype=np.float64)
        self.hi = np.asarray(hi, dtype=np.float64)
        if np.any(self.hi <= self.lo):
            raise ValueError("every force axis needs a non-zero range, got lo=%s hi=%s"
                             % (self.lo, self.hi))

    @classmethod
    def fit(cls, y):
        y = np.asarray(y, dtype=np.float64)
        return cls(y.min(axis=0), y.max(axis=0))

    def transform(self, y):
        return ((np.asarray(y, dtype=np.float64) - self.lo)
                / (self.hi - self.lo)).astype(np.float32)

    def inverse(self, y):
        return np.asarray(y, dtype=np.float64) * (self.hi - self.lo) + self.lo


class Standardiser:
    """Per-pixel ``(x - mean) / std`` fitted on training inputs; ``std`` is floored at
    ``floor`` (0.01, i.e. 2.55 grey levels) so near-constant pixels are not blown up."""

    def __init__(self, mean, std, floor=0.01):
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.maximum(np.asarray(std, dtype=np.float32), np.float32(floor))
        if self.mean.shape != self.std.shape:
            raise ValueError("mean and std shapes differ: %s vs %s"
                             % (self.mean.shape, self.std.shape))

    @classmethod
    def fit(cls, x, floor=0.01):
        x = np.asarray(x, dtype=np.float32)
        return cls(x.mean(axis=0), x.std(axis=0), floor)

    def transform(self, x):
        return ((np.asarray(x, dtype=np.float32) - self.mean) / self.std).astype(np.float32)


def fold_standardiser(model, standardiser):
    """A copy of ``model`` (Flatten -> Dense ...) that takes raw inputs: the standardisation is
    folded into the first Dense layer, ``W' = W / s`` and ``b' = b - (m / s) W`` (computed in
    float64), so ``folded(x) == model(standardiser.transform(x))`` up to float32 rounding."""
    keras = _keras()
    folded = keras.models.clone_model(model)
    folded.set_weights(model.get_weights())
    dense = next(ly for ly in folded.layers if isinstance(ly, keras.layers.Dense))
    kernel, bias = (np.asarray(w, dtype=np.float64) for w in dense.get_weights())
    m = standardiser.mean.reshape(-1).astype(np.float64)
    s = standardiser.std.reshape(-1).astype(np.float64)
    if len(m) != kernel.shape[0]:
        raise ValueError("standardiser has %d inputs, the first Dense layer %d"
                         % (len(m), kernel.shape[0]))
    dense.set_weights([(kernel / s[:, None]).astype(np.float32),
                       (bias - (m / s) @ kernel).astype(np.float32)])
    return folded


def _keras():
    import keras
    return keras


def seed_everything(seed, threads=2):
    """Seed numpy/Python/TF and make TF ops deterministic (reproducible training)."""
    import tensorflow as tf
    keras = _keras()
    keras.utils.set_random_seed(seed)
    tf.config.experimental.enable_op_determinism()
    try:
        tf.config.threading.set_intra_op_parallelism_threads(threads)
        tf.config.threading.set_inter_op_parallelism_threads(1)
    except RuntimeError:
        pass                    # already initialised in this process: keep its settings


def build(config=CHOSEN, batch_size=None):
    """Keras model for ``config`` (see :data:`CHOSEN`); input (H, W, 1) float32 in [0, 1]."""
    keras = _keras()
    h, w = config["input"]
    reg = keras.regularizers.L2(config["l2"]) if config["l2"] else None
    x = inp = keras.Input((h, w, 1), batch_size=batch_size, name="image")
    x = keras.layers.Flatten()(x)
    for width in [config["first"], *config["hidden"]]:
        x = keras.layers.Dense(width, kernel_regularizer=reg)(x)
        x = keras.layers.BatchNormalization()(x)
        x = keras.layers.ReLU()(x)
        if config["dropout"]:
            x = keras.layers.Dropout(config["dropout"])(x)
    out = keras.layers.Dense(3, name="force")(x)
    return keras.Model(inp, out, name="force_" + describe(config).replace(", ", "_"))


class _Progress:
    """tqdm bar over epochs showing the validation loss (a Keras callback)."""

    def __new__(cls, total, desc):
        from tqdm.auto import tqdm
        keras = _keras()

        class Bar(keras.callbacks.Callback):
            def on_train_begin(self, logs=None):
                self.bar = tqdm(total=total, desc=desc, unit="epoch", leave=False)

            def on_epoch_end(self, epoch, logs=None):
                self.bar.set_postfix(val=round(float(logs.get("val_loss", np.nan)), 5))
                self.bar.update()

            def on_train_end(self, logs=None):
                self.bar.close()

        return Bar()


def recalibrate_bn(model, x):
    """Set every batch-norm layer's moving mean/variance to the statistics of ``x`` (one
    forward pass in training mode with momentum 0, layer by layer as training sees them).

    Needed here: the first Dense sums 1,350 pixels that are all positive, so its outputs have a
    large mean and a small spread; the exponential moving averages lag the weights by enough to
    double the inference-mode error (measured on the virtual paw: 0.09 vs 0.034 normalised MAE
    on the training frames). Exact statistics remove that gap."""
    keras = _keras()
    layers = [ly for ly in model.layers if isinstance(ly, keras.layers.BatchNormalization)]
    if not layers:
        return
    saved = [ly.momentum for ly in layers]
    for ly in layers:
        ly.momentum = 0.0
    model(x, training=True)
    for ly, m in zip(layers, saved):
        ly.momentum = m


class _Recalibrate:
    """Keras callback: :func:`recalibrate_bn` on a fixed training sample before each
    validation pass, so early stopping judges the model that will be exported."""

    def __new__(cls, sample):
        keras = _keras()

        class Recal(keras.callbacks.Callback):
            def on_test_begin(self, logs=None):
                recalibrate_bn(self.model, sample)

        return Recal()


def fit(model, x, y, x_val, y_val, epochs=150, batch=64, lr=1e-3, patience=15, desc="force",
        decay=None, min_delta=0.0):
    """Train ``model`` on normalised labels with MAE loss and Adam; returns the Keras history.
    ``decay`` (steps, rate): the learning rate is multiplied by ``rate`` every ``steps``
    optimiser steps (staircase exponential decay); ``min_delta``: early stopping's least
    improvement.

    Batch-norm statistics are recalibrated on (up to) 4,096 training samples before every
    validation pass; early stopping on validation MAE restores the best weights (with their
    statistics)."""
    keras = _keras()
    if decay:
        lr = keras.optimizers.schedules.ExponentialDecay(lr, decay_steps=decay[0],
                                                         decay_rate=decay[1], staircase=True)
    model.compile(optimizer=keras.optimizers.Adam(lr), loss="mae", steps_per_execution=32)
    stop = keras.callbacks.EarlyStopping(patience=patience, min_delta=min_delta,
                                         restore_best_weights=True)
    sample = x[np.linspace(0, len(x) - 1, min(len(x), 4096)).astype(int)]
    return model.fit(x, y, validation_data=(x_val, y_val), epochs=epochs, batch_size=batch,
                     shuffle=True, verbose=0,
                     callbacks=[_Recalibrate(sample), stop, _Progress(epochs, desc)])


def train(config, x, y, x_val, y_val, recipe=RECIPE, desc="force"):
    """(model, history): the network of ``config`` trained with ``recipe`` on normalised labels;
    with ``recipe["standardise"]`` the returned model has the input standardisation folded in,
    so it takes the firmware's ``pixel/255`` inputs directly. A recipe's ``l2`` (the published
    one's) replaces the config's."""
    std = Standardiser.fit(x) if recipe["standardise"] else None
    prep = std.transform if std else np.asarray
    if "l2" in recipe:
        config = dict(config, l2=recipe["l2"])
    model = build(config)
    hist = fit(model, prep(x), y, prep(x_val), y_val, epochs=recipe["epochs"],
               batch=recipe["batch"], lr=recipe["lr"], patience=recipe["patience"], desc=desc,
               decay=recipe.get("decay"), min_delta=recipe.get("min_delta", 0.0))
    return (fold_standardiser(model, std) if std else model), hist


def predict(model, x):
    return np.asarray(model.predict(x, batch_size=1024, verbose=0), dtype=np.float64)


def ridge_baseline(x, y, x_val, y_val, alphas=(1.0, 10.0, 100.0, 1000.0)):
    """Linear baseline: ridge regression on the flattened pixels, alpha chosen on validation.

    Returns (fitted sklearn Ridge, chosen alpha)."""
    from sklearn.linear_model import Ridge
    x2, xv2 = x.reshape(len(x), -1), x_val.reshape(len(x_val), -1)
    best = None
    for alpha in alphas:
        model = Ridge(alpha=alpha).fit(x2, y)
        err = float(np.abs(model.predict(xv2) - y_val).mean())
        if best is None or err < best[0]:
            best = (err, alpha, model)
    return best[2], best[1]
