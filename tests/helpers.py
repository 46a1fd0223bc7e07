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


def run_on_device(tmp_path, dev, config=None, main=None, staged=False):
    """Run main.py of a flash staged in ``tmp_path`` (by ``tools.emulate.stage`` unless
    ``staged``; ``main`` replaces its main.py) on a device the test prepared, until the
    device's time limit; return the ``emulate.Recorder`` of everything the board sent."""
    import os

    from host_emulator import boardlib, runtime
    from tools import emulate
    flash = str(tmp_path)
    if not staged:
        emulate.stage(flash, config)
    if main is not None:
        (tmp_path / "main.py").write_text(main)
    rec = emulate.Recorder()
    dev.serial.sinks.append(rec)
    runtime.set_device(dev)
    try:
        boardlib.run_script(os.path.join(flash, "main.py"), flash, dev)
    except runtime.TimeLimit:
        pass
    rec.decoder.feed(b"", final=True)
    return rec


def statement_instructions(tmp_path, profile, setup, stmt):
    """Emulated instructions (cost set ``instructions``: one microsecond each) of one board
    statement ``stmt`` after ``setup`` (module level), net of an empty function, as the
    instrument's cases are net of their loop."""
    from host_emulator import boardlib, runtime
    (tmp_path / "case.py").write_text(
        "from ulab import numpy as np\nfrom ulab import utils\n%s\ndef one():\n    %s\n"
        "def empty():\n    pass\n" % (setup, stmt))
    dev = runtime.Device(profile, costs="instructions")
    board = boardlib.board(str(tmp_path), dev)
    runtime.set_device(dev)
    mod = board.module("case")
    spent = []
    with boardlib.accounting(dev, board):
        for fn in (mod.one, mod.empty):
            t0 = dev.now_us()
            fn()
            spent.append(dev.now_us() - t0)
    return spent[0] - spent[1]


def emulator_on_pty(args, wait_s=60):
    """Start ``python -m host_emulator run ARGS --pty`` from the repository; return (pty path,
    process) once it has printed its ``PTY /dev/pts/N`` line (its later stderr is drained by a
    thread), or fail the test with what it printed."""
    import re
    import threading
    import time

    import pytest
    proc = subprocess.Popen([sys.executable, "-m", "host_emulator", "run", *args, "--pty"],
                            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    err, pty = [], None
    deadline = time.monotonic() + wait_s
    while pty is None and time.monotonic() < deadline and proc.poll() is None:
        line = proc.stderr.readline()
        err.append(line)
        match = re.match(r"PTY (\S+)", line)
        pty = match.group(1) if match else None
    if pty is None:
        proc.kill()
        pytest.fail("the emulator gave no 'PTY /dev/pts/N' line:\n" + "".join(err)
                    + (proc.stderr.read() if proc.poll() is not None else ""))
    threading.Thread(target=lambda: err.extend(proc.stderr), daemon=True).start()
    return pty, proc
