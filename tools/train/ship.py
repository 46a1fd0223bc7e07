"""The models as the firmware gets them: export checked in TFLM and through the firmware's
input path, the sidecars with their provenance, re-export of a saved model and per-unit
calibration of a shipped one."""
import datetime
import os
import subprocess

import numpy as np

from tools import features
from tools.train import calibrate, export, force, terrain
from tools.train import reference as ref_mod
from tools.train.fit import split
from tools.train.inputs import REFERENCE, force_data, terrain_data
from tools.train.metrics import AXES, force_errors


def provenance(root, ds, metrics):
    try:
        git = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=False).stdout.strip() or "unknown"
    except OSError:
        git = "unknown"
    manifest = getattr(ds, "manifest", {}) or {}
    return {"dataset": os.path.abspath(root), "dataset_manifest": manifest,
            "trained": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "git": git, "tool": "python -m tools.train", "metrics": metrics}


def force_sidecar(tflite_bytes, scaler, size, prov, reference=None):
    h, w = size
    inp = {"shape": [1, h, w, 1], "dtype": "float32",
           "resize": {"method": "nearest", "width": w, "height": h}, "pixel_scale": "x/255"}
    if REFERENCE["on"] if reference is None else reference:
        inp["reference"] = ref_mod.spec()
    return {"contract": 1, "task": "force", "model": "force.tflite",
            "sha256": export.sha256(tflite_bytes), "input": inp,
            "output": {"names": list(AXES), "units": "N",
                       "scaling": {"min": [round(float(v), 6) for v in scaler.lo],
                                   "max": [round(float(v), 6) for v in scaler.hi]}},
            "provenance": prov}


def terrain_sidecar(tflite_bytes, net, labels, prov):
    feats = dict(features.mfcc_parameters())
    feats["standardise"] = {"mean": [float(v) for v in net.mean_],
                            "std": [float(v) for v in net.std_]}
    return {"contract": 1, "task": "terrain", "model": "terrain.tflite",
            "sha256": export.sha256(tflite_bytes),
            "input": {"shape": [1, len(net.mean_)], "dtype": "float32"},
            "output": {"labels": list(labels)}, "features": feats, "provenance": prov}


def export_force(model, scaler, x, y, parts, frames_u8, size, n_check=200, int8=True, n_frames=None,
                 reference_root=None):
    """(tflite bytes, figures): float32 export checked in TFLM against Keras and through the
    firmware's input path; optional int8 export with its test errors."""
    tr, _, te = parts
    data = export.to_tflite(model)
    check = te[np.linspace(0, len(te) - 1, min(n_check, len(te))).astype(int)]
    diff = export.check_tflm(data, force.predict(model, x[check]), x[check], what="force model")
    first = check[check < n_frames][:16] if n_frames else check[:16]     # frames of --data itself
    if reference_root is not None:
        firmware = ref_mod.firmware_check(data, ref_mod.load_frames(reference_root),
                                          frames_u8(first), x[first], size)
    else:
        firmware = features.firmware_force_check(data, frames_u8(first), x[first], size)
    out = {"bytes": len(data), "ops": export.op_names(data), "tflm_vs_keras": diff,
           "n_checked": int(len(check)), "firmware_path": firmware["max_abs_diff"],
           "firmware_module": firmware["module"]}
    if int8:
        rep = x[tr[np.linspace(0, len(tr) - 1, 300).astype(int)]]
        q = export.to_tflite(model, int8_representative=rep)
        pred = scaler.inverse(export.TFLM(q).predict(x[te]))
        out["int8"] = {"bytes": len(q), "representative": len(rep),
                       "test": force_errors(y[te], pred, scaler.hi - scaler.lo)}
    return data, out


def export_terrain(net, x_test):
    data = export.to_tflite(net.model_)
    diff = export.check_tflm(data, net.predict_proba(x_test), net.standardise(x_test),
                             what="terrain model")
    return data, {"bytes": len(data), "ops": export.op_names(data), "tflm_vs_keras": diff}


def scaler_from_sidecar(sidecar):
    s = sidecar["output"]["scaling"]
    return force.LabelScaler(s["min"], s["max"])


def calibrate_unit(model_path, ds, root, n_frames, out_dir, seed):
    """Fine-tune ``model_path`` (+ its sidecar) on the first ``n_frames`` of ``ds``; the
    rest (after a gap) is the test set. Writes force.tflite + force.json into ``out_dir``."""
    import json
    with open(model_path, "rb") as f:
        shipped = f.read()
    with open(os.path.splitext(model_path)[0] + ".json") as f:
        sidecar = json.load(f)
    size = tuple(sidecar["input"]["shape"][1:3])
    scaler = scaler_from_sidecar(sidecar)
    with_ref = "reference" in sidecar["input"]
    x, y, _ = force_data(ds, root, size, reference=with_ref)
    fit_i, val_i, test_i = calibrate.calibration_split(len(x), n_frames)
    force.seed_everything(seed)
    tuned = calibrate.fine_tune(shipped, scaler, x[fit_i], y[fit_i], x[val_i], y[val_i])
    data = export.to_tflite(tuned)
    export.check_tflm(data, force.predict(tuned, x[test_i[:100]]), x[test_i[:100]],
                      what="calibrated force model")
    span = scaler.hi - scaler.lo
    figures = {"zero_shot": force_errors(
                   y[test_i], scaler.inverse(export.TFLM(shipped).predict(x[test_i])), span),
               "fine_tuned": force_errors(
                   y[test_i], scaler.inverse(export.TFLM(data).predict(x[test_i])), span)}
    prov = provenance(root, ds, figures)
    prov["calibrated_from"] = {"model": os.path.abspath(model_path),
                               "sha256": export.sha256(shipped), "frames": int(n_frames)}
    return export.write_model(out_dir, "force", data,
                              force_sidecar(data, scaler, size, prov, reference=with_ref)), figures


def reexport(task, ds, root, keras_dir, models_dir, int8):
    """Export build/train/<task>.keras again (TFLM-checked) with a fresh sidecar."""
    import keras
    model = keras.models.load_model(os.path.join(keras_dir, task + ".keras"))
    paths = []
    if task == "force":
        s = np.load(os.path.join(keras_dir, "force_scaler.npz"))
        scaler = force.LabelScaler(s["lo"], s["hi"])
        size = tuple(model.input_shape[1:3])
        x, y, _ = force_data(ds, root, size)
        parts = split(len(x), 0)
        data, fig = export_force(model, scaler, x, y, parts, ds.read_frames, size, int8=int8)
        prov = provenance(root, ds, {"export": {k: v for k, v in fig.items() if k != "int8"}})
        paths += export.write_model(models_dir, "force", data,
                                    force_sidecar(data, scaler, size, prov))
        if int8:
            rep = x[parts[0][np.linspace(0, len(parts[0]) - 1, 300).astype(int)]]
            q = export.to_tflite(model, int8_representative=rep)
            path = os.path.join(models_dir, "force_int8.tflite")
            with open(path, "wb") as f:
                f.write(q)
            paths.append(path)
    else:
        s = np.load(os.path.join(keras_dir, "terrain_scaler.npz"))
        x, y, labels = terrain_data(ds, root)
        net = terrain.TerrainNet()
        net.model_, net.mean_, net.std_, net.classes_ = (model, s["mean"], s["std"],
                                                         np.arange(len(labels)))
        _, te = terrain.holdout(y)
        data, fig = export_terrain(net, x[te])
        prov = provenance(root, ds, {"export": fig})
        paths += export.write_model(models_dir, "terrain", data,
                                    terrain_sidecar(data, net, labels, prov))
    return paths
