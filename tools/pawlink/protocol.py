"""The board's protocol module (``board/lib/protocol.py``), loaded through the emulator bridge.

Host code never imports board code directly (docs/architecture.md, "One source of truth"):
``host_emulator.boardlib`` executes the board file in its own namespace.
"""
from pathlib import Path

from host_emulator import boardlib

BOARD_DIR = str(Path(__file__).resolve().parents[2] / "board")

P = boardlib.load("protocol", flash=BOARD_DIR)


def fault_namer():
    """``bits -> [names]`` from ``board/lib/faults.py`` (the firmware owns the fault bits)."""
    try:
        faults = boardlib.load("faults", flash=BOARD_DIR)
    except ImportError:
        return lambda bits: ["bit%d" % b for b in range(32) if bits >> b & 1]
    return faults.names
