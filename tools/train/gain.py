"""``python -m tools.train gain``: one force gain for a new paw from frames of it standing.

    python -m tools.train gain --model models/force.tflite --unit 25 --out build/gain/u25
    python -m tools.train gain --model models/force.tflite --csv standing.csv --fz 93.5 --out DIR
    python -m tools.train gain --model models/force.tflite --bias 0-19,28-31   (remake b)

A sole's silicone stiffness k is a gain no frame shows (the image depends on F / k only:
``tools/virtual_paw/elastic.py``; reports/transfer.md, "Per-paw transfer"), so a new paw is
checked against a known load: a robot standing still puts a known vertical load on each foot
(statics: its mass, centre of mass and foot positions; exactly determinate on three feet). One
gain g through the origin is fitted on fz over all standing frames, g = sum(known * est) /
sum(est^2), and applied through the sidecar: ``output.scaling`` min and max times g, so the
firmware's ``force = min + (max - min) * output`` (``board/lib/force.py``, ``tile_flow.py``)
is g times the whole force, with no firmware change and no retraining. Writes
``OUT/force.tflite`` (a copy of ``--model``) and ``OUT/force.json`` (the sidecar, scaled, with
``provenance.gain``).

The model reads standing frames lower than the walk's mix, so the standing fit is divided by
the model's standing bias b, measured once on its training units (``--bias UNITS``,
``tools/train/gain_bias.py``) and kept beside it in the host-only ``M_gain.json``
(``models/force_gain.json``; never staged to the board): g = standing fit / b. A file of
another model (its ``model_sha256``) is refused; without a file, or with ``--no-bias``, b = 1.

- ``--unit U``: the virtual paw U (``tools.virtual_paw.camera.Camera``) rendered unloaded for
  the tare (the sidecar's K reference frames), then standing (:func:`standing`: foot flat with
  a small sway, small shear, fz at each of ``--loads`` with a standing robot's fluctuation),
  the frames run through the firmware's estimator under the emulator
  (``tools.features.firmware_estimates``: the sidecar read by ``board/lib/sidecar.py``,
  ``backend.Model``, ``force.estimator``); "after" is the firmware again on the new sidecar.
- ``--csv FILE``: a pawlink recording of the real paw standing (``pawlink record --csv``; its
  ``force`` rows are the firmware's estimates with ``--model``'s sidecar), with the known load
  ``--fz N`` for every row or ``--fz-column NAME`` per row (rows with an empty cell are left
  out, so the standing rows can be marked). When the recording has status rows, only the force
  rows after the first status saying the reference is ``ready`` count (the tare is taken with
  the foot in the air before the robot stands).

Every problem (no frames, all-zero estimates, g outside 0.5..2, a missing column or file) is a
:class:`GainError` whose text is the one line the command prints, naming the place.
"""
import csv
import hashlib
import json
import math
import os
import sys
import time

import numpy as np

from tools.virtual_paw.stand import standing

LOADS = (60.0, 90.0, 120.0)     # N: the default known loads (the walk's peaks are 60-130 N)
FRAMES = 40                     # standing frames per load (about 1 s at 43 FPS)
G_RANGE = (0.5, 2.0)            # a gain outside this is a wrong load, tare or model
STANDING_SHARE = 0.5 / G_RANGE[1]  # a standing row reads at least this share of its load


class GainError(ValueError):
    """A problem with the command's input, reported in one line (exit status 2)."""


def log(msg):
    print("[gain] " + msg, file=sys.stderr, flush=True)


def add_parser(sub):
    """The ``gain`` subcommand's options."""
    g = sub.add_parser("gain", help="one force gain for a new paw from frames of it standing "
                                    "(sidecar output.scaling times g; tools/train/gain.py)")
    g.add_argument("--model", default="models/force.tflite",
                   help="the force model the paw runs (its sidecar next to it)")
    g.add_argument("--out", help="folder for force.tflite + force.json (not with --bias)")
    src = g.add_mutually_exclusive_group(required=True)
    src.add_argument("--unit", type=int, help="virtual paw: render unit U standing")
    src.add_argument("--csv", help="real paw: a pawlink CSV recording of it standing")
    src.add_argument("--bias", metavar="UNITS",
                     help="measure the model's standing bias b on these training units "
                          "(e.g. 0,1,3-7) and write it beside the model (M_gain.json; "
                          "tools/train/gain_bias.py)")
    g.add_argument("--no-bias", action="store_true",
                   help="do not divide g by the standing bias of M_gain.json")
    g.add_argument("--walk-seconds", type=float, default=10.0,
                   help="--bias: device-seconds of each unit's zero-shot walk")
    g.add_argument("--loads", default=",".join("%g" % v for v in LOADS),
                   help="--unit: known vertical loads, N (comma separated)")
    g.add_argument("--frames", type=int, default=FRAMES, help="--unit: standing frames per load")
    g.add_argument("--load-error", type=float, default=0.0,
                   help="--unit: the fit is told (1 + E) x the rendered load (a statics "
                        "estimate off by E; for sensitivity checks)")
    from tools.virtual_paw.camera import PRESETS
    g.add_argument("--camera", default="default", choices=tuple(PRESETS),
                   help="--unit: camera preset (the walk's default; camera.PRESETS)")
    g.add_argument("--seed", type=int, default=0, help="--unit: the standing frames' seed")
    g.add_argument("--firmware", default="4.4", help="--unit: the emulated firmware profile")
    known = g.add_mutually_exclusive_group()
    known.add_argument("--fz", type=float, help="--csv: the known vertical load of every row, N")
    known.add_argument("--fz-column", help="--csv: the column with each row's known load, N")


def fit(known, est, where):
    """g through the origin: sum(known * est) / sum(est^2) over all frames (fz, N)."""
    known = np.asarray(known, np.float64)
    est = np.asarray(est, np.float64)
    if len(est) == 0:
        raise GainError("%s: no standing frames to fit a gain on" % where)
    if not (np.all(np.isfinite(est)) and np.all(np.isfinite(known))):
        raise GainError("%s: a force estimate or known load is not finite" % where)
    d = float(est @ est)
    if d == 0.0:
        raise GainError("%s: the fz estimates are all zero (%d frames): no gain to fit (is the "
                        "paw loaded, its reference taken?)" % (where, len(est)))
    return float(known @ est) / d


def check(g, where):
    """``g`` if it lies in ``G_RANGE``, else GainError naming it and ``where``."""
    if not G_RANGE[0] <= g <= G_RANGE[1]:
        raise GainError("%s: gain %.3f outside %g..%g (wrong known load, a reference taken "
                        "under load, or not this model's estimates)" % (where, g, *G_RANGE))
    return g


def scaled(side, g, entry):
    """A copy of the sidecar ``side`` with ``output.scaling`` min and max times ``g`` and
    ``provenance.gain`` = ``entry`` (an earlier gain kept under ``entry["previous"]``);
    everything else identical."""
    out = json.loads(json.dumps(side))
    s = out["output"]["scaling"]
    s["min"] = [float(v) * g for v in s["min"]]
    s["max"] = [float(v) * g for v in s["max"]]
    prov = out.setdefault("provenance", {})
    if "gain" in prov:
        entry = dict(entry, previous=prov["gain"])
    prov["gain"] = entry
    return out


def parse_loads(text):
    """'60,90,120' -> [60.0, 90.0, 120.0]; GainError naming --loads on anything else."""
    try:
        loads = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        loads = []
    if not loads or not all(0 < v < 1e4 for v in loads):
        raise GainError("--loads %s: give known loads in N (> 0), comma separated" % text)
    return loads


def render(unit, poses, k, camera="default", seed=0):
    """(frames (n, 160, 240), unloaded (k, 160, 240)) uint8 of virtual unit ``unit`` (seed or
    ``Unit``): ``k`` unloaded frames for the tare, then ``poses``, each its own stream."""
    from tools.virtual_paw.camera import Camera
    cam = Camera(unit, preset=camera)
    refs = np.stack([cam.render(rng=np.random.default_rng([int(seed), 3, i]))
                     for i in range(k)]) if k else np.zeros((0, 160, 240), np.uint8)
    imgs = np.stack([cam.render(*p, rng=np.random.default_rng([int(seed), 5, i]))
                     for i, p in enumerate(poses)])
    return imgs, refs


def estimates(tfl, side, imgs, refs, firmware="4.4"):
    """(n, 3) forces (N) of the firmware's estimator on ``imgs`` after the tare ``refs``."""
    from tools import features
    return features.firmware_estimates(tfl, side, imgs, refs, (firmware,))[0][1]


def reference_frames(side):
    """K of the sidecar's ``input.reference`` (0 without one)."""
    return int(((side.get("input") or {}).get("reference") or {}).get("frames", 0))


def _number(cell, what, where):
    try:
        return float(cell)
    except ValueError:
        raise GainError("%s: %s %r is not a number" % (where, what, cell)) from None


def read_recording(path, fz=None, column=None):
    """(known (n,), est (n,)): fz of a pawlink CSV's force rows and their known load (``fz`` or
    ``column``). When it has status rows, only the rows of the first reference that is ready
    count: after the first status saying ``ready``, up to a later status that is not ``ready``
    or counts another tare (a tare sent while standing would take its reference under load).
    A row reading under :data:`STANDING_SHARE` of its known load is not the paw standing (the
    foot in the air, the touch-down, a reference taken under load: any gain in ``G_RANGE``
    would read at least twice that) and is left out, with a note."""
    if not os.path.isfile(path):
        raise GainError("--csv %s: no such file" % path)
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        names = reader.fieldnames or []
        for need in ("type", "fz") + ((column,) if column else ()):
            if need not in names:
                raise GainError("%s: no column %r (a pawlink CSV: pawlink record --csv)"
                                % (path, need))
        rows = list(reader)
    status = [i for i, r in enumerate(rows) if r["type"] == "status" and r.get("reference")]
    start, stop = 0, len(rows)
    if status:
        ready = [i for i in status if rows[i]["reference"] == "ready"]
        if not ready:
            raise GainError("%s: no status row says the reference is ready (tare the paw with "
                            "the foot in the air before it stands)" % path)
        start = ready[0] + 1
        tares = rows[ready[0]].get("tares")
        later = [i for i in status if i > ready[0] and (rows[i]["reference"] != "ready"
                                                         or rows[i].get("tares") != tares)]
        if later:
            stop = later[0]
            log("%s: rows after line %d left out (a status there: reference %s, tares %s)"
                % (path, stop + 2, rows[stop]["reference"], rows[stop].get("tares")))
    known, est, light = [], [], 0
    for i in range(start, stop):
        r = rows[i]
        if r["type"] != "force":
            continue
        where = "%s line %d" % (path, i + 2)
        if column is not None:
            if not (r[column] or "").strip():
                continue
            k = _number(r[column], column, where)
        else:
            k = fz
        if not k > 0:
            raise GainError("%s: known load %g N, must be > 0" % (where, k))
        e = _number(r["fz"], "fz", where)
        if e < STANDING_SHARE * k:
            light += 1
            continue
        known.append(k)
        est.append(e)
    if light:
        log("%s: %d force row(s) read under %d %% of the known load (not standing on the "
            "paw) and were left out" % (path, light, round(100 * STANDING_SHARE)))
    if not est:
        raise GainError("%s: no force rows with a known load%s%s" % (
            path, " after the reference was ready" if status else "",
            " (%d read under %d %% of it: is the paw standing on the load?)"
            % (light, round(100 * STANDING_SHARE)) if light else ""))
    return np.asarray(known), np.asarray(est)


def read_bias(model, tfl):
    """(b, path) of the standing bias file beside ``model`` (:func:`gain_bias.bias_path`),
    (1.0, None) without one; GainError if it names another model's sha256 or no valid b."""
    from tools.train.gain_bias import bias_path
    path = bias_path(model)
    if not os.path.isfile(path):
        return 1.0, None
    try:
        with open(path) as f:
            spec = json.load(f)
        b, sha = float(spec["standing_bias"]), spec["model_sha256"]
    except (ValueError, KeyError, TypeError) as e:
        raise GainError("%s: no standing_bias and model_sha256 (%s)" % (path, e)) from None
    if sha != hashlib.sha256(tfl).hexdigest():
        raise GainError("%s: measured on another model (sha256 %s..., %s is %s...): remake it "
                        "(python -m tools.train gain --bias UNITS --model %s) or pass --no-bias"
                        % (path, str(sha)[:12], model, hashlib.sha256(tfl).hexdigest()[:12],
                           model))
    if not (math.isfinite(b) and 0.8 <= b <= 1.25):
        raise GainError("%s: standing_bias %g outside 0.8..1.25" % (path, b))
    return b, path


def _model(path):
    if not os.path.isfile(path):
        raise GainError("--model %s: no such model file" % path)
    side_path = os.path.splitext(path)[0] + ".json"
    if not os.path.isfile(side_path):
        raise GainError("--model %s: its sidecar %s is missing" % (path, side_path))
    with open(path, "rb") as f:
        tfl = f.read()
    with open(side_path) as f:
        try:
            side = json.load(f)
        except ValueError as e:
            raise GainError("%s: not valid JSON (%s)" % (side_path, e)) from None
    if not isinstance((side.get("output") or {}).get("scaling"), dict):
        raise GainError("%s: no output.scaling to scale" % side_path)
    return tfl, side


def _per_load(known, before, after):
    lines = []
    for L in sorted(set(known.tolist())):
        m = known == L
        lines.append("known fz %6.1f N: estimated %6.1f N before, %6.1f N after (%d frames)"
                     % (L, before[m].mean(), after[m].mean(), int(m.sum())))
    return lines


def run(a):
    """The command (exit status 0): :func:`gain_paw`, or the bias of ``--bias``."""
    if a.bias is not None:
        bias(a)
    else:
        gain_paw(a)


def _check_unit_args(a, unit):
    if unit < 0:
        raise GainError("--unit %d: unit seeds are non-negative integers" % unit)
    if a.frames < 1:
        raise GainError("--frames %d: give at least 1 standing frame per load" % a.frames)
    if not -0.5 < a.load_error < 1.0:
        raise GainError("--load-error %g: must be in -0.5..1" % a.load_error)
    return parse_loads(a.loads)


def _standing_unit(a, tfl, side, unit):
    """(known (n,), est fz (n,), imgs, refs) of virtual unit ``unit`` standing."""
    loads = _check_unit_args(a, unit)
    poses, load = standing(loads, a.frames, a.seed)
    imgs, refs = render(unit, poses, reference_frames(side), a.camera, a.seed)
    log("unit %d: %d standing frames at %s N rendered; through the firmware (profile %s)"
        % (unit, len(imgs), "/".join("%g" % v for v in loads), a.firmware))
    est = estimates(tfl, side, imgs, refs, a.firmware)[:, 2]
    return load * (1.0 + a.load_error), est, imgs, refs


def bias(a):
    """``--bias UNITS``: the model's standing bias, :func:`gain_bias.measure`."""
    from tools.train import gain_bias
    if a.out is not None:
        raise GainError("--out %s: --bias writes beside the model (%s)"
                        % (a.out, gain_bias.bias_path(a.model)))
    if a.load_error != 0.0 or a.no_bias:
        raise GainError("--bias: measured with the known load exact and no earlier bias "
                        "(drop --load-error / --no-bias)")
    if not a.walk_seconds > 2.0:
        raise GainError("--walk-seconds %g: give more than 2 device-s" % a.walk_seconds)
    tfl, side = _model(a.model)

    def standing_gain(unit):
        known, est, _, _ = _standing_unit(a, tfl, side, unit)
        return check(fit(known, est, "unit %d" % unit), "unit %d" % unit)
    try:
        gain_bias.parse_units(a.bias)
        return gain_bias.measure(a, tfl, side, hashlib.sha256(tfl).hexdigest(), standing_gain,
                                 log)
    except ValueError as e:
        if isinstance(e, GainError):
            raise
        raise GainError(str(e)) from None


def gain_paw(a):
    """The command's work; returns {gain, standing_gain, bias, known, before, after (fz, N),
    paths}: g = the standing fit / the model's standing bias b (:func:`read_bias`)."""
    t0 = time.time()
    if a.out is None:
        raise GainError("--out: give the folder for the gained force.tflite + force.json")
    if a.csv is None and (a.fz is not None or a.fz_column is not None):
        raise GainError("--fz / --fz-column: the known load of a recording (--csv), not of a "
                        "virtual unit (--loads)")
    if a.csv is not None and a.fz is None and a.fz_column is None:
        raise GainError("--csv %s: give the known load, --fz N or --fz-column NAME" % a.csv)
    if a.fz is not None and not a.fz > 0:
        raise GainError("--fz %g: the known load must be > 0 N" % a.fz)
    if os.path.abspath(a.out) == os.path.abspath(os.path.dirname(a.model) or "."):
        raise GainError("--out %s: the model's own folder; write the gained model elsewhere"
                        % a.out)
    tfl, side = _model(a.model)
    b, bias_file = (1.0, None) if a.no_bias else read_bias(a.model, tfl)
    entry = {"gain": None, "fit": "one gain through the origin on fz, least squares, over the "
                                  "model's standing bias",
             "from_model": os.path.abspath(a.model), "from_sha256": side.get("sha256")}
    if a.csv is None:
        where = "unit %d" % a.unit
        known, est, imgs, refs = _standing_unit(a, tfl, side, a.unit)
        from tools.virtual_paw.unit import Unit
        entry.update(unit=a.unit, stiffness=round(Unit(a.unit).stiffness, 4),
                     loads=parse_loads(a.loads), load_error=a.load_error, camera=a.camera,
                     seed=a.seed, firmware=a.firmware)
    else:
        where = a.csv
        known, est = read_recording(a.csv, a.fz, a.fz_column)
        entry.update(recording=os.path.abspath(a.csv),
                     known=a.fz if a.fz is not None else "column %s" % a.fz_column)
    g_stand = check(fit(known, est, where), where)
    g = check(g_stand / b, where)
    entry.update(gain=round(g, 6), standing_gain=round(g_stand, 6), standing_bias=b,
                 bias_file=None if bias_file is None else os.path.abspath(bias_file),
                 frames=int(len(est)), fz_mae_before=round(float(np.abs(est - known).mean()), 3))
    new = scaled(side, g, entry)
    if a.csv is None:       # the firmware again, on the new sidecar (its parser, its scaling)
        after = estimates(tfl, new, imgs, refs, a.firmware)[:, 2]
    else:
        after = g * est
    entry["fz_mae_after"] = round(float(np.abs(after - known).mean()), 3)
    new["provenance"]["gain"]["fz_mae_after"] = entry["fz_mae_after"]
    from tools.train import export
    os.makedirs(a.out, exist_ok=True)
    paths = export.write_model(a.out, "force", tfl, new)
    for line in _per_load(known, est, after):
        print(line)
    print("%s: gain g = %.4f from %d standing frames (standing fit %.4f / standing bias %.4f%s); "
          "fz MAE against the known load %.2f N before, %.2f N after"
          % (where, g, len(est), g_stand, b, ", " + bias_file if bias_file else
             ", none" if a.no_bias else ", no bias file beside the model",
             entry["fz_mae_before"], entry["fz_mae_after"]))
    log("wrote %s (%.1f s)" % (", ".join(paths), time.time() - t0))
    return {"gain": g, "standing_gain": g_stand, "bias": b, "known": known, "before": est,
            "after": after, "paths": paths}
