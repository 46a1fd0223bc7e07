"""Table I of the calibration on a chosen input path (``make calibration``'s Table I step).

``python -m tools.train all --split paper --recipe paper`` trains Table I on the firmware's
inputs: each structure's input size resized nearest from the 240x160 frame. The published
Table I was made otherwise (:mod:`tools.train.published_inputs`): every structure was fed the
camera's nearest 45x30 frame, stored as a quality-95 JPEG, resized bicubic to its input size.
This command trains the eight structures under the published protocol (random split, the
published recipe; #8 as ``all`` trains it, the others capped at ``--epochs``) on the inputs
``--inputs`` names and writes the rows into a run's ``metrics.json`` (``force.table_i``, with
``force.table_i_inputs`` saying which path), where ``calibration-table`` reads them::

    python -m tools.train.table_i_inputs --data data/virtual-calibrated \\
        --metrics build/calibration/reports/metrics.json --inputs published --epochs 300

``--chosen`` also replaces the run's #8 figures (validation MAE, test MAE per axis: Keras
float32 predictions) with those of #8 on these inputs. ``--only 1,2,8`` trains some rows
(screening); ``--json`` writes the rows to a file of their own instead of the metrics.
"""
import argparse
import json
import os
import sys
import time

INPUTS = ("firmware", "published")


def rows_for(x30, y, parts, inputs, seed=0, epochs=300, only=None, quality=95,
             method="bicubic", chosen_epochs=None):
    """[(row index 1..8, figures)] of Table I trained on ``inputs`` ("published": x30 through
    :func:`published_inputs.published`; "firmware": the nearest resize of each size, which
    needs ``x30`` to be a callable size -> inputs)."""
    from tools.train import force, published_inputs
    from tools.train.fit import train_force
    cache, out = {}, []
    for i, (size, first, hidden, params, mae, us) in enumerate(force.PUBLISHED_TABLE_I, 1):
        if only and i not in only:
            continue
        if size not in cache:
            if inputs == "published":
                cache[size] = published_inputs.published(x30, size, quality, method)
            else:
                cache[size] = x30(size)
        config = dict(force.CHOSEN, input=size, first=first, hidden=hidden)
        t0 = time.perf_counter()
        cap = chosen_epochs if config == force.CHOSEN else epochs
        fig = train_force(cache[size], y, parts, config, seed, epochs=cap)[2]
        fig["seconds"] = time.perf_counter() - t0
        fig["published"] = [mae, us, params]
        out.append((i, fig))
        print("[table_i] %d %s: val %.4f test %s (%d epochs, %.0f s)"
              % (i, fig["structure"], fig["val_nmae"],
                 " / ".join("%.2f" % fig["test"]["mae_" + a] for a in ("fx", "fy", "fz")),
                 fig["epochs"], fig["seconds"]), file=sys.stderr, flush=True)
    return out


KEEP = ("structure", "params", "val_nmae", "test", "est_us", "epochs", "published")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m tools.train.table_i_inputs",
                                description=__doc__.split("\n")[0])
    p.add_argument("--data", required=True)
    p.add_argument("--metrics", help="metrics.json of a tools.train all run to fill in")
    p.add_argument("--json", help="write the rows here instead")
    p.add_argument("--inputs", choices=INPUTS, default="published")
    p.add_argument("--quality", type=int, default=95,
                   help="JPEG quality of the published path (0: no JPEG)")
    p.add_argument("--method", default="bicubic", help="tf.image.resize method")
    p.add_argument("--epochs", type=int, default=300, help="epoch cap of rows 1-7")
    p.add_argument("--only", help="comma-separated Table I rows (1-8) to train")
    p.add_argument("--chosen", action="store_true",
                   help="also replace the run's #8 figures with #8 on these inputs")
    p.add_argument("--rows", help="take the rows from an earlier --json run of this command "
                                  "instead of training them (fills --metrics)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args(argv)
    if not a.metrics and not a.json:
        p.error("give --metrics (fill in a run) or --json (rows alone)")
    only = None
    if a.only:
        try:
            only = {int(s) for s in a.only.split(",")}
        except ValueError:
            p.error("--only %r: expected row numbers 1-8 separated by commas" % a.only)
        if not only <= set(range(1, 9)):
            p.error("--only %r: Table I has rows 1-8" % a.only)
    if a.chosen and only and 8 not in only:
        p.error("--chosen needs row 8 trained (add 8 to --only)")
    if a.metrics and not os.path.exists(a.metrics):
        p.error("--metrics %s: no such file (run tools.train all first)" % a.metrics)
    if a.rows:
        if not a.metrics:
            p.error("--rows fills a run's metrics: give --metrics")
        try:
            with open(a.rows) as f:
                done = json.load(f)
            got = list(zip(done["table_i_inputs"]["rows"], done["table_i"]))
        except (OSError, ValueError, KeyError) as e:
            p.error("--rows %s: not the --json output of this command (%s)" % (a.rows, e))
        if done.get("chosen") is not None:
            got[-1] = (got[-1][0], dict(got[-1][1], **done["chosen"]))
        return _fill(a.metrics, got, done["table_i_inputs"], a.chosen)
    import tensorflow as tf
    try:
        tf.config.threading.set_intra_op_parallelism_threads(a.threads)
        tf.config.threading.set_inter_op_parallelism_threads(1)
    except RuntimeError:
        pass
    from tools.train import fit, inputs
    fit.SPLIT["method"] = "paper"
    fit.RECIPE["name"] = "paper"
    ds = inputs.load(a.data)
    x30, y, _ = inputs.force_data(ds, a.data, (30, 45), reference=False)
    parts = fit.split(len(y), a.seed)
    source = x30 if a.inputs == "published" else (
        lambda size: inputs.force_data(ds, a.data, size, reference=False)[0])
    got = rows_for(source, y, parts, a.inputs, a.seed, a.epochs, only,
                   a.quality or None, a.method)
    table = [{k: fig[k] for k in KEEP} for _, fig in got]
    info = {"inputs": a.inputs, "epochs": a.epochs, "rows": [i for i, _ in got]}
    if a.inputs == "published":
        info.update(quality=a.quality or None, method=a.method)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"table_i": table, "table_i_inputs": info,
                       "chosen": ({k: got[-1][1][k] for k in ("val_nmae", "test", "train")}
                                  if got and got[-1][0] == 8 else None)},
                      f, indent=2, default=str)
        if not a.metrics:
            return 0
    return _fill(a.metrics, got, info, a.chosen)


def _fill(path, got, info, chosen):
    """Write Table I rows ``got`` [(row, figures)] into the metrics at ``path``; with
    ``chosen``, #8's figures replace the run's (the run's own kept as ``firmware_path``)."""
    with open(path) as f:
        m = json.load(f)
    force = m.setdefault("force", {})
    force["table_i"] = [{k: fig[k] for k in KEEP} for _, fig in got]
    info = dict(info)
    force["table_i_epochs"] = info.get("epochs")
    if chosen:
        if not got or got[-1][0] != 8:
            raise SystemExit("--chosen: row 8 was not trained")
        fig = got[-1][1]
        force["firmware_path"] = {k: force.get(k) for k in ("val_nmae", "test", "train")}
        force.update(val_nmae=fig["val_nmae"], test=fig["test"], train=fig["train"])
        info["chosen"] = True
    force["table_i_inputs"] = info
    with open(path, "w") as f:
        json.dump(m, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
