"""The ulab (and ``utils``) calls the firmware makes under the emulator, by kind, size and site.

    python -m tools.armsim.firmware_calls [--profile 4.4] [--seconds 10] [--costs central]
        [--coverage]

Runs the walk of ``tools/benchmarks/firmware.py``'s ``frame_costs`` (the plain, impact and
status frames; ``--coverage`` also the walk with a tile-flow force model) and the MFCC window
of ``tests/test_fw_mfcc.py``'s harness with
``runtime.CostModel.ulab`` / ``.fft`` wrapped: each charge is recorded with its kind, units,
the board source line that made it and the device microseconds charged. Prints, per (site,
kind, units), calls and their share of the device time (``docs/device_time.md``, "The
firmware's calls at their sizes").
"""
import argparse
import collections
import linecache
import os
import sys

from host_emulator import cost_model

BOARD = os.sep + "board" + os.sep


def _site():
    """``(site, function)`` of the board line that made the charge: ``"file:line code"`` and
    the board function it is in (``("?", "?")`` outside board code, e.g. a test harness)."""
    f = sys._getframe(2)
    while f is not None:
        name = f.f_code.co_filename
        if BOARD in name or "paw-bench-" in name:      # board/ or the staged flash
            line = linecache.getline(name, f.f_lineno).strip()
            return ("%s:%d %s" % (os.path.basename(name), f.f_lineno, line[:70]),
                    f.f_code.co_name)
        f = f.f_back
    return "?", "?"


class Recorder:
    """Wraps ``CostModel.ulab`` and ``CostModel.fft`` while active (a context manager)."""

    def __init__(self):
        self.rows = collections.defaultdict(lambda: [0, 0.0])    # key -> [calls, us]
        self.functions = {}                                      # site -> board function

    def add(self, kind, units, calls, us):
        site, function = _site()
        self.functions[site] = function
        row = self.rows[(site, kind, units, calls)]
        row[0] += 1
        row[1] += us

    def __enter__(self):
        self._ulab, self._fft = cost_model.CostModel.ulab, cost_model.CostModel.fft
        rec, ulab, fft = self, self._ulab, self._fft

        def wrapped_ulab(model, n_elements, calls=1, kind="binary"):
            us = ulab(model, n_elements, calls, kind)
            rec.add(kind, n_elements, calls, us)
            return us

        def wrapped_fft(model, n_points, imaginary=False):
            us = fft(model, n_points, imaginary)
            rec.add("fft" + ("+fft_im" if imaginary else ""), n_points, 1, us)
            return us
        cost_model.CostModel.ulab, cost_model.CostModel.fft = wrapped_ulab, wrapped_fft
        return self

    def __exit__(self, *exc):
        cost_model.CostModel.ulab, cost_model.CostModel.fft = self._ulab, self._fft
        return False


def walk(profile, seconds, costs):
    from tools.benchmarks import firmware as bench
    with Recorder() as rec:
        busy, kind, _, _, _ = bench.frame_costs(profile, seconds, costs)
    return rec, len(busy)


def tile_flow_walk(profile, seconds, costs):
    """The walk with a tile-flow force model (``tools/benchmarks/tile_flow.py``: the fixture
    model under a tile-flow sidecar), its reference retaken every 43 frames as REQ_TARE does:
    the estimator's frames, its reference frames and the reference's completion."""
    from tools.benchmarks import tile_flow
    with Recorder() as rec:
        busy, _, _, _, _ = tile_flow.frame_costs(profile, seconds, costs, tare_every=43)
    return rec, len(busy)


def window(profile, costs):
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))
    from tests.test_fw_mfcc import window_device_ms
    with Recorder() as rec:
        ms = window_device_ms(profile, costs)
    return rec, ms


# Board functions that run before the first frame (tables and buffers made once): their calls
# are on no deadline path, so their shapes need no instrument row of their own.
BOOT_FUNCTIONS = frozenset(("<module>", "__init__", "mel_blocks", "_band", "hann",
                            "dct_matrix", "vector_input"))     # (backend: the model's input)
# Calls whose units the data decide, not the code (the detector's chunks past the refractory
# time, 1..16): covered by measured cases of the kind at or below and at or above the call's
# units. (The audio ring's copy across its wrap was one, 1..999 samples a side, until it went
# by bytes.)
DATA_SIZED = frozenset((("detector.py", "_scan"), ("detector.py", "_quiet")))


def measured_shapes(profile):
    """{(kind, units, calls): [case, ...]}: what each instrument case with a fresh-heap row in
    ``tools/armsim/costs_<profile>.json`` is charged as (``case_charges``)."""
    import json
    from tools.armsim import cases
    with open(os.path.join(os.path.dirname(__file__), "costs_%s.json" % profile)) as f:
        rows = json.load(f)["clean_ops"]
    shapes = collections.defaultdict(list)
    for name, *_ in cases.CLEAN_CASES:
        if name in rows:
            for key in case_charges(profile, name):
                shapes[key].append(name)
    return shapes


def coverage(profile, seconds=3.0):
    """The firmware's run-time ulab calls (a walk of ``seconds`` device-s with the shipped
    models, the same walk with a tile-flow force model, and an MFCC window; not those of
    ``BOOT_FUNCTIONS``) with the instrument cases that measure each: a list of
    ``(site, function, kind, units, calls, cases)``, ``cases`` empty when none does. A call is
    covered by a case charged as the same kind, units and calls; one of ``DATA_SIZED`` by
    cases of its kind and calls on both sides of its units."""
    shapes = measured_shapes(profile)
    sizes = collections.defaultdict(list)
    for (kind, units, calls), names in shapes.items():
        sizes[(kind, calls)].extend((units, n) for n in names)
    out, seen = [], set()
    for rec in (walk(profile, seconds, "central")[0], window(profile, "central")[0],
                tile_flow_walk(profile, seconds, "central")[0]):
        for (site, kind, units, calls) in rec.rows:
            function = rec.functions[site]
            if function in BOOT_FUNCTIONS or site == "?" or (site, kind, units) in seen:
                continue
            seen.add((site, kind, units))
            names = list(shapes.get((kind, units, calls), ()))
            if not names and (site.split(":")[0], function) in DATA_SIZED:
                have = sizes.get((kind, calls), ())
                below = [n for u, n in have if u <= units]
                above = [n for u, n in have if u >= units]
                if below and above:
                    names = [below[0], above[0]]
            out.append((site, function, kind, units, calls, names))
    return out


def report(rec, per, label):
    total = sum(us for _, us in rec.rows.values())
    print("== %s: %.1f us of ulab charges%s"
          % (label, total / per, " per frame" if per > 1 else ""))
    for (site, kind, n, _), (count, us) in sorted(rec.rows.items(), key=lambda kv: -kv[1][1]):
        print("%9.3f us %8.2f calls  %-14s n=%-6d %s" % (us / per, count / per, kind, n, site))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.armsim.firmware_calls")
    ap.add_argument("--profile", default="4.4")
    ap.add_argument("--seconds", type=float, default=10)
    ap.add_argument("--costs", default="central")
    ap.add_argument("--coverage", action="store_true",
                    help="also list each run-time call with the instrument cases measuring it")
    a = ap.parse_args(argv)
    rec, frames = walk(a.profile, a.seconds, a.costs)
    report(rec, frames, "walk %s, %g device-s, %d frames" % (a.profile, a.seconds, frames))
    rec, ms = window(a.profile, a.costs)
    report(rec, 1, "MFCC window %s (%.3f ms; the harness's MFCC() and samples included)"
           % (a.profile, ms))
    if a.coverage:
        rows = coverage(a.profile, min(a.seconds, 3.0))
        print("== run-time calls and the instrument cases that measure them (%d calls, %d "
              "without)" % (len(rows), sum(1 for r in rows if not r[5])))
        for site, function, kind, units, calls, names in rows:
            print("%-14s n=%-5d %-60s %s" % (kind, units, site[:60],
                                            ", ".join(names[:2]) or "-- NO CASE"))


if __name__ == "__main__":
    sys.exit(main())


def case_charges(profile, name):
    """What the emulator charges one iteration of instrument case ``name`` (its statement):
    ``(line classes per iteration net of the loop's, {(kind, units): calls})``, by running the
    case's factory on the emulator's ulab with the charges recorded (run(3) less run(1))."""
    from host_emulator import runtime
    from tools.armsim import host_cases
    src = host_cases.case_sources()[name]
    runtime.set_device(runtime.Device(profile, costs="instructions"))
    ns = host_cases._namespace()
    exec(compile(src, host_cases.FILENAME, "exec"), ns)
    run = ns["_mk"]()
    counts = []
    for n in (1, 3):
        with Recorder() as rec:
            run(n)
        c = collections.Counter()
        for (_, kind, units, calls), (count, _) in rec.rows.items():
            c[(kind, units, calls)] += count
        counts.append(c)
    kinds = {k: (counts[1][k] - counts[0][k]) / 2 for k in set(counts[0]) | set(counts[1])}
    return {k: v for k, v in kinds.items() if v}


def model_instructions(profile, name, costs, table=None):
    """The emulator's instructions for one iteration of case ``name`` under cost set
    ``costs`` (central or pessimistic kinds; the line at the committed weights, net of the
    loop as the instrument's rows are), from ``host_emulator/costs/<profile>.json``."""
    from tools.armsim import fit, host_cases, measure
    data = table or cost_model.cost_data(profile)
    weights = data["lines"]["instructions_per_class"]
    sources = host_cases.case_sources()
    feats = {n: host_cases.per_iteration(sources[n]) for n in (name, measure.LOOP_BASE)}
    line = fit._line_model(name, weights, {name: {"kind": measure.NET}}, dict(
        feats, loop_for=feats[measure.LOOP_BASE]))
    kinds = data["kinds"][costs]
    total = line
    for (kind, units, calls), times in case_charges(profile, name).items():
        if kind.startswith("fft"):
            raise ValueError("model_instructions: %s charges an FFT (use CostModel.fft)" % name)
        total += times * kind_instructions(kinds, kind, units, calls)
    return total


def kind_instructions(kinds, kind, units, calls=1):
    """Instructions ``runtime.CostModel.ulab`` charges (its rule: ``fixed + per x units``, at
    least the kind's ``at`` measurement for one call of those units; a kind the table lacks
    as its ``cost_model.KIND_FALLBACK``, else ``binary``)."""
    k = kinds.get(kind) or kinds.get(cost_model.KIND_FALLBACK.get(kind), kinds["binary"])
    n = calls * k["fixed"] + units * k["per"]
    at = k.get("at", {}).get(str(units))
    if calls == 1 and at is not None:
        n = max(n, at)
    return n
