"""Helpers shared by several test files."""
import csv
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MICROPYTHON = Path(sys.executable).parent / "micropython"
STUBS = REPO / "tools" / "mpstubs"


def edit_csv(path, row, column, value):
    """Overwrite one cell of a CSV file (row 0 is the header)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    rows[row][rows[0].index(column)] = value
    with open(path, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)


def run_board_micropython(folder, script, heap="183K"):
    """Run ``script`` on the real MicroPython unix port with board/lib and the profile-4.4
    stand-ins on its path; return the JSON object it prints last."""
    (folder / "script.py").write_text(script)
    path = ":".join(str(p) for p in (STUBS / "4.4", STUBS / "common", REPO / "board" / "lib"))
    proc = subprocess.run([str(MICROPYTHON), "-X", "heapsize=" + heap, "script.py"], cwd=folder,
                          env={"MICROPYPATH": path}, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])
