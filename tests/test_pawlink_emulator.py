"""pawlink against the real firmware: board/main.py under the emulator, over its pty.

One emulator run (``python -m host_emulator run board/main.py --pty --stimulus virtual:walk``,
paced to the wall clock, with a serial log of every byte it sent; when no trained
models/force.tflite is there, the flash gets the published force model from ../shared) serves
two checks in any order: the monitor CLI's captured view, and reconnection after the port is
unplugged and plugged back in. A shorter run of its own serves the MCAP recording compared
message by message with the serial log, since that test waits for the run to end.
"""
import math
import os
import re
import select
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.helpers import emulator_on_pty
from tests.test_pawlink import PtyDevice
from tools import pawlink
from tools.flash import stage as stage_flash
from tools.pawlink.decoder import decode_bytes

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
PY = sys.executable
SECONDS = 180        # an upper bound: the module's run is killed once its tests are done
RECORD_SECONDS = 12


def _flash(dest):
    """Script and flash arguments: the deploy layout, with the published force model (and the
    firmware's reference sidecar for it) when no trained models/force.tflite exists yet."""
    published = SHARED / "reference_models" / "trace_paw" / "Model_30x45_0.tflite"
    sidecar = ROOT / "models" / "reference" / "force.json"
    if (ROOT / "models" / "force.tflite").exists() or not (published.exists() and sidecar.exists()):
        return ["board/main.py"]
    dest.mkdir()
    stage_flash(str(dest))
    shutil.copy(published, dest / "models" / published.name)
    shutil.copy(sidecar, dest / "models" / "force.json")
    return [str(dest / "main.py"), "--flash", str(dest)]


def _start(tmp, seconds):
    """Start the emulator on its pty; yield (pty path, serial log path, process)."""
    log = tmp / "serial.bin"
    pty, proc = emulator_on_pty([*_flash(tmp / "flash"), "--stimulus", "virtual:walk",
                                 "--seconds", str(seconds), "--serial-log", str(log)])
    yield pty, log, proc
    proc.kill()
    proc.wait()


@pytest.fixture(scope="module")
def emulator(tmp_path_factory):
    """One live run for the tests that use the pty while it runs, in any order and with the
    other tests of the module (runs of their own) in between: it lasts until the module ends."""
    yield from _start(tmp_path_factory.mktemp("emu"), SECONDS)


@pytest.fixture
def emulator_to_the_end(tmp_path):
    """A run of its own for the test that waits for the run's end (its serial log complete):
    sharing the module's run would end it under the tests that still need it."""
    yield from _start(tmp_path, RECORD_SECONDS)


def test_monitor_once_shows_the_live_paw(emulator):
    pty, _, _ = emulator
    proc = subprocess.run([PY, "-m", "tools.pawlink", "monitor", pty, "--once", "--duration",
                           "3"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert re.search(r"TRACE Paw  fw \S+  profile 4\.4", text), text
    fps = float(re.search(r"([\d.]+) FPS device", text).group(1))
    assert 40.0 < fps < 44.0, text
    assert int(re.search(r"heap free\s+(\d+) B", text).group(1)) > 10_000
    assert re.search(r"clock\s+offset [\d.]+ s  drift [+-][\d.]+ ppm", text), text
    assert "CRC 0" in text, text


def test_reconnects_after_the_cable_is_pulled(emulator, tmp_path):
    pty, _, _ = emulator
    emu_fd = os.open(pty, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    cable = PtyDevice(tmp_path / "ttyPAW")
    stop = threading.Event()

    def relay():            # emulator pty <-> the pluggable port the client opens
        while not stop.is_set():
            ready = select.select([emu_fd], [], [], 0.01)[0]
            if ready:
                cable.write(os.read(emu_fd, 4096))
            if cable.any():
                data = cable.read(4096)
                if data:
                    os.write(emu_fd, data)

    thread = threading.Thread(target=relay, daemon=True)
    thread.start()
    conn = pawlink.Connection(str(cable.path), hello_timeout=5, reconnect_timeout=10)
    frames, unplugged = [], False
    try:
        for msg in conn.messages(duration=20):
            if msg.kind != "status":
                continue
            frames.append((conn.reconnects, msg.frames))
            if len(frames) == 2 and not unplugged:
                cable.unplug()
                time.sleep(1.5)                 # a status message falls into the gap
                cable.plug()
                unplugged = True
            if sum(r for r, _ in frames) >= 2:
                break
    finally:
        stop.set()
        thread.join(2)
        conn.close()
        os.close(emu_fd)
    assert conn.reconnects == 1
    assert [r for r, _ in frames] == [0, 0, 1, 1]
    counts = [f for _, f in frames]
    assert counts == sorted(counts) and counts[2] - counts[1] > 1.5 * 43
    assert conn.stats.seq_gaps >= 1 and conn.stats.lost >= 1 and conn.stats.restarts == 0


def test_recording_matches_the_serial_log_message_for_message(emulator_to_the_end, tmp_path):
    pty, log, emu = emulator_to_the_end
    out = tmp_path / "walk.mcap"
    proc = subprocess.run([PY, "-m", "tools.pawlink", "record", pty, "--out", str(out),
                           "--duration", "5", "--frame-id", "lf_foot"],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    emu.wait(timeout=RECORD_SECONDS + 30)          # the serial log is complete once the run ends
    sent = {m.seq: m for m in decode_bytes(log.read_bytes())[0]}
    from mcap_ros2.reader import read_ros2_messages
    recorded = list(read_ros2_messages(str(out)))
    statuses = [r for r in recorded if r.channel.topic == "/diagnostics"]
    assert len(statuses) >= 3
    for r in statuses:
        values = {kv.key: kv.value for kv in r.ros_msg.status[0].values}
        assert values["frames"] == str(sent[r.sequence_count].frames)
    forces = [r for r in recorded if r.channel.topic == "/paw/force"]
    # no force stream is a failure, whatever the reason (a fault the firmware reports, such as
    # a model whose hash differs from its sidecar, included): the flash always has a model
    assert forces, "no /paw/force messages; last diagnostics: %s %s" % (
        statuses[-1].ros_msg.status[0].message,
        {kv.key: kv.value for kv in statuses[-1].ros_msg.status[0].values})
    # bytes the TX ring held from before the client opened the port may precede a gap; from
    # the hello the client asked for on, the stream must be complete
    hello_seq = next(r.sequence_count for r in recorded if r.channel.topic == "/paw/hello")
    # in sequence order: the reader orders by log time, which follows the clock fit's steps
    forces = sorted((r for r in forces if r.sequence_count > hello_seq),
                    key=lambda r: r.sequence_count)
    assert len(forces) > 4 * 40
    seqs = [r.sequence_count for r in forces]
    expected = [s for s in range(seqs[0], seqs[-1] + 1) if s in sent and sent[s].kind == "force"]
    assert seqs == expected                                  # none missing, none extra
    for r in forces:
        w, m = r.ros_msg.wrench, sent[r.sequence_count]
        assert (w.force.x, w.force.y, w.force.z) == (m.fx, m.fy, m.fz)
        assert r.ros_msg.header.frame_id == "lf_foot" and w.torque.z == 0.0
        stamp = r.ros_msg.header.stamp.sec + r.ros_msg.header.stamp.nanosec * 1e-9
        assert math.isclose(stamp, r.log_time_ns * 1e-9, abs_tol=1e-6)


def test_full_frames_cross_the_pty_without_loss(tmp_path):
    """Collection mode with full 240x160 frames (38.6 kB each): the link throttles the firmware
    (the TX ring fills, the send waits) instead of losing bytes, so every frame after the hello
    arrives complete and in sequence, at the rate the link sustains."""
    flash = tmp_path / "flash"
    flash.mkdir()
    stage_flash(str(flash))
    (flash / "config.json").write_text('{"mode": "collect", "collect": {"frame": "full"}}')
    proc = subprocess.Popen([PY, "-m", "host_emulator", "run", str(flash / "main.py"), "--flash",
                             str(flash), "--pty", "--seconds", "30"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = next(line for line in proc.stderr if line.startswith("PTY "))
        conn = pawlink.Connection(line.split()[1], reconnect=False, clock=time.monotonic)
        frames = []
        for msg in conn.messages(duration=3):
            if msg.kind == "frame":
                frames.append((msg.seq, msg.index, msg.t_host - msg.t_device_us / 1e6,
                               bytes(msg.pixels)))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    s = conn.stats
    assert s.seq_gaps == 0 and s.crc_errors == 0 and s.incomplete == 0, s.as_dict()
    assert all(len(px) == 240 * 160 for _, _, _, px in frames)
    indices = [i for _, i, _, _ in frames]
    assert indices == sorted(indices) and len(frames) >= 2 * 10        # >= 10 FPS over ~2 s
    # the fitted host time of a capture never precedes the true one, t0 + device time (the
    # emulator's pacing may run 1 ms ahead of the wall clock)
    t0 = float(re.search(r"t0_monotonic=([\d.]+)", line).group(1))
    assert min(offset for _, _, offset, _ in frames) - t0 > -0.0015
