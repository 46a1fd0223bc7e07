"""pawlink client: decode CLI, MCAP recording (read back, crash safety), monitor capture,
connection (hello, version check, reconnection) and the Foxglove server.

The paw here is the board's own Link (board/lib/link.py through boardlib) writing into a
recorded log or into a pseudo-terminal the test owns; tests/test_pawlink_emulator.py drives the
real firmware over the emulator's pty.
"""
import base64
import csv
import json
import math
import os
import queue
import re
import select
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import tty
import zlib
from pathlib import Path

import pytest

from tests.test_protocol import BytePort, board_link
from tools import pawlink
from tools.pawlink.monitor import capture
from tools.pawlink.protocol import P
from tools.pawlink.record import read_mcap, record

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
PERIOD_US = 23_256


def walk_log(n_force=200, corrupt_at=None):
    """A serial log as the firmware writes it: hello, force at 43 Hz, terrain, status."""
    port = BytePort()
    link, _ = board_link(port)
    t = link._ticks
    link.hello(t, "1.2.3", "4.4", {"force": "ab" * 32, "terrain": "cd" * 8})
    for k in range(n_force):
        t = (t + PERIOD_US) % (1 << 30)
        link.force(t, 0.01 * k, -0.02 * k, 5.0 + 0.1 * k)
        if k % 50 == 49:
            link.terrain(t, (t - 40_000) % (1 << 30), k // 50 % 6,
                         [0.5 if i == k // 50 % 6 else 0.1 for i in range(6)])
        if k % 43 == 42:
            link.status(t, fps=43.0, frames=k + 1, heap_free=120_000, faults=0x8,
                        fault_text="camera: timeout")
    data = bytearray(port.out)
    if corrupt_at is not None:
        data[corrupt_at] ^= 0x40
    return bytes(data)


def test_decode_cli_writes_rows_and_reports_crc_errors(tmp_path):
    log = tmp_path / "run.bin"
    clean = walk_log()
    log.write_bytes(walk_log(corrupt_at=len(clean) // 2))
    out = tmp_path / "run.csv"
    proc = subprocess.run([PY, "-m", "tools.pawlink", "decode", str(log), "--csv", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(out.open()))
    kinds = [r["type"] for r in rows]
    assert kinds.count("hello") == 1 and kinds.count("terrain") == 4
    assert kinds.count("force") + kinds.count("status") == 200 + 4 - 1     # one lost to the flip
    assert "1 CRC errors" in proc.stderr and "1 sequence gaps (1 messages lost)" in proc.stderr
    header = list(rows[0])
    assert header[:3] == ["type", "seq", "t_us"]
    assert {"fx", "fy", "fz", "label", "p_gravel", "p_grass", "heap_free", "faults"} <= set(header)
    terrain = next(r for r in rows if r["type"] == "terrain")
    assert terrain["label"] == "gravel" and float(terrain["p_gravel"]) == pytest.approx(0.5)
    status = next(r for r in rows if r["type"] == "status")
    assert status["fault_names"] == "camera" and status["heap_free"] == "120000"
    force = [r for r in rows if r["type"] == "force"][10]
    assert float(force["fz"]) == pytest.approx(6.0, abs=1e-5)


def test_decode_cli_names_a_missing_file(tmp_path):
    proc = subprocess.run([PY, "-m", "tools.pawlink", "decode", str(tmp_path / "nope.bin")],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "no such log file" in proc.stderr and "nope.bin" in proc.stderr


def test_record_from_log_reads_back_every_force_intact(tmp_path):
    log = tmp_path / "run.bin"
    log.write_bytes(walk_log())
    out = tmp_path / "run.mcap"
    counts = record(pawlink.open(str(log)), out, frame_id="lf_foot", csv_path=tmp_path / "r.csv")
    assert counts == {"hello": 1, "force": 200, "terrain": 4, "status": 4}
    from mcap_ros2.reader import read_ros2_messages
    forces = [m for m in read_ros2_messages(str(out)) if m.channel.topic == "/paw/force"]
    assert len(forces) == 200
    for k, m in enumerate(forces):
        w = m.ros_msg.wrench
        assert (w.force.x, w.force.y, w.force.z) == pytest.approx(
            (0.01 * k, -0.02 * k, 5.0 + 0.1 * k), abs=1e-5)
        assert (w.torque.x, w.torque.y, w.torque.z) == (0, 0, 0)
        assert m.ros_msg.header.frame_id == "lf_foot"
        assert m.schema.name == "geometry_msgs/msg/WrenchStamped"
    terrain = [m.ros_msg for m in read_ros2_messages(str(out)) if m.channel.topic == "/paw/terrain"]
    assert terrain[1].results[0].class_id == "concrete"
    assert terrain[1].results[0].score == pytest.approx(0.5)
    diag = [m.ros_msg for m in read_ros2_messages(str(out)) if m.channel.topic == "/diagnostics"]
    values = {kv.key: kv.value for kv in diag[0].status[0].values}
    assert diag[0].status[0].level == 2 and values["heap_free"] == "120000"
    assert sum(1 for _ in csv.DictReader((tmp_path / "r.csv").open())) == 209


def test_killed_recorder_leaves_a_readable_file(tmp_path):
    out = tmp_path / "killed.mcap"
    script = (
        "import os, signal, sys\n"
        "from tools.pawlink.decoder import decode_bytes\n"
        "from tools.pawlink.record import Recorder\n"
        "from tests.test_pawlink import walk_log\n"
        "msgs, _ = decode_bytes(walk_log(3000))\n"
        "rec = Recorder(sys.argv[1], chunk_kib=4)\n"
        "for m in msgs: rec.write(m)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n")
    proc = subprocess.run([PY, "-c", script, str(out)], cwd=ROOT, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    forces = [msg for topic, msg, _ in read_mcap(out) if topic == "/paw/force"]
    assert 2800 < len(forces) < 3000                   # all but the last, unfinished chunk
    assert [round(f.wrench.force.z, 3) for f in forces] == \
        [round(5.0 + 0.1 * k, 3) for k in range(len(forces))]


def test_monitor_capture_of_a_log_shows_force_terrain_and_health(tmp_path):
    log = tmp_path / "run.bin"
    log.write_bytes(walk_log(corrupt_at=300))
    text = capture(pawlink.open(str(log)), duration=0)
    assert "fw 1.2.3" in text and "profile 4.4" in text
    assert "fz  +24.90" in text and any(c in text for c in "▁▂▃▄▅▆▇█")
    assert "terrain  snow" in text and "snow 0.50" in text and "sand 0.10" in text
    assert "CRC 1" in text and "sequence gaps 1" in text
    assert "heap free  120000 B" in text and "camera" in text
    assert "43.0 FPS device, 43.0 Hz force messages" in text


class PtyDevice:
    """The device end of a pseudo-terminal, reached through a symlink that can move.

    ``unplug()`` closes the pty (the client's reads fail as when the cable is pulled) and with
    ``gone=True`` removes the symlink too, as udev removes the node of a vanished device (the
    freed /dev/pts/N may be handed to another process's pty); ``plug()`` makes a new one and
    points the symlink at it, as udev does for /dev/serial/by-id names. The board Link writes
    into it and answers requests.
    """

    def __init__(self, path, version=None):
        self.path = Path(path)
        self.master = None
        self.version = version
        self._lock = threading.Lock()
        self.plug()

    def plug(self):
        with self._lock:
            self.master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self.master, False)
            tmp = self.path.with_suffix(".new")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(os.ttyname(self._slave))
            os.replace(tmp, self.path)

    def unplug(self, gone=False):
        with self._lock:
            if gone:
                self.path.unlink(missing_ok=True)
            if self.master is not None:
                os.close(self.master)
                os.close(self._slave)
            self.master = None

    # the port interface Link uses
    def write(self, buf):
        data = bytearray(buf)
        if self.version is not None:
            data[2] = self.version
            struct.pack_into("<I", data, len(data) - 4, zlib.crc32(data[2:-4]))
        with self._lock:
            if self.master is None:
                return None             # unplugged: USB_VCP takes nothing
            try:
                return os.write(self.master, data)
            except BlockingIOError:
                return None

    def any(self):
        with self._lock:
            return self.master is not None and bool(select.select([self.master], [], [], 0)[0])

    def read(self, n):
        with self._lock:
            try:
                return os.read(self.master, n) if self.master is not None else None
            except OSError:
                return None


def run_device(link, stop, period_s=0.004):
    """The firmware's link duties: hello at boot and on request, force every frame."""
    t = link._ticks
    link.hello(t, "1.2.3", "4.4", {"force": "ab" * 32})
    while not stop.is_set():
        t = (t + PERIOD_US) % (1 << 30)
        if link.poll_request() == P.REQ_HELLO:
            link.hello(t, "1.2.3", "4.4", {"force": "ab" * 32})
        link.force(t, 0.0, 0.0, 1.0)
        time.sleep(period_s)


def _device(tmp_path):
    """A PtyDevice with the board Link running on it in a thread; returns (dev, link, stop)."""
    dev = PtyDevice(tmp_path / "ttyPAW")
    link, _ = board_link(dev)
    stop = threading.Event()
    thread = threading.Thread(target=run_device, args=(link, stop), daemon=True)
    thread.start()
    stop.thread = thread
    return dev, link, stop


def test_reconnects_after_unplug_and_keeps_counters(tmp_path):
    """Unplugged 0.3 s (the node gone meanwhile) and back within ``reconnect_timeout``: the
    stream carries on, the gap counted; the link reads as up again."""
    dev, link, device = _device(tmp_path)
    conn = pawlink.Connection(str(dev.path), hello_timeout=5, reconnect_timeout=10)
    seqs, down, t0 = [], [], time.monotonic()
    try:
        for msg in conn.messages(duration=20):
            seqs.append(msg.seq)
            if len(seqs) == 100:
                dev.unplug(gone=True)
                time.sleep(0.3)                 # messages sent now are lost
                dev.plug()
            elif len(seqs) == 101:
                down.append(conn.down_since)
            if conn.reconnects and len(seqs) > 300:
                break
    finally:
        device.set()
        device.thread.join(2)
        conn.close()
    assert conn.reconnects == 1 and down == [None]
    assert conn.down_since is None and conn.reconnect_left() is None
    assert time.monotonic() - t0 < 20
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert conn.stats.seq_gaps >= 1
    missing = seqs[-1] - seqs[0] + 1 - len(seqs)
    assert conn.stats.lost == missing >= link.dropped > 20     # 0.3 s unplugged at 250 Hz
    assert conn.stats.crc_errors <= 1 and conn.stats.restarts == 0
    assert conn.clock.ready and conn.clock.samples >= len(seqs)


def _watch(conn, seen, stop):
    """Sample what another thread sees of the link every 20 ms into ``seen``."""
    while not stop.is_set():
        seen.append((conn.down_since, conn.reconnect_left(), conn.silent_for()))
        time.sleep(0.02)


@pytest.mark.parametrize("case", ["never", "silent", "quiet"])
def test_a_paw_that_does_not_come_back_raises_link_lost_at_the_deadline(tmp_path, case):
    """``LinkLost`` once no message has decoded for ``reconnect_timeout``, not a wait forever:
    unplugged for good (``never``: the node removed); a port that comes back but on which
    nothing speaks (``silent``); a paw that stops sending while its port stays (``quiet``: hung
    firmware). The time left (or the quiet time) is readable from another thread."""
    dev, _, device = _device(tmp_path)
    conn = pawlink.Connection(str(dev.path), hello_timeout=5, reconnect_timeout=1.0)
    seen, watching = [], threading.Event()
    watcher = threading.Thread(target=_watch, args=(conn, seen, watching), daemon=True)
    n, gone_at = 0, None
    try:
        with pytest.raises(pawlink.LinkLost) as lost:
            for _ in conn.messages(duration=60):
                n += 1
                if n == 50:
                    if case != "never":
                        device.set()
                        device.thread.join(2)
                    if case == "silent":
                        dev.unplug()
                        dev.plug()          # the port is back, but no paw speaks on it
                    elif case == "never":
                        dev.unplug(gone=True)
                    gone_at = time.monotonic()
                    watcher.start()
        took = time.monotonic() - gone_at
    finally:
        watching.set()
        device.set()
        device.thread.join(2)
        dev.unplug(gone=True)
    assert 0.5 < took < 10                  # the deadline, with slack for a loaded host
    assert lost.value.source == str(dev.path) and lost.value.timeout == 1.0
    assert conn.reconnects == (1 if case == "silent" else 0)
    if case == "quiet":
        assert lost.value.silent and str(lost.value).startswith(
            "%s: the port is open but no message came from the paw for 1 s, since " % dev.path)
        assert all(d is None and r is None for d, r, _ in seen)
        quiet = [q for _, _, q in seen if q is not None]
        assert quiet and quiet[-1] > 0.5 and quiet == sorted(quiet)
        return
    assert not lost.value.silent
    assert str(lost.value).startswith("%s: the link went down at " % dev.path)
    assert "no paw spoke on it again within 1 s" in str(lost.value)
    left = [r for d, r, _ in seen if d is not None]
    assert left and all(0.0 <= r <= 1.0 for r in left) and left[0] > left[-1]
    assert all(q is None for d, _, q in seen if d is not None)


def test_a_duration_ends_while_waiting_for_the_paw(tmp_path):
    """Without a deadline the wait for a vanished port is forever, but ``messages(duration)``
    still ends at its duration (``pawlink record --duration``), with no error."""
    dev, _, device = _device(tmp_path)
    conn = pawlink.Connection(str(dev.path), hello_timeout=5)
    t0, n = time.monotonic(), 0
    try:
        for _ in conn.messages(duration=2.0):
            n += 1
            if n == 20:
                dev.unplug(gone=True)
    finally:
        device.set()
        device.thread.join(2)
    assert n >= 20 and 1.9 < time.monotonic() - t0 < 10 and conn.down_since is not None


def test_reconnect_timeout_takes_seconds_or_forever():
    assert pawlink.Connection("/dev/null", reconnect_timeout=math.inf).reconnect_timeout is None
    for bad in (0, -1, math.nan):
        with pytest.raises(ValueError, match="reconnect_timeout=.*give seconds > 0, or None"):
            pawlink.Connection("/dev/ttyACM9", reconnect_timeout=bad)


def test_close_from_another_thread_ends_messages(tmp_path):
    dev, _, device = _device(tmp_path)
    conn = pawlink.Connection(str(dev.path), hello_timeout=5)
    got, ended = [], threading.Event()

    def consume():
        try:
            for msg in conn.messages():
                got.append(msg)
        except BaseException as exc:            # noqa: BLE001  (seen by the assert below)
            got.append(exc)
        ended.set()

    reader = threading.Thread(target=consume, daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 30
        while len(got) < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
        conn.close()
        assert ended.wait(10)
    finally:
        device.set()
        device.thread.join(2)
    assert len(got) >= 20 and not any(isinstance(m, BaseException) for m in got)
    assert conn._port is None


def test_version_mismatch_is_named(tmp_path):
    dev = PtyDevice(tmp_path / "ttyPAW", version=P.VERSION + 1)
    link, _ = board_link(dev)
    stop = threading.Event()
    thread = threading.Thread(target=run_device, args=(link, stop), daemon=True)
    thread.start()
    try:
        with pytest.raises(pawlink.ProtocolMismatch, match="version %d, this pawlink speaks "
                           "version %d" % (P.VERSION + 1, P.VERSION)):
            for _ in pawlink.open(str(dev.path), hello_timeout=5):
                pass
    finally:
        stop.set()
        thread.join(2)


def test_silent_port_gives_a_clear_no_hello_error(tmp_path):
    dev = PtyDevice(tmp_path / "ttyPAW")
    t0 = time.monotonic()
    with pytest.raises(pawlink.NoHello, match="no hello from .*ttyPAW within 0.5 s"):
        next(iter(pawlink.open(str(dev.path), hello_timeout=0.5)))
    assert time.monotonic() - t0 < 3
    dev.unplug()


def _ws_client(port):
    """A minimal WebSocket client (RFC 6455) for the foxglove.sdk.v1 subprotocol
    (foxglove-sdk 0.30)."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=5)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(("GET / HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\n"
                  "Connection: Upgrade\r\nSec-WebSocket-Key: %s\r\nSec-WebSocket-Version: 13\r\n"
                  "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n" % (port, key)).encode())
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)
    assert b" 101 " in head.split(b"\r\n")[0]
    return sock


def _ws_recv(sock):
    def exact(n):
        out = b""
        while len(out) < n:
            chunk = sock.recv(n - len(out))
            assert chunk
            out += chunk
        return out
    b0, b1 = exact(2)
    n = b1 & 0x7F
    if n == 126:
        n = struct.unpack(">H", exact(2))[0]
    elif n == 127:
        n = struct.unpack(">Q", exact(8))[0]
    return b0 & 0x0F, exact(n)


def _ws_send_text(sock, text):
    data, mask = text.encode(), os.urandom(4)
    head = bytes([0x81, 0x80 | 126]) + struct.pack(">H", len(data)) if len(data) > 125 else \
        bytes([0x81, 0x80 | len(data)])
    sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))


def test_serve_publishes_force_on_a_foxglove_websocket(tmp_path):
    """A client subscribed to /paw/force gets the device's wrenches. Nothing here races the
    clock: the server takes a free port itself (port 0, read from its announcement) and serves
    until the test closes the paw, after the client has had 20 messages, so a loaded host
    only makes the test slower (it once failed under load when a 4-s serve ended first)."""
    from tools.pawlink.serve import serve
    dev, _, device = _device(tmp_path)
    paw = pawlink.open(str(dev.path))
    result, announced = {}, queue.Queue()
    server = threading.Thread(target=lambda: result.setdefault("n", serve(
        paw, port=0, announce=announced.put)), daemon=True)
    server.start()
    try:
        port = int(re.search(r"ws://127\.0\.0\.1:(\d+) ", announced.get(timeout=60)).group(1))
        sock = _ws_client(port)
        sock.settimeout(60)
        channels = {}
        while "/paw/force" not in channels:
            op, data = _ws_recv(sock)
            if op == 1 and json.loads(data).get("op") == "advertise":
                for ch in json.loads(data)["channels"]:
                    channels[ch["topic"]] = ch
        force = channels["/paw/force"]
        assert force["schemaName"] == "geometry_msgs/msg/WrenchStamped"
        assert force["encoding"] == "json"
        # The SDK can advertise a channel before it takes subscriptions to it: it then logs
        # "attempted to subscribe to unknown channel" and drops the request (seen once in CI
        # when the client subscribed at once). A client that hears nothing for 5 s while the
        # paw streams at 43 Hz subscribes again, as a viewer's user would.
        subscribed = [7]
        _ws_send_text(sock, json.dumps({"op": "subscribe",
                                        "subscriptions": [{"id": 7, "channelId": force["id"]}]}))
        sock.settimeout(5)
        received = []
        while len(received) < 20:
            try:
                op, data = _ws_recv(sock)
            except TimeoutError:
                assert not received and len(subscribed) < 12, (subscribed, len(received))
                subscribed.append(subscribed[-1] + 1)
                _ws_send_text(sock, json.dumps({"op": "subscribe", "subscriptions": [
                    {"id": subscribed[-1], "channelId": force["id"]}]}))
                continue
            if op == 2 and data[0] == 1:
                sub_id, _ = struct.unpack_from("<IQ", data, 1)
                received.append((sub_id, json.loads(data[13:])))
        sock.close()
    finally:
        paw.close()                     # serve() ends, stops its server and returns
        server.join(30)
        device.set()
        device.thread.join(2)
    assert not server.is_alive()
    for sub_id, body in received:
        assert sub_id in subscribed and body["wrench"]["force"]["z"] == 1.0
        assert body["header"]["frame_id"] == "paw" and body["wrench"]["torque"]["x"] == 0.0
    assert result["n"] > 20


def test_api_callbacks_receive_typed_messages(tmp_path):
    log = tmp_path / "run.bin"
    log.write_bytes(walk_log())
    paw = pawlink.open(str(log))
    seen = {"force": [], "terrain": [], "*": []}
    paw.on("force", seen["force"].append).on("terrain", seen["terrain"].append)
    paw.on("*", seen["*"].append)
    with pytest.raises(ValueError, match="unknown message kind 'forces'"):
        paw.on("forces", print)
    paw.run()
    assert len(seen["force"]) == 200 and len(seen["*"]) == 209
    assert seen["force"][3].fz == pytest.approx(5.3) and seen["force"][3].t_host is None
    t = seen["terrain"][0]
    assert t.probabilities["gravel"] == pytest.approx(0.5) and t.label == "gravel"
    assert t.t_device_us - t.impact_t_us == 40_000
    with pytest.raises(AttributeError, match="force message has no field 'label'"):
        seen["force"][0].label
    assert paw.hello["models"]["terrain"] == "cd" * 8


def test_record_asks_a_live_paw_for_a_status_at_its_start(tmp_path):
    """A recording of a live paw says the paw's state from its start: record() sends one
    REQ_STATUS once the first message is in (the paw's own status comes once a second)."""
    dev = PtyDevice(tmp_path / "ttyREC")
    link, _ = board_link(dev)
    stop, codes = threading.Event(), []

    def device():
        t = link._ticks
        link.hello(t, "1.2.3", "4.4", {"force": "ab" * 32})
        while not stop.is_set():
            t = (t + PERIOD_US) % (1 << 30)
            code = link.poll_request()
            if code is not None:
                codes.append(code)
            if code == P.REQ_HELLO:
                link.hello(t, "1.2.3", "4.4", {"force": "ab" * 32})
            link.force(t, 0.0, 0.0, 1.0)
            time.sleep(0.004)
    thread = threading.Thread(target=device, daemon=True)
    thread.start()
    try:
        record(pawlink.open(str(dev.path)), tmp_path / "r.mcap", duration=1.0)
    finally:
        stop.set()
        thread.join(2)
    assert codes.count(P.REQ_STATUS) == 1
