"""Which force input transfers to a paw the training never saw? (issue 14, point 2)

``python -m tools.train.transfer_features --units 0-15 --frames 600 --eval-units 20,21``

Renders virtual units in memory with exactly the calls of ``python -m tools.virtual_paw
dataset --clips-per-class 0 --unit U --seed U`` (:func:`render_unit`; the same frames, poses and
reference as that command writes, ``tests/test_train_transfer_features.py``), computes each
candidate input per frame, trains ridge regression and a small MLP on the training units and
prints force-magnitude MAE (N) on the training units' held-out time blocks ("own"), on each
evaluation unit zero-shot, after a per-axis gain and offset ("gain") and after a 3x3 matrix
and offset ("affine") fitted on its first 100 labelled frames (tested on the frames after a
gap of 20, as ``tools/train/calibrate.py``).

Inputs (``--inputs``):

- ``raw``: the firmware's input today, 45x30 nearest resize, pixel / 255;
- ``diff``: the reference-frame model's input, ``clamp(pixel - ref + 128) / 255`` at 45x30;
- ``lk``: one Lucas-Kanade step per tile against the unloaded reference (``tile_flow.single``);
- ``lk60``: the same at 60x40 (the 120x80 frame halved again; 6x7-pixel tiles, margin 2);
- ``lkt``: tracked Lucas-Kanade (``tile_flow.tracked``, warm start from the previous frame,
  two passes, reset at a recording gap);
- ``dots``: the true mean dot displacement per tile (the renderer's own dot positions): what
  perfect dot tracking in image coordinates would give, an upper bound for displacement inputs.

The reference is the mean of the generator's 8 unloaded frames; ``--loaded-ref N`` adds rows
where each evaluation unit's reference is taken under N newtons of normal load instead.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

from tools.train import tile_flow, transfer_finetune
from tools.train.metrics import force_errors
from tools.train.split import block_split

CACHE = os.path.join("data", "transfer_features")
INPUTS = ("raw", "diff", "lk", "lk60", "lkt", "dots")
REGRESSORS = ("ridge", "mlp")
CALIB, GAP = 100, 20
GAP_US = 100000                 # a jump in t_us larger than this is a recording gap


def log(msg):
    print("[transfer] " + msg, file=sys.stderr, flush=True)


def render_unit(unit, frames, seed, loaded_ref=0.0):
    """(frames uint8 (N, 160, 240), poses (N, 6), t_us (N,), reference uint8 (160, 240), camera)
    as ``tools.virtual_paw.generate`` makes them; the reference is the rounded mean of its 8
    unloaded frames, or of 8 frames under ``loaded_ref`` N of normal load."""
    from tools.virtual_paw.camera import Camera
    from tools.virtual_paw.gait import dataset_poses
    from tools.virtual_paw.generate import REFERENCE_FRAMES
    from tools.virtual_paw.seeding import Streams
    camera = Camera(unit)
    t_us, poses = dataset_poses(frames, seed)
    streams = Streams((int(seed), 1))
    imgs = np.empty((len(t_us), 160, 240), np.uint8)
    for i in range(len(t_us)):
        imgs[i] = camera.render(*poses[i], rng=streams.at(i))
    refs = [camera.render(0.0, 0.0, float(loaded_ref), rng=np.random.default_rng([int(seed), 3, i]))
            for i in range(REFERENCE_FRAMES)]
    ref = np.floor(np.mean(np.array(refs, np.float64), axis=0) + 0.5).astype(np.uint8)
    return imgs, poses, t_us, ref, camera


_NEAREST = {}


def nearest_map(width=45, height=30):
    """Row and column indices of the firmware's nearest resize (``board/lib/force.py`` under
    the emulator), read off by resizing images that hold their own coordinates."""
    key = (width, height)
    if key not in _NEAREST:
        from tools import features
        y, x = np.mgrid[0:160, 0:240]
        got = features.image_inputs(np.stack([y, x]).astype(np.uint8), width, height,
                                    progress=False)[..., 0]
        got = np.rint(got * 255.0).astype(np.intp)
        _NEAREST[key] = (got[0][:, :1], got[1][:1, :])
    return _NEAREST[key]


def true_tiles(camera, pose, prep):
    """Mean image displacement (dx, dy) at the working resolution of the dots whose rest
    position lies in each tile (the renderer's ground truth)."""
    ny, nx = prep["tiles"]
    th, tw = prep["size"]
    m = prep["margin"]
    rest = camera.dots()[0]
    xy = camera.dots(*pose)[0]
    d = (xy - rest) / 2.0
    q = rest / 2.0
    gi = np.floor((q[:, 1] - m) / th).astype(int)
    gj = np.floor((q[:, 0] - m) / tw).astype(int)
    ok = (gi >= 0) & (gi < ny) & (gj >= 0) & (gj < nx)
    idx = gi[ok] * nx + gj[ok]
    n = np.maximum(np.bincount(idx, minlength=ny * nx), 1)
    return (np.bincount(idx, d[ok, 0], ny * nx) / n).reshape(ny, nx), \
        (np.bincount(idx, d[ok, 1], ny * nx) / n).reshape(ny, nx)


def unit_inputs(unit, frames, seed, inputs, loaded_ref=0.0):
    """Dict input name -> (N, F) float32, plus ``y`` (N, 3) and ``t_us``; cached on disk."""
    key = "u%d_f%d_s%d_r%g_v2" % (unit, frames, seed, loaded_ref)
    path = os.path.join(CACHE, key + ".npz")
    have = dict(np.load(path)) if os.path.exists(path) else {}
    todo = [k for k in inputs if k not in have]
    if not todo and "y" in have:
        return have
    t0 = time.time()
    imgs, poses, t_us, ref, camera = render_unit(unit, frames, seed, loaded_ref)
    have["y"], have["t_us"] = poses[:, :3].astype(np.float64), t_us
    ry, rx = nearest_map()
    prep = tile_flow.prepare(tile_flow.halve(ref))
    prep60 = tile_flow.prepare(tile_flow.halve(tile_flow.halve(ref)), margin=2)
    small_ref = ref[ry, rx].astype(np.int16)
    out = {k: [] for k in todo}
    start = None
    for i in range(len(imgs)):
        img = imgs[i]
        if "raw" in out:
            out["raw"].append(img[ry, rx].ravel() / 255.0)
        if "diff" in out:
            out["diff"].append(np.clip(img[ry, rx] - small_ref + 128, 0, 255).ravel() / 255.0)
        if "lk" in out or "lkt" in out or "lk60" in out:
            half = tile_flow.halve(img)
            if "lk60" in out:
                out["lk60"].append(tile_flow.features(
                    *tile_flow.single(tile_flow.halve(half), prep60)))
            if "lk" in out:
                out["lk"].append(tile_flow.features(*tile_flow.single(half, prep)))
            if "lkt" in out:
                if i and t_us[i] - t_us[i - 1] > GAP_US:
                    start = None
                start = tile_flow.tracked(half, prep, start=start, iterations=2)
                out["lkt"].append(tile_flow.features(*start))
        if "dots" in out:
            out["dots"].append(tile_flow.features(*true_tiles(camera, poses[i], prep)))
    for k, v in out.items():
        have[k] = np.asarray(v, np.float32)
    os.makedirs(CACHE, exist_ok=True)
    np.savez(path, **have)
    log("unit %d: %d frames, %s in %.0f s" % (unit, len(imgs), ",".join(todo), time.time() - t0))
    return have


def thin(d, frames, trajectory):
    """Every ``trajectory // frames``-th frame of one unit's cached per-frame arrays ``d``: a
    small per-unit budget that keeps its whole trajectory's loads, not its first segment's."""
    if trajectory % frames:
        raise ValueError("transfer_features: %d frames do not divide a trajectory of %d"
                         % (frames, trajectory))
    return {k: v[::trajectory // frames][:frames] for k, v in d.items()}


def make_regressor(name, x, y, x_val, y_val, seed=0):
    """Fitted predictor ``f(x) -> (N, 3)``: standardised inputs and targets; ridge picks its
    alpha on the validation blocks, the MLP (64-64, ReLU, Adam) stops early on them."""
    from sklearn.linear_model import Ridge
    from sklearn.neural_network import MLPRegressor
    mx, sx = x.mean(0), x.std(0) + 1e-6
    my, sy = y.mean(0), y.std(0)
    xs, ys, xv = (x - mx) / sx, (y - my) / sy, (x_val - mx) / sx
    if name == "ridge":
        best = None
        for alpha in (0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0):
            m = Ridge(alpha=alpha).fit(xs, ys)
            err = np.abs(m.predict(xv) * sy + my - y_val).mean()
            if best is None or err < best[0]:
                best = (err, m)
        model = best[1]
    elif name == "mlp":
        model = MLPRegressor(hidden_layer_sizes=(64, 64), alpha=1e-3, learning_rate_init=1e-3,
                             batch_size=128, max_iter=1, warm_start=True, random_state=seed)
        best, stale = None, 0
        import warnings
        from sklearn.exceptions import ConvergenceWarning
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            for _ in range(150):
                model.fit(xs, ys)
                err = np.abs(model.predict(xv) * sy + my - y_val).mean()
                if best is None or err < best[0] - 1e-4:
                    best, stale = (err, [c.copy() for c in model.coefs_],
                                   [b.copy() for b in model.intercepts_]), 0
                else:
                    stale += 1
                    if stale >= 10:
                        break
        model.coefs_, model.intercepts_ = best[1], best[2]
    else:
        raise ValueError("transfer_features: unknown regressor %r" % name)
    f = lambda q: model.predict((q - mx) / sx) * sy + my      # noqa: E731
    f.model, f.scale = model, (mx, sx, my, sy)                  # for transfer_finetune.tune
    return f


def affine_fit(pred, y):
    """3x3 matrix and offset (least squares, (4, 3)) mapping ``pred`` onto ``y``: also undoes
    a turn of the camera about its axis, which mixes the two shear axes."""
    a = np.concatenate([pred, np.ones((len(pred), 1))], 1)
    return np.linalg.lstsq(a, y, rcond=None)[0]


def evaluate(f, x, y):
    """Force-magnitude MAE of predictor ``f`` on one unit's frames after the first CALIB + GAP:
    (zero-shot, per-axis gain, affine), the last two fitted on the first CALIB frames."""
    pred = f(x)
    test = np.arange(CALIB + GAP, len(y))
    g = transfer_finetune.gain_fit(pred[:CALIB], y[:CALIB])
    m = affine_fit(pred[:CALIB], y[:CALIB])
    aff = np.concatenate([pred[test], np.ones((len(test), 1))], 1) @ m
    return (force_errors(y[test], pred[test])["mae_mag"],
            force_errors(y[test], pred[test] * g[0] + g[1])["mae_mag"],
            force_errors(y[test], aff)["mae_mag"])


def stiffness_floor(units, eval_units, evals):
    """Zero-shot MAE (N) of an ideal model that knows F / k exactly but not the new unit's
    stiffness k: it predicts F k_mean / k with k_mean the training units' mean (the image of
    a load depends on F / k only, tools/virtual_paw/elastic.py)."""
    from tools.virtual_paw.unit import Unit
    k_mean = float(np.mean([Unit(u).stiffness for u in units]))
    out = {}
    for u in eval_units:
        y = evals[u]["y"][CALIB + GAP:]
        out[u] = force_errors(y, y * (k_mean / Unit(u).stiffness))["mae_mag"]
    return out


def lk_accuracy(unit=20, frames=600, bands=(0.0, 0.5, 1.0, 2.0, 8.0)):
    """Rows (band lo, hi in px at 120x80, tiles, then mean error (px) and gain (slope of the
    estimate on the truth) of one step, tracked, and phase correlation as OpenMV's
    ``find_displacement`` computes it) of each tile displacement against the renderer's true
    dot motion, by the size of the true motion: where each aliases."""
    imgs, poses, t_us, ref, camera = render_unit(unit, frames, unit)
    prep = tile_flow.prepare(tile_flow.halve(ref))
    est, true = ([], [], []), []
    start = None
    for i in range(len(imgs)):
        half = tile_flow.halve(imgs[i])
        if i and t_us[i] - t_us[i - 1] > GAP_US:
            start = None
        start = tile_flow.tracked(half, prep, start=start, iterations=2)
        for out, d in zip(est, (tile_flow.single(half, prep), start,
                                tile_flow.phase_correlation(half, prep))):
            out.append(d)
        true.append(true_tiles(camera, poses[i], prep))
    est = [np.array(a).transpose(1, 0, 2, 3).reshape(2, -1) for a in est]
    true = np.array(true).transpose(1, 0, 2, 3).reshape(2, -1)
    mag = np.hypot(*true)
    rows = []
    for lo, hi in zip(bands[:-1], bands[1:]):
        sel = (mag >= lo) & (mag < hi)
        t = true[:, sel]
        row = [lo, hi, int(sel.sum())]
        for e in est:
            row += [float(np.hypot(*(e[:, sel] - t)).mean()),
                    float((e[:, sel] * t).sum() / (t * t).sum())]
        rows.append(tuple(row))
    return rows, np.percentile(mag, [50, 99, 100])


def parse_units(text):
    """'0-7' or '0,1,5' or '0-3,9' -> list of ints."""
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                lo, hi = part.split("-")
                out.extend(range(int(lo), int(hi) + 1))
            elif part:
                out.append(int(part))
        except ValueError:
            raise SystemExit("transfer_features: bad unit list %r (want e.g. 0-7 or 0,3,5)"
                             % text) from None
    if not out:
        raise SystemExit("transfer_features: empty unit list %r" % text)
    return out


def run(units, frames, eval_units, eval_frames, inputs, regressors, loaded_refs=(), seed=0,
        finetune=(), recipes=(), eval_seed=0, trajectory=None):
    """The experiment; returns a list of result rows (dicts); with ``finetune`` (frame counts)
    each MLP row gets ``finetune``: [unit, N, {zero, gain, recipe: MAE}] (transfer_finetune);
    with ``trajectory``, each training unit's frames are thinned from that many (:func:`thin`)."""
    train = [thin(unit_inputs(u, trajectory, u, inputs), frames, trajectory) if trajectory
             else unit_inputs(u, frames, u, inputs) for u in units]
    evals = {u: unit_inputs(u, eval_frames, u + eval_seed, inputs) for u in eval_units}
    loaded = {(u, r): unit_inputs(u, eval_frames, u, inputs, loaded_ref=r)
              for u in eval_units for r in loaded_refs}
    splits = [block_split(len(d["y"]), seed=u) for u, d in zip(units, train)]
    rows = []
    for name in inputs:
        def cat(part):
            return (np.concatenate([d[name][s[part]] for d, s in zip(train, splits)]),
                    np.concatenate([d["y"][s[part]] for d, s in zip(train, splits)]))
        (x, y), (xv, yv), (xt, yt) = cat(0), cat(1), cat(2)
        for reg in regressors:
            t0 = time.time()
            f = make_regressor(reg, x, y, xv, yv, seed)
            row = {"input": name, "regressor": reg, "features": int(x.shape[1]),
                   "own": force_errors(yt, f(xt))["mae_mag"]}
            for u, d in evals.items():
                row["zero_%d" % u], row["gain_%d" % u], row["affine_%d" % u] = \
                    evaluate(f, d[name], d["y"])
            for (u, r), d in loaded.items():
                if name in ("raw", "dots"):         # neither uses the reference
                    continue
                row["zero_%d_ref%g" % (u, r)], row["gain_%d_ref%g" % (u, r)], \
                    row["affine_%d_ref%g" % (u, r)] = evaluate(f, d[name], d["y"])
            row["seed"], row["finetune"] = seed, []
            for u, n in ((u, n) for u in evals for n in finetune if reg == "mlp"):
                t1 = time.time()
                res = transfer_finetune.finetune_unit(f, evals[u][name], evals[u]["y"], n,
                                                      recipes, (x, y), seed)
                res.pop("test"), res.pop("predict")
                row["finetune"].append((u, n, res))
                log("%s/%s unit %d, %d frames: %s (%.0f s)" % (name, reg, u, n, ", ".join(
                    "%s %.1f" % kv for kv in res.items()), time.time() - t1))
            rows.append(row)
            log("%s/%s: own %.2f N, %s (%.0f s)" % (
                name, reg, row["own"], ", ".join("%s %.1f" % (k, v) for k, v in row.items()
                                                  if k.startswith(("zero", "gain"))),
                time.time() - t0))
    return rows


def table(rows, eval_units, ref=None):
    """Markdown table of ``rows``: MAE in N and, in brackets, the ratio to the own MAE; with
    ``ref`` the columns of the evaluation units whose reference was taken under ``ref`` N."""
    head = ["input", "model", "own"]
    keys = []
    tag = "" if ref is None else "_ref%g" % ref
    for u in eval_units:
        keys += ["zero_%d%s" % (u, tag), "gain_%d%s" % (u, tag), "affine_%d%s" % (u, tag)]
        head += ["unit %d zero-shot" % u, "unit %d gain" % u, "unit %d affine" % u]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        if ref is not None and keys[0] not in row:
            continue
        cells = [row["input"], row["regressor"], "%.2f" % row["own"]]
        for k in keys:
            v = row.get(k)
            cells.append("-" if v is None else "%.1f (x%.1f)" % (v, v / row["own"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m tools.train.transfer_features",
                                description=__doc__.split("\n")[0])
    p.add_argument("--units", default="0-15", help="training units, e.g. 0-15 or 0,1,2")
    p.add_argument("--frames", type=int, default=600, help="frames per training unit")
    p.add_argument("--eval-units", default="20,21", help="units the training never sees")
    p.add_argument("--trajectory-frames", type=int, default=0, help="render each training "
                   "unit's trajectory of this many frames and keep --frames of them evenly "
                   "(a multiple of --frames; 0: the first --frames)")
    p.add_argument("--eval-frames", type=int, default=2000)
    p.add_argument("--eval-seed-offset", type=int, default=0, help="render evaluation unit U "
                   "with seed U + this: a fresh trajectory, so a training unit can be one")
    p.add_argument("--inputs", default=",".join(INPUTS), help="subset of " + ",".join(INPUTS))
    p.add_argument("--regressors", default=",".join(REGRESSORS))
    p.add_argument("--loaded-ref", default="5", help="extra reference loads (N) to test, "
                   "comma separated, '' for none")
    p.add_argument("--seed", type=int, default=0, help="the MLP's initialisation and shuffling")
    p.add_argument("--finetune", default="", help="fine-tune the MLP on each evaluation "
                   "unit's first N frames, e.g. 100,400 (tools/train/transfer_finetune.py)")
    p.add_argument("--recipes", default=",".join(transfer_finetune.RECIPES))
    p.add_argument("--json", help="also write the rows to this file")
    p.add_argument("--cost", action="store_true", help="only print the emulated device time "
                   "and heap of the tile displacement on each profile")
    p.add_argument("--accuracy", action="store_true", help="only print the tile displacement "
                   "against the true dot motion of the first evaluation unit, by motion size")
    a = p.parse_args(argv)
    if a.accuracy:
        rows, pct = lk_accuracy(parse_units(a.eval_units)[0], min(a.eval_frames, 600))
        print("true tile motion at 120x80: median %.2f, 99th percentile %.2f, max %.2f px"
              % tuple(pct))
        print("| true motion (px, 120x80) | tiles | one step: error (px), gain | tracked | "
              "phase correlation |\n|---|---|---|---|---|")
        for lo, hi, n, *e in rows:
            print("| %.1f-%.1f | %d | %.3f, %.2f | %.3f, %.2f | %.3f, %.2f |" % (lo, hi, n, *e))
        return
    if a.cost:
        print("| layout | profile | prepare (ms) | per frame (ms) | one tracked pass (ms) | "
              "heap kept (B) | per-frame peak above it (B) |\n|---|---|---|---|---|---|---|")
        for name, prof, t_prep, t_single, t_tracked, kept, peak in tile_flow.device_cost():
            print("| %s | %s | %.2f | %.2f | %.2f | %d | %d |" % (
                name, prof, t_prep / 1e3, t_single / 1e3, t_tracked / 1e3, kept, peak))
        return
    inputs = [s for s in a.inputs.split(",") if s]
    regressors = [s for s in a.regressors.split(",") if s]
    for s in inputs:
        if s not in INPUTS:
            p.error("--inputs: unknown input %r (known: %s)" % (s, ", ".join(INPUTS)))
    for s in regressors:
        if s not in REGRESSORS:
            p.error("--regressors: unknown regressor %r (known: %s)" % (s, ", ".join(REGRESSORS)))
    if a.frames < 200 or a.eval_frames < CALIB + GAP + 100:
        p.error("--frames must be >= 200 and --eval-frames >= %d" % (CALIB + GAP + 100))
    if a.trajectory_frames and (a.trajectory_frames < a.frames or a.trajectory_frames % a.frames):
        p.error("--trajectory-frames must be a multiple of --frames (got %d and %d)"
                % (a.trajectory_frames, a.frames))
    units, eval_units = parse_units(a.units), parse_units(a.eval_units)
    if set(units) & set(eval_units) and not a.eval_seed_offset:
        p.error("--eval-units must not overlap --units (unless --eval-seed-offset)")
    try:
        loaded = [float(s) for s in a.loaded_ref.split(",") if s.strip()]
    except ValueError:
        p.error("--loaded-ref: expected newtons, comma separated, got %r" % a.loaded_ref)
    try:
        finetune = [int(s) for s in a.finetune.split(",") if s.strip()]
    except ValueError:
        p.error("--finetune: expected frame counts, comma separated, got %r" % a.finetune)
    recipes = [s for s in a.recipes.split(",") if s]
    if set(recipes) - set(transfer_finetune.RECIPES) or any(n < 10 for n in finetune) or \
            any(n + 20 + 100 > a.eval_frames for n in finetune):
        p.error("--recipes: subset of %s; --finetune: 10 <= N <= --eval-frames - 120"
                % ",".join(transfer_finetune.RECIPES))
    rows = run(units, a.frames, eval_units, a.eval_frames, inputs, regressors, loaded, a.seed,
               finetune, recipes, a.eval_seed_offset, a.trajectory_frames or None)
    print("training units %s, %d frames each; evaluation units %s, %d frames; MAE of the force "
          "magnitude in N (ratio to own)" % (a.units, a.frames, a.eval_units, a.eval_frames))
    print(table(rows, eval_units))
    if finetune:
        print("\nfine-tuned on each evaluation unit's first N frames (tested after N + 20)")
        print(transfer_finetune.table(rows, recipes))
    for r in loaded:
        print("\nthe same models, each evaluation unit's reference taken under %g N" % r)
        print(table(rows, eval_units, r))
    evals = {u: unit_inputs(u, a.eval_frames, u + a.eval_seed_offset, inputs)
             for u in eval_units}
    floor = stiffness_floor(units, eval_units, evals)
    print("\nstiffness alone (an exact F/k model, the new unit's k unknown) costs zero-shot: "
          + ", ".join("unit %d %.1f N" % kv for kv in floor.items()))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
