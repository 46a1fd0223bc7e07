"""Run a board script on a fresh emulated device: ``python -m host_emulator run`` and ``run()``.

Each run boots a new :class:`runtime.Device` (fresh clock, heap, shim state) and a new board
module world (``boardlib.Board``), runs the script as ``__main__`` under cost accounting and
returns a :class:`RunResult`. ``seconds`` counts device time: when the virtual clock passes it
the script is stopped and the run ends with exit status 0. A script that raises ends with
status 1 and its MicroPython-style traceback; ``sys.exit(n)`` ends with status n; Ctrl-C
with 130.
"""

import csv
import fcntl
import os
import select
import struct
import sys
import threading
import time
import tty

from host_emulator import boardlib, runtime, staging, stimulus as stimulus_mod

TRUTH_COLUMNS = stimulus_mod.TRUTH_KEYS


class RunResult:
    """Outcome of a run: ``exit_code``, ``error`` (traceback text or None), ``summary``,
    ``device``."""

    def __init__(self, exit_code, error, summary, device):
        self.exit_code = exit_code
        self.error = error
        self.summary = summary
        self.device = device

    def __repr__(self):
        return "RunResult(exit_code=%d, device_s=%.3f)" % (self.exit_code,
                                                           self.summary["device_s"])


_TCGETS2 = 0x802C542A          # struct termios2: c_ospeed at byte 40 (any baud, BOTHER included)


def _pty_baud(fd):
    """The baud the client set on the pty (its termios output speed), or None."""
    try:
        return struct.unpack_from("I", fcntl.ioctl(fd, _TCGETS2, bytes(44)), 40)[0]
    except OSError:
        return None


class PtyBridge:
    """USB_VCP as a pseudo-terminal, with the board's TX ring draining into it as the host reads.

    The bridge is the serial port's flow-controlled ``link`` (``runtime.SerialPort``): the
    board's bytes wait in a ring of ``serial.tx_capacity`` bytes (``profile.usb_cdc_ring`` - 1,
    the device side) and move into the pty whenever it has room, so a slow host blocks the
    board's sends, as USB does, instead of losing bytes. ``connected`` (DTR) is whether a client
    has the pty open: the bridge does not hold the slave side, so the master reports a hang-up
    while nobody has it open. A client may close and reopen the device during a run.

    The baud the client sets (termios) is the CDC line coding: the bridge polls it and hands
    every change to ``serial.set_line_coding``, so 921600 (and 12,000,000 on 4.x) switch the
    port to OpenMV IDE debug mode / the OpenMV protocol as on the board; on 4.x each change
    also empties the TX ring (``usbd_cdc_reset_buffers``).
    """

    def __init__(self, serial):
        self.serial = serial
        self.master, slave = os.openpty()
        tty.setraw(slave)                   # the settings outlive this descriptor
        self.path = os.ttyname(slave)
        os.close(slave)
        os.set_blocking(self.master, False)
        self.capacity = serial.tx_capacity
        self._ring = bytearray()
        self._lock = threading.Lock()
        self._poll = select.poll()
        self._poll.register(self.master, select.POLLIN)
        self._stop = threading.Event()
        self.baud = _pty_baud(self.master)
        self._thread = threading.Thread(target=self._run, name="pty-bridge", daemon=True)
        self._thread.start()

    @property
    def connected(self):
        return not any(ev & select.POLLHUP for _, ev in self._poll.poll(0))

    def room(self):
        with self._lock:
            self._flush()
            return max(0, self.capacity - len(self._ring))

    def sink(self, data, t_us):
        with self._lock:
            self._ring += data
            self._flush()

    def _flush(self):
        while self._ring:
            try:
                n = os.write(self.master, self._ring)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:             # no client: the ring waits for one
                return
            del self._ring[:n]

    def _line_coding(self):
        baud = _pty_baud(self.master)
        if baud is None or baud == self.baud:
            return
        self.baud = baud
        with self._lock:
            if self.serial.set_line_coding(baud):
                del self._ring[:]

    def _run(self):
        while not self._stop.is_set():
            self._line_coding()
            pending = [self.master] if self._ring else []
            readable, writable, _ = select.select([self.master], pending, [], 0.002)
            if writable:
                with self._lock:
                    self._flush()
            if not readable:
                continue
            self._line_coding()         # a client's baud applies to the bytes it then sends
            try:
                data = os.read(self.master, 4096)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:             # EIO: nobody has the pty open
                time.sleep(0.005)
                continue
            if data:
                self.serial.feed(data)

    def close(self):
        self._stop.set()
        self._thread.join(timeout=1)
        os.close(self.master)


def _feed_rx(dev, rx):
    if rx is None:
        return
    if isinstance(rx, (bytes, bytearray, memoryview)):
        dev.serial.feed(rx)
        return
    for t_us, data in rx:
        dev.add_timer(t_us, lambda d, data=bytes(data): d.serial.feed(data), host=True)


def boot(dev, flash, script, board=None):
    """Run ``script`` as ``main.py`` on ``dev``, and again on every reset, as the board does.

    A reset (:class:`runtime.Reset`: ``machine.reset()`` or the watchdog running out) boots the
    same device afresh (:meth:`runtime.Device.reboot`) and runs the script in a new module
    world. With the watchdog running, a script that ends or raises leaves the board in the
    REPL (its traceback printed on the USB stream, as ``pyexec`` prints it) until the watchdog
    resets it. Returns the Board of the last boot; its exception propagates when no watchdog
    runs."""
    while True:
        if board is None:
            board = boardlib.Board(flash, dev)
        try:
            try:
                board.run(script)
            except (Exception, SystemExit) as exc:
                if dev.watchdog is None:
                    raise
                if not isinstance(exc, SystemExit):
                    dev.print_exception(exc)
            if dev.watchdog is None:
                return board
            dev.wait_until(float("inf"))    # the REPL idles: the watchdog resets the board
        except runtime.Reset as reset:
            dev.reboot(reset.cause, reset.why)
            board = None


def run(script=None, firmware="4.4", seconds=None, flash=None, stimulus="constant", truth=None,
        serial_log=None, pty=False, realtime=False, on_tx=None, rx=None, quiet=True,
        costs="central"):
    """Run ``script`` on a fresh device and return a :class:`RunResult`.

    ``flash``: the flash folder (a staged flash: ``--flash DIR``); without a ``script`` its
    ``main.py`` runs. Without ``flash`` a script with a stager (``staging``: the repository's
    ``board/main.py``) boots from a freshly staged flash, any other from its own folder.

    ``costs``: the device-time cost set, ``"central"`` or ``"pessimistic"``
    (``runtime.CostModel``, ``docs/device_time.md``).

    ``rx`` is host-to-board input: bytes available at boot, or ``[(t_us, bytes), ...]``.
    ``on_tx(data, t_us)`` sees every byte the board sends. ``quiet=False`` prints the summary
    (and a traceback) on stderr."""
    source = stimulus_mod.parse(stimulus)
    with staging.prepared(script, flash) as (flash, script):
        return _run(script, flash, source, firmware, seconds, truth, serial_log, pty, realtime,
                    on_tx, rx, quiet, costs)


def _run(script, flash, source, firmware, seconds, truth, serial_log, pty, realtime, on_tx, rx,
         quiet, costs):
    dev = runtime.Device(firmware, stimulus=source, seconds=seconds, realtime=realtime or pty,
                         costs=costs)
    runtime.set_device(dev)
    if truth:
        dev.truth = []
    closers = []
    if serial_log:
        log = open(serial_log, "wb")
        dev.serial.sinks.append(lambda data, t_us: log.write(data))
        closers.append(log.close)
    if on_tx is not None:
        dev.serial.sinks.append(on_tx)
    bridge = None
    if pty:
        bridge = PtyBridge(dev.serial)
        dev.serial.sinks.append(bridge.sink)
        dev.serial.link = bridge
        closers.append(bridge.close)
    _feed_rx(dev, rx)
    board = boardlib.Board(flash, dev)
    exit_code, error = 0, None
    if pty:
        sys.stderr.write("PTY %s t0_monotonic=%.6f\n" % (bridge.path, dev.anchor()))
        sys.stderr.flush()
    wall0 = time.perf_counter()
    try:
        board = boot(dev, flash, script, board)
    except runtime.TimeLimit:
        pass
    except runtime.HardFault as exc:
        exit_code, error = 3, "HardFault: %s\n" % exc
    except SystemExit as exc:
        exit_code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except KeyboardInterrupt as exc:
        exit_code, error = 130, board.format_exception(exc)
    except Exception as exc:        # the script's own error
        exit_code, error = 1, board.format_exception(exc)
    finally:
        wall = time.perf_counter() - wall0
        for close in closers:
            close()
    if truth:
        write_truth(truth, dev.truth)
    summary = summarize(dev, wall)
    if not quiet:
        if error:
            sys.stderr.write(error)
        sys.stderr.write(format_summary(summary))
    return RunResult(exit_code, error, summary, dev)


def write_truth(path, rows):
    """One CSV row per camera frame: t_us,fx,fy,fz,roll,pitch,yaw,impact,terrain."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(TRUTH_COLUMNS)
        for row in rows:
            writer.writerow([row[key] for key in TRUTH_COLUMNS])


def summarize(dev, wall_s):
    """The run summary as a dict (figures in bytes, ms and s)."""
    st = dev.stats
    device_us = dev.now_us()
    frames = st["frames_captured"]
    calls = st["callbacks_delivered"]
    busy_us = max(0.0, device_us - st["idle_us"])

    def per(total, count, scale=1.0):
        return round(total * scale / count, 4) if count else None

    return {
        "firmware": dev.profile.name,
        "costs": dev.cost.costs,
        "device_s": device_us / 1e6,
        "host_s": round(wall_s, 4),
        "device_s_per_host_s": round(device_us / 1e6 / wall_s, 3) if wall_s > 0 else None,
        "busy_fraction": round(busy_us / device_us, 4) if device_us else 0.0,
        "frames_captured": frames,
        "frames_dropped": st["frames_dropped"],
        "host_ms_per_frame": per(wall_s, frames, 1e3),
        "device_ms_per_frame": per(device_us, frames, 1e-3),
        "busy_ms_per_frame": per(busy_us, frames, 1e-3),
        "callbacks_delivered": calls,
        "callbacks_dropped": st["callbacks_dropped"],
        "host_ms_per_callback": per(st["callback_host_s"], calls, 1e3),
        "device_ms_per_callback": per(st["callback_device_us"], calls, 1e-3),
        "device_ms_per_callback_max": round(st["callback_max_us"] / 1e3, 4),
        "heap_capacity_bytes": dev.heap.capacity,
        "heap_peak_bytes": dev.heap.peak,
        "fb_peak_bytes": dev.fb.peak,
        "arena_bytes": st.get("arena_bytes"),
        "serial_tx_bytes": dev.serial.tx_bytes,
        "serial_tx_lost_bytes": dev.serial.tx_lost,
        "serial_rx_bytes": dev.serial.rx_bytes,
    }


def format_summary(summary):
    lines = ["-- run summary (firmware %s, %s costs) --" % (summary["firmware"],
                                                          summary.get("costs", "central"))]
    for key, value in summary.items():
        if key not in ("firmware", "costs"):
            lines.append("%-28s %s" % (key, "-" if value is None else value))
    return "\n".join(lines) + "\n"
