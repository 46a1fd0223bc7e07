"""Memory and flash budget of the firmware: ``make budget`` (CI), one table, exit 1 on any overrun.

Checks (``docs/budget.md`` says what each figure covers and what it does not):

1. every board file compiles with ``mpy-cross -march=armv7emsp`` (Cortex-M7, single FPU);
2. flash: the deployed files (``tools.deploy.stage``), each rounded up to a 4 KiB FAT cluster,
   against the Nicla's flash filesystem;
3. frame buffer: the frame, the resized input, models loaded with ``load_to_fb`` and (profile
   4.4) the TFLM arena as tflite-micro measures it, against OMV_FB_SIZE and OMV_FB_ALLOC_SIZE;
4. GC heap: board code runs on the real MicroPython interpreter (unix port) with the stand-ins
   of ``tools/mpstubs/<profile>``, from boot through ``--frames`` camera frames with impacts.
   The peak is the smallest ``-X heapsize`` at which that run completes with no MemoryError and
   no loop error (bisection, 1 KiB), minus the same figure for the stand-ins alone; it fails
   above 183 KiB and warns above 120 KiB. ``--leak-frames N`` adds the leak check: the live
   heap (after ``gc.collect()``) sampled along an N-frame run, reported as bytes per frame.
"""
import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from tools import deploy

REPO = Path(__file__).resolve().parents[1]
STUBS = REPO / "tools" / "mpstubs"
MICROPYTHON = Path(sys.executable).parent / "micropython"
PROFILES = ("4.4", "4.6")
KIB = 1024
HEAP_LIMIT = 183 * KIB          # OMV_HEAP_SIZE of NICLAV v4.3.3-v4.4.2 (openmv_api.md s7)
HEAP_AIM = 120 * KIB            # what leaves room for a user's own code
FB_SIZE = 400 * KIB             # OMV_FB_SIZE
FB_ALLOC = {"4.4": 100 * KIB, "4.6": 76 * KIB}   # OMV_FB_ALLOC_SIZE (76K from v4.5.6)
#: Flash filesystem: the QSPI block device of openmv/micropython
#: ports/stm32/boards/ARDUINO_NICLA_VISION/mpconfigboard.h, MICROPY_HW_SPIFLASH_SIZE_BITS
#: (88 Mibit = 11 MiB of the 16 MiB chip; 4 MiB romfs and 1 MiB WiFi/BT firmware reserved).
FLASH_FS = 88 * 1024 * 1024 // 8
CLUSTER = 4096
FRAME = (240, 160)              # HQVGA grayscale, one byte per pixel
#: Terrain features contract 1 accepts (docs/model_contract.md); used only to make a sidecar of
#: a model the firmware rejects acceptable for the memory run, so the terrain path is measured.
PROJECT_FEATURES = {
    "sample_rate": 16000, "n_fft": 512, "hop": 160, "n_mels": 20, "n_mfcc": 13, "fmin": 0,
    "fmax": 8000, "window": 1000, "pre_trigger": 64, "mel": "htk-linear-hz", "log": "10log10",
    "dct": "ortho", "standardise": {"mean": [0.0] * 13, "std": [1.0] * 13}}


class Budget:
    """Rows of the one table, and whether any is over its limit."""

    def __init__(self):
        self.rows = []
        self.failed = []
        self.notes = []

    def add(self, section, item, value, limit="", ok=True, note=""):
        self.rows.append((section, item, value, limit, "ok" if ok else "OVER", note))
        if not ok:
            self.failed.append("%s: %s %s (limit %s) %s" % (section, item, value, limit, note))

    def render(self):
        head = ("check", "item", "value", "limit", "", "note")
        rows = [head] + [tuple(str(c) for c in r) for r in self.rows]
        width = [max(len(r[i]) for r in rows) for i in range(5)]
        lines = []
        for r in rows:
            lines.append("  ".join(r[i].ljust(width[i]) for i in range(5)) + "  " + r[5])
            if r is head:
                lines.append("-" * (sum(width) + 10))
        return "\n".join(lines)


def kb(n):
    return "%.1f kB" % (n / KIB)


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
    if meta.get("features") == PROJECT_FEATURES or (
            meta.get("features", {}).get("sample_rate") == 16000
            and meta["features"].get("mel") == "htk-linear-hz"):
        return None
    meta["features"] = PROJECT_FEATURES
    path.write_text(json.dumps(meta))
    return "terrain sidecar %s given contract-1 features for this run" % meta["model"]


# -- 4. heap run -------------------------------------------------------------------------
class Run:
    """One board run on the unix port: report, messages sent, error with its source line."""

    def __init__(self, heap, rc, report, stderr, messages):
        self.heap = heap
        self.rc = rc
        self.report = report or {}
        self.stderr = stderr
        self.messages = messages
        self.loop_faults = sorted({m.fault_text for m in messages
                                   if m.kind == "status" and m.loop_errors})
        self.loop_errors = max([m.loop_errors for m in messages if m.kind == "status"] or [0])

    @property
    def clean(self):
        return self.rc == 0 and not self.report.get("error") and not self.loop_errors \
            and self.report.get("frames", 0) > 0

    def count(self, kind):
        return sum(1 for m in self.messages if m.kind == kind)

    def failure(self):
        """The failing allocation and the board source line it came from, as one message."""
        if self.report.get("error") or self.rc:
            text = self.report.get("error") or (self.stderr.strip().splitlines() or
                                                ["exit status %d" % self.rc])[-1]
            where = re.findall(r'File "([^"]+)", line (\d+)', self.stderr)
            board = [w for w in where if not w[0].startswith("/.stubs")]
            line = ""
            if board:
                f, n = board[-1]
                line = " at %s:%s" % (f.lstrip("/"), n)
            return "%s%s" % (text, line)
        if self.loop_errors:
            return "%d loop error(s): %s" % (self.loop_errors, "; ".join(self.loop_faults))
        return "no frame processed"


def compile_stubs(out):
    """The stand-ins as bytecode .mpy in ``out``: importing them then costs no compiler heap."""
    out = Path(out)
    for src in STUBS.rglob("*.py"):
        rel = src.relative_to(STUBS)
        dst = out / rel.with_suffix(".mpy" if src.name != "boot.py" else ".py")
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.name == "boot.py":
            dst.write_bytes(src.read_bytes())
            continue
        proc = subprocess.run([str(deploy.MPY_CROSS[0]), "-s", "/.stubs/" + rel.as_posix(),
                               "-o", str(dst), str(src)],
                              capture_output=True, text=True)
        if proc.returncode:
            raise deploy.DeployError("mpy-cross %s: %s" % (src, proc.stderr.strip()))
    return out


def run_board(flash, profile, heap, frames, facts, impact_blocks=20, leak_every=0, stubs=STUBS):
    from tools.pawlink.decoder import Decoder

    with tempfile.TemporaryDirectory() as ctl:
        Path(ctl, "control.json").write_text(json.dumps({
            "frames": frames, "impact_blocks": impact_blocks, "leak_every": leak_every,
            "models": facts}))
        proc = subprocess.run(
            [str(MICROPYTHON), "-X", "heapsize=%d" % heap, str(stubs / "boot.py"),
             str(stubs / profile), str(stubs / "common"), ctl],
            cwd=flash, capture_output=True, text=True, timeout=600)
        report = None
        for line in proc.stdout.splitlines():
            if line.startswith("PAW-REPORT "):
                report = json.loads(line[len("PAW-REPORT "):])
        usb = Path(ctl, "usb.bin")
        messages = Decoder().feed(usb.read_bytes(), final=True) if usb.exists() else []
    return Run(heap, proc.returncode, report, proc.stderr, messages)


def probe_flash(tmp, modules):
    """A flash image whose main.py only imports the stand-ins ``modules``: their own heap."""
    probe = Path(tmp) / "probe"
    probe.mkdir(exist_ok=True)
    imports = "".join("import %s\n" % m for m in sorted(set(modules) | {"sensor"}))
    (probe / "main.py").write_text(
        imports + "import sensor\nsensor.reset()\nsensor.set_pixformat(sensor.GRAYSCALE)\n"
        "sensor.set_framesize(sensor.HQVGA)\nwhile True:\n    sensor.snapshot()\n")
    return probe


def min_heap(flash, profile, frames, facts, high, stubs):
    """Smallest heapsize (1 KiB steps, <= high) with a clean run, and the run at ``high``."""
    top = run_board(flash, profile, high, frames, facts, stubs=stubs)
    if not top.clean:
        return None, top
    lo, hi = 0, high // KIB
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if run_board(flash, profile, mid * KIB, frames, facts, stubs=stubs).clean:
            hi = mid
        else:
            lo = mid
    return hi * KIB, top


def check_heap(budget, flash, tmp, profile, frames, facts, stubs):
    """Row of the peak GC heap of one profile; the failing allocation when it does not fit."""
    first = run_board(flash, profile, 4 * HEAP_LIMIT, 2, facts, stubs=stubs)
    probe = probe_flash(tmp, first.report.get("stubs", []))
    stub_need, _ = min_heap(probe, profile, 2, facts, HEAP_LIMIT, stubs)
    fit = run_board(flash, profile, HEAP_LIMIT + stub_need, frames, facts, stubs=stubs)
    name = "peak, profile %s" % profile
    if not fit.clean and "MemoryError" not in fit.failure():
        budget.add("GC heap", name, "run failed", kb(HEAP_LIMIT), False, fit.failure())
        return fit
    high = HEAP_LIMIT + stub_need if fit.clean else 2 * HEAP_LIMIT + stub_need
    need, top = min_heap(flash, profile, frames, facts, high, stubs)
    peak = None if need is None else need - stub_need - top.report.get("fb_shadow", 0)
    if fit.clean:
        note = "%d frames, %d impacts -> %d force, %d terrain msgs; stand-ins %s excluded" % (
            fit.report["frames"], fit.report["impacts"], fit.count("force"),
            fit.count("terrain"), kb(stub_need))
    else:
        note = "at %s: %s" % (kb(HEAP_LIMIT), fit.failure())
    value = kb(peak) if peak is not None else "> %s" % kb(2 * HEAP_LIMIT)
    budget.add("GC heap", name, value, kb(HEAP_LIMIT), fit.clean and peak <= HEAP_LIMIT, note)
    if fit.clean and peak > HEAP_AIM:
        budget.notes.append("profile %s heap peak %s is above the %s aim" %
                            (profile, kb(peak), kb(HEAP_AIM)))
    return fit


def leak_slope(flash, profile, frames, facts, stubs, samples=50):
    """Least-squares slope (bytes/frame) of the live heap over a ``frames``-frame run."""
    every = max(1, frames // samples)
    run = run_board(flash, profile, 2 * HEAP_LIMIT, frames, facts, leak_every=every,
                    stubs=stubs)
    ys = run.report.get("leak", [])[2:]     # skip start-up: first lazy allocations
    if not run.clean or len(ys) < 3:
        return None, run
    xs = [every * (i + 3) for i in range(len(ys))]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    return slope, run


# -- 3. frame buffer ----------------------------------------------------------------------
def check_fb(budget, profile, facts, sidecars_dir, loads_to_fb):
    frame = FRAME[0] * FRAME[1]
    force = json.loads((Path(sidecars_dir) / "force.json").read_text()) \
        if (Path(sidecars_dir) / "force.json").is_file() else None
    resized = 0
    if force:
        r = force["input"]["resize"]
        resized = r["width"] * r["height"]
    on_fb = sum(f["len"] for f in facts.values()) if loads_to_fb else 0
    arena = max([f["arena"] + 1024 for f in facts.values()] or [0]) if profile == "4.4" else 0
    stack = resized + on_fb + arena
    capacity = FB_ALLOC[profile] + FB_SIZE - frame
    budget.add("frame buffer", "frame 240x160 gray, profile %s" % profile, kb(frame),
               kb(FB_SIZE), frame <= FB_SIZE)
    budget.add("frame buffer", "fb_alloc, profile %s" % profile, kb(stack), kb(capacity),
               stack <= capacity,
               "resized input %d B + models on FB %d B + TFLM arena %d B%s" % (
                   resized, on_fb, arena, "" if profile == "4.4" else " (arena on GC heap)"))


def loads_models_to_fb(board):
    """Whether board code asks for load_to_fb=True (backend.py)."""
    return any("load_to_fb=True" in p.read_text() for p in (Path(board) / "lib").glob("*.py"))


def measure(board=None, models=None, frames=430, leak_frames=0, profiles=PROFILES, out=print):
    """Build the whole budget; return the :class:`Budget`."""
    board = Path(board or REPO / "board")
    budget = Budget()
    with tempfile.TemporaryDirectory() as tmp:
        check_compile(budget, board, tmp)
        files_py = deploy.stage(Path(tmp) / "flash", board=board, models=models)
        check_flash(budget, files_py, "as .py")
        files_mpy = deploy.stage(Path(tmp) / "flash_mpy", board=board, models=models, mpy=True)
        check_flash(budget, files_mpy, "lib as .mpy")
        flash = Path(tmp) / "flash"
        facts = model_facts(flash)
        for name, f in sorted(facts.items()):
            budget.add("model", name, "%d B file" % f["len"], "",
                       note="TFLM arena %d B; input %s" % (f["arena"], f["input_shape"]))
        to_fb = loads_models_to_fb(board)
        for profile in profiles:
            check_fb(budget, profile, facts, flash / "models", to_fb)
        note = acceptable_terrain(flash)
        if note:
            budget.notes.append(note)
        stubs = compile_stubs(Path(tmp) / "stubs")
        for profile in profiles:
            out("heap run, profile %s ..." % profile, file=sys.stderr)
            check_heap(budget, flash, tmp, profile, frames, facts, stubs)
        if leak_frames:
            for profile in profiles:
                out("leak run, profile %s, %d frames ..." % (profile, leak_frames),
                    file=sys.stderr)
                slope, run = leak_slope(flash, profile, leak_frames, facts, stubs)
                if slope is None:
                    budget.add("leak", "profile %s" % profile, "run failed", "", False,
                               run.failure())
                else:
                    budget.add("leak", "profile %s, %d frames" % (profile, leak_frames),
                               "%+.3f B/frame" % slope, "< 0.5 B/frame", abs(slope) < 0.5,
                               "live heap %d..%d B" % (min(run.report["leak"][2:]),
                                                       max(run.report["leak"][2:])))
    return budget


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.budget", description=__doc__.split("\n")[0])
    ap.add_argument("--board", default=str(REPO / "board"), help="board folder (main.py, lib/)")
    ap.add_argument("--models", default=str(REPO / "models"), help="models folder")
    ap.add_argument("--frames", type=int, default=430, help="camera frames per heap run")
    ap.add_argument("--leak-frames", type=int, default=3000,
                    help="frames of the leak run (0: skip; docs/budget.md: 100000 in bench)")
    ap.add_argument("--profile", choices=PROFILES, action="append", help="only this profile")
    args = ap.parse_args(argv)
    try:
        budget = measure(args.board, args.models, args.frames, args.leak_frames,
                         tuple(args.profile or PROFILES))
    except deploy.DeployError as e:
        print("budget: error: %s" % e, file=sys.stderr)
        return 2
    print(budget.render())
    for note in budget.notes:
        print("note: " + note)
    if budget.failed:
        print("\nbudget: FAILED\n  " + "\n  ".join(budget.failed), file=sys.stderr)
        return 1
    print("\nbudget: all within limits")
    return 0


if __name__ == "__main__":
    sys.exit(main())
