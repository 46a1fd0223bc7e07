"""The GC heap checks of the budget: board code on the real MicroPython interpreter (unix
port) with the stand-ins of ``tools/mpstubs/<profile>`` (``tools/budget.py``, check 4):
one run (:func:`run_board`), the lowest heap from which every KiB up to the board's passes
(:func:`clean_from`: the run is not monotone in the heap size, so a bisection, :func:`min_heap`,
can land in a hole), the rows of a profile (:func:`check_heap`) and the leak slope
(:func:`leak_slope`)."""
import ast
import json
import re
import subprocess
import sys
import tempfile
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from host_emulator import profiles as P
from tools import deploy
from tools.budget_table import KIB, PROFILES, kb, limits

REPO = Path(__file__).resolve().parents[1]
STUBS = REPO / "tools" / "mpstubs"
MICROPYTHON = Path(sys.executable).parent / "micropython"
AIM = 2 / 3                     # a note above this share of the GC pool (120 kB of 183 on 4.4)
# the unix port is 64-bit, the board 32-bit: its objects take more heap. The same firmware
# needed 1.315 x (pixel force model, 146.0 / 111.0 kB) and 1.332 x (tile-flow model, 192.7 /
# 144.7 kB bisected) on 4.4 of what it needs on the Cortex-M7 instrument (real ulab, 32-bit;
# docs/budget.md, "The port ratio"). A profile whose heap fails at the board's size is then run
# once at PORT_RATIO x it (rounded down from both): clean there, it passes, and the table says so.
PORT_RATIO = 1.30
#: The gate's window: the run must pass at every KiB from the board's heap down to this much
#: below it, so that a fragmentation hole just under the board's size fails (docs/budget.md).
MARGIN = 16 * KIB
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
        self.loop_faults = sorted({m.fault_text for m in messages      # ("": no text)
                                   if m.kind == "status" and m.loop_errors and m.fault_text})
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
    """Smallest n in (lo, hi] KiB with ``passes(n * KIB)``, given that ``hi`` passes. Right
    only for a monotone ``passes``; the board run is not one (:func:`clean_from`)."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if passes(mid * KIB):
            hi = mid
        else:
            lo = mid
    return hi * KIB


def first_failure(passes, heaps, workers=1):
    """``passes`` over ``heaps`` (descending), ``workers`` runs at a time, read in order: the
    last heap that passed before the first that failed, and that one (None for either when
    there is none). At most ``workers - 1`` runs past the first failure are wasted."""
    last, running = None, deque()
    with ThreadPoolExecutor(max(1, workers)) as pool:
        for n in heaps:
            running.append((n, pool.submit(passes, n)))
            while running and (len(running) >= workers or running[0][1].done()):
                n, job = running.popleft()
                if not job.result():
                    for _, rest in running:
                        rest.cancel()
                    return last, n
                last = n
        for n, job in running:
            if not job.result():
                return last, n
            last = n
    return last, None


def clean_from(passes, top, fine=MARGIN, step=1, workers=1):
    """Lowest heap N such that every heap from N up to ``top`` passes, scanning down from
    ``top``: ``top`` itself, then the KiB multiples below it, every KiB within ``fine`` bytes
    of ``top`` and every ``step`` KiB under that; a failure met between strides is refined
    KiB by KiB up to the pass above it. Returns ``(N, the failing heap under it)``; N is None
    when ``top`` fails. With ``step`` 1 every KiB from N to ``top`` passed; with more, a hole
    narrower than ``step`` KiB under the fine window can be stepped over (N then too low)."""
    under = (top - 1) // KIB
    heaps = [top] + [k * KIB for k in range(under, 0, -1)
                     if k * KIB >= top - fine or (under - k) % step == 0]
    last, fail = first_failure(passes, heaps, workers)
    if last is None or fail is None or last - fail <= KIB:
        return last, fail
    low, below = first_failure(passes, range(last - KIB, fail, -KIB), workers)
    return (last if low is None else low), (fail if below is None else below)


def window_holds(low, fail, top, margin=MARGIN):
    """Whether a scan's ``(low, fail)`` (:func:`clean_from` from ``top``) passed every heap it
    ran within ``margin`` bytes under ``top``: ``top`` and the KiB multiples down to
    ``top - margin``."""
    return low is not None and (fail is None or fail < top - margin)


def min_heap(flash, profile, frames, facts, high, stubs, pool=None, runs=None):
    """Smallest heapsize (1 KiB bisection, <= high) with a clean run, and the run at ``high``.
    With ``pool`` (a report's ``pool``), a run passes only with the same weights in the v5.0
    UMA pool: otherwise a smaller heap would pass by pushing them off the heap. ``runs``
    (heap -> Run) keeps every run made, for a scan to reuse."""
    runs = {} if runs is None else runs

    def passes(n):
        if n not in runs:
            runs[n] = run_board(flash, profile, n, frames, facts, stubs=stubs)
        return runs[n].clean and (pool is None or runs[n].report.get("pool") == pool)

    if not passes(high):
        return None, runs[high]
    return bisect(passes, 0, high // KIB), runs[high]


def check_heap(budget, flash, tmp, profile, frames, facts, stubs, margin=MARGIN, step=1,
               workers=1):
    """Rows of the GC heap of one profile: the heap from which every KiB up to the board's
    passes (a downward scan, :func:`clean_from`; with the bisected figure) against the whole
    pool, the run at every KiB within ``margin`` under the board's heap, the run in the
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
    board = total + stub_need   # the board's heap and the stand-ins' own share, one area
    runs = {}
    if split:       # the board's areas, and one more of the stand-ins' own share
        areas = list(lim["pools"]) + [stub_need]
        layout = {"areas": areas}
        fit = run_board(flash, profile, 2 * (total + stub_need), frames, facts, stubs=stubs,
                        layout=layout)
    else:
        fit = runs[board] = run_board(flash, profile, board, frames, facts, stubs=stubs)
    name = "heap clean from, profile %s" % profile
    unscaled = ""
    if not split and not fit.clean and "MemoryError" in fit.failure():
        # the 64-bit port's larger objects (PORT_RATIO): judged at the board's heap x the
        # ratio, every row, and the table says so
        wide = stub_need + int(total * PORT_RATIO)
        trial = run_board(flash, profile, wide, frames, facts, stubs=stubs)
        if trial.clean:
            budget.notes.append(
                "profile %s: fails at the board's %s on the 64-bit unix port (%s), runs at x %.2f"
                " (%s): judged with the port ratio (docs/budget.md); the Cortex-M7 instrument "
                "judges this profile (python -m tools.armsim.heap)"
                % (profile, kb(total), fit.failure(), PORT_RATIO, kb(wide - stub_need)))
            # one block is the same bytes on either port: the largest area is not scaled, and
            # a block too large for it fails with what the board's heap said
            unscaled = "; at the board's %s: %s" % (kb(total), fit.failure())
            total = int(total * PORT_RATIO)
            board = total + stub_need
            fit = runs[board] = trial
            name += " (x %.2f port ratio)" % PORT_RATIO
    if not fit.clean and "MemoryError" not in fit.failure():
        budget.add("GC heap", name, "run failed", kb(total), False, fit.failure(), profile)
        return fit
    pool = fit.report.get("pool", {}) if fit.clean else None
    high = 2 * total + stub_need
    need, top = min_heap(flash, profile, frames, facts, high, stubs, pool, runs)

    def clean_at(n):
        if n not in runs:
            runs[n] = run_board(flash, profile, n, frames, facts, stubs=stubs)
        return runs[n].clean and (pool is None or runs[n].report.get("pool") == pool)

    low, fail = clean_from(clean_at, board, margin, step, workers)
    shadow = top.report.get("fb_shadow", 0)
    bisected = "bisection %s" % (kb(need - stub_need - shadow) if need is not None else
                                 "> %s (at %s: %s)" % (kb(2 * total), kb(high), top.failure()))
    at = runs.get(board, top)
    if low is None:
        value, ok = "fails at %s" % kb(total), False
        note = "at the board's %s: %s; %s" % (kb(total), runs[board].failure(), bisected)
    else:
        value, ok = kb(low - stub_need - shadow), True
        note = ("every %s from it up to the board's %s runs clean%s; %s; %d frames, %d "
                "impacts -> %d force, %d terrain msgs; stand-ins %s excluded" % (
                    "KiB" if step == 1 else "KiB within %s of the board's, every %d KiB under"
                    % (kb(margin), step), kb(total),
                    "" if fail is None else ", %s fails" % kb(fail - stub_need - shadow),
                    bisected, at.report.get("frames", 0), at.report.get("impacts", 0),
                    at.count("force"), at.count("terrain"), kb(stub_need)))
    budget.add("GC heap", name, value, kb(total), ok, note, profile)
    if ok and low - stub_need - shadow > AIM * total:
        budget.notes.append("profile %s heap clean from %s, above %d %% of its %s GC pool" %
                            (profile, kb(low - stub_need - shadow), round(100 * AIM),
                             kb(total)))
    # the gate's window: every KiB from the board's heap down to ``margin`` under it
    window = "%s-%s heap" % (kb(total - margin).split()[0], kb(total))
    inside = window_holds(low, fail, board, margin)
    budget.add("GC heap", "runs at every KiB of a %s, profile %s" % (window, profile),
               "runs" if inside else "fails", "MemoryError-free", inside,
               ("one area; %d runs" % sum(1 for n in runs if board - margin <= n <= board))
               if inside else hole(runs, board if low is None else fail, board,
                                   stub_need + shadow), profile)
    # the run at the board's heap (split areas or the one heap): what the firmware meets there
    where = "%s split heap" % "+".join("%dK" % (b // KIB) for b in lim["profile"].heap_blocks) \
        if split else "%s heap" % kb(total)
    budget.add("GC heap", "runs in the %s, profile %s" % (where, profile),
               "runs" if fit.clean else "fails", "MemoryError-free", fit.clean,
               ("%d frames, %d force, %d terrain msgs" % (fit.report.get("frames", 0),
                fit.count("force"), fit.count("terrain"))) if fit.clean
               else "at the board's sizes: %s" % fit.failure(), profile)
    if split and fit.clean and margin >= KIB:
        check_split_window(budget, flash, profile, frames, facts, stubs, areas, pool, margin,
                           workers, where, lim["profile"].heap_blocks)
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
                   "largest heap area %s%s" % (kb(largest), unscaled if block > largest else ""),
                   profile)
    else:
        budget.add("GC heap", "largest block needed, profile %s" % profile,
                   "> %s" % kb(hi * KIB), kb(largest), False,
                   "does not run in areas of %s%s" % (kb(hi * KIB), unscaled), profile)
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


def hole(runs, n, board, share):
    """The note of a failing run in the gate's window: where, how far under the board's heap
    (``board``, the stand-ins' ``share`` included), and the failure."""
    return "at %s (%s under the board's heap): %s" % (kb(n - share), kb(board - n),
                                                     runs[n].failure())


def check_split_window(budget, flash, profile, frames, facts, stubs, areas, pool, margin,
                       workers, where, blocks):
    """The gate's window in the split heap: the run with the largest area 1 KiB, 2 KiB, ...
    ``margin`` smaller (the other areas as on the board), each clean with the weights where
    they are at the board's sizes."""
    big = areas.index(max(areas[:-1]))

    def clean_less(k):
        less = list(areas)
        less[big] -= k * KIB
        run = run_board(flash, profile, 2 * sum(areas), frames, facts, stubs=stubs,
                        layout={"areas": less})
        fails[k] = run
        return run.clean and run.report.get("pool") == pool

    fails = {}
    _, fail = first_failure(clean_less, range(1, margin // KIB + 1), workers)
    area = "%dK" % (blocks[big] // KIB)
    budget.add("GC heap", "runs in the %s with 1-%d KiB less in the %s area, profile %s" % (
        where, margin // KIB, area, profile), "runs" if fail is None else "fails",
        "MemoryError-free", fail is None,
        "every KiB" if fail is None else "with %d KiB less: %s" % (fail, fails[fail].failure()),
        profile)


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

