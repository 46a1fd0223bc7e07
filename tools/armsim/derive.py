"""Derive the emulator's cost table from the instrument's measurements.

    python -m tools.armsim.derive [--profile 4.4 4.6 5.0] [--pystone PATH]

Reads ``tools/armsim/costs_<profile>.json`` (``measure.py``: instructions per operation on
the Cortex-M7 instrument) and writes ``host_emulator/costs/<profile>.json``, the data file
``runtime.CostModel`` reads. Three steps, each recorded in the output with its inputs:

1. **Lines.** Every interpreted-line case of the instrument (guest_bench's hand-written ones
   and ``cases.LINE_CASES``) is run here in CPython under a tracer that counts, per iteration,
   what the emulator's line tracer will charge (``host_emulator.bytecode_cost``: operation
   classes of each line event's run, plus one ``pycall`` per Python call). Instructions per
   class are the non-negative least-squares fit of those counts to the instrument's counts.
2. **ulab and other C calls.** For each kind of call (``KINDS``), the instrument's count minus
   what the line model already charges for the case's statement is fitted as
   ``fixed + per * units`` (units: elements, multiply-accumulates, FFT point-stages...).
3. **Cycles.** Instructions become time at 400 MHz with a cycles-per-instruction factor per
   class of code (``CPI``): interpreter (lines, call overheads, allocation, the collector)
   and kernel (ulab's per-element loops), central and pessimistic, each from a published
   board figure (sources below and in the output).

The cases as CPython runs them are in ``host_cases.py``, the fits in ``fit.py``, the CPI in
``cpi.py``; here, what the instrument cannot measure and the table written. TFLM stays fitted
to the paper's Table I (no other board source of truth exists); image scaling, USB and audio
conversion keep their literature estimates (``FITTED``/``LITERATURE``).
"""
import argparse
import json
import os
import sys

from host_emulator import runtime
from tools.armsim.cpi import cpi_table
from tools.armsim.fit import checks, fit_kinds, fit_lines
from tools.armsim.host_cases import NullCost, case_sources, per_iteration

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
OUT_DIR = os.path.join(ROOT, "host_emulator", "costs")
CPU_HZ = 400e6

# Not measured on the instrument (no OpenMV C modules there): fitted to the paper, or estimates.
FITTED = {
    "tflm_invoke_us": {"value": 118.0, "source": "terrain inference ~0.13 ms for 560 MACs and no "
                       "image (paper, on-board computation); TFLM is not on the instrument"},
    "tflm_mac_us": {"value": 0.0215, "source": "least-squares fit of the paper's Table I, 30x45 "
                    "rows: force pass = 391 us + 0.0215 us per MAC (residuals < 9 us)"},
    "tensor_pixel_us": {"value": 0.18, "source": "the rest of Table I's 391 us fixed part: the "
                        "bilinear image-to-tensor draw of 1350 pixels (~250 us)"},
}
LITERATURE = {
    "image_pixel_us": {"value": 0.0125, "source": "nearest-neighbour scale, ~5 cycles per output "
                       "pixel at 400 MHz (estimate; OpenMV's imlib is not on the instrument)"},
    "byte_copy_us": {"value": 0.002, "source": "memcpy, ~1 cycle per byte (estimate)"},
    "usb_byte_us": {"value": 0.09, "source": "USB full speed, ~11 MB/s (optimistic estimate)"},
    "sample_us": {"value": 0.02, "source": "DFSDM result to int16 in the audio task, per sample "
                  "(estimate)"},
}



# fragmented-heap figure is the fresh-heap one times the ratio the same case shows on 4.6
# (the same interpreter; the penalty is gc_alloc's scan, not ulab's loops)
FRAGMENTATION_DONOR = {"4.4": "4.6"}


def _borrow_fragmentation(profile, table, bench):
    donor = FRAGMENTATION_DONOR.get(profile)
    if donor is None:
        return []
    with open(os.path.join(HERE, "costs_%s.json" % donor)) as f:
        other = json.load(f)
    done = []
    for name, v in table.get("clean_ops", {}).items():
        if name in table["ops"] or name not in other["ops"] or name not in other["clean_ops"]:
            continue
        ratio = (other["ops"][name]["instructions"]
                 / max(1, other["clean_ops"][name]["instructions"]))
        bench[name] = dict(v, instructions=round(v["instructions"] * max(1.0, ratio)))
        done.append(name)
    return done


def derive(profile):
    src = os.path.join(HERE, "costs_%s.json" % profile)
    with open(src) as f:
        table = json.load(f)
    ops = table["ops"]
    runtime.set_device(runtime.Device(profile, cost=NullCost()))
    feats = {}
    for name, text in case_sources().items():
        if name in ops:
            feats[name] = per_iteration(text)
    weights, fit = fit_lines(ops, feats)
    clean = dict(ops, **table.get("clean_ops", {}))     # fresh heap, bench where missing
    bench = dict(table.get("clean_ops", {}), **ops)     # fragmented heap, fresh where missing
    borrowed = _borrow_fragmentation(profile, table, bench)
    sources = case_sources()
    for name in clean:
        if name not in feats and name in sources:
            feats[name] = per_iteration(sources[name])
    kinds = {"central": fit_kinds(clean, weights, feats),
             "pessimistic": fit_kinds(bench, weights, feats)}
    gc = table["gc"]
    return {
        "profile": profile,
        "generated_by": "python -m tools.armsim.derive (from tools/armsim/costs_%s.json)" % profile,
        "python": "%d.%d" % sys.version_info[:2],
        "cpu_hz": CPU_HZ,
        "cpu_source": "OMV_MAX_CPU_FREQ 400 (src/omv/boards/NICLAV/omv_boardconfig.h@v4.4.2), "
                      "CPU_FREQ_HZ=400000000 (boards/ARDUINO_NICLA_VISION/board_config.mk@v5.0.0)",
        "instrument": table["method"],
        "cpi": cpi_table(),
        "lines": {"instructions_per_class": weights, "fit": fit,
                  "note": "non-negative least squares over the line cases; classes from "
                          "host_emulator/bytecode_cost.py; 'pycall' is one Python call "
                          "(frame set-up and return)"},
        "kinds": kinds,
        "kinds_borrowed": {"from": FRAGMENTATION_DONOR.get(profile), "cases": borrowed},
        "kinds_note": "ulab calls allocate, and MicroPython's gc_alloc scans the heap from its "
                      "lowest free block for every multi-block request, so their cost depends "
                      "on fragmentation: 'central' is fitted to the cases timed in a freshly "
                      "collected heap (guest_clean.py), 'pessimistic' to the same cases in the "
                      "benchmark's heap (~120 kB of other live objects with holes, "
                      "guest_bench.py); a 512-element product costs 15,000 instructions in an "
                      "empty heap and 61,000 behind 1,000 one-block holes",
        "gc": {"fixed": gc["fixed_instructions"], "per_live_byte": gc["per_live_byte_instructions"],
               "points": gc["points"], "heap_total_bytes": gc["heap_total_bytes"],
               "source": "gc.collect() on the instrument against firmware-like live heaps "
                         "(tools/armsim/gc_guest.py), least squares"},
        "checks": checks(ops, weights, feats, kinds["pessimistic"]),
        "fitted": FITTED,
        "literature": LITERATURE,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.armsim.derive")
    ap.add_argument("--profile", nargs="*", default=["4.4", "4.6", "5.0"])
    a = ap.parse_args(argv)
    os.makedirs(OUT_DIR, exist_ok=True)
    for p in a.profile:
        res = derive(p)
        path = os.path.join(OUT_DIR, "%s.json" % p)
        with open(path, "w") as f:
            json.dump(res, f, indent=1)
            f.write("\n")
        bad = {n: v for n, v in res["lines"]["fit"].items()
               if abs(v["model"] - v["measured"]) > 0.5 * max(v["measured"], 100)}
        print("%s: %d line cases fitted (%d off by > 50 %%), %d kinds -> %s"
              % (p, len(res["lines"]["fit"]), len(bad), len(res["kinds"]),
                 os.path.relpath(path, ROOT)))


if __name__ == "__main__":
    sys.exit(main())
