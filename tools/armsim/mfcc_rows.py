"""The board's MFCC of one window on the armsim instrument (tools/armsim/guest_mfcc.py).

    python -m tools.armsim.mfcc_rows [--profiles 4.4,4.6,5.0] [--write]

Prints, per profile, the instructions of one window (reset, every frame, coefficients) and of
each call of it, in a fresh heap with collection off (the method of guest_board.py); with
``--write`` replaces the ``board_mfcc_window`` row of ``clean_ops`` in
``tools/armsim/costs_<profile>.json`` (the row tests/test_cost_model.py checks the emulator
against) and drops ``board_mfcc_frame`` (one frame is half a pair now: docs/device_time.md).
"""
import argparse
import json
import os

from tools.armsim import run as armrun
from tools.armsim.cpi import cpi_table

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))
IPT = 40.0          # instructions per SysTick count (armsim README: 40.00 measured)
CPU_HZ = 400e6


def measure(profile):
    firmware = "/work/build/armsim/%s/firmware.elf" % profile
    with open(os.path.join(ROOT, "board", "lib", "mfcc.py")) as f:
        files = {"mfcc.py": f.read()}
    with open(os.path.join(HERE, "guest_fresh.py")) as f:
        files["fresh.py"] = f.read()
    with open(os.path.join(HERE, "guest_mfcc.py")) as f:
        out = armrun.run(firmware, f.read(), files)
    rows, frames = {}, []
    for line in out.splitlines():
        p = line.split()
        if p and p[0] == "R":
            rows[p[1]] = round(int(p[2]) * IPT / int(p[3]))
        elif p and p[0] == "F":
            frames = [round(int(t) * IPT) for t in p[1:]]
    return rows, frames


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m tools.armsim.mfcc_rows")
    ap.add_argument("--profiles", default="4.4,4.6,5.0")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    cpi = cpi_table()
    for profile in a.profiles.split(","):
        rows, frames = measure(profile)
        print("%s: window %d instructions (reset %d); add_frame x%d, coefficients: %s"
              % (profile, rows["board_mfcc_window"], rows["board_mfcc_reset"],
                 len(frames) - 1, ", ".join("%d" % t for t in frames)))
        if a.write:
            path = os.path.join(HERE, "costs_%s.json" % profile)
            with open(path) as f:
                data = json.load(f)
            n = rows["board_mfcc_window"]
            row = {"instructions": n, "reps": 2,
                   "kind": "board code, whole call (board/lib as in this commit), fresh heap "
                           "(guest_mfcc.py: reset, 4 frames, coefficients)"}
            for k in ("central", "pessimistic"):
                row["us_" + k] = round(n * cpi[k]["interp"] / CPU_HZ * 1e6, 3)
            data["clean_ops"]["board_mfcc_window"] = row
            data["clean_ops"].pop("board_mfcc_frame", None)
            with open(path, "w") as f:
                json.dump(data, f, indent=1)
                f.write("\n")


if __name__ == "__main__":
    main()
