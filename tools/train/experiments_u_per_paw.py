"""Why some unseen paws miss zero-shot, for a tile-flow force model: an experiment, not part of
the training pipeline (``reports/transfer.md``, "Per-paw transfer"). Run with TensorFlow:

    .venv-train/bin/python -m tools.train.experiments_u_per_paw split [--models models]
    .venv-train/bin/python -m tools.train.experiments_u_per_paw variants [--models models]
    .venv-train/bin/python -m tools.train.experiments_u_per_paw gain [--models models] [--recipe-b]

- ``split``: each unseen (20-27) and control unit's |F| MAE with a per-axis gain, an offset,
  both, a 3x3 map, fitted on its test frames 120-1059 and measured on 1060-1999; the fitted
  gains and rotation about z.
- ``variants``: units with every parameter nominal but one (unit 22's value, or a sweep), on
  the trajectories of seeds 22 and 23, through the model; then the flow's gain against pitch
  at three resizes (the same motion, mean |displacement| over the nominal unit's).
- ``gain``: per-paw calibrations on N = 5, 10, 20, 100 labelled frames: a per-axis gain (the
  first N frames, or N spread over the first 100), one gain from fz of the N most loaded of the
  first 100 (a robot standing still); ``--recipe-b``: recipe (b) and recipe (b) + gain beside.

Features as the training command computes them (``tile_flow_data``, cached); the model read
back from its ``.tflite`` with its ``force_replay.npz`` as ``calibrate`` does.
"""
import argparse
import json
import os

import numpy as np

from tools.train import tile_flow_data as data

NOMINAL = dict(lattice_pitch=12.0, lattice_angle=0.0, jitter=0.5, missing_fraction=0.02,
               dot_radius=0.235 * 12.0, ink_contrast=0.70, led_brightness=200.0,
               led_asymmetry=0.0, camera_offset=np.zeros(2), camera_rotation=0.0,
               camera_scale=1.0, focus_blur=1.8, stiffness=1.0)
ONE = ("lattice_pitch", "lattice_angle", "camera_rotation", "dot_radius", "focus_blur",
       "stiffness", "camera_offset", "camera_scale", "jitter", "ink_contrast", "led_asymmetry",
       "led_brightness")


def load_model(models):
    from tools.train import calibrate, tile_flow_model as tfm, tile_flow_run as tfr
    with open(os.path.join(models, "force.tflite"), "rb") as f:
        tfl = f.read()
    with open(os.path.join(models, "force.json")) as f:
        s = json.load(f)["output"]["scaling"]
    rx, ry, st = tfr.load_replay(os.path.join(models, "force_replay.npz"))
    net = tfm.unfold(calibrate.keras_from_tflite(tfl), s["min"], s["max"], st["mx"], st["sx"],
                     st["my"], st["sy"])
    return net, (rx, ry)


def mag(y, p):
    return float(np.mean(np.abs(np.linalg.norm(y, axis=1) - np.linalg.norm(p, axis=1))))


def gain(p, y):
    return np.sum(p * y, 0) / np.maximum(np.sum(p * p, 0), 1e-12)


def affine(p, y):
    """Per-axis (gain, offset) rows fitted by least squares."""
    return [np.linalg.lstsq(np.c_[p[:, i], np.ones(len(p))], y[:, i], rcond=None)[0]
            for i in range(3)]


def eval_units():
    ev = dict(zip(data.EVAL_UNITS, data.units(data.EVAL_UNITS, 2000, 2000, 0)))
    ct = dict(zip(data.CONTROL_UNITS, data.units(data.CONTROL_UNITS, 2000, 2000,
                                                 data.CONTROL_SEED_OFFSET)))
    return ev, ct


def split(net):
    ev, ct = eval_units()
    print("| unit | raw | offset | gain | gain + offset | 3x3 + offset | gain x/y/z | rot deg |")
    print("|---|---|---|---|---|---|---|---|")
    for grp, rows in (("unseen", ev), ("control", ct)):
        for u, d in rows.items():
            p, y = net.predict(d["x"]), d["y"]
            a, b = slice(120, 1060), slice(1060, 2000)
            g, aff = gain(p[a], y[a]), affine(p[a], y[a])
            full = np.linalg.lstsq(np.c_[p[a], np.ones(940)], y[a], rcond=None)[0]
            pc, yc = p[a] - p[a].mean(0), y[a] - y[a].mean(0)
            rot = np.degrees(np.arctan2(np.sum(pc[:, 0] * yc[:, 1] - pc[:, 1] * yc[:, 0]),
                                        np.sum(pc[:, 0] * yc[:, 0] + pc[:, 1] * yc[:, 1])))
            cells = [mag(y[b], p[b]), mag(y[b], p[b] + np.mean(y[a] - p[a], 0)),
                     mag(y[b], p[b] * g),
                     mag(y[b], np.stack([p[b, i] * aff[i][0] + aff[i][1] for i in range(3)], 1)),
                     mag(y[b], np.c_[p[b], np.ones(940)] @ full)]
            print("| %s %d | %s | %s | %+.1f |" % (grp, u, " | ".join("%.2f" % c for c in cells),
                                                  " / ".join("%.2f" % v for v in g), rot))


def variant(moves):
    from tools.virtual_paw.unit import Unit
    u = Unit(22)
    for k, v in list(NOMINAL.items()) + list(moves.items()):
        setattr(u, k, v)
    return u


def render(unit, seed, index):
    from tools.virtual_paw.camera import Camera
    from tools.virtual_paw.gait import dataset_poses
    from tools.virtual_paw.seeding import Streams
    cam = Camera(unit, preset="paper")
    _, poses = dataset_poses(2000, seed)
    st = Streams((seed, 1))
    imgs = np.stack([cam.render(*poses[i], rng=st.at(int(i))) for i in index])
    refs = np.stack([cam.render(rng=np.random.default_rng([seed, 3, i]))
                     for i in range(data.REFERENCE_FRAMES)])
    return imgs, refs, poses[index, :3]


def shrink(frames, w, h):
    from host_emulator.openmv import image
    from tools.features import _gray
    force = data._board("force")
    return np.stack([np.asarray(image.pixels(force.shrink(_gray(f), w, h, True)), np.uint8)
                     .reshape(h, w) for f in frames])


def variants(net, frames):
    from tools.virtual_paw.unit import Unit
    u22 = Unit(22)
    todo = [("nominal", {})] + [(k, {k: getattr(u22, k)}) for k in ONE]
    todo += [("pitch %.2f" % p, {"lattice_pitch": p, "dot_radius": 0.235 * p})
             for p in (10.54, 11.0, 11.5, 12.5, 13.0, 13.5)]
    todo += [("stiffness %.2f" % k, {"stiffness": k}) for k in (0.8, 0.93, 1.07, 1.2)]
    todo += [("pitch 10.54 + stiffness 0.86", {"lattice_pitch": 10.54, "stiffness": 0.86,
                                               "dot_radius": 0.235 * 10.54})]
    index = data.kept(2000, frames)
    print("| variant | traj. 22: N, x nominal | traj. 23 | gain x/y/z (22) | flow (22) |")
    print("|---|---|---|---|---|")
    base = {}
    for name, moves in todo:
        cells = []
        for seed in (22, 23):
            imgs, refs, y = render(variant(moves), seed, index)
            x = data.features(data.shrink(imgs), data.shrink(refs))
            p, m, fl = net.predict(x), None, float(np.mean(np.abs(x)))
            m = mag(y, p)
            base.setdefault(seed, (m, fl))
            cells.append((m, gain(p, y), fl))
        print("| %s | %.2f, x%.2f | %.2f, x%.2f | %s | %.3f |" % (
            name, cells[0][0], cells[0][0] / base[22][0], cells[1][0], cells[1][0] / base[23][0],
            " / ".join("%.2f" % v for v in cells[0][1]), cells[0][2] / base[22][1]))
    flow_gain()


def flow_gain(n=300):
    """Mean |displacement| (px of 240x160) of pitch / stiffness variants over nominal's on the
    same frames, at 60x40, 90x60, 120x80 (host ``tile_flow``, margins 2, 3, 4)."""
    from tools.train import tile_flow
    index = np.arange(0, 2000, 7)[:n]
    cases = [("nominal", {})] + [("pitch %.2f" % p, {"lattice_pitch": p, "dot_radius": 0.235 * p})
                                 for p in (10.54, 11.0, 13.5)] + [("stiffness 0.86",
                                                                   {"stiffness": 0.86})]
    sizes = ((60, 40, 2), (90, 60, 3), (120, 80, 4))
    out = {}
    for name, moves in cases:
        imgs, refs, _ = render(variant(moves), 22, index)
        for w, h, m in sizes:
            prep = tile_flow.prepare(data.reference(shrink(refs, w, h)), tiles=data.TILES,
                                     margin=m)
            out[name, w] = np.stack([tile_flow.features(*tile_flow.single(s, prep))
                                     for s in shrink(imgs, w, h)]) * (240.0 / w)
    print("\n| resize | " + " | ".join(c[0] for c in cases[1:]) + " |")
    print("|---|" + "---|" * (len(cases) - 1))
    for w, h, m in sizes:
        nom = out["nominal", w]
        print("| %dx%d, margin %d | " % (w, h, m) + " | ".join(
            "%.3f (%.3f)" % (np.mean(np.abs(out[c[0], w])) / np.mean(np.abs(nom)),
                             np.sum(out[c[0], w] * nom) / np.sum(nom * nom)) for c in cases[1:])
            + " |")


def gains(net, replay, recipe_b):
    from tools.train import tile_flow_model as tfm
    from tools.train.calibrate import calibration_split
    ev, ct = eval_units()
    ctl = np.mean([mag(d["y"][120:], net.predict(d["x"][120:])) for d in ct.values()])
    rows = {}
    for u, d in ev.items():
        p, y, t = net.predict(d["x"]), d["y"], slice(120, None)
        r = {"zero-shot": mag(y[t], p[t])}
        for n in (5, 10, 20, 100):
            spread = np.linspace(0, 99, n).round().astype(int)
            loaded = np.argsort(-y[:100, 2])[:n]
            gz = gain(p[loaded, 2:], y[loaded, 2:])[0]
            r["gain, first N %d" % n] = mag(y[t], p[t] * gain(p[:n], y[:n]))
            r["gain, N spread %d" % n] = mag(y[t], p[t] * gain(p[spread], y[spread]))
            r["fz gain, N loaded %d" % n] = mag(y[t], p[t] * gz)
            if recipe_b and n >= 10:
                fit, val, _ = calibration_split(len(y), n, 20)
                tuned, _ = tfm.finetune(net, d["x"][fit], y[fit], d["x"][val], y[val], replay)
                q = tuned.predict(d["x"])
                r["recipe (b) %d" % n] = mag(y[t], q[t])
                r["recipe (b) + gain %d" % n] = mag(y[t], q[t] * gain(q[:n], y[:n]))
        rows[u] = r
    print("control zero-shot (from 120): %.2f N" % ctl)
    print("| calibration, N | " + " | ".join(str(u) for u in ev) + " | mean | x | worst x |")
    print("|---|" + "---|" * (len(ev) + 3))
    for k in rows[data.EVAL_UNITS[0]]:
        v = [rows[u][k] for u in ev]
        print("| %s | %s | %.2f | x%.2f | x%.2f |" % (k, " | ".join("%.2f" % c for c in v),
                                                      np.mean(v), np.mean(v) / ctl, max(v) / ctl))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=("split", "variants", "gain"))
    ap.add_argument("--models", default="models", help="folder with force.tflite, force.json "
                    "and force_replay.npz of a tile-flow model")
    ap.add_argument("--frames", type=int, default=1000, help="variants: frames per trajectory")
    ap.add_argument("--recipe-b", action="store_true", help="gain: recipe (b) beside")
    a = ap.parse_args(argv)
    net, replay = load_model(a.models)
    if a.what == "split":
        split(net)
    elif a.what == "variants":
        variants(net, a.frames)
    else:
        gains(net, replay, a.recipe_b)


if __name__ == "__main__":
    main()
