"""`make emulate`: the firmware on the virtual paw, decoded live and scored against the truth.

    python -m tools.emulate --firmware 4.4 --seconds 20 [--stimulus virtual:walk] [--png PATH]
                            [--tare | --no-tare]

Runs ``board/main.py`` under the emulator (``host_emulator.runner.run``) on a staged flash
(``stage``: the repository's models, or the published reference models when no trained model
is there yet, which the output says), decodes the link bytes as they come with
``tools.pawlink.decoder.Decoder``, shows force and terrain next to the ground truth, then prints
a summary and writes ``build/emulate.png`` (``make figures``: ``reports/emulate.png``).
The scoring (``score``) is shared with the
firmware tests and benchmark. ``--tare`` (``run(tare=K)``) has the host send REQ_TARE early
in every swing after the hello until a status says the force reference is ready
(``SwingTare``: the paw's take of K still frames adds up over swings, docs/tare.md); it is the
default when the staged force model has ``input.reference`` and the stimulus has a gait (a
robot would tare its paw in swing, as ``tools.train walk`` does); ``--no-tare`` keeps the boot
reference.
"""
import argparse
import json
import os
import sys
import tempfile

import numpy as np

from host_emulator import boardlib, profiles, runner
from tools import flash as flash_image
from tools.pawlink.decoder import Decoder
from tools.swing_tare import SwingTare, tare_line

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = os.path.join(REPO, "models")
MATCH_US = 60000            # an impact message belongs to the true onset within 60 ms


def probe_terrain_contract():
    """A sidecar that runs the published audio model on this project's features.

    The published model was trained on other features (``docs/model_contract.md``), so its
    labels are meaningless here; the probe only exercises the terrain path (detector, MFCC,
    inference, message, latency) until a trained ``models/terrain.tflite`` exists."""
    with open(os.path.join(MODELS, "reference", "terrain.json")) as f:
        contract = json.load(f)
    mfcc = boardlib.load("mfcc", flash=os.path.join(REPO, "board"))
    features = dict(mfcc.DEFAULTS, mel="htk-linear-hz", log="10log10", dct="ortho",
                    standardise={"mean": [0.0] * 13, "std": [1.0] * 13})
    contract["features"] = features
    contract["provenance"] = {"probe": "published audio model under project features; "
                                       "labels meaningless"}
    return contract


def stage(dest, config=None, models=MODELS, reference=True, probe=True, board=None):
    """Write a flash folder for ``board/main.py`` into ``dest``; return (dest, notes).

    The flash is ``tools.flash.stage``'s, as deploy writes it, with the models chosen here:
    ``<task>.json`` of ``models`` and the model it names, else (``reference``) the published
    reference sidecar (``models/reference/<task>.json``) and the model it names (``source``);
    for terrain, whose published model the firmware rejects, ``probe`` swaps in
    :func:`probe_terrain_contract`. A model file that is absent is left out (the firmware
    reports it). ``config``: a dict written as ``config.json`` in the flash root. ``notes`` says
    what each task got.
    """
    chosen, notes = {}, []
    for task in flash_image.TASKS:
        side = os.path.join(models, task + ".json")
        if os.path.exists(side):
            with open(side) as f:
                notes.append("%s: trained model models/%s" % (task, json.load(f)["model"]))
            chosen[task] = side
            continue
        if not reference:
            notes.append("%s: no model" % task)
            continue
        ref = os.path.join(MODELS, "reference", task + ".json")
        with open(ref) as f:
            contract = json.load(f)
        note = "%s: no trained model yet; published reference %s" % (task, contract["model"])
        chosen[task] = ref
        if task == "terrain" and probe:
            chosen[task] = probe_terrain_contract()
            note += (" under a probe sidecar with this project's features (the published "
                     "features are not supported): its labels are meaningless")
        if not os.path.exists(os.path.join(REPO, contract["source"])):
            note = "%s: no trained model and %s is absent" % (task, contract["source"])
        notes.append(note)
    flash_image.stage(dest, board=board, chosen=chosen, config=config, missing_ok=True)
    return dest, notes


def reference_frames(flash, default=8):
    """K of the staged force sidecar's ``input.reference`` in ``flash``; ``default`` without
    one (the tare is then answered ``none`` and changes nothing)."""
    path = os.path.join(flash, "models", "force.json")
    if not os.path.exists(path):
        return default
    with open(path) as f:
        spec = json.load(f).get("input", {}).get("reference")
    return default if not spec else spec["frames"]


class Recorder:
    """``on_tx`` sink: decodes the link bytes as they arrive and keeps every message; each one
    also goes to ``live`` and ``tare`` (their ``update(msg)``) when given."""

    def __init__(self, live=None, tare=None):
        self.decoder = Decoder()
        self.messages = []
        self.live = live
        self.tare = tare

    def __call__(self, data, t_us):
        for msg in self.decoder.feed(bytes(data)):
            self.messages.append(msg)
            if self.live is not None:
                self.live.update(msg)
            if self.tare is not None:
                self.tare.update(msg)

    def of(self, kind):
        return [m for m in self.messages if m.kind == kind]


def run(firmware="4.4", seconds=20.0, stimulus="virtual:walk", config=None, live=None,
        flash=None, rx=None, costs="central", tare=None):
    """Run the firmware; return (RunResult, Recorder, notes). ``rx``: host-to-board bytes,
    ``[(t_us, bytes), ...]`` (``runner.run``); ``costs``: ``"central"`` or ``"pessimistic"``;
    ``tare``: K, the force reference's frames: send REQ_TARE early in every swing after the
    hello until a status says ready (:class:`SwingTare`, kept as ``rec.tare``)."""
    tmp = None
    notes = []
    if flash is None:
        tmp = tempfile.TemporaryDirectory(prefix="paw-emulate-")
        flash, notes = stage(tmp.name, config)
    rec = Recorder(live, None if tare is None else SwingTare(tare))
    truth = tempfile.NamedTemporaryFile(prefix="paw-truth-", suffix=".csv", delete=False)
    truth.close()
    try:
        result = runner.run(os.path.join(flash, "main.py"), firmware=firmware, seconds=seconds,
                            flash=flash, stimulus=stimulus, truth=truth.name, on_tx=rec,
                            rx=rx, costs=costs)
    finally:
        os.remove(truth.name)
        if tmp is not None:
            tmp.cleanup()
    rec.decoder.feed(b"", final=True)
    return result, rec, notes


def nearest(t_truth, t_est):
    """Index into the sorted ``t_truth`` of the row nearest each time of ``t_est``."""
    idx = np.clip(np.searchsorted(t_truth, t_est), 0, len(t_truth) - 1)
    prev = np.clip(idx - 1, 0, len(t_truth) - 1)
    return np.where(np.abs(t_truth[prev] - t_est) < np.abs(t_truth[idx] - t_est), prev, idx)


def score(result, rec):
    """Figures of one run: force MAE vs truth, impacts, latency, terrain accuracy, load."""
    out = {}
    rows = getattr(result.device, "truth", None) or []
    forces = rec.of("force")
    if forces and rows:
        t_truth = np.array([r["t_us"] for r in rows], dtype=np.int64)
        truth = np.array([[r["fx"], r["fy"], r["fz"]] for r in rows])
        t_est = np.array([m.t_device_us for m in forces], dtype=np.int64)
        est = np.array([[m.fx, m.fy, m.fz] for m in forces])
        idx = nearest(t_truth, t_est)
        err = est - truth[idx]
        out["force_messages"] = len(forces)
        out["force_mae_n"] = [round(float(v), 3) for v in np.mean(np.abs(err), axis=0)]
        out["force_mag_mae_n"] = round(float(np.mean(np.abs(
            np.linalg.norm(est, axis=1) - np.linalg.norm(truth[idx], axis=1)))), 3)
        out["force_series"] = (t_est, est, t_truth, truth)
    end_us = result.device.now_us()
    hello = rec.of("hello")
    start_us = hello[0].t_device_us if hello else end_us     # listening from the first hello
    impacts = [(t, k) for t, k in result.device.stimulus.impacts()
               if start_us <= t < end_us - 150000] if result.device.stimulus else []
    terr = rec.of("terrain")
    used, matched = set(), []
    for t, kind in impacts:
        best = None
        for i, m in enumerate(terr):
            if i not in used and abs(m.impact_t_us - t) <= MATCH_US:
                if best is None or abs(m.impact_t_us - t) < abs(terr[best].impact_t_us - t):
                    best = i
        if best is not None:
            used.add(best)
            matched.append((t, kind, terr[best]))
    out["impacts_true"] = len(impacts)
    out["impacts_detected"] = len(matched)
    out["impacts_missed"] = len(impacts) - len(matched)
    out["impacts_false"] = len([i for i, m in enumerate(terr)
                                if i not in used and start_us <= m.impact_t_us < end_us - 150000])
    if matched:
        lat = np.array([(m.t_device_us - t) / 1000.0 for t, _, m in matched])
        out["latency_ms_mean"] = round(float(lat.mean()), 1)
        out["latency_ms_max"] = round(float(lat.max()), 1)
        out["terrain_accuracy"] = round(float(np.mean([m.label == k for _, k, m in matched])), 3)
    out["terrain_series"] = (impacts, matched)
    status = rec.of("status")
    s = result.summary
    out["frames_captured"] = s["frames_captured"]
    out["frames_dropped"] = s["frames_dropped"]
    out["audio_callbacks_dropped"] = s["callbacks_dropped"]
    out["mcu_load"] = s["busy_fraction"]
    out["costs"] = s.get("costs", "central")
    out["heap_peak_bytes"] = s["heap_peak_bytes"]
    if status:
        last = status[-1]
        out["status_last"] = {k: last.fields[k] for k in (
            "fps", "frames", "frames_dropped", "audio_blocks", "audio_dropped", "impacts",
            "heap_free", "loop_errors", "faults", "fault_text", "fault_names")}
        out["heap_free_min"] = min(m.heap_free for m in status)
    if hello:
        out["hello"] = {"fw_version": hello[0].fw_version, "profile": hello[0].profile,
                        "models": {k: v[:12] for k, v in hello[0].models.items()}}
    return out


class Live:
    """A light rich table: latest force vs truth, last terrain, status (the latest message of
    each kind is kept by pawlink's monitor, ``MonitorState``)."""

    def __init__(self, console):
        from rich.live import Live as RichLive

        from tools.pawlink.monitor import MonitorState
        self._live = RichLive(console=console, refresh_per_second=4, transient=True)
        self.state = MonitorState()

    def __enter__(self):
        self._live.__enter__()
        return self

    def __exit__(self, *exc):
        self._live.__exit__(*exc)

    def update(self, msg):
        from rich.table import Table
        from host_emulator import runtime
        self.state.update(msg)
        if msg.kind not in ("force", "terrain", "status") or (msg.kind == "force"
                                                               and msg.seq % 8):
            return
        rows = getattr(runtime.device(), "truth", None) or []
        t = Table(title="TRACE Paw firmware (emulated) - device t %.2f s"
                  % (runtime.device().now_us() / 1e6), min_width=72)
        for col in ("", "fx N", "fy N", "fz N", "terrain"):
            t.add_column(col)
        force, terrain, status = self.state.force, self.state.terrain, self.state.status
        if force is not None:
            t.add_row("estimate", *("%.1f" % v for v in force),
                      terrain.label if terrain is not None else "-")
        if rows:
            r = rows[-1]
            t.add_row("truth", "%.1f" % r["fx"], "%.1f" % r["fy"], "%.1f" % r["fz"],
                      str(r["terrain"]))
        if status is not None:
            t.caption = "fps %.1f  dropped %d  impacts %d  heap free %d  faults %s" % (
                status.fps, status.frames_dropped, status.impacts, status.heap_free,
                ",".join(status.fault_names) or "-")
        self._live.update(t)


def plot(figures, path):
    """Force estimate vs truth (3 axes) and the terrain timeline, to ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
    series = figures.get("force_series")
    if series is not None:
        t_est, est, t_truth, truth = series
        for i, name in enumerate(("Fx", "Fy", "Fz")):
            ax = axes[i]
            ax.plot(t_truth / 1e6, truth[:, i], "k-", lw=1, label="truth")
            ax.plot(t_est / 1e6, est[:, i], "r-", lw=0.8, alpha=0.8, label="firmware")
            ax.set_ylabel(name + " (N)")
        axes[0].legend(loc="upper right")
    impacts, matched = figures["terrain_series"]
    ax = axes[3]
    names = sorted({k for _, k in impacts} | {m.label for _, _, m in matched})
    ypos = {n: i for i, n in enumerate(names)}
    if impacts:
        ax.scatter([t / 1e6 for t, _ in impacts], [ypos[k] for _, k in impacts], marker="|",
                   s=200, c="k", label="true impact")
    if matched:
        ax.scatter([m.t_device_us / 1e6 for _, _, m in matched],
                   [ypos[m.label] for _, _, m in matched], marker="o", s=25,
                   c=["g" if m.label == k else "r" for _, k, m in matched],
                   label="terrain message (green: correct)")
    ax.set_yticks(range(len(names)), names)
    ax.set_ylim(-0.5, len(names) - 0.5 + 0.5)     # headroom: the legend covers no marker
    ax.set_xlabel("device time (s)")
    ax.legend(loc="upper right", fontsize=8, ncol=2)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def format_figures(figures, notes):
    lines = ["-- TRACE Paw firmware on the emulator --"]
    if "costs" in figures:
        lines.append("costs   %s (docs/device_time.md)" % figures["costs"])
    lines += ["model   " + n for n in notes]
    keys = ("force_messages", "force_mae_n", "force_mag_mae_n", "impacts_true",
            "impacts_detected", "impacts_missed", "impacts_false", "latency_ms_mean",
            "latency_ms_max", "terrain_accuracy", "frames_captured", "frames_dropped",
            "audio_callbacks_dropped", "mcu_load", "heap_peak_bytes", "heap_free_min",
            "hello", "status_last")
    for key in keys:
        lines.append("%-24s %s" % (key, figures.get(key, "- (not available in this run)")))
    return "\n".join(lines)


DEFAULT_PNG = os.path.join(REPO, "build", "emulate.png")     # untracked: see .gitignore


def _run_cli(args, console):
    """Stage a flash, settle the tare default and run ``args``: (result, rec, notes)."""
    from host_emulator import stimulus
    with tempfile.TemporaryDirectory(prefix="paw-emulate-") as tmp:
        flash, notes = stage(tmp)
        for n in notes:
            console.print("[bold]model[/bold] " + n)
        if args.tare is None:           # the robot's default: tare in swing if it can
            has_gait = getattr(stimulus.parse(args.stimulus), "gait", None) is not None
            args.tare = has_gait and reference_frames(flash, None) is not None
        tare = reference_frames(flash) if args.tare else None
        if args.no_live or not console.is_terminal:
            result, rec, _ = run(args.firmware, args.seconds, args.stimulus, flash=flash,
                                 costs=args.costs, tare=tare)
        else:
            with Live(console) as live:
                result, rec, _ = run(args.firmware, args.seconds, args.stimulus, live=live,
                                     flash=flash, costs=args.costs, tare=tare)
    return result, rec, notes


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.emulate", description=__doc__.split("\n")[0])
    ap.add_argument("--firmware", choices=profiles.NAMES, default="4.4")
    ap.add_argument("--seconds", type=float, default=20.0, help="device seconds (default 20)")
    ap.add_argument("--stimulus", default="virtual:walk")
    ap.add_argument("--png", default=DEFAULT_PNG,
                    help="plot (default build/emulate.png, untracked; "
                         "make figures writes reports/)")
    ap.add_argument("--no-live", action="store_true", help="no live table")
    ap.add_argument("--costs", choices=("central", "pessimistic"), default="central",
                    help="device-time cost set (docs/device_time.md)")
    ap.add_argument("--tare", action=argparse.BooleanOptionalAction, default=None,
                    help="send REQ_TARE early in every swing after the hello until a status "
                         "says the force reference is ready (a model without a reference "
                         "answers none; default: when the force model has input.reference and "
                         "the stimulus a gait, as a robot would)")
    args = ap.parse_args(argv)
    from rich.console import Console
    console = Console(stderr=True)
    from host_emulator import stimulus
    try:
        result, rec, notes = _run_cli(args, console)
    except stimulus.StimulusError as exc:   # a bad --stimulus: one line, as host_emulator run
        sys.stderr.write("error: %s\n" % exc)
        return 2
    if result.error:
        console.print(result.error)
    figures = score(result, rec)
    print(format_figures(figures, notes))
    if rec.tare is not None:
        t = rec.tare
        print("tare                     %s" % tare_line(t))
    print("decoder                  %s" % rec.decoder.stats.as_dict())
    plot(figures, args.png)
    print("wrote %s" % os.path.relpath(args.png, os.getcwd()))
    return result.exit_code


if __name__ == "__main__":
    sys.exit(main())
