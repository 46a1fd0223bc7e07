"""The firmware under the emulator on the virtual walk of several paws: force magnitude MAE.

    python -m tools.train walk --models models --units 0,20,21 [--seconds 10] [--seed 0]
                               [--camera default|paper|paper-rig] [--acoustics default|paper]

For each unit the unmodified firmware (``board/main.py``, profile 4.4 unless ``--firmware``)
runs on ``virtual:walk,unit=U,seed=S`` (with ``camera=P,acoustics=P`` when not the default
presets: the calibrated paw) with the force model of ``--models`` (a folder with
``force.tflite`` + ``force.json``; the terrain model is taken from there too, or from
``models/``); its force messages are scored against the walk's truth by ``tools.emulate.score``.
A model with ``input.reference`` (pixels or tile flow) takes its reference from the first
frames after boot, which on the walk come under load (the firmware is up at 0.56 s, the first
stance starts at 0.1-0.4 s); so the robot's side sends REQ_TARE in the first swing after the
hello with room for the reference's K frames (``tools.swing_tare.SwingTare``), and the paw
retakes it there (``tare=False``: the boot reference kept). The terrain figures are the
firmware's terrain messages scored against the walk's impacts (``tools.emulate.score``).
Figures go to stdout and, with ``--json``, to a file.
"""
import json
import os
import shutil
import tempfile

from tools import emulate


def reference_frames(models):
    """K of the force sidecar's ``input.reference`` in ``models``, None without one."""
    with open(os.path.join(models, "force.json")) as f:
        spec = json.load(f)["input"].get("reference")
    return None if spec is None else spec["frames"]


def spec(unit, seed, camera="default", acoustics="default"):
    """The walk's stimulus spec; the presets are named only when not the default (the
    default walk's spec is as before)."""
    text = "virtual:walk,unit=%d,seed=%d" % (unit, seed)
    if camera != "default":
        text += ",camera=%s" % camera
    if acoustics != "default":
        text += ",acoustics=%s" % acoustics
    return text


def walk(models, units, seconds=10.0, seed=0, firmware="4.4", tare=True, camera="default",
         acoustics="default", series=False):
    """[{unit, force_mag_mae_n, force_mae_n, force_messages, frames_dropped, tare_s,
    impacts_true, impacts_detected, terrain_accuracy, ...}] per unit; ``tare``: REQ_TARE in
    the first long swing when the model has a reference (``tare_s``: when it was sent,
    device s; None: not sent); ``camera`` / ``acoustics``: the walk's presets
    (tools/virtual_paw/stimulus.py); ``series``: each row also carries ``tools.emulate.score``'s
    ``force_series`` (t_est, est, t_truth, truth)."""
    frames = reference_frames(models) if tare else None
    out = []
    for unit in units:
        with tempfile.TemporaryDirectory(prefix="paw-walk-") as tmp:
            src = tempfile.mkdtemp(prefix="paw-walk-models-")
            try:
                for task in ("force", "terrain"):
                    folder = (models if os.path.exists(os.path.join(models, task + ".json"))
                              else emulate.MODELS)
                    for name in (task + ".json", task + ".tflite"):
                        if os.path.exists(os.path.join(folder, name)):
                            shutil.copy2(os.path.join(folder, name), src)
                flash, _ = emulate.stage(tmp, models=src)
            finally:
                shutil.rmtree(src, ignore_errors=True)
            result, rec, _ = emulate.run(firmware, seconds=seconds, flash=flash,
                                         stimulus=spec(unit, seed, camera, acoustics),
                                         tare=frames)
            if result.error is not None:
                raise RuntimeError("unit %d: firmware stopped: %s" % (unit, result.error))
            s = emulate.score(result, rec)
            out.append({"unit": int(unit), "force_mag_mae_n": s.get("force_mag_mae_n"),
                        "force_mae_n": s.get("force_mae_n"),
                        "force_messages": s.get("force_messages"),
                        "frames_dropped": s["frames_dropped"], "seconds": seconds, "seed": seed,
                        "firmware": firmware, "camera": camera, "acoustics": acoustics,
                        "impacts_true": s["impacts_true"],
                        "impacts_detected": s["impacts_detected"],
                        "terrain_correct": sum(m.label == k for _, k, m in s["terrain_series"][1]),
                        "terrain_accuracy": s.get("terrain_accuracy"),
                        "tare_s": (None if rec.tare is None or rec.tare.sent_us is None
                                   else round(rec.tare.sent_us / 1e6, 3))})
            if series:
                out[-1]["force_series"] = s.get("force_series")
    return out
