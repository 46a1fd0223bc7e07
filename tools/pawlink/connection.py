"""A paw on a serial port, the emulator's pty, or a recorded serial log.

    conn = Connection("/dev/ttyACM0")         # or "/dev/pts/7", "socket://host:port", "run.bin"
    for msg in conn.messages():               # waits for hello, checks the protocol version
        print(msg.kind, msg.t_host, msg.fields)

Live ports: after opening, the client asks for a hello (REQ_HELLO) and waits ``hello_timeout``
seconds for one. A message from another protocol version raises :class:`ProtocolMismatch`, which
names both versions. When the port goes away (the cable is pulled, or the pty closes), the
client closes it, waits for the path to come back and reopens it. The decoder, its counters
(CRC errors, sequence gaps, lost messages) and the clock map all survive the reconnect. The
messages missed in between show up as one sequence gap, and a device that rebooted shows up as
a restart, whose clock is fitted from scratch.

By default it waits for the paw forever (a pulled cable comes back). ``reconnect_timeout=S``
bounds the wait: the link counts as down from the failed read until a message decodes again
(a port that reopens but stays silent, or carries something else, is still down), and when
it has been down for S seconds, :class:`LinkLost` is raised from ``messages()``; so it is
when, after a first message, the port stays open but no message decodes for S seconds
(``silent``: the paw sends a status every second). ``down_since``,
:meth:`Connection.reconnect_left` and :meth:`Connection.silent_for` say, from any thread,
whether the link is down or quiet and how long is left. ``close()`` may be called from
another thread: the read in progress is cancelled and ``messages()`` ends.

Terrain messages also get ``t_impact_host``, the host time of the impact onset.

Host times are readings of ``clock`` (default ``time.time``: wall time, what MCAP ``log_time``
and ROS stamps carry); pass ``clock=time.monotonic`` to share a monotonic timeline with other
sensors (the collection rig does). Each read takes what the port holds (at least one byte, at
most ``read_size``), so a message is stamped as soon as its last byte is there: pyserial's
``read(n)`` would wait for n bytes or its 50-ms timeout.

Recorded logs (a regular file of raw link bytes, e.g. ``host_emulator run --serial-log``) are
decoded as they are: no host arrival times, so ``t_host`` stays None. A log does not have to
contain a hello.
"""
import math
import os
import threading
import time

import serial

from .clock import ClockMap
from .decoder import Decoder
from .protocol import P, request_frame


#: USB baud pawlink sets by default. USB CDC ignores the rate, except that OpenMV gives some rates
#: to its own protocols: 921600 and 12,000,000 put the 4.x USB_VCP in OpenMV IDE debug mode
#: (``IDE_BAUDRATE_SLOW``/``_FAST`` in ``ports/stm32/usbd_cdc_interface.c``: reads return nothing,
#: writes are not sent), and on 5.0 921600 is ``OMV_PROTOCOL_MAGIC_BAUDRATE``
#: (``protocol/omv_protocol.h@v5.0.0``: the OpenMV protocol takes the port). A UART link needs
#: the UART's rate instead (``config.json`` ``uart.baud``, default 921600): pass it.
DEFAULT_BAUD = 115200


class ProtocolMismatch(RuntimeError):
    """The paw speaks another protocol version than this client."""


class NoHello(TimeoutError):
    """No hello message arrived in time."""


class LinkLost(ConnectionError):
    """No message came through for ``reconnect_timeout`` seconds: the link went down and the
    paw did not come back, or (``silent``) the port stayed open but nothing decoded on it.

    ``source`` is the port, ``timeout`` the deadline in seconds, ``down_since`` the
    ``time.time()`` at which the link went down (or the last message came)."""

    def __init__(self, source, timeout, down_since, silent=False):
        self.source, self.timeout, self.down_since = source, timeout, down_since
        self.silent = silent
        at = time.strftime("%H:%M:%S", time.localtime(down_since))
        if silent:
            text = ("%s: the port is open but no message came from the paw for %g s, since %s "
                    "(its firmware stopped?)" % (source, timeout, at))
        else:
            text = ("%s: the link went down at %s and no paw spoke on it again within %g s "
                    "(unplugged, crashed or without power?)" % (source, at, timeout))
        super().__init__(text)


class Connection:
    """Messages from one paw, with host times from an online clock fit.

    ``reconnect``: reopen the port when it goes away (False: the read error is raised);
    ``reconnect_timeout``: seconds the link may stay down before :class:`LinkLost` (None or
    ``math.inf``: forever, the default)."""

    def __init__(self, source, baudrate=DEFAULT_BAUD, hello_timeout=5.0, reconnect=True,
                 reconnect_timeout=None, read_size=4096, clock=time.time):
        self.source = str(source)
        self.baudrate = baudrate
        self.hello_timeout = hello_timeout
        self.reconnect = reconnect
        if reconnect_timeout is not None and math.isinf(reconnect_timeout):
            reconnect_timeout = None
        if reconnect_timeout is not None and not reconnect_timeout > 0:
            raise ValueError("reconnect_timeout=%r: give seconds > 0, or None to wait forever "
                             "(reconnect=False not to reconnect)" % (reconnect_timeout,))
        self.reconnect_timeout = reconnect_timeout
        #: ``time.monotonic()`` at which the link went down; None while it is up
        self.down_since = None
        self._down_wall = None
        self._heard = None                # time.monotonic() of the last message
        self.read_size = read_size
        self.host_clock = clock
        self.decoder = Decoder()
        self.clock = ClockMap()
        self.reconnects = 0
        self.is_log = os.path.isfile(self.source)
        self._port = None
        self._session = 0
        self._seq = 0
        self._closed = False
        self._until = None                # time.monotonic() at which messages(duration) ends
        self._io = threading.Lock()       # a read in progress vs close() from another thread

    # -- public -----------------------------------------------------------------------------

    @property
    def stats(self):
        return self.decoder.stats

    @property
    def hello(self):
        return self.decoder.hello

    def reconnect_left(self):
        """Seconds left before :class:`LinkLost` while the link is down (``math.inf`` without
        a ``reconnect_timeout``); None while it is up."""
        since = self.down_since
        if since is None:
            return None
        if self.reconnect_timeout is None:
            return math.inf
        return max(0.0, since + self.reconnect_timeout - time.monotonic())

    def silent_for(self):
        """Seconds since the last message while the link is up; None while it is down or
        before the first message (a port silent from the start is :class:`NoHello`'s)."""
        heard = self._heard
        if heard is None or self.down_since is not None:
            return None
        return max(0.0, time.monotonic() - heard)

    def messages(self, duration=None):
        """Yield decoded messages; stop after ``duration`` host seconds (None: forever)."""
        stop = self._until = None if duration is None else time.monotonic() + duration
        if self.is_log:
            yield from self._from_log()
            return
        self._open()
        try:
            yield from self._await_hello()
            while not self._closed and (stop is None or time.monotonic() < stop):
                for msg in self._read():
                    yield msg
        finally:
            self.close()

    __iter__ = messages

    def request(self, code):
        """Send a request (``P.REQ_HELLO``, ``P.REQ_STATUS``, ``P.REQ_AUDIO_CLIP``,
        ``P.REQ_TARE``); False when no port is open or the write fails."""
        port = self._port
        if port is None:
            return False
        # a sequence number whose frame holds no 0x03 (Ctrl-C to the board); no code is 3
        frame, self._seq = request_frame(code, self._seq)
        try:
            port.write(frame)
            port.flush()
        except (serial.SerialException, OSError):
            return False
        except Exception:                   # closed under us by another thread
            if self._closed:
                return False
            raise
        return True

    def close(self):
        """Close the port; from another thread, the read in progress is cancelled first and
        ``messages()`` ends."""
        self._closed = True
        port = self._port
        if port is not None and hasattr(port, "cancel_read"):
            try:
                port.cancel_read()
            except Exception:               # already closed by the reading thread
                pass
        with self._io:
            self._close_port()

    def _close_port(self):
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- internals --------------------------------------------------------------------------

    def _from_log(self):
        with open(self.source, "rb") as fh:
            while True:
                chunk = fh.read(1 << 16)
                for msg in self.decoder.feed(chunk, final=not chunk):
                    self._check_version(msg)
                    yield msg
                if not chunk:
                    return

    def _open(self):
        self._port = serial.serial_for_url(self.source, baudrate=self.baudrate, timeout=0.05)
        self.request(P.REQ_HELLO)

    def _await_hello(self):
        deadline = time.monotonic() + self.hello_timeout
        held = []
        while self.decoder.hello is None:
            if time.monotonic() > deadline:
                s = self.decoder.stats
                raise NoHello("no hello from %s within %.1f s (%d bytes, %d CRC errors, %d "
                              "messages): is the paw running the TRACE firmware (board/main.py)?"
                              % (self.source, self.hello_timeout, s.bytes, s.crc_errors,
                                 s.messages))
            held += self._read()
            if len(held) > 1000:
                del held[:-1000]
        yield from held

    def _read(self):
        with self._io:
            port = self._port
            if port is None or self._closed:
                return []
            try:
                data = port.read(min(self.read_size, max(1, port.in_waiting)))
                failed = False
            except (serial.SerialException, OSError):     # EIO, or the device node is gone
                if not self.reconnect and not self._closed:
                    raise
                failed = True
        if self._closed:
            return []
        if failed:
            self._went_down()
            self._reopen()
            return []
        if not data:
            self._check_deadline()
            return []
        host_s = self.host_clock()
        msgs = self.decoder.feed(data)
        if not msgs:
            self._check_deadline()
            return []
        self._heard = time.monotonic()
        if self.down_since is not None:         # a message came through: the link is back
            self.down_since = self._down_wall = None
        for msg in msgs:
            self._check_version(msg)
            if msg.session != self._session:
                self._session = msg.session
                self.clock.reset()
            if msg.t_device_us is not None:
                self.clock.update(msg.t_device_us, host_s)
        for msg in msgs:
            if msg.t_device_us is not None:
                msg.t_host = self.clock.to_host(msg.t_device_us)
            if msg.kind == "terrain":
                msg.fields["t_impact_host"] = self.clock.to_host(msg.impact_t_us)
        return msgs

    def _check_version(self, msg):
        if msg.kind == "unsupported":
            raise ProtocolMismatch(
                "%s speaks link protocol version %d, this pawlink speaks version %d: update "
                "tools/pawlink or flash matching firmware" % (self.source, msg.version, P.VERSION))

    def _went_down(self):
        if self.down_since is None:
            self.down_since, self._down_wall = time.monotonic(), time.time()

    def _check_deadline(self):
        """Raise :class:`LinkLost` once the link has been down, or the open port silent,
        for ``reconnect_timeout`` s."""
        timeout = self.reconnect_timeout
        if timeout is None:
            return
        now = time.monotonic()
        if self.down_since is not None:
            if now - self.down_since < timeout:
                return
            lost = LinkLost(self.source, timeout, self._down_wall)
        elif self._heard is not None and now - self._heard >= timeout:
            lost = LinkLost(self.source, timeout, time.time() - (now - self._heard), silent=True)
        else:
            return
        with self._io:
            self._close_port()
        raise lost

    def _reopen(self):
        """Close the port and open its path again, every 0.1 s until it opens (or the
        duration of ``messages()`` ends); the link stays down until a message decodes."""
        with self._io:
            self._close_port()
        while not self._closed and (self._until is None or time.monotonic() < self._until):
            self._check_deadline()
            time.sleep(0.1)
            try:
                self._open()
            except (serial.SerialException, OSError):
                continue
            self.reconnects += 1
            return
