"""``python -m tools.train tile-flow``: train, export and measure the tile-flow force model.

    python -m tools.train tile-flow --models build/tileflow/models --reports build/tileflow/reports

Training set C' of ``reports/transfer.md`` by default (units 0-19, 28-99, 116-119; each unit's
2,400-frame trajectory with seed U thinned evenly to 400 frames), rendered with the calibrated
camera (``--camera paper``), features by the firmware's code (``tools/train/tile_flow_data.py``);
``--pitch-units N:LO-HI`` adds N units (seeds 200..) with their lattice pitch drawn again in
LO..HI (``tile_flow_data.pitch_unit``; reports/transfer.md, "Per-paw transfer").
Split: each unit's frames into time blocks (``block_split``, seed U), the units' parts joined.
Measured, force-magnitude MAE in N (``metrics.force_errors``):

- ``own``: the training units' held-out test blocks;
- ``control``: training units 0, 1, 3, 5, 7, 9, 11, 13 on fresh trajectories (seed U + 100,
  2,000 frames), zero-shot on frames 120.. (and N + 20.. for each fine-tuning size N): the
  denominator of the ratios, as the report defines it;
- ``unseen``: units 20-27 (seed U, 2,000 frames) zero-shot, and after fine-tuning on their
  first N frames (replay recipe (b); the first 80 % fit, the last 20 % stop early; tested after
  a gap of 20) for N in ``--finetune`` (100, 400).

Writes ``force.tflite`` (float32, checked in TFLM against Keras and, when the firmware has the
tile-flow estimator, through it under the emulator), ``force.json`` (``input.kind
"tile_flow"``) and ``force_replay.npz`` (training frames for ``calibrate``'s replay, with the
standardisation) into ``--models``; ``tile_flow.json`` (the figures) and ``tile_flow.md``
into ``--reports``.
"""
import json
import os
import time

import numpy as np

from tools.train import tile_flow_data as data
from tools.train import tile_flow_model as tfm
from tools.train.metrics import AXES, force_errors
from tools.train.split import block_split

CALIB_GAP = 20
REPLAY_EVERY = 8                # every 8th training frame goes into force_replay.npz


def parse_units(text, flag):
    """'0-19,28-99' -> [0, ..., 19, 28, ...]; ValueError naming ``flag`` on anything else."""
    out = []
    for part in (text or "").split(","):
        part = part.strip()
        if not part:
            continue
        lo, _, hi = part.partition("-")
        if not lo.isdigit() or (hi and not hi.isdigit()) or (hi and int(hi) < int(lo)):
            raise ValueError("%s %s: unit seeds are integers or ranges A-B, comma separated"
                             % (flag, text))
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def parse_pitch_units(text):
    """'32:10.3-11.2' -> (seeds 200..231, (10.3, 11.2)); '' -> ((), None); ValueError else."""
    if not text:
        return (), None
    n, _, span = text.partition(":")
    lo, _, hi = span.partition("-")
    try:
        n, lo, hi = int(n), float(lo), float(hi)
    except ValueError:
        n = 0
    if n < 1 or not 0 < lo < hi:
        raise ValueError("--pitch-units %s: give N:LO-HI (N units, lattice pitch LO..HI px)"
                         % text)
    return tuple(range(data.PITCH_UNIT_SEEDS, data.PITCH_UNIT_SEEDS + n)), (lo, hi)


def training_set(units, trajectory, frames, preset, pitch_units=""):
    """(x, y, parts, per-unit dicts): the units' frames joined (and the ``--pitch-units``
    ones after them), with each unit's block split."""
    rows = data.units(units, trajectory, frames, 0, preset, desc="training units")
    extra, pitch = parse_pitch_units(pitch_units)
    if extra:
        rows += data.units(extra, trajectory, frames, 0, preset, desc="pitch units",
                           pitch=pitch)
    parts, xs, ys, base = ([], [], []), [], [], 0
    for u, d in zip(tuple(units) + extra, rows):
        for k, idx in enumerate(block_split(len(d["y"]), seed=u)):
            parts[k].append(idx + base)
        xs.append(d["x"])
        ys.append(d["y"])
        base += len(d["y"])
    return (np.concatenate(xs), np.concatenate(ys),
            tuple(np.concatenate(p) for p in parts), rows)


def unit_figures(net, d, sizes, replay, seed, tune=True):
    """{zero_N, tuned_N, tune_N} for one evaluation unit: zero-shot and recipe (b) MAE (N) on
    its frames after N + 20, for each N of ``sizes`` (and N = 100 zero-shot always)."""
    from tools.train.calibrate import calibration_split
    x, y = d["x"], d["y"]
    pred = net.predict(x)
    out = {}
    for n in sorted(set(sizes) | {100}):
        fit_i, val_i, test_i = calibration_split(len(y), n, CALIB_GAP)
        out["zero_%d" % n] = force_errors(y[test_i], pred[test_i])["mae_mag"]
        if tune and n in sizes and replay is not None:
            tuned, info = tfm.finetune(net, x[fit_i], y[fit_i], x[val_i], y[val_i], replay, seed,
                                       desc="fine-tune (b), %d frames" % n)
            out["tuned_%d" % n] = force_errors(y[test_i], tuned.predict(x[test_i]))["mae_mag"]
            out["tune_%d" % n] = info
    return out


def summarise(unseen, control, sizes):
    """Means and ratios to the control (its mean zero-shot on the same test frames)."""
    out = {}
    for n in sorted(set(sizes) | {100}):
        ctl = float(np.mean([r["zero_%d" % n] for r in control.values()]))
        z = [r["zero_%d" % n] for r in unseen.values()]
        out["control_zero_%d" % n] = ctl
        out["unseen_zero_%d" % n] = float(np.mean(z))
        out["x_control_zero_%d" % n] = float(np.mean(z)) / ctl
        out["cells_zero_%d_within_1.5" % n] = int(sum(v / ctl <= 1.5 for v in z))
        if all("tuned_%d" % n in r for r in unseen.values()):
            t = [r["tuned_%d" % n] for r in unseen.values()]
            target = 1.15 if n <= 100 else 1.05
            out["unseen_tuned_%d" % n] = float(np.mean(t))
            out["x_control_tuned_%d" % n] = float(np.mean(t)) / ctl
            out["cells_tuned_%d_within_%g" % (n, target)] = int(sum(v / ctl <= target for v in t))
        if all("tuned_%d" % n in r for r in control.values()):
            out["control_tuned_%d" % n] = float(np.mean([r["tuned_%d" % n]
                                                         for r in control.values()]))
    return out


def sidecar(tflite_bytes, lo, hi, prov):
    from tools.train import export
    return {"contract": 1, "task": "force", "model": "force.tflite",
            "sha256": export.sha256(tflite_bytes), "input": data.spec(),
            "output": {"names": list(AXES), "units": "N",
                       "scaling": {"min": [float(v) for v in lo], "max": [float(v) for v in hi]}},
            "provenance": prov}


def export_model(net, lo, hi, x_check):
    """(tflite bytes, figures): the folded model exported float32 and checked in TFLM."""
    from tools.train import export, force
    model = tfm.fold(net, lo, hi)
    tfl = export.to_tflite(model)
    diff = export.check_tflm(tfl, force.predict(model, x_check), x_check,
                             what="tile-flow force model")
    want = (net.predict(x_check) - lo) / (hi - lo)
    fold_diff = float(np.max(np.abs(force.predict(model, x_check) - want)))
    return tfl, {"bytes": len(tfl), "ops": export.op_names(tfl), "tflm_vs_keras": diff,
                 "fold_vs_unfolded": fold_diff, "n_checked": int(len(x_check))}


def write_replay(path, x, y, net, lo, hi):
    np.savez_compressed(path, x=np.asarray(x, np.float32), y=np.asarray(y, np.float64),
                        mx=net.mx, sx=net.sx, my=net.my, sy=net.sy, lo=lo, hi=hi)


def load_replay(path):
    """(x, y, stats dict) of a ``force_replay.npz``."""
    with np.load(path) as z:
        return z["x"], z["y"], {k: z[k] for k in ("mx", "sx", "my", "sy", "lo", "hi")}


def run(a):
    """The whole command; returns the metrics dict."""
    from tools.train import export
    t0 = time.time()
    seconds = {}
    units = parse_units(a.units, "--units")
    evals = parse_units(a.eval_units, "--eval-units")
    controls = parse_units(a.control_units, "--control-units")
    sizes = [int(s) for s in str(a.finetune).split(",") if s.strip()]
    pitch_units = getattr(a, "pitch_units", "")
    x, y, (tr, va, te), _ = training_set(units, a.trajectory_frames, a.frames, a.camera,
                                         pitch_units)
    seconds["training features"] = time.time() - t0
    t1 = time.time()
    net, fit = tfm.train(x[tr], y[tr], x[va], y[va], seed=a.seed)
    seconds["training"] = time.time() - t1
    own = force_errors(y[te], net.predict(x[te]))
    lo = np.round(y[tr].min(0), 6)
    hi = np.round(y[tr].max(0), 6)
    replay = (x[tr], y[tr])
    t1 = time.time()
    check = te[np.linspace(0, len(te) - 1, min(200, len(te))).astype(int)]
    tfl, exp = export_model(net, lo, hi, x[check])
    fw = firmware_check(tfl, lo, hi, a, units[0])
    if fw is not None:
        exp["firmware_path"], exp["firmware_module"] = fw["max_abs_diff"], fw["module"]
    seconds["export"] = time.time() - t1
    t1 = time.time()
    rep = tr[::REPLAY_EVERY]
    ev = data.units(evals, a.eval_frames, a.eval_frames, 0, a.camera, desc="unseen units")
    ct = data.units(controls, a.eval_frames, a.eval_frames, a.control_seed_offset, a.camera,
                    desc="control units")
    replay_set = (x[rep], y[rep]) if a.replay == "saved" else replay
    unseen = {u: unit_figures(net, d, sizes, replay_set, a.seed) for u, d in zip(evals, ev)}
    control = {u: unit_figures(net, d, sizes, replay_set, a.seed, a.tune_control)
               for u, d in zip(controls, ct)}
    seconds["evaluation"] = time.time() - t1
    summary = summarise(unseen, control, sizes)
    metrics = {"command": a.command, "seed": a.seed, "camera": a.camera,
               "units": units, "pitch_units": pitch_units, "frames": a.frames,
               "trajectory_frames": a.trajectory_frames,
               "n_train": int(len(tr)), "n_val": int(len(va)), "n_test": int(len(te)),
               "feature_code": data.backend(), "feature_fingerprint": data.fingerprint(),
               "fit": fit, "own": own, "export": exp,
               "eval_frames": a.eval_frames, "control_seed_offset": a.control_seed_offset,
               "replay": a.replay, "unseen": unseen, "control": control, "summary": summary}
    prov = provenance(None, {"own_mae_mag": own["mae_mag"], "summary": summary})
    prov["training_set"] = {"units": a.units, "frames": a.frames,
                            **({"pitch_units": pitch_units} if pitch_units else {}),
                            "trajectory_frames": a.trajectory_frames, "camera": a.camera,
                            "feature_code": data.backend()}
    export.write_model(a.models, "force", tfl, sidecar(tfl, lo, hi, prov))
    write_replay(os.path.join(a.models, "force_replay.npz"), x[rep], y[rep], net, lo, hi)
    seconds["total"] = time.time() - t0
    metrics["seconds"] = seconds
    os.makedirs(a.reports, exist_ok=True)
    with open(os.path.join(a.reports, "tile_flow.json"), "w") as f:
        json.dump(metrics, f, indent=1, default=_jsonable)
    with open(os.path.join(a.reports, "tile_flow.md"), "w") as f:
        f.write(render(metrics))
    return metrics


def provenance(dataset, metrics):
    """The sidecar's provenance: ``ship.provenance`` with the dataset's description."""
    from tools.train import ship
    prov = ship.provenance(".", None, metrics)
    prov["dataset"] = dataset or "virtual units rendered in memory (tools/train/tile_flow_data.py)"
    prov.pop("dataset_manifest", None)
    return prov


def _jsonable(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(type(v))


def render(m):
    """Markdown of the metrics: per-unit table and the summary."""
    s = m["summary"]
    sizes = sorted({int(k.split("_")[-1]) for k in s if k.startswith("unseen_tuned_")})
    lines = ["# Tile-flow force model (%s)" % m["command"], "",
             "own (test blocks) |F| MAE %.2f N; %d training frames, stopped at epoch %d of %d; "
             "features by the %s code" % (m["own"]["mae_mag"], m["n_train"],
                                         m["fit"]["best_epoch"], m["fit"]["epochs"],
                                         m["feature_code"]), ""]
    head = ["unit", "zero-shot (from 120)"]
    for n in sizes:
        head += [] if n == 100 else ["zero-shot (from %d)" % (n + 20)]
        head += ["after %d frames (b)" % n]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for group, rows in (("unseen", m["unseen"]), ("control", m["control"])):
        for u, r in rows.items():
            cells = ["%s %s" % (group, u), "%.2f" % r["zero_100"]]
            for n in sizes:
                cells += [] if n == 100 else ["%.2f" % r["zero_%d" % n]]
                cells += ["%.2f" % r["tuned_%d" % n] if "tuned_%d" % n in r else "-"]
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "control mean zero-shot: %.2f N (from 120)" % s["control_zero_100"],
              "unseen mean zero-shot: %.2f N, x%.2f of control (%d of %d units within x1.5)"
              % (s["unseen_zero_100"], s["x_control_zero_100"],
                 s["cells_zero_100_within_1.5"], len(m["unseen"]))]
    for n in sizes:
        target = 1.15 if n <= 100 else 1.05
        lines.append("after %d frames (b): %.2f N, x%.2f of control %.2f N (%d of %d units "
                     "within x%g)" % (n, s["unseen_tuned_%d" % n], s["x_control_tuned_%d" % n],
                                      s["control_zero_%d" % n],
                                      s["cells_tuned_%d_within_%g" % (n, target)],
                                      len(m["unseen"]), target))
    return "\n".join(lines) + "\n"


def firmware_check(tfl, lo, hi, a, unit_seed, n=16):
    """The exported model run the firmware's way on training unit ``unit_seed``
    (:func:`tile_flow_data.firmware_check`); None while the firmware has no tile-flow code."""
    if data.backend() != "board":
        return None
    return data.firmware_check(tfl, sidecar(tfl, lo, hi, {}), unit_seed, a.trajectory_frames,
                               a.frames, a.camera, n)


def calibrate_unit(model_path, ds, root, n_frames, out_dir, seed, replay_path):
    """``calibrate`` for a tile-flow model: a per-axis gain, then recipe (b)
    (``calibrate.gain_then_replay``) on the first ``n_frames`` of the dataset
    ``ds`` (its ``reference/`` frames are the paw's unloaded sole), replaying the frames of
    ``replay_path``; the model read back from its ``.tflite`` (checked in TFLM), exported and
    checked again. Writes force.tflite, force.json and force_replay.npz into ``out_dir``;
    returns (paths, figures) as ``ship.calibrate_unit``."""
    from tools.train import calibrate, export
    with open(model_path, "rb") as f:
        shipped = f.read()
    with open(os.path.splitext(model_path)[0] + ".json") as f:
        side = json.load(f)
    scaling = side["output"]["scaling"]
    lo, hi = np.asarray(scaling["min"], np.float64), np.asarray(scaling["max"], np.float64)
    rx, ry, stats = load_replay(replay_path)
    net = tfm.unfold(calibrate.keras_from_tflite(shipped), lo, hi, stats["mx"], stats["sx"],
                     stats["my"], stats["sy"])
    x, y, _ = data.dataset_features(ds, root)
    fit_i, val_i, test_i = calibrate.calibration_split(len(x), n_frames, CALIB_GAP)
    tuned, info = calibrate.gain_then_replay(net, x[fit_i], y[fit_i], x[val_i], y[val_i],
                                             (rx, ry), seed)
    tfl, exp = export_model(tuned, lo, hi, x[test_i[:100]])
    span = hi - lo
    figures = {"zero_shot": force_errors(
                   y[test_i], export.TFLM(shipped).predict(x[test_i]) * span + lo, span),
               "fine_tuned": force_errors(
                   y[test_i], export.TFLM(tfl).predict(x[test_i]) * span + lo, span),
               "tune": info, "export": exp}
    prov = provenance(os.path.abspath(root), {k: figures[k] for k in ("zero_shot", "fine_tuned")})
    prov["calibrated_from"] = {"model": os.path.abspath(model_path),
                               "sha256": export.sha256(shipped), "frames": int(n_frames),
                               "recipe": "per-axis gain, then b (replay 1:1)",
                               "replay": os.path.abspath(replay_path)}
    out = side.copy()
    out.update(sidecar(tfl, lo, hi, prov))
    paths = list(export.write_model(out_dir, "force", tfl, out))
    paths.append(os.path.join(out_dir, "force_replay.npz"))
    write_replay(paths[-1], rx, ry, tuned, lo, hi)
    return paths, figures
