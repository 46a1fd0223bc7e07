"""Emulator core: the run CLI (exit codes, --seconds, --serial-log, --truth, --pty) and
determinism."""

import csv
import os
import re
import select
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from host_emulator import runner

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable


def script(tmp_path, code, name="main.py"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(code))
    return path


def cli(*args, timeout=60):
    return subprocess.run([PY, "-m", "host_emulator", "run", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


FOREVER = """
    import time
    n = 0
    while True:
        time.sleep_ms(10)
        n += 1
"""


def test_seconds_stops_an_endless_script_with_status_0(tmp_path):
    proc = cli(script(tmp_path, FOREVER), "--seconds", "2")
    assert proc.returncode == 0, proc.stderr
    device_s = float(re.search(r"device_s\s+(\S+)", proc.stderr).group(1))
    assert device_s == pytest.approx(2.0, abs=1e-3)


def test_a_raising_script_exits_1_with_a_micropython_traceback(tmp_path):
    (tmp_path / "lib").mkdir()
    script(tmp_path, "def boom():\n    raise ValueError('bad frame 3')\n", "lib/thing.py")
    proc = cli(script(tmp_path, "import sys\nsys.path.append('lib')\nimport thing\nthing.boom()\n"))
    assert proc.returncode == 1
    assert ('Traceback (most recent call last):\n  File "main.py", line 4, in <module>\n'
            '  File "lib/thing.py", line 2, in boom\nValueError: bad frame 3\n') in proc.stderr


def test_a_syntax_error_names_the_board_file_and_line(tmp_path):
    proc = cli(script(tmp_path, "x = 1\nif x\n    pass\n"))
    assert proc.returncode == 1
    assert ('Traceback (most recent call last):\n  File "main.py", line 2\nSyntaxError: '
            in proc.stderr)


def test_sys_exit_status_and_a_clean_end(tmp_path):
    assert cli(script(tmp_path, "import sys\nsys.exit(4)\n")).returncode == 4
    assert cli(script(tmp_path, "x = 1\n")).returncode == 0


def test_bad_stimulus_is_a_clear_cli_error(tmp_path):
    proc = cli(script(tmp_path, "x = 1\n"), "--stimulus", "png:%s" % (tmp_path / "none"))
    assert proc.returncode == 2 and "no such folder" in proc.stderr


def test_serial_log_holds_every_byte(tmp_path):
    payload = bytes(range(256))
    path = script(tmp_path, """
        import pyb, time
        u = pyb.USB_VCP()
        u.send(bytes(range(256)))
        pyb.UART("LP1", 115200).write(b"uart")
        time.sleep_ms(5)
        print("end")
    """)
    log = tmp_path / "serial.bin"
    proc = cli(path, "--serial-log", log)
    assert proc.returncode == 0, proc.stderr
    assert log.read_bytes() == payload + b"uart" + b"end\r\n"


def test_runs_are_deterministic(tmp_path):
    path = script(tmp_path, """
        import pyb, time, audio, ustruct
        u = pyb.USB_VCP()
        def cb(buf):
            u.send(ustruct.pack("<I", time.ticks_us()))
        audio.init()
        audio.start_streaming(cb)
        while True:
            u.send(ustruct.pack("<I", time.ticks_us()))
            s = 0
            for i in range(50):
                s += i
            time.sleep_ms(3)
    """)
    outs = []
    for _ in range(2):
        sent = bytearray()
        res = runner.run(str(path), seconds=0.5, on_tx=lambda d, t: sent.extend(d))
        assert res.exit_code == 0, res.error
        outs.append(bytes(sent))
    assert outs[0] == outs[1] and len(outs[0]) > 400


def test_truth_csv_has_one_row_per_camera_frame(tmp_path):
    path = script(tmp_path, """
        import sensor, time
        sensor.reset()
        sensor.set_pixformat(sensor.GRAYSCALE)
        sensor.set_framesize(sensor.HQVGA)
        for i in range(10):
            img = sensor.snapshot()
            if i == 5:
                time.sleep_ms(60)       # 2.6 periods: with the 3 buffers HQVGA gets, the
                                        # newest frame comes back at once, one is dropped
    """)
    truth = tmp_path / "truth.csv"
    res = runner.run(str(path), truth=str(truth))
    assert res.exit_code == 0, res.error
    rows = list(csv.reader(truth.open()))
    assert rows[0] == ["t_us", "fx", "fy", "fz", "roll", "pitch", "yaw", "impact", "terrain"]
    assert res.summary["frames_dropped"] == 1
    assert len(rows) - 1 == res.summary["frames_captured"] + 1
    stamps = [int(r[0]) for r in rows[1:]]
    assert all(abs(b - a - 1e6 / 43) <= 1 for a, b in zip(stamps, stamps[1:]))


ECHO = """
    import pyb, time
    u = pyb.USB_VCP()
    while True:
        if u.any():
            u.write(u.read().upper())
        time.sleep_ms(2)
"""


def _read_until(fd, want, timeout=5.0):
    got = b""
    end = time.monotonic() + timeout
    while want not in got and time.monotonic() < end:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if ready:
            got += os.read(fd, 1024)
    return got


def test_pty_round_trip_survives_reconnection(tmp_path):
    import termios
    import tty
    proc = subprocess.Popen([PY, "-m", "host_emulator", "run", str(script(tmp_path, ECHO)),
                             "--pty", "--seconds", "4"], cwd=REPO, stderr=subprocess.PIPE,
                            text=True)
    try:
        line = proc.stderr.readline()
        assert line.startswith("PTY /dev/"), line
        path = line.split()[1]
        for word in (b"ping", b"again"):
            fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
            tty.setraw(fd)
            termios.tcflush(fd, termios.TCIOFLUSH)
            os.write(fd, word)
            assert word.upper() in _read_until(fd, word.upper())
            os.close(fd)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()

