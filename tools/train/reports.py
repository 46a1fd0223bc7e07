"""Markdown tables (in the form of the published Tables I and II) and plots of a training run.

:func:`write` renders ``reports/training.md`` from the run's JSON-able summary (also saved as
``reports/metrics.json``); the plot functions write PNGs next to it.
"""
import json
import os

import numpy as np

from tools.train.metrics import AXES, PUBLISHED_TEST_MAE_N

PUBLISHED_TABLE_II = {      # size kB, CV mean, CV std (Vangen et al. 2023, Table II)
    "SVM": (17.527, 0.718, 0.106), "k-NN": (29.108, 0.629, 0.112),
    "Random forest": (74.490, 0.667, 0.088), "AdaBoost": (88.229, 0.665, 0.0123),
    "Decision tree": (7.463, 0.486, 0.200), "Gaussian naive Bayes": (1.936, 0.736, 0.127),
    "QDA": (10.350, 0.314, 0.094), "Template matching": (1.009, 0.681, 0.052),
    "Neural network": (3.128, 0.779, 0.039),
}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def force_histograms(y_true, y_pred, path):
    """Histogram of the signed error per axis and of the magnitude error."""
    plt = _plt()
    err = np.asarray(y_pred) - np.asarray(y_true)
    mag = np.linalg.norm(y_pred, axis=1) - np.linalg.norm(y_true, axis=1)
    fig, axes = plt.subplots(1, 4, figsize=(14, 3), constrained_layout=True)
    for ax, e, name in zip(axes, [*err.T, mag], ["Fx", "Fy", "Fz", "|F|"]):
        ax.hist(e, bins=60, color="tab:blue")
        ax.set_title("%s error: MAE %.2f N" % (name, np.abs(e).mean()))
        ax.set_xlabel("predicted - true (N)")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def force_timeseries(t_s, y_true, y_pred, path, seconds=10.0):
    """Predicted vs true force over the first ``seconds`` of the test frames."""
    plt = _plt()
    t_s = np.asarray(t_s)
    keep = t_s - t_s[0] <= seconds
    fig, axes = plt.subplots(3, 1, figsize=(12, 6), sharex=True, constrained_layout=True)
    for i, ax in enumerate(axes):
        ax.plot(t_s[keep], np.asarray(y_true)[keep, i], "k-", lw=1, label="true")
        ax.plot(t_s[keep], np.asarray(y_pred)[keep, i], "r.", ms=2, label="predicted")
        ax.set_ylabel("%s (N)" % AXES[i])
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("time (s)")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def confusion(y_true, y_pred, labels, path, title):
    """Confusion matrix (rows true, columns predicted, counts) as a PNG; returns the matrix."""
    plt = _plt()
    k = len(labels)
    m = np.zeros((k, k), dtype=int)
    for t, p in zip(y_true, y_pred):
        m[int(t), int(p)] += 1
    fig, ax = plt.subplots(figsize=(5.5, 5), constrained_layout=True)
    ax.imshow(m, cmap="Blues")
    for i in range(k):
        for j in range(k):
            ax.text(j, i, str(m[i, j]), ha="center", va="center")
    ax.set_xticks(range(k), labels, rotation=45)
    ax.set_yticks(range(k), labels)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return m


def size_accuracy(methods, path):
    """Deployed size (log) against held-out accuracy for each terrain method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for r in (m for m in methods if not m.get("error")):
        ax.scatter(r["size_bytes"] / 1000.0, r["test_acc"])
        ax.annotate(r["name"], (r["size_bytes"] / 1000.0, r["test_acc"]), fontsize=8,
                    xytext=(4, 2), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("size as deployed (kB; pickle or .tflite)")
    ax.set_ylabel("test accuracy")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _row(cells):
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(header, rows):
    return "\n".join([_row(header), _row(["---"] * len(header)), *(_row(r) for r in rows)])


def _n(e):
    return "%.2f / %.2f / %.2f" % (e["mae_fx"], e["mae_fy"], e["mae_fz"])


def table_i(rows):
    """Table I: structure, parameters, validation MAE (normalised), test MAE (N), estimated time."""
    out = []
    for i, r in enumerate(rows, 1):
        pub = r.get("published")
        out.append([i, r["structure"], "{:,}".format(r["params"]), "%.4f" % r["val_nmae"],
                    _n(r["test"]) if r.get("test") else "-", "%.0f" % r["est_us"],
                    "%.4f / %s" % (pub[0], pub[1]) if pub else "-"])
    return _table(["#", "structure (input, widths)", "parameters", "val MAE (norm.)",
                   "test MAE fx / fy / fz (N)", "est. inference (us)",
                   "published MAE / us"], out)


def table_ii(methods):
    """Table II: method, size, CV mean and std, test accuracy (+ published figures)."""
    out = []
    for r in methods:
        pub = PUBLISHED_TABLE_II.get(r["name"])
        if r.get("error"):
            out.append([r["name"], "-", "-", "-", "-", "%.3f / %.3f / %.3f" % pub if pub else "-",
                         "failed: " + r["error"], "%.1f s" % r["search_s"]])
            continue
        out.append([r["name"], "{:,} ({})".format(r["size_bytes"], r["size_kind"]),
                    "%.3f" % r["cv_mean"], "%.3f" % r["cv_std"], "%.3f" % r["test_acc"],
                    "%.3f / %.3f / %.3f" % pub if pub else "-",
                    ", ".join("%s=%s" % (k.replace("clf__", ""), v)
                              for k, v in r["params"].items()),
                    "%d in %.1f s" % (r["n_configs"], r["search_s"])])
    return _table(["method", "size bytes (as deployed)", "CV mean", "CV std", "test acc",
                   "published kB / CV mean / std", "chosen", "search (configs, time)"], out)


def _errors_table(named):
    rows = [[name, "%.2f" % e["mae_fx"], "%.2f" % e["mae_fy"], "%.2f" % e["mae_fz"],
             "%.2f +- %.2f" % (e["mae_mag"], e["std_mag"]),
             "%.2f / %.2f / %.2f" % (e["pct_fx"], e["pct_fy"], e["pct_fz"]), e["n"]]
            for name, e in named]
    return _table(["", "MAE fx (N)", "MAE fy (N)", "MAE fz (N)", "magnitude MAE +- std (N)",
                   "% of range fx / fy / fz", "frames"], rows)


def _recipe(r, config):
    if not r:
        return []
    return ["Recipe: Adam lr %g, batch %d, epoch cap %d, early-stopping patience %d, L2 %g, "
            "dropout %g; inputs %s." % (r["lr"], r["batch"], r["epochs"], r["patience"],
                                        config.get("l2", 0.0), config.get("dropout", 0.0),
        "standardised per pixel on the training frames, folded into the first Dense layer at "
        "export (the deployed model still takes pixel/255)" if r["standardise"] else "pixel/255"),
            ""]


def _fit_tables(f):
    """Train / validation / test errors (over- vs under-fitting) and the error of each test
    block."""
    if not f.get("train") or not f.get("val"):
        return []
    rows = [["FC network, every 4th training frame", _n(f["train"])],
            ["FC network, validation", _n(f["val"])],
            ["FC network, test", _n(f["test"])]]
    if f["ridge"].get("val"):
        rows += [["ridge, validation", _n(f["ridge"]["val"])],
                 ["ridge, test", _n(f["ridge"]["test"])]]
    out = ["### Train, validation and test error", "",
           _table(["", "MAE fx / fy / fz (N)"], rows), ""]
    blocks = f.get("test_blocks") or []
    ridge = {(b["start"], b["stop"]): b for b in f["ridge"].get("test_blocks") or []}
    if blocks:
        out += ["Per contiguous test block (frames; the blocks are different gait and rig-sweep "
                "segments, so their difficulty differs):", "",
                _table(["frames", "n", "FC network MAE fx / fy / fz (N)",
                        "ridge MAE fx / fy / fz (N)"],
                       [["%d-%d" % (b["start"], b["stop"]), b["n"], _n(b),
                         _n(ridge[(b["start"], b["stop"])])
                         if (b["start"], b["stop"]) in ridge else "-"]
                        for b in blocks]), ""]
    return out


def _split_text(split):
    if split.get("method") == "paper":
        return ("Split as published: 10 % of the frames at random for test, 10 % of the rest for "
                "validation (neighbouring frames on both sides: optimistic, used to calibrate the "
                "virtual paw against the paper).")
    return ("Split 80/10/10 by %d contiguous time blocks (gap %d frames)."
            % (split["blocks"], split["gap"]))


def unit_table(f):
    """Unit-to-unit table: magnitude MAE on units the training never saw, zero-shot and after
    fine-tuning on 100 / 400 labelled frames, as a ratio of the training units' test MAE."""
    base = f["test"]["mae_mag"]
    rows = []
    for r in f["units"]:
        cells = [r["unit"], "%.2f (x%.2f)" % (r["all_frames"]["mae_mag"],
                                              r["all_frames"]["mae_mag"] / base)]
        for k in (100, 400):
            c = r.get("calib_%d" % k)
            if c is None:
                cells += ["-", "-"]
                continue
            cells += ["%.2f (x%.2f)" % (c["zero_shot"]["mae_mag"],
                                        c["zero_shot"]["mae_mag"] / base),
                      "%.2f (x%.2f)" % (c["fine_tuned"]["mae_mag"],
                                        c["fine_tuned"]["mae_mag"] / base)]
        rows.append(cells)
    worst = {}
    for key, pick in (("zero", lambda r: r["all_frames"]["mae_mag"]),
                      ("100", lambda r: r["calib_100"]["fine_tuned"]["mae_mag"]
                       if "calib_100" in r else None),
                      ("400", lambda r: r["calib_400"]["fine_tuned"]["mae_mag"]
                       if "calib_400" in r else None)):
        vals = [pick(r) for r in f["units"]]
        worst[key] = max(vals) / base if all(v is not None for v in vals) else None
    verdict = "; ".join("%s: worst x%s (target x%s)"
                        % (name, "%.2f" % worst[k] if worst[k] else "-", tgt)
                        for name, k, tgt in (("zero labelled frames", "zero", "1.5"),
                                             ("100 frames", "100", "1.15"),
                                             ("400 frames", "400", "1.05")))
    return ["### Units the training never saw (force magnitude MAE, N, and ratio to the "
            "training units' test MAE %.2f N)"
            % base, "",
            _table(["unit", "zero-shot, all its frames", "zero-shot, test frames (100 split)",
                    "fine-tuned on 100 frames", "zero-shot, test frames (400 split)",
                    "fine-tuned on 400 frames"], rows), "",
            verdict + ".", ""]


def force_section(f):
    lines = ["## Force, pixel model (`models/pixels/`)", "",
             "Model: %s (%s parameters, %s MACs), trained %d epochs (early stopping), labels "
             "min-max normalised per axis. %s"
             % (f["structure"], "{:,}".format(f["params"]), "{:,}".format(f["macs"]), f["epochs"],
                _split_text(f["split"])), "",
             *_recipe(f.get("recipe"), f.get("config") or {}),
             "### Test error beside the published one", "",
             _errors_table([("virtual paw, FC network (float32 TFLite in TFLM)", f["test"]),
                            ("virtual paw, ridge baseline (alpha %g)" % f["ridge"]["alpha"],
                             f["ridge"]["test"])]),
             "",
             _table(["axis", "virtual paw test MAE (N)", "published test MAE (N)"],
                    [[a, "%.2f" % f["test"]["mae_" + a], "%.2f" % PUBLISHED_TEST_MAE_N[a]]
                     for a in AXES]),
             "",
             "The published figures are on the real paw's rig data (17,975 frames); ours are on "
             "the virtual paw, so they show that the pipeline works and how hard the simulated "
             "problem is, not the accuracy of a real sole.", "",
             *_fit_tables(f),
             "### Table I (structures of the published grid)", "",
             table_i(f["table_i"]), "",
             "Every row is trained on this dataset as the shipped one (#8) is, with an epoch cap "
             "of %s and early stopping; `make grid` searches the whole grid (all widths, dropout, "
             "L2). Row 1's published parameter count (40,138) does not "
             % f.get("table_i_epochs", "-") +
             "match its structure (40,183 counted as Keras does, BN included), presumably a "
             "typo.", "",
             "Estimated inference time is the emulator's cost model (`CostModel.tflm(macs)`: "
             "%.0f us fixed + %.3f us per MAC, BN folded), an estimate, not a measurement; the "
             "published column is measured on the board (1,000 runs)."
             % (f["cost_model"]["invoke_us"], f["cost_model"]["mac_us"]), ""]
    if f.get("cross_unit"):
        c = f["cross_unit"]
        lines += ["### Another unit (manufacturing variation)", "",
                  _errors_table([("unit %s (trained on), test split" % c["train_unit"],
                                  f["test"]),
                                 ("unit %s, same model, no calibration" % c["unit"],
                                  c["other"])]), "",
                  "Magnitude MAE grows by a factor %.1f on unit %s."
                  % (c["other"]["mae_mag"] / f["test"]["mae_mag"], c["unit"]), ""]
    if f.get("calibration"):
        c = f["calibration"]
        lines += ["### Per-unit calibration (unit %s, %d frames)" % (c["unit"], c["n_calib"]), "",
                  _errors_table([("shipped model, zero-shot", c["zero_shot"]),
                                 ("shipped model fine-tuned on the %d frames" % c["n_calib"],
                                  c["fine_tuned"]),
                                 ("trained from scratch on the same %d frames" % c["n_calib"],
                                  c["scratch"])]), "",
                  "Test frames: the %d frames recorded after the calibration frames."
                  % c["n_test"], ""]
    if f.get("units"):
        lines += unit_table(f)
    e = f["export"]
    lines += ["### Export", "",
              "- float32 `.tflite`: %s bytes, ops %s; TFLM vs Keras max abs difference %.2g "
              "(tolerance 1e-4) "
              "on %d test frames; firmware input path (emulator `%s` shim on emulated images) vs "
              "training features: max abs difference %s." % (
                  "{:,}".format(e["bytes"]), ", ".join(e["ops"]), e["tflm_vs_keras"],
                  e["n_checked"], e.get("firmware_module", "tf"),
                  "%.2g" % e["firmware_path"] if e.get("firmware_path") is not None
                  else "not checked"),
              ]
    if e.get("int8"):
        q = e["int8"]
        lines += ["- int8 (not shipped; representative set of %d training frames): %s bytes, "
                  "test MAE %s N (change %+.2f / %+.2f / %+.2f N)." % (
                      q["representative"], "{:,}".format(q["bytes"]), _n(q["test"]),
                      q["test"]["mae_fx"] - f["test"]["mae_fx"],
                      q["test"]["mae_fy"] - f["test"]["mae_fy"],
                      q["test"]["mae_fz"] - f["test"]["mae_fz"])]
    lines += ["", "![force errors](force_errors.png)", "",
              "![force time series](force_timeseries.png)", ""]
    return lines


def terrain_section(t):
    net = next(r for r in t["methods"] if r["name"] == "Neural network")
    return ["## Terrain", "",
            "%d clips (%s%s), 13 mean MFCCs from the firmware's own code. Stratified 80/20 "
            "split; hyper-parameters by stratified 5-fold CV grid search on the 80%%; CV mean/std "
            "of the chosen configuration; test accuracy on the held-out 20%% (%d clips)."
            % (t["n_clips"], ", ".join(t["labels"]),
               "" if t.get("acoustics", "default") == "default" else
               "; acoustics %s: each terrain's clips once per preset" % t["acoustics"],
               t["n_test"]), "",
            "### Table II", "", table_ii(t["methods"]), "",
            "Size: pickled scikit-learn pipeline (StandardScaler included) for the classical "
            "methods, float32 `.tflite` bytes for the network (the shipped "
            "`models/terrain.tflite`). "
            "The published sizes are of the authors' files (kB) and are given for the form only.",
            "",
            "Shipped network: test accuracy %.3f; TFLM vs Keras max abs difference %.2g on the "
            "test clips' probabilities." % (net["test_acc"], t["export"]["tflm_vs_keras"]), "",
            "![terrain confusion](terrain_confusion.png)", "",
            "![size vs accuracy](terrain_size_accuracy.png)", ""]


def tile_flow_section(reports_dir):
    """The shipped force model's section: ``tile_flow.md`` of ``python -m tools.train tile-flow``
    (``make train`` writes it beside this report), its title made a section; none without it."""
    path = os.path.join(reports_dir, "tile_flow.md")
    if not os.path.exists(path):
        return []
    with open(path) as f:
        body = f.read().split("\n")
    title = body[0].lstrip("# ").strip()
    return (["## Force, shipped model: tile flow", "",
             "`models/force.*` is the tile-flow network (`input.kind` \"tile_flow\"), trained "
             "across virtual units (the run's command says which); the next section's pixel "
             "network is `models/pixels/` "
             "(the lowest error on the paw it was trained on, nonsense on another). From "
             "`%s`:" % title.replace("Tile-flow force model (", "").rstrip(")"), ""]
            + [line.replace("# ", "### ", 1) if line.startswith("# ") else line
               for line in body[1:]] + [""])


TASK_SECTIONS = {"force": "Force, pixel model (`models/pixels/`)",
                 "terrain": "Terrain (`models/terrain.*`)"}


def _run_line(section, run):
    """One bullet: the section, its dataset and the run that wrote it (command, time, host)."""
    d = run["dataset"]
    data = "`%s` (unit %s, %s frames, %s clips%s)" % (
        d["root"], d["unit"], "{:,}".format(d["frames"]), d["clips"],
        "" if d.get("acoustics", "default") == "default" else ", acoustics " + d["acoustics"])
    if "command" not in run:
        return "- %s: %s, by an earlier run (its command and times not recorded)" % (section, data)
    return "- %s: %s, by `%s` in %.0f s on %s; stage times (s): %s" % (
        section, data, run["command"], run["seconds"]["total"], run["host"],
        ", ".join("%s %.0f" % kv for kv in run["seconds"].items()))


def write(summary, reports_dir):
    """Write ``training.md`` and ``metrics.json`` under ``reports_dir``; returns the md path."""
    os.makedirs(reports_dir, exist_ok=True)
    with open(os.path.join(reports_dir, "metrics.json"), "w") as f:
        json.dump(summary, f, indent=2, sort_keys=True)
        f.write("\n")
    d = summary["dataset"]
    runs = summary.get("runs")
    if runs:
        lines = ["# Training report", "",
                 "Trained on the **virtual paw**, not on a real sole. Each section below comes "
                 "from the run named here (`make train` runs them one after the other):", ""]
        lines += [_run_line(TASK_SECTIONS[t], runs[t]) for t in ("force", "terrain")
                  if t in runs and t in summary]
        lines.append("")
    else:
        lines = ["# Training report", "",
                 "Trained on the **virtual paw** (`%s`, unit %s, %s frames, %s clips), not on a "
                 "real sole. Generated by `%s` in %.0f s on %s." % (
                     d["root"], d["unit"], "{:,}".format(d["frames"]), d["clips"],
                     summary.get("command", "make train"), summary["seconds"]["total"],
                     summary["host"]), "",
                 "Stage times (s): "
                 + ", ".join("%s %.0f" % kv for kv in summary["seconds"].items()), ""]
    if summary.get("reproducibility"):
        r = summary["reproducibility"]
        lines += ["Reproducibility: compared with the previous run's `metrics.json`: %s "
                  "(tolerance: force MAE +-%.2f N per axis, terrain test accuracy +-%.2f)."
                  % (r["verdict"], r["tol_n"], r["tol_acc"]), ""]
    lines += tile_flow_section(reports_dir)
    if "force" in summary:
        lines += force_section(summary["force"])
    if "terrain" in summary:
        lines += terrain_section(summary["terrain"])
    path = os.path.join(reports_dir, "training.md")
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path
