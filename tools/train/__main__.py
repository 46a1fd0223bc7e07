"""``python -m tools.train``: train, export and report the TRACE Paw models.

Subcommands::

    all --data DIR --models models --reports reports   (make train) dataset -> models -> reports
    force / terrain                                    the same for one task only
    grid --data DIR --reports reports [--quick]        (make grid) full searches with their cost
    calibrate --model models/force.tflite --data NEW --frames 300 --out DIR   per-unit fine-tune
    tile-flow --models DIR [--units 0-19,28-99,116-119 --frames 400 --trajectory-frames 2400]
                                                       the tile-flow force model: train on
                                                       rendered units, export, measure
    walk --models DIR --units 0,20,21 [--seconds 10] [--camera P --acoustics P]
                                                        firmware under the emulator on several
                                                        virtual paws
    gain --model M --unit U|--csv F --out DIR          one force gain from the paw standing
    calibration-table --metrics M.json [--before B.json] --out reports/calibration.md
                                                       paper vs virtual paw
    export --task force|terrain --data DIR --models models [--int8]   re-export build/train/*.keras

``--data`` must be a dataset directory: a missing one is an error (``--generate`` writes the
default virtual-paw dataset there first, as ``make train`` asks). Models are written only to
the ``--models`` folder given (no default: the repository's shipped models are never replaced
by accident). A malformed or too small dataset stops with one line naming the file, row or
count, and exit status 2, without a traceback.
"""
import argparse
import json
import os
import sys

import numpy as np

KERAS_DIR = os.path.join("build", "train")
MIN_FRAMES = 150        # three time blocks of 50 frames (tools/train/split.py: train/val/test)
MIN_CLIPS = 7           # per terrain seen: 5-fold CV on the 80 % left after the held-out test


class CliError(Exception):
    """A problem with the command line or the data, reported in one line (exit status 2)."""


def _args(argv):
    p = argparse.ArgumentParser(prog="python -m tools.train",
                                description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("all", "force", "terrain"):
        s = sub.add_parser(name, help="train %s, export and report"
                           % ("both models" if name == "all" else name))
        s.add_argument("--data", default="data/virtual", help="dataset directory (must exist)")
        s.add_argument("--generate", action="store_true",
                       help="write the default virtual-paw dataset to --data if it is absent")
        s.add_argument("--models", required=True,
                       help="folder for <task>.tflite + <task>.json (e.g. models)")
        s.add_argument("--reports", default="reports")
        s.add_argument("--seed", type=int, default=0)
        s.add_argument("--other-unit-frames", type=int, default=2000,
                       help="frames of another virtual unit for the cross-unit and calibration "
                            "figures (0: skip)")
        s.add_argument("--calib-frames", type=int, default=400)
        s.add_argument("--table1-epochs", type=int, default=120,
                       help="epoch cap for the other Table I structures (default: as the shipped "
                            "one; 0: skip them)")
        s.add_argument("--no-int8", action="store_true")
        s.add_argument("--reference", action="store_true",
                       help="force model fed the difference from the unloaded sole (sidecar "
                            "input.reference; the dataset needs reference/*.png)")
        s.add_argument("--extra-units", default="",
                       help="comma-separated virtual unit seeds added to the force training set "
                            "(DATA-train-unitU)")
        s.add_argument("--unit-frames", type=int, default=2250,
                       help="frames of each extra training unit")
        s.add_argument("--eval-units", default="",
                       help="comma-separated virtual unit seeds the training never sees, for the "
                            "unit-to-unit table (default: the next unit seed only)")
        s.add_argument("--split", choices=("blocks", "paper"), default="blocks",
                       help="force split: contiguous time blocks (default) or the published random "
                            "frame split (make calibration); paper also takes Table II under the "
                            "published notebook's protocol (tools/train/terrain.py)")
        s.add_argument("--recipe", choices=("default", "paper"), default="default",
                       help="force training recipe: this project's (default) or the published "
                            "notebook's (make calibration; tools/train/force.py PAPER_RECIPE)")
        s.add_argument("--terrain-splits", type=int, default=1,
                       help="Table II CV means averaged over this many random 80/20 splits "
                            "(seeds --seed ..); models and test figures from the first")
    g = sub.add_parser("grid", help="full hyper-parameter searches with their cost")
    g.add_argument("--data", default="data/virtual", help="dataset directory (must exist)")
    g.add_argument("--generate", action="store_true",
                   help="write the default virtual-paw dataset to --data if it is absent")
    g.add_argument("--reports", default="reports")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--epochs", type=int, default=60)
    g.add_argument("--quick", action="store_true", help="the published Table I structures only")
    g.add_argument("--task", choices=("both", "force", "terrain"), default="both")
    g.add_argument("--split", choices=("blocks", "paper"), default="blocks")
    w = sub.add_parser("walk",
                       help="the firmware under the emulator on the virtual walk of several units")
    w.add_argument("--models", default="models", help="folder with force.tflite + force.json")
    w.add_argument("--units", default="0", help="comma-separated virtual unit seeds")
    w.add_argument("--seconds", type=float, default=10.0)
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--firmware", default="4.4")
    from tools.virtual_paw.camera import PRESETS as camera_presets
    w.add_argument("--camera", default="default", choices=tuple(camera_presets),
                   help="the walk's camera preset (tools/virtual_paw/camera.py PRESETS)")
    w.add_argument("--acoustics", default="default", choices=("default", "paper"),
                   help="the walk's acoustics (paper: microphone.CALIBRATED)")
    w.add_argument("--json", help="also write the figures to this file")
    from tools.train import gain, tile_flow_cli
    tile_flow_cli.add_parser(sub)
    gain.add_parser(sub)
    t = sub.add_parser("calibration-table",
                       help="the virtual paw against the paper (reports/calibration.md)")
    t.add_argument("--metrics", required=True,
                   help="metrics.json of a run under the published protocol")
    t.add_argument("--before",
                   help="metrics.json of the same run before the virtual paw was calibrated")
    t.add_argument("--out", default=os.path.join("reports", "calibration.md"))
    c = sub.add_parser("calibrate",
                       help="fine-tune a force model on a few hundred frames of a new unit")
    c.add_argument("--model", default="models/force.tflite")
    c.add_argument("--data", required=True, help="dataset recorded on the new unit")
    c.add_argument("--frames", type=int, default=300)
    c.add_argument("--out", help="folder for the calibrated force.tflite + force.json "
                                 "(default: DATA/calibrated)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--replay", help="a tile-flow model's replay frames (default: "
                                    "force_replay.npz next to --model)")
    e = sub.add_parser("export", help="re-export a trained Keras model (build/train/<task>.keras)")
    e.add_argument("--task", choices=("force", "terrain"), required=True)
    e.add_argument("--data", default="data/virtual")
    e.add_argument("--models", required=True, help="folder for the re-exported model")
    e.add_argument("--int8", action="store_true",
                   help="also write <task>_int8.tflite (not read by the firmware)")
    return p.parse_args(argv)


def _dataset(a, pipeline):
    """The dataset of ``--data``: a missing folder is a CliError unless ``--generate``."""
    if not os.path.exists(a.data):
        if not getattr(a, "generate", False):
            raise CliError("--data %s: no such dataset directory (make data writes the virtual "
                           "one; or pass --generate)" % a.data)
        pipeline.ensure_dataset(a.data)
    elif not os.path.isdir(a.data):
        raise CliError("--data %s: is a file, not a dataset directory" % a.data)
    return pipeline.load(a.data)


def _enough(ds, a, force=True, terrain=True):
    """CliError unless ``ds`` has what the requested training needs."""
    if force and len(ds) < MIN_FRAMES:
        raise CliError("%s: %d frames; force training needs at least %d (3 time blocks of 50)"
                       % (a.data, len(ds), MIN_FRAMES))
    if terrain:
        counts = {}
        for c in ds.clips:
            counts[c["terrain"]] = counts.get(c["terrain"], 0) + 1
        few = sorted((n, t) for t, n in counts.items() if n < MIN_CLIPS)
        if len(counts) < 2 or few:
            raise CliError("%s: %s; terrain training needs at least %d clips of each of 2 or more "
                           "terrains" % (a.data, ", ".join("%d %s" % (n, t) for n, t in sorted(
                               (n, t) for t, n in counts.items())) or "no clips", MIN_CLIPS))


def _units(text, flag):
    """Unit seeds of a comma-separated option; CliError naming the flag on anything else."""
    out = []
    for part in (text or "").split(","):
        part = part.strip()
        if not part:
            continue
        if not part.isdigit():
            raise CliError("%s %s: unit seeds must be non-negative integers separated by commas"
                           % (flag, text))
        out.append(int(part))
    return out


def _summary_path(reports_dir):
    return os.path.join(reports_dir, "metrics.json")


def _same_data(a, b):
    """True if two runs' dataset records name the same data (root, unit, counts, acoustics)."""
    return (a is not None and all(a.get(k) == b.get(k) for k in ("root", "unit", "frames", "clips"))
            and a.get("acoustics", "default") == b.get("acoustics", "default"))


def _previous(summary, dataset, tasks):
    """(runs, old) of an earlier run's ``summary`` before a run on ``dataset`` trains ``tasks``:
    the run each section is from (``runs``; a summary from before them: its one dataset), and
    what reproducibility compares with (a task only if its earlier run had the same dataset)."""
    runs = dict(summary.get("runs") or {t: {"dataset": summary["dataset"]} for t in (
        "force", "terrain") if t in summary and "dataset" in summary})
    return runs, {k: v for k, v in summary.items()
                  if k not in tasks or _same_data(runs.get(k, {}).get("dataset"), dataset)}


def run_train(a):
    from host_emulator.runtime import CostModel
    from tools.train import export, force, pipeline, reports, terrain
    from tools.train import fit as fit_mod
    from tools.train.metrics import force_errors
    pipeline.SPLIT["method"] = a.split
    fit_mod.RECIPE["name"] = a.recipe
    if a.terrain_splits < 1:
        raise CliError("--terrain-splits %d: must be 1 or more" % a.terrain_splits)
    pipeline.REFERENCE["on"] = bool(getattr(a, "reference", False))
    clock = pipeline.timer()
    seconds = {}
    stage = pipeline.timer()
    ds = _dataset(a, pipeline)
    _enough(ds, a, force=a.cmd in ("all", "force"), terrain=a.cmd in ("all", "terrain"))
    seconds["data"] = stage()
    previous = _summary_path(a.reports)
    summary = {}
    if os.path.exists(previous):
        with open(previous) as f:
            summary = json.load(f)
    manifest = getattr(ds, "manifest", {}) or {}
    dataset = {"root": a.data, "unit": manifest.get("unit_seed"), "source": manifest.get("source"),
               "frames": len(ds.frames["t_us"]), "clips": len(ds.clips),
               "acoustics": (manifest.get("provenance") or {}).get("acoustics", "default")}
    # one task only: the other task's section (and its figures) are the earlier run's, and
    # summary["runs"] says which run (dataset, command, times) each section comes from
    tasks = ("force", "terrain") if a.cmd == "all" else (a.cmd,)
    runs, old = _previous(summary, dataset, tasks)
    summary["dataset"] = dataset
    summary["host"] = pipeline.host()
    summary["command"] = "make train" if a.cmd == "all" else "python -m tools.train " + a.cmd
    os.makedirs(KERAS_DIR, exist_ok=True)
    os.makedirs(a.reports, exist_ok=True)

    if a.cmd in ("all", "force"):
        stage = pipeline.timer()
        x, y, t_s = pipeline.force_data(ds, a.data)
        extra = _units(a.extra_units, "--extra-units")
        if extra and a.table1_epochs:
            pipeline.log("--extra-units: Table I rows other than the shipped one skipped (they "
                         "train on --data only)")
            a.table1_epochs = 0
        if extra:
            xs, ys = pipeline.extra_units(a.data, extra, a.unit_frames, a.seed)
            x = np.concatenate([x] + xs)
            y = np.concatenate([y] + ys)
            t_s = np.concatenate([t_s] + [t_s[-1] + 1.0 + np.arange(len(v)) / 43.0 for v in ys])
            summary["dataset"]["extra_units"] = {"units": extra, "frames_each": a.unit_frames}
        seconds["force features"] = stage()
        stage = pipeline.timer()
        parts = pipeline.split(len(x), a.seed)
        model, scaler, fig = pipeline.train_force(x, y, parts, seed=a.seed)
        model.save(os.path.join(KERAS_DIR, "force.keras"))
        np.savez(os.path.join(KERAS_DIR, "force_scaler.npz"), lo=scaler.lo, hi=scaler.hi)
        fig["split"] = dict(pipeline.SPLIT)
        fig["ridge"] = pipeline.ridge(x, y, parts)
        fig["cost_model"] = {"invoke_us": CostModel.tflm_invoke_us, "mac_us": CostModel.tflm_mac_us}
        seconds["force training"] = stage()
        stage = pipeline.timer()
        data, fig["export"] = pipeline.export_force(model, scaler, x, y, parts, ds.read_frames,
                                                    force.CHOSEN["input"], int8=not a.no_int8,
                                                    n_frames=len(ds.frames["t_us"]),
                                                    reference_root=a.data if a.reference else None)
        te = parts[2]
        pred = scaler.inverse(export.TFLM(data).predict(x[te]))
        fig["test"] = force_errors(y[te], pred, scaler.hi - scaler.lo)
        reports.force_histograms(y[te], pred, os.path.join(a.reports, "force_errors.png"))
        reports.force_timeseries(t_s[te], y[te], pred,
                                 os.path.join(a.reports, "force_timeseries.png"))
        prov = pipeline.provenance(a.data, ds, {"test": fig["test"], "val_nmae": fig["val_nmae"]})
        export.write_model(a.models, "force", data,
                           pipeline.force_sidecar(data, scaler, force.CHOSEN["input"], prov))
        seconds["force export"] = stage()
        stage = pipeline.timer()
        fig["table_i"] = pipeline.table_i(x, y, parts, fig, a.seed, a.table1_epochs, a.data, ds)
        fig["table_i_epochs"] = a.table1_epochs
        seconds["table I"] = stage()
        if a.other_unit_frames:
            stage = pipeline.timer()
            fig["cross_unit"], fig["calibration"], fig["units"] = pipeline.other_unit(
                a.data, summary["dataset"]["unit"], a.other_unit_frames, a.calib_frames, data,
                scaler, a.seed, units=_units(a.eval_units, "--eval-units"))
            seconds["other unit"] = stage()
        summary["force"] = fig

    if a.cmd in ("all", "terrain"):
        stage = pipeline.timer()
        xa, ya, labels = pipeline.terrain_data(ds, a.data)
        seconds["terrain features"] = stage()
        stage = pipeline.timer()
        # --split paper: the published protocol for Table II as well (tools/train/terrain.py)
        results = terrain.compare_splits(xa, ya, seed=a.seed, splits=a.terrain_splits,
                                         tflite=lambda net: export.to_tflite(net.model_),
                                         protocol="paper" if a.split == "paper" else "ours")
        net = next(r for r in results if r["name"] == terrain.NETWORK)
        _, te = terrain.holdout(ya, seed=a.seed)
        data, tex = pipeline.export_terrain(net["estimator"], xa[te])
        net["estimator"].model_.save(os.path.join(KERAS_DIR, "terrain.keras"))
        np.savez(os.path.join(KERAS_DIR, "terrain_scaler.npz"), mean=net["estimator"].mean_,
                 std=net["estimator"].std_)
        reports.confusion(net["y_test"], net["y_pred"], labels,
                          os.path.join(a.reports, "terrain_confusion.png"),
                          "network, held-out test (%d clips)" % len(te))
        reports.size_accuracy(results, os.path.join(a.reports, "terrain_size_accuracy.png"))
        summary["terrain"] = {"methods": pipeline.strip(results), "labels": labels,
                              "acoustics": summary["dataset"]["acoustics"],
                              "protocol": "paper" if a.split == "paper" else "ours",
                              "splits": a.terrain_splits,
                              "n_clips": int(len(ya)),
                              "n_test": int(len(te)), "export": tex}
        prov = pipeline.provenance(a.data, ds, {"test_acc": net["test_acc"],
                                                "cv_mean": net["cv_mean"],
                                                "cv_std": net["cv_std"]})
        export.write_model(a.models, "terrain", data,
                           pipeline.terrain_sidecar(data, net["estimator"], labels, prov))
        seconds["terrain"] = stage()

    seconds["total"] = clock()
    summary["seconds"] = seconds
    for task in tasks:
        runs[task] = {"dataset": summary["dataset"], "command": summary["command"],
                      "seconds": seconds, "host": summary["host"]}
    summary["runs"] = runs
    summary["reproducibility"] = pipeline.compare_previous(old, summary)
    path = reports.write(summary, a.reports)
    pipeline.log("wrote %s, models in %s (%.0f s)" % (path, a.models, seconds["total"]))
    if summary["reproducibility"]:
        pipeline.log("reproducibility: " + summary["reproducibility"]["verdict"])


def run_grid(a):
    from tools.train import pipeline
    pipeline.SPLIT["method"] = a.split
    ds = _dataset(a, pipeline)
    _enough(ds, a, force=a.task in ("both", "force"), terrain=a.task in ("both", "terrain"))
    path = pipeline.run_grid(ds, a.data, a.reports, a.seed, a.epochs, a.quick, a.task)
    pipeline.log("wrote " + path)


def run_calibrate(a):
    from tools.train import pipeline
    if not os.path.isdir(a.data):
        raise CliError("--data %s: no such dataset directory" % a.data)
    if not os.path.isfile(a.model):
        raise CliError("--model %s: no such model file" % a.model)
    if not os.path.isfile(os.path.splitext(a.model)[0] + ".json"):
        raise CliError("--model %s: its sidecar %s is missing"
                       % (a.model, os.path.splitext(a.model)[0] + ".json"))
    if a.out is None:
        a.out = os.path.join(a.data, "calibrated")
    ds = pipeline.load(a.data)
    if a.frames < 20 or a.frames + 40 > len(ds):
        raise CliError("--frames %d: %s has %d frames; calibration needs 20..%d (the rest, after "
                       "a gap of 20, is the held-out test)"
                       % (a.frames, a.data, len(ds), max(20, len(ds) - 40)))
    with open(os.path.splitext(a.model)[0] + ".json") as f:
        kind = (json.load(f).get("input") or {}).get("kind", "pixels")
    if kind == "tile_flow":
        from tools.train import tile_flow_cli
        try:
            paths, figures = tile_flow_cli.calibrate(a, ds)
        except ValueError as e:
            raise CliError(str(e))
    else:
        paths, figures = pipeline.calibrate_unit(a.model, ds, a.data, a.frames, a.out, a.seed)
    n_test = figures["zero_shot"]["n"]
    print("held-out frames of this paw: %d (after the %d calibration frames)" % (n_test, a.frames))
    for name, label in (("zero_shot", "before"), ("fine_tuned", "after")):
        e = figures[name]
        print("%-7s MAE fx %.2f fy %.2f fz %.2f |F| %.2f N"
              % (label, e["mae_fx"], e["mae_fy"], e["mae_fz"], e["mae_mag"]))
    pipeline.log("wrote " + ", ".join(paths))


def run_calibration_table(a):
    from tools.train import calibration
    runs = []
    for label, path in (("before", a.before), ("virtual paw", a.metrics)):
        if path is None:
            continue
        if not os.path.isfile(path):
            raise CliError("--%s %s: no such metrics file (make calibration writes it)"
                           % ("before" if label == "before" else "metrics", path))
        with open(path) as f:
            try:
                runs.append((label, json.load(f)))
            except ValueError as e:
                raise CliError("%s: not valid JSON (%s)" % (path, e))
    text, ok = calibration.render(runs)
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w") as f:
        f.write(text)
    print("wrote %s: %s" % (a.out, "every row within tolerance" if ok
                            else "some rows OUT of tolerance"))


def run_walk(a):
    from tools.train import walk
    units = _units(a.units, "--units")
    if not units:
        raise CliError("--units: give at least one unit seed")
    if not os.path.isfile(os.path.join(a.models, "force.json")):
        raise CliError("--models %s: no force.json there" % a.models)
    rows = walk.walk(a.models, units, a.seconds, a.seed, a.firmware, camera=a.camera,
                     acoustics=a.acoustics)
    for r in rows:
        print("unit %3d  |F| MAE %6.2f N  per axis %s  messages %s  frames dropped %d  "
              "terrain %d/%d of %d impacts"
              % (r["unit"], r["force_mag_mae_n"], r["force_mae_n"], r["force_messages"],
                 r["frames_dropped"], r["terrain_correct"], r["impacts_detected"],
                 r["impacts_true"]))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2)


def run_tile_flow(a):
    from tools.train import tile_flow_cli
    try:
        tile_flow_cli.run(a)
    except ValueError as e:
        raise CliError(str(e))


def run_export(a):
    from tools.train import pipeline
    ds = pipeline.load(a.data)
    paths = pipeline.reexport(a.task, ds, a.data, KERAS_DIR, a.models, a.int8)
    pipeline.log("wrote " + ", ".join(paths))


def main(argv=None):
    a = _args(argv)
    from tools.dataset import DatasetError
    from tools.pawlink.cli import run_command
    from tools.train import gain
    from tools.train.export import ExportCheckError
    run = {"all": run_train, "force": run_train, "terrain": run_train, "grid": run_grid,
           "calibrate": run_calibrate, "export": run_export,
           "calibration-table": run_calibration_table, "walk": run_walk,
           "tile-flow": run_tile_flow, "gain": gain.run}[a.cmd]
    return run_command(lambda: run(a), [
        (DatasetError, 2, "error: bad dataset: %s"),
        ((CliError, gain.GainError), 2, "error: %s"),
        (ExportCheckError, 3, "error: export check failed, no model written: %s"),
    ])


if __name__ == "__main__":
    sys.exit(main())
