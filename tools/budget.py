"""Memory and flash budget of the firmware per firmware profile: ``make budget`` (CI), one table,
exit 1 on any overrun, and which release the firmware cannot serve and why.

Profiles and their limits come from ``host_emulator/profiles.py`` (heap blocks, frame buffer,
fb_alloc, the v5.0 memory pool) and the emulator's memory models (``host_emulator/runtime.py``:
``HeapModel``, ``FrameBufferModel``). Checks (``docs/budget.md`` says what each figure covers):

1. every board file compiles with ``mpy-cross -march=armv7emsp`` (Cortex-M7, single FPU);
2. flash: the deployed files (``tools.deploy.stage``), each rounded up to a 4 KiB FAT cluster,
   against the Nicla's flash filesystem;
3. frame buffer / pool: the frame buffers the camera set-up leaves (the release's automatic
   count), models loaded with ``load_to_fb`` (v4.x) or pushed off the GC heap (v5.0), and the
   largest scratch request of a frame (the in-place resize's copy of the frame; on 4.4 the
   TFLM arena, made per call), simulated in ``FrameBufferModel`` of each profile;
4. GC heap: board code runs on the real MicroPython interpreter (unix port) with the stand-ins
   of ``tools/mpstubs/<profile>``, from boot through ``--frames`` camera frames with impacts:
   - clean from: the lowest ``-X heapsize`` from which every KiB up to the board's heap runs
     with no MemoryError and no loop error (a downward scan: the run is not monotone in the
     heap size), minus the same figure for the stand-ins alone (bisected), against the
     profile's whole GC pool; the 1 KiB bisection's figure is in its note;
   - the gate's window: the run passes at every KiB from the board's heap down to
     ``--margin`` KiB under it (one area);
   - split heap (4.6, 5.0): the same run with the free heap carved into the profile's areas
     (30/32K, 63K, 276K; no object spans two), at the board's sizes, then with 1 KiB, 2 KiB
     ... ``--margin`` KiB less in the 276K area;
   - largest block needed: the smallest area size with which the run passes when the whole
     heap is carved into areas of that size, against the profile's largest area;
   ``--leak-frames N`` adds the leak check: the live heap (after ``gc.collect()``) sampled along
   an N-frame run, reported as bytes per frame.

Checks 1 and 2 and the whole run are here; the table and the limits are in
``tools/budget_table.py``, check 3 in ``tools/budget_fb.py``, check 4 in ``tools/budget_heap.py``.
"""
import argparse
import json
import sys
import tempfile
from pathlib import Path

from host_emulator import boardlib
from tools import budget_inplace, deploy, features
from tools.budget_fb import check_fb, framebuffers_requested, loads_models_to_fb
from tools.budget_heap import (  # noqa: F401  (the heap checks, also as budget.X)
    MARGIN, MICROPYTHON, STUBS, Run, bisect, check_heap, check_stub_profiles, clean_from,
    compile_stubs, leak_slope, min_heap, probe_flash, run_board, window_holds)
from tools.budget_table import KIB, PROFILES, Budget, kb, limits  # noqa: F401

REPO = Path(__file__).resolve().parents[1]
#: Flash filesystem: the QSPI block device of openmv/micropython
#: ports/stm32/boards/ARDUINO_NICLA_VISION/mpconfigboard.h, MICROPY_HW_SPIFLASH_SIZE_BITS
#: (88 Mibit = 11 MiB of the 16 MiB chip; 4 MiB romfs and 1 MiB WiFi/BT firmware reserved).
#: v5.0.0 puts its ROMFS at 0x90B00000, 11 MiB into the chip (board_config.h), so the same
#: 11 MiB are inferred for 5.0.
FLASH_FS = 88 * 1024 * 1024 // 8
CLUSTER = 4096


def project_features(flash):
    """Terrain features contract 1 accepts (docs/model_contract.md): the staged firmware's
    ``mfcc.DEFAULTS``, from which training writes its sidecars, with a neutral standardisation;
    used only to make a sidecar of a model the firmware rejects acceptable for the memory run,
    so the terrain path is measured."""
    defaults = boardlib.load("mfcc", flash=str(flash)).DEFAULTS
    return dict(defaults, standardise={"mean": [0.0] * 13, "std": [1.0] * 13},
                **features.FEATURE_STRINGS)


# -- 1. compile --------------------------------------------------------------------------
def check_compile(budget, board, out_dir):
    for src in [board / "main.py"] + sorted((board / "lib").glob("*.py")):
        rel = src.relative_to(board)
        try:
            deploy.compile_mpy(src, Path(out_dir) / (src.stem + ".mpy"))
            size = (Path(out_dir) / (src.stem + ".mpy")).stat().st_size
            budget.add("mpy-cross", str(rel), "%d B .mpy" % size, "armv7emsp")
        except deploy.DeployError as e:
            budget.add("mpy-cross", str(rel), "error", "armv7emsp", False, str(e))


# -- 2. flash ----------------------------------------------------------------------------
def check_flash(budget, files, label):
    used = sum(-(-Path(f).stat().st_size // CLUSTER) * CLUSTER for _, f in files)
    raw = sum(Path(f).stat().st_size for _, f in files)
    budget.add("flash", "%d files (%s)" % (len(files), label), kb(used), kb(FLASH_FS),
               used <= FLASH_FS, "%s of file data" % kb(raw))


# -- model facts (tflite-micro) -----------------------------------------------------------
def model_facts(flash):
    """``{"/models/x.tflite": {input_shape, output_shape, arena, len}}`` measured with TFLM."""
    from host_emulator import tflm

    facts = {}
    for path in sorted((Path(flash) / "models").glob("*.tflite")):
        m = tflm.Model(path.read_bytes(), name=path.name)
        facts["/models/" + path.name] = {
            "input_shape": list(m.inputs[0].shape), "output_shape": list(m.outputs[0].shape),
            "arena": m.arena_bytes, "len": path.stat().st_size}
    return facts


def acceptable_terrain(flash):
    """Give a rejected terrain sidecar the project's features (memory run only); say so."""
    path = Path(flash) / "models" / "terrain.json"
    if not path.is_file():
        return None
    meta = json.loads(path.read_text())
    if (meta.get("features", {}).get("sample_rate") == 16000
            and meta["features"].get("mel") == "htk-linear-hz"):
        return None
    meta["features"] = project_features(flash)
    path.write_text(json.dumps(meta))
    return "terrain sidecar %s given contract-1 features for this run" % meta["model"]



def compile_lib(flash):
    """The heap runs of a ``make deploy MPY=1`` board: every staged ``lib/*.py`` (in-place
    operators already staged) replaced by its ``.mpy``, so the board imports without compiling
    (the unix port loads the bytecode-only files as the board does)."""
    for src in sorted((Path(flash) / "lib").glob("*.py")):
        deploy.compile_mpy(src, src.with_suffix(".mpy"))
        src.unlink()


def measure(board=None, models=None, frames=430, leak_frames=0, profiles=PROFILES, out=print,
            margin=MARGIN, step=1, workers=1, mpy=False):
    """Build the whole budget; return the :class:`Budget`. ``margin``, ``step`` and
    ``workers`` are the heap scan's (``tools.budget_heap.clean_from``); ``mpy``: the heap runs
    of the board deployed with lib/ as .mpy (``make deploy MPY=1``), not the gate's .py."""
    board = Path(board or REPO / "board")
    budget = Budget()
    with tempfile.TemporaryDirectory() as tmp:
        check_compile(budget, board, tmp)
        files_py = deploy.stage(Path(tmp) / "flash", board=board, models=models)
        check_flash(budget, files_py, "as .py")
        files_mpy = deploy.stage(Path(tmp) / "flash_mpy", board=board, models=models, mpy=True)
        check_flash(budget, files_mpy, "lib as .mpy")
        flash = Path(tmp) / "flash"
        staged = budget_inplace.stage(flash)        # after the flash rows: heap runs only
        if staged:
            budget.notes.append("heap runs: `*=` and `/=` of %d board file(s) staged as the "
                                "stand-in ulab's in-place calls (docs/budget.md)" % staged)
        if mpy:
            compile_lib(flash)
            budget.notes.append("heap runs: lib/ deployed as .mpy (make deploy MPY=1), not as .py")
        facts = model_facts(flash)
        for name, f in sorted(facts.items()):
            budget.add("model", name, "%d B file" % f["len"], "",
                       note="TFLM arena %d B; input %s" % (f["arena"], f["input_shape"]))
        to_fb = loads_models_to_fb(board)
        note = acceptable_terrain(flash)
        if note:
            budget.notes.append(note)
        stubs = compile_stubs(Path(tmp) / "stubs")
        for profile in profiles:
            out("heap runs, profile %s ..." % profile, file=sys.stderr)
            fit = check_heap(budget, flash, tmp, profile, frames, facts, stubs, margin, step,
                             workers)
            check_fb(budget, profile, facts, to_fb, fit.report.get("pool", {}),
                     framebuffers_requested(board))
        if leak_frames:
            for profile in profiles:
                out("leak run, profile %s, %d frames ..." % (profile, leak_frames),
                    file=sys.stderr)
                slope, run = leak_slope(flash, profile, leak_frames, facts, stubs)
                if slope is None:
                    budget.add("leak", "profile %s" % profile, "run failed", "", False,
                               run.failure(), profile)
                else:
                    budget.add("leak", "profile %s, %d frames" % (profile, leak_frames),
                               "%+.3f B/frame" % slope, "< 0.5 B/frame", abs(slope) < 0.5,
                               "live heap %d..%d B" % (min(run.report["leak"][2:]),
                                                       max(run.report["leak"][2:])), profile)
    return budget


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.budget", description=__doc__.split("\n")[0])
    ap.add_argument("--board", default=str(REPO / "board"), help="board folder (main.py, lib/)")
    ap.add_argument("--models", default=str(REPO / "models"), help="models folder")
    ap.add_argument("--frames", type=int, default=430, help="camera frames per heap run")
    ap.add_argument("--leak-frames", type=int, default=3000,
                    help="frames of the leak run (0: skip; docs/budget.md: 100000 in bench)")
    ap.add_argument("--profile", choices=PROFILES, action="append", help="only this profile")
    ap.add_argument("--margin", type=int, default=MARGIN // KIB,
                    help="KiB under the board's heap the run must pass at every KiB of")
    ap.add_argument("--scan-step", type=int, default=1,
                    help="KiB between the heap scan's runs under the margin (1: every KiB)")
    ap.add_argument("--workers", type=int, default=2, help="heap runs at a time (CI: 2 cores)")
    ap.add_argument("--mpy", action="store_true",
                    help="heap runs with lib/ as .mpy (make deploy MPY=1); the gate is .py")
    args = ap.parse_args(argv)
    chosen = tuple(args.profile or PROFILES)
    if args.margin < 0 or args.scan_step < 1 or args.workers < 1:
        ap.error("--margin must be >= 0, --scan-step and --workers >= 1")
    try:
        budget = measure(args.board, args.models, args.frames, args.leak_frames, chosen,
                         margin=args.margin * KIB, step=args.scan_step, workers=args.workers,
                         mpy=args.mpy)
    except deploy.DeployError as e:
        print("budget: error: %s" % e, file=sys.stderr)
        return 2
    print(budget.render())
    for note in budget.notes:
        print("note: " + note)
    print()
    for line in budget.verdicts(chosen):
        print(line)
    if budget.failed:
        print("\nbudget: FAILED\n  " + "\n  ".join(budget.failed), file=sys.stderr)
        return 1
    print("\nbudget: all within limits")
    return 0


if __name__ == "__main__":
    sys.exit(main())

