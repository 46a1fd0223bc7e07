"""The board's serial byte stream: USB CDC rings, flow control, line coding, UART bytes.

Re-exported by ``host_emulator.runtime`` (``runtime.SerialPort``); the device's is
``dev.serial``.
"""

import collections
import sys


class SerialPort:
    """The board's serial byte stream (USB CDC; UART writes join it).

    Bytes the board sends go to the sinks ``sink(data, t_us)`` (serial log, in-process tools,
    the pty). Host bytes arrive with ``feed(data)`` (thread-safe: the pty reader thread calls
    it) and board code reads them with ``take(n)``.

    Rings: ``profile.usb_cdc_ring`` bytes each way (``MICROPY_HW_USB_CDC_TX_DATA_SIZE`` /
    ``_RX_DATA_SIZE``: 512 in ``ports/stm32/boards/NICLAV/mpconfigboard.h`` of the 4.4.2
    firmware, 1024 for ARDUINO_NICLA_VISION from 4.6); a ring holds one byte less than its size
    (``usbd_cdc_tx_buffer_full``: put + 1 == get).

    Transmit side as on stm32 (``ports/stm32/usbd_cdc_interface.c``): with no ``link`` the host
    takes every byte at once. A flow-controlled ``link`` (the pty bridge) has ``room()``, the free
    space of the device's TX ring (``tx_capacity``), and ``connected`` (DTR).

    - ``queue(data, timeout_ms)`` is ``usbd_cdc_tx``: it waits while the host is disconnected or
      the ring is full, the timeout restarting with every byte queued, and returns the count.
    - ``write(data)`` is ``usbd_cdc_tx_always`` (stdout, and ``USB_VCP.write`` while the port is
      attached to the REPL): connected, it waits up to 500 ms for room, then (or at once when
      disconnected) the rolling buffer overwrites what was not sent. The emulator drops the
      bytes that do not fit instead and counts them in ``tx_lost``.
    - ``emit(data)`` bypasses flow control (UART bytes, which have their own wire).

    Receive side (``usbd_cdc_receive``): host bytes enter the RX ring; with ``USB_VCP.RTS`` in
    ``usb_flow`` a full ring NAKs the host (the bytes wait, nothing is lost), without it (the
    default: USB_VCP(0) is attached to the REPL, ``usbd_cdc_init``) what does not fit is
    discarded and counted in ``rx_lost``.

    Line coding (``set_line_coding(baud)``, called by the pty bridge when the client sets a
    baud): a baud in ``profile.usb_debug_bauds`` hands the port to another protocol, ``mode``:

    - ``"usbdbg"`` (4.x, ``usbd_cdc_reset_buffers``: 921600 and 12,000,000 enable OpenMV IDE
      debug mode; every SET_LINE_CODING also empties the TX ring): reads return nothing
      (``usbd_cdc_rx``/``_rx_num`` return 0), host bytes go to the IDE command parser (lost),
      and ``usbd_cdc_try_tx`` sends nothing: written bytes stay in the TX ring for the IDE to
      poll; once it is full ``write`` waits 500 ms per byte while connected and overwrites,
      ``queue`` times out.
    - ``"protocol"`` (5.0, ``protocol/omv_protocol_channel_stmusb.c@v5.0.0``: 921600 =
      ``OMV_PROTOCOL_MAGIC_BAUDRATE``): USB_VCP(0) is detached from the REPL with flow
      RTS|CTS, the protocol task takes every host byte (reads return nothing; inferred: it runs
      as a scheduled task before board code can read), ``USB_VCP.write`` queues what fits and
      is sent, and stdout goes to the protocol's stdout channel, not the wire
      (``__wrap_mp_hal_stdout_tx_strn``). Leaving it resets the RX ring.
    """

    ALWAYS_WAIT_MS = 500
    POLL_US = 125               # a USB high-speed microframe: how often the host takes data
    RTS = 1                     # USB_VCP.RTS, USBD_CDC_FLOWCONTROL_RTS
    CTS = 2

    def __init__(self, device):
        self._device = device
        ring = device.profile.usb_cdc_ring
        self.tx_ring = ring
        self.tx_capacity = ring - 1
        self.rx_capacity = ring - 1
        self.sinks = []
        self.link = None
        self.rx = bytearray()
        self._incoming = collections.deque()
        self.tx_bytes = 0
        self.tx_lost = 0
        self.rx_bytes = 0
        self.rx_lost = 0
        self.usb_flow = 0       # USB_VCP.init(flow=...) (0: attached to the REPL, CTS cleared)
        self.baud = None        # the host's line coding, when a link reports it
        self.mode = None        # None, "usbdbg" or "protocol" (see set_line_coding)
        self.held = 0           # usbdbg: bytes sitting unsent in the TX ring
        self.stdout_captured = 0    # protocol: stdout bytes kept off the wire
        self._connected = True
        self.interrupt_char = 3         # USB_VCP.setinterrupt(); -1 turns it off
        self.interrupts = 0

    @property
    def TX_BUFFER(self):
        return self.tx_capacity

    @property
    def connected(self):
        """DTR as seen by USB_VCP.isconnected()."""
        return self._connected if self.link is None else self.link.connected

    @connected.setter
    def connected(self, value):
        self._connected = bool(value)

    # line coding ------------------------------------------------------------
    def set_line_coding(self, baud):
        """The host set ``baud`` (CDC SET_LINE_CODING); returns True when pending TX bytes
        are to be dropped (the 4.x ``usbd_cdc_reset_buffers``)."""
        prof = self._device.profile
        self.baud = baud
        special = baud in prof.usb_debug_bauds
        if prof.usb_debug_mode == "usbdbg":
            self.mode = "usbdbg" if special else None
            self.held = 0
            return True
        was = self.mode
        self.mode = "protocol" if special else None
        if was == "protocol" and self.mode is None:
            self._incoming.clear()          # reattach: rx_buf_put = rx_buf_get = 0
            del self.rx[:]
        return False

    @property
    def usb_rx_blocked(self):
        """USB_VCP reads see nothing: another protocol owns the port."""
        return self.mode is not None

    @property
    def vcp_cts(self):
        """Whether USB_VCP.write takes only what fits (``usbd_cdc_tx_flow``): CTS set by
        ``init(flow=...)`` or by the 5.0 protocol's detach."""
        return bool(self.usb_flow & self.CTS) or self.mode == "protocol"

    # transmit ---------------------------------------------------------------
    def room(self):
        """Bytes the TX ring takes now (0 while the host is disconnected)."""
        if self.mode == "usbdbg":
            return max(0, self.tx_capacity - self.held)
        if self.link is None:
            return sys.maxsize if self._connected else 0
        return self.link.room() if self.link.connected else 0

    def emit(self, data):
        data = bytes(data)
        self.tx_bytes += len(data)
        t_us = self._device.now_us()
        for sink in self.sinks:
            sink(data, t_us)
        return len(data)

    def _put(self, data):
        if self.mode == "usbdbg":
            self.held += len(data)          # stays in the ring: usbd_cdc_try_tx sends nothing
            return len(data)
        return self.emit(data)

    def queue(self, data, timeout_ms):
        """Queue bytes, waiting for room (virtual time); return how many were queued."""
        data = bytes(data)
        if self.link is None and self.mode is None and self._connected:
            # the host takes every byte at once (room() unlimited, _put is emit): the loop
            # below in one step
            if data:
                self.emit(data)
            return len(data)
        dev = self._device
        sent, deadline = 0, None
        while sent < len(data):
            room = self.room()
            if room > 0:
                k = min(room, len(data) - sent)
                self._put(data[sent:sent + k])
                sent += k
                deadline = None
                continue
            if timeout_ms <= 0:
                break
            if deadline is None:
                deadline = dev.now_us() + timeout_ms * 1000
            if dev.now_us() >= deadline:
                break
            # usbd_cdc_tx waits with a bare __WFI(): no scheduled callback runs meanwhile
            # (ports/stm32/usbd_cdc_interface.c@v1.19.1..v1.27.0)
            dev.wait_for(lambda: self.room() > 0, min(deadline, dev.now_us() + self.POLL_US),
                         deliver=False)
        return sent

    def write(self, data):
        """``usbd_cdc_tx_always``: returns len(data); what does not fit is lost (counted)."""
        data = bytes(data)
        if self.mode == "usbdbg":
            return self._write_held(data)
        sent = self.queue(data, self.ALWAYS_WAIT_MS if self.connected else 0)
        self.tx_lost += len(data) - sent
        return len(data)

    def _write_held(self, data):
        """IDE debug mode: the ring never drains; once full every byte waits 500 ms while the
        host is connected (bare WFI), then overwrites the oldest."""
        fits = min(len(data), self.room())
        self.held += fits
        over = len(data) - fits
        if over:
            self.tx_lost += over
            if self.connected:
                dev = self._device
                dev.wait_for(lambda: self.mode != "usbdbg",
                             dev.now_us() + over * self.ALWAYS_WAIT_MS * 1000, deliver=False)
        return len(data)

    def stdout(self, data):
        """Board stdout (print, tracebacks): the REPL's ``write``, or, while the 5.0 protocol
        owns the port, its stdout channel (kept off the wire)."""
        if self.mode == "protocol":
            self.stdout_captured += len(data)
            return len(data)
        return self.write(data)

    # receive ----------------------------------------------------------------
    def feed(self, data):
        if self.mode is not None:
            self.rx_lost += len(data)       # the IDE / protocol parser takes them
            return
        data = bytes(data)
        if self.interrupt_char >= 0 and self.interrupt_char in data:
            # usbd_cdc_receive: the interrupt character (Ctrl-C while main.py runs, set by
            # pyexec) is dropped and raises KeyboardInterrupt at the next pending check
            self.interrupts += data.count(self.interrupt_char)
            data = data.replace(bytes([self.interrupt_char]), b"")
            self._device.keyboard_interrupt = True
        self._incoming.append(data)

    def _drain(self):
        while self._incoming:
            room = self.rx_capacity - len(self.rx)
            chunk = self._incoming[0]
            if len(chunk) <= room:
                self._incoming.popleft()
            elif self.usb_flow & self.RTS:
                if room <= 0:
                    return                  # NAK: the host holds the rest
                self._incoming[0] = chunk[room:]
                chunk = chunk[:room]
            else:
                self._incoming.popleft()
                self.rx_lost += len(chunk) - max(room, 0)
                chunk = chunk[:max(room, 0)]
            self.rx += chunk
            self.rx_bytes += len(chunk)

    def available(self):
        self._drain()
        return len(self.rx)

    def take(self, n=-1):
        self._drain()
        if n < 0:
            n = len(self.rx)
        out = bytes(self.rx[:n])
        del self.rx[:n]
        return out

    def peek(self):
        self._drain()
        return bytes(self.rx)
