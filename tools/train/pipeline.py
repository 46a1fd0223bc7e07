"""The stages of ``make train`` / ``make grid``: dataset -> features -> models -> checks -> reports.

Each stage returns JSON-able figures for :mod:`tools.train.reports`; the CLI in
:mod:`tools.train.__main__` strings them together. The stages live in one module per concern:
:mod:`tools.train.inputs` (datasets and cached features), :mod:`tools.train.fit` (the split and
the force training), :mod:`tools.train.ship` (export, sidecars, re-export, calibration),
:mod:`tools.train.grid` (``make grid``); here, what compares a run with the published table,
with other units and with an earlier run.
"""
from tools.train import calibrate, export, force
from tools.train.fit import (  # noqa: F401  (the stages, also as pipeline.X)
    SPLIT, block_errors, ridge, split, train_force)
from tools.train.grid import GRID_PATIENCE, host, run_grid, strip, timer  # noqa: F401
from tools.train.inputs import (  # noqa: F401
    CACHE, REFERENCE, ensure_dataset, extra_units, force_data, load, log,
    terrain_data, unit_root)
from tools.train.metrics import AXES, force_errors
from tools.train.ship import (  # noqa: F401
    calibrate_unit, export_force, export_terrain, force_sidecar, provenance, reexport,
    scaler_from_sidecar, terrain_sidecar)

TOL_N = 0.15            # stated reproducibility tolerance: force test MAE per axis (N)
TOL_ACC = 0.03          # and terrain test accuracy


def compare_previous(old, summary):
    """Reproducibility verdict against an earlier run's summary (None without one)."""
    worst_n = worst_acc = None
    if "force" in old and "force" in summary:
        worst_n = max(abs(old["force"]["test"]["mae_" + a] - summary["force"]["test"]["mae_" + a])
                      for a in AXES)
    if "terrain" in old and "terrain" in summary:
        o = {r["name"]: r["test_acc"] for r in old["terrain"]["methods"]}
        worst_acc = max(abs(o[r["name"]] - r["test_acc"]) for r in summary["terrain"]["methods"]
                        if r["name"] in o)
    if worst_n is None and worst_acc is None:
        return None
    ok = (worst_n or 0.0) <= TOL_N and (worst_acc or 0.0) <= TOL_ACC
    return {"verdict": "%s (largest change: force %s N, terrain accuracy %s)" % (
                "within tolerance" if ok else "OUTSIDE tolerance",
                "-" if worst_n is None else "%.3f" % worst_n,
                "-" if worst_acc is None else "%.3f" % worst_acc),
            "ok": ok, "tol_n": TOL_N, "tol_acc": TOL_ACC}


def table_i(x, y, parts, chosen, seed, epochs, root, ds):
    """Rows of Table I: the published structures trained on this dataset (the chosen one is the
    shipped model; the others with an epoch cap of ``epochs``; 0 skips them)."""
    rows = []
    inputs = {tuple(force.CHOSEN["input"]): x}
    for size, first, hidden, params, mae, us in force.PUBLISHED_TABLE_I:
        config = dict(force.CHOSEN, input=size, first=first, hidden=hidden)
        if config == force.CHOSEN:
            fig = dict(chosen)
        elif epochs:
            if size not in inputs:
                inputs[size] = force_data(ds, root, size)[0]
            fig = train_force(inputs[size], y, parts, config, seed, epochs=epochs)[2]
        else:
            continue
        fig["published"] = [mae, us, params]
        rows.append({k: fig[k] for k in ("structure", "params", "val_nmae", "test", "est_us",
                                         "epochs", "published")})
    return rows


def other_unit(root, unit, frames, n_calib, tflite_bytes, scaler, seed, units=None,
               calib_sizes=(100, 400)):
    """Cross-unit loss and per-unit calibration on small datasets of other unit seeds
    (default: the next one; ``units``: several the training never saw). Returns
    (cross, calibration, per-unit table rows)."""
    unit = int(unit) if str(unit).lstrip("-").isdigit() else 0
    units = [unit + 1] if not units else list(units)
    span = scaler.hi - scaler.lo
    table, cross, calib = [], None, None
    for other in units:
        other_root = unit_root(root, other, "eval")
        ensure_dataset(other_root, frames=frames, unit=other, clips_per_class=0, seed=seed + other)
        ds = load(other_root)
        x, y, _ = force_data(ds, other_root)
        row = {"unit": other,
               "all_frames": force_errors(y, scaler.inverse(export.TFLM(tflite_bytes).predict(x)),
                                          span)}
        for k in calib_sizes:
            res = calibrate.compare(tflite_bytes, scaler, x, y, n_calib=k, seed=seed,
                                    scratch=(k == n_calib))
            row["calib_%d" % k] = {key: res[key] for key in ("n_calib", "n_test", "zero_shot",
                                                             "fine_tuned", "scratch")
                                   if key in res}
        table.append(row)
        if cross is None:
            cross = {"unit": other, "train_unit": unit, "root": other_root,
                     "other": row["all_frames"]}
            c = row.get("calib_%d" % n_calib)
            if c is not None:
                calib = dict(c, unit=other)
    return cross, calib, table

