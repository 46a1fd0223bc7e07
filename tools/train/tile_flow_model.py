"""The tile-flow force network: an MLP 64-64 on the 96 tile displacements, in Keras.

The host experiment's ``make_regressor("mlp")`` (``tools/train/transfer_features.py``,
scikit-learn) carried over: inputs and targets standardised on the training frames (input std
+ 1e-6), 96 -> Dense 64 ReLU -> Dense 64 ReLU -> Dense 3, squared loss, L2 on every kernel
equal to scikit-learn's ``alpha`` 1e-3 (its penalty ``0.5 alpha |W|^2 / batch`` next to half
the mean squared error, i.e. Keras ``L2(alpha / batch)`` next to the mean squared error), Adam
at 1e-3, batches of 128, at most 150 epochs, stopped when the validation blocks' MAE in N has
not improved by 1e-4 for 10 epochs, the best epoch kept.

:func:`fold` folds both standardisations into the first and last Dense layers, so the exported
model takes the raw features and outputs y in [0, 1] of the sidecar's ``output.scaling``
(``y * (max - min) + min`` in the firmware); :func:`unfold` undoes it for fine-tuning.
:func:`finetune` is replay recipe (b) of ``tools/train/transfer_finetune.py``: Adam at 1e-4,
batches of 16, at most 200 epochs, patience 20 on the calibration frames' last 20 %, each
epoch's fitting set the new frames plus as many training frames drawn afresh.
"""
import numpy as np

from tools.train.tile_flow_data import N_FEATURES

HIDDEN = (64, 64)
ALPHA = 1e-3                    # scikit-learn's L2 alpha in make_regressor
TRAIN = {"lr": 1e-3, "batch": 128, "epochs": 150, "patience": 10, "min_delta": 1e-4}
TUNE = {"lr": 1e-4, "batch": 16, "epochs": 200, "patience": 20, "min_delta": 1e-4}


class Net:
    """A Keras model in standardised space with its scales: ``predict(x)`` in N."""

    def __init__(self, model, mx, sx, my, sy):
        self.model = model
        self.mx, self.sx = np.asarray(mx, np.float64), np.asarray(sx, np.float64)
        self.my, self.sy = np.asarray(my, np.float64), np.asarray(sy, np.float64)

    def xs(self, x):
        return ((np.asarray(x, np.float64) - self.mx) / self.sx).astype(np.float32)

    def ys(self, y):
        return ((np.asarray(y, np.float64) - self.my) / self.sy).astype(np.float32)

    def predict(self, x):
        z = np.asarray(self.model(self.xs(x), training=False), np.float64)
        return z * self.sy + self.my


def build(batch=TRAIN["batch"], batch_size=None):
    import keras
    reg = keras.regularizers.L2(ALPHA / batch)
    x = inp = keras.Input((N_FEATURES,), batch_size=batch_size, name="tile_flow")
    for width in HIDDEN:
        x = keras.layers.Dense(width, activation="relu", kernel_regularizer=reg)(x)
    out = keras.layers.Dense(3, kernel_regularizer=reg, name="force")(x)
    return keras.Model(inp, out, name="force_tile_flow_64_64")


def _stopper(net, x_val, y_val, patience, min_delta, start=None, bar=None, total=None):
    """Keras callback: validation MAE in N after each epoch, the best weights kept, training
    stopped after ``patience`` epochs without an improvement of ``min_delta``; ``bar``: the
    description of a progress bar of ``total`` epochs showing the validation MAE."""
    import keras
    from tqdm.auto import tqdm

    class Stop(keras.callbacks.Callback):
        def __init__(self):
            super().__init__()
            self.best, self.weights, self.stale, self.history = start, None, 0, []
            self.bar = (tqdm(total=total, desc=bar, unit="epoch", leave=False)
                        if bar else None)

        def close(self):
            if self.bar is not None:
                self.bar.close()

        def on_epoch_end(self, epoch, logs=None):
            err = float(np.abs(net.predict(x_val) - y_val).mean())
            self.history.append(err)
            if self.bar is not None:
                self.bar.set_postfix(val_mae_n=round(err, 3))
                self.bar.update()
            if self.best is None or err < self.best - min_delta:
                self.best, self.weights, self.stale = err, net.model.get_weights(), 0
            else:
                self.stale += 1
                if self.stale >= patience:
                    self.model.stop_training = True

    return Stop()


def train(x, y, x_val, y_val, seed=0, desc="tile-flow MLP"):
    """(Net, figures): the MLP trained on (x, y) and stopped early on (x_val, y_val) (N)."""
    import keras
    from tools.train import force
    force.seed_everything(seed)
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    net = Net(build(), x.mean(0), x.std(0) + 1e-6, y.mean(0), y.std(0))
    net.model.compile(optimizer=keras.optimizers.Adam(TRAIN["lr"]), loss="mse")
    stop = _stopper(net, x_val, y_val, TRAIN["patience"], TRAIN["min_delta"], bar=desc,
                    total=TRAIN["epochs"])
    net.model.fit(net.xs(x), net.ys(y), batch_size=TRAIN["batch"], epochs=TRAIN["epochs"],
                  shuffle=True, verbose=0, callbacks=[stop])
    stop.close()
    net.model.set_weights(stop.weights)
    return net, {"epochs": len(stop.history), "best_epoch": int(np.argmin(stop.history)) + 1,
                 "val_mae": stop.best}


def fold(net, lo, hi):
    """Keras model (batch 1) of raw features -> y in [0, 1] of the scaling ``lo``..``hi``:
    ``W1' = W1 / sx``, ``b1' = b1 - (mx / sx) W1``; ``W3' = W3 sy / (hi - lo)``,
    ``b3' = (b3 sy + my - lo) / (hi - lo)`` (float64)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    span = hi - lo
    w = [np.asarray(a, np.float64) for a in net.model.get_weights()]
    w[0], w[1] = w[0] / net.sx[:, None], w[1] - (net.mx / net.sx) @ w[0]
    w[-2], w[-1] = w[-2] * (net.sy / span)[None, :], (w[-1] * net.sy + net.my - lo) / span
    model = build(batch_size=1)
    model.set_weights([a.astype(np.float32) for a in w])
    return model


def unfold(model, lo, hi, mx, sx, my, sy):
    """Net in standardised space from a folded model (:func:`fold`'s inverse), e.g. the one
    ``calibrate.keras_from_tflite`` reads back from a ``.tflite``."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    mx, sx = np.asarray(mx, np.float64), np.asarray(sx, np.float64)
    my, sy = np.asarray(my, np.float64), np.asarray(sy, np.float64)
    span = hi - lo
    w = [np.asarray(a, np.float64) for a in model.get_weights()]
    if len(w) != 2 * (len(HIDDEN) + 1) or w[0].shape != (N_FEATURES, HIDDEN[0]):
        raise ValueError("tile-flow model: expected a 96-64-64-3 network, got kernels %s"
                         % [a.shape for a in w[::2]])
    w[1], w[0] = w[1] + mx @ w[0], w[0] * sx[:, None]
    w[-2], w[-1] = w[-2] * (span / sy)[None, :], (w[-1] * span + lo - my) / sy
    net = Net(build(), mx, sx, my, sy)
    net.model.set_weights([a.astype(np.float32) for a in w])
    return net


def finetune(net, x, y, x_val, y_val, replay=None, seed=0, desc="fine-tune (b)"):
    """(Net, figures): a copy of ``net`` continued on (x, y) (N) with replay recipe (b)
    (``replay`` = training (x, y) mixed in 1:1, drawn afresh each epoch; None: recipe (a)),
    stopped on (x_val, y_val); the starting weights are kept unless an epoch beats them."""
    import keras
    from tools.train import force
    force.seed_everything(seed)
    tuned = Net(build(batch=TUNE["batch"]), net.mx, net.sx, net.my, net.sy)
    tuned.model.set_weights(net.model.get_weights())
    tuned.model.compile(optimizer=keras.optimizers.Adam(TUNE["lr"]), loss="mse")
    start = float(np.abs(tuned.predict(x_val) - y_val).mean())
    stop = _stopper(tuned, x_val, y_val, TUNE["patience"], TUNE["min_delta"], start=start,
                    bar=desc, total=TUNE["epochs"])
    stop.set_model(tuned.model)
    rng = np.random.default_rng(seed)
    xs, ys = tuned.xs(x), tuned.ys(y)
    for epoch in range(TUNE["epochs"]):
        if replay is None:
            fx, fy = xs, ys
        else:
            pick = rng.choice(len(replay[0]), len(x), replace=len(replay[0]) < len(x))
            fx = np.concatenate([xs, tuned.xs(replay[0][pick])])
            fy = np.concatenate([ys, tuned.ys(replay[1][pick])])
        tuned.model.fit(fx, fy, batch_size=TUNE["batch"], epochs=1, shuffle=True, verbose=0)
        stop.on_epoch_end(epoch)
        if tuned.model.stop_training:
            break
    stop.close()
    if stop.weights is None:
        tuned.model.set_weights(net.model.get_weights())
    else:
        tuned.model.set_weights(stop.weights)
    return tuned, {"epochs": len(stop.history), "start_val_mae": start, "val_mae": stop.best,
                   "kept_start": stop.weights is None}
