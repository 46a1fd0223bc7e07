"""The standing gain's bias b of a force model, measured on its training units; the host-only
file ``<model>_gain.json`` (e.g. ``models/force_gain.json``) that ``python -m tools.train gain``
divides every new paw's standing g by.

    python -m tools.train gain --bias 0,1,3,5,8,12 --model models/force.tflite

The model reads standing frames (little shear, high loads) lower than the walk's mix, so the
standing g (:func:`tools.train.gain.fit` on :func:`tools.virtual_paw.stand.standing` frames) is
above the walk's best single gain. That is a property of the model, not of a paw, so it is
measured once on paws whose truth is known: for each unit, the standing g over the walk's best
single gain (:func:`walk_gain`: g through the origin on fz of the zero-shot force messages of
the virtual walk, ``tools.train.walk``, on its stance frames, true fz > 5 N); b is the geometric
mean of the ratios. The file names the model's sha256: a retrained model needs a new file
(``gain`` refuses a mismatch). It is not a task sidecar (``tools.flash.TASKS``), so no stage or
deploy ever copies it to the board.
"""
import json
import math
import os
import shutil
import tempfile
import time

import numpy as np

STANCE_FZ = 5.0         # N: the walk's stance frames, as the ninth session's oracle


def bias_path(model):
    """``models/force.tflite`` -> ``models/force_gain.json``: the standing bias file."""
    return os.path.splitext(model)[0] + "_gain.json"


def parse_units(text, flag="--bias"):
    """'0-3,7' -> [0, 1, 2, 3, 7] (``tile_flow_run.parse_units``, the training set's own
    syntax); ValueError naming ``flag`` on anything else or on no unit."""
    from tools.train.tile_flow_run import parse_units as units
    out = units(text, flag)
    if not out:
        raise ValueError("%s %s: give at least one unit seed" % (flag, text))
    return out


def training_units(side):
    """The unit seeds of the sidecar's ``provenance.training_set.units`` (None if not named)."""
    text = ((side.get("provenance") or {}).get("training_set") or {}).get("units")
    if not isinstance(text, str):
        return None
    try:
        return set(parse_units(text, "training_set.units"))
    except ValueError:
        return None


def walk_gain(series, min_fz=STANCE_FZ):
    """(g, |F| MAE N with g, |F| MAE N without) of one walk's force messages: ``series`` is
    ``tools.emulate.score``'s ``force_series`` (t_est, est, t_truth, truth); each message meets
    the nearest truth row (as ``score`` does), g = sum(true fz * est fz) / sum(est fz^2) over
    the messages whose true fz > ``min_fz``."""
    from tools.emulate import nearest
    t_est, est, t_truth, truth = (np.asarray(v) for v in series)
    true = truth[nearest(t_truth, t_est)]
    m = true[:, 2] > min_fz
    e = est[m, 2].astype(np.float64)
    g = float(true[m, 2] @ e) / float(e @ e)
    mag = np.linalg.norm(true, axis=1)
    return (g, float(np.mean(np.abs(g * np.linalg.norm(est, axis=1) - mag))),
            float(np.mean(np.abs(np.linalg.norm(est, axis=1) - mag))))


def walk_series(tfl, side, unit, seconds, firmware="4.4", camera="default"):
    """``tools.emulate.score``'s force_series of the zero-shot walk of ``unit`` (seed 0) with
    the model (``tools.train.walk.walk``)."""
    from tools.train import walk
    tmp = tempfile.mkdtemp(prefix="paw-bias-")
    try:
        with open(os.path.join(tmp, "force.tflite"), "wb") as f:
            f.write(tfl)
        with open(os.path.join(tmp, "force.json"), "w") as f:
            json.dump(side, f)
        row, = walk.walk(tmp, [unit], seconds=seconds, firmware=firmware, camera=camera,
                         series=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if row["force_series"] is None:
        raise ValueError("unit %d: the walk sent no force message" % unit)
    return row["force_series"]


def measure(a, tfl, side, sha, standing_gain, log):
    """The ``--bias`` command: b over the units of ``a.bias``, written to :func:`bias_path`;
    ``standing_gain(unit)`` is the gain command's standing fit of a unit (uncorrected).
    Returns the file's dict. ValueError (one line) on a unit the model was not trained on."""
    t0 = time.time()
    units = parse_units(a.bias)
    trained = training_units(side)
    if trained is not None and set(units) - trained:
        raise ValueError("--bias %s: unit %d is not one of the model's training units (%s): "
                         "b is measured on training paws only, the unseen ones check it"
                         % (a.bias, min(set(units) - trained),
                            side["provenance"]["training_set"]["units"]))
    rows = {}
    for i, u in enumerate(units):
        gs = standing_gain(u)
        gw, mae_g, mae0 = walk_gain(walk_series(tfl, side, u, a.walk_seconds, a.firmware,
                                                a.camera))
        rows[str(u)] = {"standing_gain": round(gs, 5), "walk_gain": round(gw, 5),
                        "ratio": round(gs / gw, 5), "walk_mae_n": round(mae0, 3),
                        "walk_mae_with_walk_gain_n": round(mae_g, 3)}
        log("[%d/%d] unit %d: standing g %.4f, walk's best g %.4f, ratio %.4f (%.0f s)"
            % (i + 1, len(units), u, gs, gw, gs / gw, time.time() - t0))
    logs = np.log([r["ratio"] for r in rows.values()])
    b = float(np.exp(logs.mean()))
    sd = float(logs.std(ddof=1)) if len(logs) > 1 else 0.0
    out = {"standing_bias": round(b, 5),
           "spread": {"geometric_sd": round(math.exp(sd), 5),
                      "standard_error": round(math.exp(sd / math.sqrt(len(logs))), 5),
                      "min": min(r["ratio"] for r in rows.values()),
                      "max": max(r["ratio"] for r in rows.values())},
           "measured": "per unit: the gain command's standing g (loads %s N, %d frames each, "
                       "seed %d, camera %s, firmware %s) over the walk's best single gain (g "
                       "through the origin on fz of the zero-shot force messages, true fz > %g "
                       "N; virtual walk seed 0, %g device-s); b = their geometric mean"
                       % (a.loads, a.frames, a.seed, a.camera, a.firmware, STANCE_FZ,
                          a.walk_seconds),
           "units": units, "per_unit": rows,
           "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "model": os.path.basename(a.model), "model_sha256": sha,
           "command": "python -m tools.train gain --bias %s --model %s" % (a.bias, a.model)}
    path = bias_path(a.model)
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print("standing bias b = %.4f over %d training units (geometric sd x%.4f, ratios %.4f.."
          "%.4f)" % (b, len(units), out["spread"]["geometric_sd"], out["spread"]["min"],
                     out["spread"]["max"]))
    log("wrote %s (%.1f s)" % (path, time.time() - t0))
    return out
