"""``make grid``: every force configuration and the wide terrain grids, with the cost of
each search (grid.md / grid.json)."""
import os
import platform
import time

from tools.train import export, force, reports, terrain
from tools.train.fit import split, train_force
from tools.train.inputs import force_data, terrain_data

GRID_PATIENCE = 8       # early-stopping patience in make grid (its epoch cap is --epochs)


def run_grid(ds, root, reports_dir, seed, epochs, quick, task):
    """``make grid``: every force configuration of :func:`force.grid` and the wide terrain
    grids; writes grid.md / grid.json with the cost of each search."""
    import json
    out = {"epochs_cap": epochs, "host": host()}
    lines = ["# Hyper-parameter searches (`make grid`)", ""]
    if task in ("both", "force"):
        configs = force.grid(quick=quick)
        inputs, rows, clock = {}, [], timer()
        y = parts = None
        for config in configs:
            size = tuple(config["input"])
            if size not in inputs:
                inputs[size], y, _ = force_data(ds, root, size)
                parts = split(len(y), seed)
            t = timer()
            fig = train_force(inputs[size], y, parts, config, seed, epochs=epochs,
                              patience=GRID_PATIENCE)[2]
            fig["seconds"] = t()
            rows.append(fig)
        rows.sort(key=lambda r: r["val_nmae"])
        out["force"] = {"rows": rows, "seconds": clock(), "configs": len(configs)}
        lines += ["## Force: %d configurations in %.0f s (%.1f s each, epoch cap %d, early "
                  "stopping patience %d)"
                  % (len(configs), out["force"]["seconds"], out["force"]["seconds"] / len(configs),
                     epochs, GRID_PATIENCE), "",
                  reports._table(["rank", "structure", "dropout", "L2", "parameters",
                                  "val MAE (norm.)", "test MAE fx / fy / fz (N)", "est. us",
                                  "epochs", "train s"],
                                 [[i + 1, r["structure"], r["config"]["dropout"], r["config"]["l2"],
                                   "{:,}".format(r["params"]), "%.4f" % r["val_nmae"],
                                   reports._n(r["test"]),
                                   "%.0f" % r["est_us"], r["epochs"], "%.1f" % r["seconds"]]
                                  for i, r in enumerate(rows)]), ""]
    if task in ("both", "terrain"):
        xa, ya, labels = terrain_data(ds, root)
        clock = timer()
        results = terrain.compare(xa, ya, seed=seed, full=True,
                                  tflite=lambda net: export.to_tflite(net.model_))
        out["terrain"] = {"methods": strip(results), "seconds": clock()}
        lines += ["## Terrain: wide grids, %.0f s in all" % out["terrain"]["seconds"], "",
                  reports.table_ii(out["terrain"]["methods"]), ""]
    os.makedirs(reports_dir, exist_ok=True)
    with open(os.path.join(reports_dir, "grid.json"), "w") as f:
        json.dump(out, f, indent=2)
    path = os.path.join(reports_dir, "grid.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path


def host():
    return "%s, %d CPUs, Python %s" % (platform.machine(), os.cpu_count() or 0,
                                       platform.python_version())



def timer():
    t0 = time.perf_counter()
    return lambda: time.perf_counter() - t0


def strip(results):
    """Terrain results without the fitted estimators and arrays (for JSON)."""
    keep = ("name", "cv_mean", "cv_std", "test_acc", "size_bytes", "size_kind", "search_s",
            "n_configs", "error", "cv_on", "search_cv_mean", "cv_means", "split_seeds")
    out = []
    for r in results:
        row = {k: r[k] for k in keep if k in r}
        row["params"] = {k: v if v is None or isinstance(v, (int, float, str)) else str(v)
                         for k, v in r["params"].items()}
        out.append(row)
    return out
