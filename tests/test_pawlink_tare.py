"""pawlink's tare against the real firmware: board/main.py under the emulator on its pty (paced
to the wall clock), with the shipped force model (the tile-flow one, which has a reference of
8 frames) or the pixel model without a reference (models/pixels; tests/test_fw_tare_app.py
stages both). ``Paw.tare()`` in each swing gets the answer status (``taking``, one more tare)
and then ``ready``; ``pawlink tare PORT`` prints the answer, and says in one line (exit 2)
that a paw whose force model has no reference has nothing to tare; the decoder names every
reference state, ``waiting`` included, and the monitor and CSV show it."""
import csv
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

from tests.helpers import emulator_on_pty
from tests.test_fw_tare_app import MODEL_DIRS, _flash
from tools import pawlink

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
pytestmark = pytest.mark.skipif(
    not all((d / "force.tflite").exists() for d in MODEL_DIRS.values()),
    reason="no models/force.tflite (tile-flow) or models/pixels/force.tflite")


def _start(flash, seconds):
    return emulator_on_pty([str(Path(flash) / "main.py"), "--flash", flash, "--stimulus",
                            "virtual:walk", "--seconds", str(seconds)])


def _cli(pty, seconds=15):
    return subprocess.run([PY, "-m", "tools.pawlink", "tare", pty, "--hello-timeout", "30",
                           "--duration", str(seconds)], cwd=ROOT, capture_output=True,
                          text=True, timeout=90)


def test_the_client_tares_in_every_swing_until_the_reference_is_ready(tmp_path):
    """A robot's node on the walk (virtual:walk: unit 0, seed 0, whose contact schedule is
    tools.virtual_paw.gait's): ``Paw.tare()`` one frame after each lift-off, a status asked
    for two frames after that swing's touch-down, until a status says ``ready``. The answer to
    the first tare says ``taking`` with one tare; every status after it names the take
    (``taking``, ``waiting``) or ``ready``, with as many tares as were sent."""
    import numpy as np

    from tools.pawlink.protocol import P
    from tools.virtual_paw.gait import FRAME_US, Gait
    gait = Gait(0)
    gait.touchdowns(90e6)
    t0, stance = gait.steps["t0"], gait.steps["stance"]
    pty, proc = _start(_flash(tmp_path, "tile_flow"), 60)       # the shipped model
    try:
        paw = pawlink.open(pty, hello_timeout=30, reconnect=False)
        seen, tared, asked, first = [], [], set(), None
        for msg in paw.messages(40):
            if msg.kind == "force" and first is not None:
                t = msg.t_device_us
                k = int(np.searchsorted(t0, t, side="right")) - 1
                lift = t0[k] + stance[k]
                if k not in tared and lift + FRAME_US <= t <= min(lift + 3 * FRAME_US,
                                                                  t0[k + 1] - FRAME_US):
                    assert paw.tare() is True
                    tared.append(k)
                if tared and tared[-1] == k - 1 and k not in asked and t >= t0[k] + 2 * FRAME_US:
                    assert paw.connection.request(P.REQ_STATUS)
                    asked.add(k)
                continue
            if msg.kind != "status":
                continue
            if first is None:
                assert msg.reference is None and msg.tares is None    # no tare yet
                first = msg
                continue
            if tared:
                seen.append((msg.reference, msg.tares))
                if msg.reference == "ready":
                    break
        paw.close()
        assert seen[0] == ("taking", 1) and seen[-1] == ("ready", len(tared)), seen
        assert {r for r, _ in seen} <= {"taking", "waiting", "ready"}, seen
        out = _cli(pty)
        assert out.returncode == 0, out.stderr
        assert out.stdout == "%s: tare %d taken, reference taking\n" % (pty, len(tared) + 1)
    finally:
        proc.kill()
        proc.wait()


def test_the_cli_says_a_paw_without_a_reference_has_nothing_to_tare(tmp_path):
    pty, proc = _start(_flash(tmp_path, "pixels"), 40)      # the pixel model: no reference
    try:
        out = _cli(pty)
    finally:
        proc.kill()
        proc.wait()
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr == ("error: %s: the paw's force model has no reference to tare (a model "
                          "without input.reference, or none loaded): nothing changed\n" % pty)


def _status(text=b"", extra=b""):
    from tools.pawlink.protocol import P, encode
    payload = struct.pack(P.STATUS_FMT, 43.0, *range(1, 10)) + bytes([len(text)]) + text + extra
    return encode(P.STATUS, 0, 1000, payload)


def test_the_decoder_reads_the_reference_fields_when_they_follow_and_none_before(tmp_path):
    from tools.pawlink.csvout import CsvWriter
    from tools.pawlink.decoder import Decoder
    from tools.pawlink.protocol import P
    dec = Decoder()
    plain, = dec.feed(_status(b"camera"))
    assert plain.reference is None and plain.tares is None and plain.fault_text == "camera"
    for code, name in ((P.REF_NONE, "none"), (P.REF_TAKING, "taking"), (P.REF_READY, "ready"),
                       (P.REF_WAITING, "waiting"), (9, "unknown")):
        msg, = dec.feed(_status(b"x", struct.pack(P.STATUS_REF_FMT, code, 65535)))
        assert (msg.reference, msg.tares, msg.fault_text) == (name, 65535, "x")
    dec.feed(_status(b"", b"\x01\x02"))       # 2 bytes after the text: not the layout
    assert dec.stats.malformed == 1 and dec.stats.messages == 6
    out = tmp_path / "s.csv"
    w = CsvWriter(str(out), P.TERRAIN_LABELS)
    waiting, = dec.feed(_status(b"", struct.pack(P.STATUS_REF_FMT, P.REF_WAITING, 2)))
    w.write(plain)
    w.write(waiting)
    w.write(msg)
    w.close()
    rows = list(csv.DictReader(out.open()))
    assert [(r["reference"], r["tares"]) for r in rows] == [("", ""), ("waiting", "2"),
                                                             ("unknown", "65535")]


def test_the_monitor_shows_the_reference_once_the_status_has_it():
    import io

    from rich.console import Console

    from tools.pawlink.clock import ClockMap
    from tools.pawlink.decoder import Decoder
    from tools.pawlink.monitor import MonitorState
    from tools.pawlink.protocol import P

    def view(frame):
        dec, state = Decoder(), MonitorState()
        for msg in dec.feed(frame):
            state.update(msg)
        out = io.StringIO()
        Console(file=out, width=100).print(state.render(dec.stats, ClockMap()))
        return out.getvalue()

    assert "reference" not in view(_status())
    assert "reference  taking  tares 3" in view(
        _status(extra=struct.pack(P.STATUS_REF_FMT, P.REF_TAKING, 3)))
    assert "reference  waiting  tares 4" in view(
        _status(extra=struct.pack(P.STATUS_REF_FMT, P.REF_WAITING, 4)))


# docs/protocol.md's status with the reference fields, laid out by hand: the golden STATUS of
# tests/test_protocol_golden.py with reference 2 (ready) and tares 7 after its fault text
STATUS_REF_BODY = bytes.fromhex(
    "01 04 03 00"           # version 1, type status, seq 3
    " 40 5d c6 00"          # t_us 13,000,000
    " 40 00"                # length 41 + 20 + 3
    " 00 00 2c 42"          # fps 43.0
    " f4 01 00 00 03 00 00 00 90 01 00 00 01 00 00 00"
    " 02 00 00 00 00 00 01 00 00 00 00 00"
    " 48 00 00 00 00 00 00 00"
    " 14 61 75 64 69 6f 3a 20 31 20 62 6c 6f 63 6b 73 20 6c 6f 73 74"   # "audio: 1 blocks lost"
    " 02 07 00")            # reference ready, tares 7
STATUS_REF = b"\xa5\x5a" + STATUS_REF_BODY + struct.pack("<I", zlib.crc32(STATUS_REF_BODY))


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_the_board_link_writes_the_golden_status_with_the_reference_fields(profile):
    from host_emulator import boardlib, runtime
    from tests.test_protocol_golden import BytePort
    from tools.pawlink.decoder import decode_bytes
    from tools.pawlink.protocol import BOARD_DIR
    port = BytePort()
    link = boardlib.load("link", flash=BOARD_DIR, device=runtime.Device(profile))
    lk = link.Link(port)
    lk._ticks = lk._low = 0
    lk._seq = 3
    lk.status(13000000, fps=43.0, frames=500, frames_dropped=3, audio_blocks=400,
              audio_dropped=1, impacts=2, heap_free=65536, loop_errors=0, faults=0x48,
              fault_text="audio: 1 blocks lost", reference=2, tares=7)
    assert bytes(port.out) == STATUS_REF
    (msg,), stats = decode_bytes(STATUS_REF)
    assert (msg.reference, msg.tares, msg.fault_text, msg.frames) == (
        "ready", 7, "audio: 1 blocks lost", 500)
