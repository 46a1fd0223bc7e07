"""The GC heap checks of the budget: board code on the real MicroPython interpreter (unix
port) with the stand-ins of ``tools/mpstubs/<profile>`` (``tools/budget.py``, check 4):
one run (:func:`run_board`), the smallest heap it passes in (:func:`min_heap`), the rows of
a profile (:func:`check_heap`) and the leak slope (:func:`leak_slope`)."""
import ast
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from host_emulator import profiles as P
from tools import deploy
from tools.budget_table import KIB, PROFILES, kb, limits

REPO = Path(__file__).resolve().parents[1]
STUBS = REPO / "tools" / "mpstubs"
MICROPYTHON = Path(sys.executable).parent / "micropython"
AIM = 2 / 3                     # a note above this share of the GC pool (120 kB of 183 on 4.4)
#: Stand-in facts (tools/mpstubs/<profile>/_profile.py) and the profile field each must equal.
STUB_FACTS = {"VERSION": "version", "ULAB_VERSION": "ulab_version",
              "ULAB_MAX_DIMS": "ulab_max_dims", "SCALE_KWONLY": "scale_kwonly",
              "AUDIO_KWONLY": "audio_kwonly", "AUDIO_SAMPLES_KWARG": "audio_samples_kwarg",
              "SPECTROGRAM_KWARGS": "ulab_spectrogram_kwargs", "ML_LOAD_TO_FB": "ml_load_to_fb"}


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
        # a start-up fault (a model that did not load, say) leaves the loop running without it
        self.faults = sorted({m.fault_text for m in messages
                              if m.kind == "status" and m.faults and m.fault_text})

    @property
    def silent(self):
        """Firmware that said hello but sent no status: every pass failed before its status
        (the loop counts such errors, but only a status message carries the count)."""
        return self.count("hello") > 0 and self.count("status") == 0 \
            and self.report.get("frames", 0) > 60

    @property
    def clean(self):
        return self.rc == 0 and not self.report.get("error") and not self.loop_errors \
            and self.report.get("frames", 0) > 0 and not self.silent and not self.faults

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
        if self.faults:
            return "firmware fault: %s" % "; ".join(self.faults)
        if self.silent:
            return "no status message in %d frames (every loop pass failed?)" % \
                self.report["frames"]
        return "no frame processed"


def check_stub_profiles(stubs=STUBS):
    """The stand-ins' ``_profile.py`` facts must equal host_emulator/profiles.py (one source)."""
    for name in PROFILES:
        path = Path(stubs) / name / "_profile.py"
        if not path.is_file():
            raise deploy.DeployError("%s: missing (profile %s has no stand-ins)" % (path, name))
        found = {}
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
                found[node.targets[0].id] = ast.literal_eval(node.value)
        prof = P.get(name)
        for key, field in STUB_FACTS.items():
            want = getattr(prof, field)
            if found.get(key) != want:
                raise deploy.DeployError("%s: %s = %r, host_emulator/profiles.py %s.%s = %r"
                                         % (path.relative_to(REPO) if path.is_relative_to(REPO)
                                            else path, key, found.get(key), name, field, want))


def compile_stubs(out):
    """The stand-ins as bytecode .mpy in ``out``: importing them then costs no compiler heap."""
    check_stub_profiles()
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


def run_board(flash, profile, heap, frames, facts, impact_blocks=20, leak_every=0, stubs=STUBS,
              layout=None):
    """One run of ``flash`` on the unix port at ``heap`` bytes; ``layout`` carves the heap
    (``tools/mpstubs/boot.py``: ``{"areas": [...]}`` or ``{"chop": n}``)."""
    from tools.pawlink.decoder import Decoder

    with tempfile.TemporaryDirectory() as ctl:
        Path(ctl, "control.json").write_text(json.dumps({
            "frames": frames, "impact_blocks": impact_blocks, "leak_every": leak_every,
            "models": facts, "layout": layout}))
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
    probe.mkdir(parents=True, exist_ok=True)
    imports = "".join("import %s\n" % m for m in sorted(set(modules) | {"sensor"}))
    (probe / "main.py").write_text(
        imports + "import sensor\nsensor.reset()\nsensor.set_pixformat(sensor.GRAYSCALE)\n"
        "sensor.set_framesize(sensor.HQVGA)\nwhile True:\n    sensor.snapshot()\n")
    return probe


def bisect(passes, lo, hi):
    """Smallest n in (lo, hi] KiB with ``passes(n * KIB)``, given that ``hi`` passes."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if passes(mid * KIB):
            hi = mid
        else:
            lo = mid
    return hi * KIB


def min_heap(flash, profile, frames, facts, high, stubs, pool=None):
    """Smallest heapsize (1 KiB steps, <= high) with a clean run, and the run at ``high``.
    With ``pool`` (a report's ``pool``), a run passes only with the same weights in the v5.0
    UMA pool: otherwise a smaller heap would pass by pushing them off the heap."""
    def passes(run):
        return run.clean and (pool is None or run.report.get("pool") == pool)

    top = run_board(flash, profile, high, frames, facts, stubs=stubs)
    if not passes(top):
        return None, top
    need = bisect(lambda n: passes(run_board(flash, profile, n, frames, facts, stubs=stubs)),
                  0, high // KIB)
    return need, top


def check_heap(budget, flash, tmp, profile, frames, facts, stubs):
    """Rows of the GC heap of one profile: the peak against the whole pool, the run in the
    profile's split heap, and the largest block needed against the largest area. Returns the
    run at the profile's heap (its report says where the weights went)."""
    lim = limits(profile)
    total, largest = lim["heap"], lim["largest"]
    first = run_board(flash, profile, 4 * total, 2, facts, stubs=stubs)
    probe = probe_flash(tmp, first.report.get("stubs", []))
    stub_need, _ = min_heap(probe, profile, 2, facts, total, stubs)
    if stub_need is None:
        budget.add("GC heap", "stand-ins, profile %s" % profile, "run failed", kb(total),
                   False, "the stand-ins alone do not run", profile)
        return first
    split = len(lim["pools"]) > 1
    if split:       # the board's areas, and one more of the stand-ins' own share
        areas = list(lim["pools"]) + [stub_need]
        layout = {"areas": areas}
        fit = run_board(flash, profile, 2 * (total + stub_need), frames, facts, stubs=stubs,
                        layout=layout)
    else:
        fit = run_board(flash, profile, total + stub_need, frames, facts, stubs=stubs)
    name = "peak, profile %s" % profile
    if not fit.clean and "MemoryError" not in fit.failure():
        budget.add("GC heap", name, "run failed", kb(total), False, fit.failure(), profile)
        return fit
    high = 2 * total + stub_need
    need, top = min_heap(flash, profile, frames, facts, high, stubs,
                         fit.report.get("pool", {}) if fit.clean else None)
    peak = None if need is None else need - stub_need - top.report.get("fb_shadow", 0)
    note = "%d frames, %d impacts -> %d force, %d terrain msgs; stand-ins %s excluded" % (
        top.report.get("frames", 0), top.report.get("impacts", 0), top.count("force"),
        top.count("terrain"), kb(stub_need))
    value = kb(peak) if peak is not None else "> %s" % kb(2 * total)
    ok = peak is not None and peak <= total
    if not ok:
        note = "at %s: %s" % (kb(total), fit.failure()) if not fit.clean else \
            "at %s: %s" % (kb(high), top.failure()) if peak is None else note
    budget.add("GC heap", name, value, kb(total), ok, note, profile)
    if ok and peak > AIM * total:
        budget.notes.append("profile %s heap peak %s is above %d %% of its %s GC pool" %
                            (profile, kb(peak), round(100 * AIM), kb(total)))
    # the run at the board's heap (split areas or the one heap): what the firmware meets there
    where = "%s split heap" % "+".join("%dK" % (b // KIB) for b in lim["profile"].heap_blocks) \
        if split else "%s heap" % kb(total)
    budget.add("GC heap", "runs in the %s, profile %s" % (where, profile),
               "runs" if fit.clean else "fails", "MemoryError-free", fit.clean,
               ("%d frames, %d force, %d terrain msgs" % (fit.report.get("frames", 0),
                fit.count("force"), fit.count("terrain"))) if fit.clean
               else "at the board's sizes: %s" % fit.failure(), profile)
    # largest contiguous block: the heap carved into areas of n bytes (fences between), as
    # much heap again as the contiguous run needed, so that only the area size can fail
    big = 2 * (need or high) + 64 * KIB

    def passes(n):      # clean, and the weights where they are at the board's heap (v5.0
        # would otherwise put what does not fit in the pool and pass)
        run = run_board(flash, profile, big + 2 * n, frames, facts, stubs=stubs,
                        layout={"chop": n})
        return run.clean and run.report.get("pool") == fit.report.get("pool")

    hi = min(2 * largest, need or 2 * largest) // KIB + 8
    if passes(hi * KIB):
        block = bisect(passes, 8, hi)
        budget.add("GC heap", "largest block needed, profile %s" % profile, kb(block),
                   kb(largest), block <= largest,
                   "smallest area size the run passes in, heap carved into such areas; "
                   "largest heap area %s" % kb(largest), profile)
    else:
        budget.add("GC heap", "largest block needed, profile %s" % profile,
                   "> %s" % kb(hi * KIB), kb(largest), False,
                   "does not run in areas of %s" % kb(hi * KIB), profile)
    weights = [(m, f["len"]) for m, f in sorted(facts.items())]
    if weights and not lim["profile"].ml_load_to_fb and lim["profile"].has_ml:
        pooled = fit.report.get("pool", {})
        on_heap = sum(-(-n // 32) * 32 + 31 for m, n in weights if m not in pooled)
        budget.add("GC heap", "model weights on the heap, profile %s" % profile, kb(on_heap),
                   kb(largest), True,
                   "ml.Model(path): no load_to_fb from v5.0.0 (modules/py_ml.c); align32 + 31 "
                   "B each%s" % ("; in the pool: " + ", ".join(sorted(pooled)) if pooled else ""),
                   profile)
    return fit


def leak_slope(flash, profile, frames, facts, stubs, samples=50):
    """Least-squares slope (bytes/frame) of the live heap over a ``frames``-frame run."""
    every = max(1, frames // samples)
    run = run_board(flash, profile, 2 * limits(profile)["heap"], frames, facts,
                    leak_every=every, stubs=stubs)
    ys = run.report.get("leak", [])[2:]     # skip start-up: first lazy allocations
    if not run.clean or len(ys) < 3:
        return None, run
    xs = [every * (i + 3) for i in range(len(ys))]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    return slope, run

