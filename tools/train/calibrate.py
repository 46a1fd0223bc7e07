"""Per-unit calibration: fine-tune a shipped force model on a few hundred frames of a new paw.

Every sole differs (dot lattice, ink, LEDs, camera pose, silicone stiffness), so a model trained
on one unit loses accuracy on another. Calibration starts from the deployed ``.tflite`` itself:
its folded fully connected layers (batch norm already merged into the weights) are read back
into an equivalent Keras network (Dense + ReLU, linear output), which is then trained briefly at
a low learning rate on the new unit's frames with the sidecar's output scaling kept, so the
fine-tuned model drops into the same sidecar fields. :func:`compare` sets this against training
the published network from scratch on the same frames.
"""
import numpy as np

from tools.train import export, force
from tools.train.metrics import force_errors


def keras_from_tflite(tflite_bytes):
    """Keras model with the weights of a float32 RESHAPE + FULLY_CONNECTED chain.

    Hidden layers are taken as ReLU (the published network) and checked: the result must match
    TFLM within :data:`export.TOLERANCE` on random inputs, else :class:`ExportCheckError`."""
    import keras
    from ai_edge_litert.interpreter import Interpreter
    ip = Interpreter(model_content=tflite_bytes,
                     experimental_op_resolver_type=export._no_delegate_resolver())
    ip.allocate_tensors()
    fcs = [op for op in ip._get_ops_details() if op["op_name"] == "FULLY_CONNECTED"]
    if not fcs or any(ip.get_tensor(op["inputs"][1]).dtype != np.float32 for op in fcs):
        raise export.ExportCheckError("calibration needs a float32 fully connected model")
    shape = tuple(int(s) for s in ip.get_input_details()[0]["shape"][1:])
    x = inp = keras.Input(shape)
    x = keras.layers.Flatten()(x)
    layers = []
    for i, op in enumerate(fcs):
        w = ip.get_tensor(op["inputs"][1])
        layer = keras.layers.Dense(w.shape[0], activation="relu" if i < len(fcs) - 1 else None)
        x = layer(x)
        layers.append((layer, w.T, ip.get_tensor(op["inputs"][2])))
    model = keras.Model(inp, x, name="force_from_tflite")
    for layer, kernel, bias in layers:
        layer.set_weights([kernel, bias])
    probe = np.random.default_rng(0).random((8, *shape), dtype=np.float32)
    export.check_tflm(tflite_bytes, force.predict(model, probe), probe,
                      what="model read back from tflite")
    return model


def fine_tune(tflite_bytes, scaler, x, y, x_val, y_val, lr=3e-4, epochs=100, patience=10):
    """Fine-tuned Keras model; ``y``/``y_val`` in N, scaled with the shipped model's ``scaler``.

    Early stopping on ``x_val``; if no epoch beats the shipped weights there, they are kept."""
    model = keras_from_tflite(tflite_bytes)
    start = model.get_weights()
    y_val_n = scaler.transform(y_val)
    before = float(np.abs(force.predict(model, x_val) - y_val_n).mean())
    hist = force.fit(model, x, scaler.transform(y), x_val, y_val_n, epochs=epochs,
                     batch=32, lr=lr, patience=patience, desc="fine-tune")
    if min(hist.history["val_loss"]) > before:
        model.set_weights(start)          # never worse on validation than the shipped model
    return model


GAIN_MIN_RMS = 5.0              # N: an axis whose calibration labels are quieter keeps gain 1
GAIN_RANGE = (0.5, 2.0)         # a gain outside it keeps 1


def axis_gain(pred, y):
    """Per-axis gain (3,) through the origin, least squares, mapping ``pred`` (N, 3) onto ``y``;
    an axis whose labels' RMS is under :data:`GAIN_MIN_RMS` N, or whose gain is outside
    :data:`GAIN_RANGE`, keeps 1."""
    pred, y = np.asarray(pred, np.float64), np.asarray(y, np.float64)
    g = np.sum(pred * y, 0) / np.maximum(np.sum(pred * pred, 0), 1e-12)
    keep = ((np.sqrt(np.mean(y * y, 0)) < GAIN_MIN_RMS) | (g < GAIN_RANGE[0])
            | (g > GAIN_RANGE[1]))
    g[keep] = 1.0
    return g


def gain_then_replay(net, x, y, x_val, y_val, replay, seed=0, desc="fine-tune (gain, b)"):
    """(Net, figures): the calibration recipe of a tile-flow model (reports/transfer.md, "The
    400-frame recipe, chosen on validation paws"): :func:`axis_gain` of ``net``'s outputs on
    the fitting frames ``x``, ``y`` folded into its output scaling (``my``, ``sy`` times g),
    then replay recipe (b) (``tile_flow_model.finetune``) from there, the new paw's frames seen
    through the gain and the replayed training frames' labels kept (their targets times g in
    the gained scaling), stopped early on ``x_val``, ``y_val``. ``figures`` adds ``gain``."""
    from tools.train import tile_flow_model as tfm
    g = axis_gain(net.predict(x), y)
    gained = tfm.Net(net.model, net.mx, net.sx, net.my * g, net.sy * g)
    tuned, info = tfm.finetune(gained, x, y, x_val, y_val,
                               (replay[0], np.asarray(replay[1], np.float64) * g), seed, desc)
    info["gain"] = [float(v) for v in g]
    return tuned, info


def from_scratch(x, y, x_val, y_val, config=force.CHOSEN, epochs=150, patience=15):
    """(model, scaler): the published network trained on the calibration frames only."""
    scaler = force.LabelScaler.fit(np.concatenate([y, y_val]))
    model = force.build(config)
    force.fit(model, x, scaler.transform(y), x_val, scaler.transform(y_val), epochs=epochs,
              batch=32, patience=patience, desc="from scratch")
    return model, scaler


def calibration_split(n, n_calib, gap=20):
    """(fit, val, test) indices for a new unit recorded in time order: the first ``n_calib``
    frames calibrate (their last 20% for early stopping), the frames after a ``gap`` test."""
    if n_calib + gap >= n:
        raise ValueError("need more than %d frames for %d calibration frames, got %d"
                         % (n_calib + gap, n_calib, n))
    cut = int(round(0.8 * n_calib))
    return np.arange(cut), np.arange(cut, n_calib), np.arange(n_calib + gap, n)


def compare(tflite_bytes, scaler, x, y, n_calib=400, seed=0, scratch=True):
    """Zero-shot vs fine-tuned (vs from-scratch, unless ``scratch`` is false) force errors on a
    new unit's test frames.

    Returns a dict with the :func:`force_errors` results, ``n_calib`` and the models."""
    fit_i, val_i, test_i = calibration_split(len(x), n_calib)
    span = scaler.hi - scaler.lo
    shipped = keras_from_tflite(tflite_bytes)
    zero = scaler.inverse(force.predict(shipped, x[test_i]))
    force.seed_everything(seed)
    tuned = fine_tune(tflite_bytes, scaler, x[fit_i], y[fit_i], x[val_i], y[val_i])
    out = {
        "n_calib": int(n_calib), "n_test": int(len(test_i)),
        "zero_shot": force_errors(y[test_i], zero, span),
        "fine_tuned": force_errors(y[test_i], scaler.inverse(force.predict(tuned, x[test_i])),
                                   span),
        "tuned_model": tuned, "test_index": test_i,
    }
    if scratch:
        force.seed_everything(seed)
        model, s_scaler = from_scratch(x[fit_i], y[fit_i], x[val_i], y[val_i])
        out["scratch"] = force_errors(y[test_i],
                                      s_scaler.inverse(force.predict(model, x[test_i])), span)
    return out
