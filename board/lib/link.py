"""Send results to the host over USB_VCP or a UART, and read its requests (docs/protocol.md).

    link = Link(pyb.USB_VCP())
    link.hello(time.ticks_us(), "1.0.0", "4.4", {"force": "3fa2..."})
    link.force(time.ticks_us(), fx, fy, fz)

Times: every ``t_us`` argument (and ``impact_t_us``, ``first_sample_t_us``) is a
``time.ticks_us()`` reading. Those wrap (at 2**30 on the board). The link adds their
``ticks_diff`` against the newest time it has sent to its own counter: the wire's monotonic
32-bit microsecond count (wraps at 2**32, about 71.6 min), kept as two small ints. Earlier
times (an impact onset) are fine as long as they lie within 2**29 us (about 9 min) of the
newest one; a status message every second keeps that.

Buffers are made once: the force message (43 Hz) has a 28-byte frame of its own whose sync,
version, type and length bytes are written at start-up, so a message is one ``pack_into`` of
seq, time, length and payload, the CRC over a view made once and one write; the other stream
messages (terrain, status, hello) share one small buffer, frame and audio chunks a 4 kB one
made on first use (collection mode only). A force message allocates nothing but the CRC's int
(a small big-int on a 32-bit port when the CRC is 2**30 or more); the others also make two
short-lived memoryview slices.

``port.write`` on USB_VCP (``ports/stm32/usb.c``, ``pyb_usb_vcp_write`` ->
``usbd_cdc_tx_flow``): USB_VCP(0) is attached to the REPL, so by default it waits up to 500 ms
for room in the 1 kB TX ring while the host is connected, then overwrites what is unsent, and
returns the full length; after ``init(flow=USB_VCP.CTS)`` it takes only what fits (a count, or
None when nothing does). Both are handled: stream messages are offered once and a short write
counts in ``dropped`` (reported in status as ``link_dropped``; the host resynchronises); frame
and audio chunks, which the host asked for, retry their remainder for up to ``bulk_retries`` ms.
"""
from micropython import const
import binascii
import struct
import time

import protocol

pack_into = struct.pack_into    # one global lookup per call in force() instead of two
crc32 = binascii.crc32
ticks_diff = time.ticks_diff

_H = protocol.HEADER_SIZE
_SMALL_PAYLOAD = const(256)
_FORCE_N = const(12)            # FORCE payload bytes (FORCE_FMT)
_FORCE_END = const(24)          # HEADER_SIZE + _FORCE_N: where the force frame's CRC goes
_FORCE_LEN = const(28)          # the whole force frame
# seq, t_us low and high halves, length, then the payload: packed from offset 4 of the force
# frame (sync, version and type are written once)
_FORCE_TAIL = "<HHHH" + protocol.FORCE_FMT[1:]
_RX_SIZE = const(64)
_REQUEST_LEN = const(17)        # HEADER_SIZE + 1 + CRC_SIZE
_MASK = const(0x3FFFFFFF)


class Link:
    """Framed messages to ``port`` (anything with write(buf), any() and read(n))."""

    def __init__(self, port, bulk_retries=200):
        self._port = port
        self._bulk_retries = bulk_retries
        self._seq = 0
        self._ticks = time.ticks_us()
        self._low = self._ticks & _MASK     # wire time = _wraps * 2**30 + _low
        self._wraps = 0
        self._lo = 0
        self._hi = 0
        self._small = bytearray(_H + _SMALL_PAYLOAD + protocol.CRC_SIZE)
        self._small_mv = memoryview(self._small)
        # force, the 43 Hz message, has a frame of its own: the constant header bytes written
        # here, a view of what its CRC covers, the port's bound write, all made once
        self._force = bytearray(_FORCE_LEN)
        struct.pack_into(protocol.HEADER_FMT, self._force, 0, protocol.SYNC0, protocol.SYNC1,
                         protocol.VERSION, protocol.FORCE, 0, 0, 0, _FORCE_N)
        self._force_mv = memoryview(self._force)
        self._force_crc = self._force_mv[2:_FORCE_END]
        self._write = port.write
        self._bulk = None
        self._bulk_mv = None
        self._rx = bytearray(_RX_SIZE)
        self._rx_n = 0
        self.dropped = 0

    # -- device -> host -------------------------------------------------------------------

    def force(self, t_us, fx, fy, fz):
        # the 43 Hz message, written out flat (no helper call but the clock's): one pack_into
        # of seq, time, length and payload into its own frame, the CRC, one write
        self._stamp(t_us)
        seq = self._seq
        self._seq = (seq + 1) & 0xFFFF
        f = self._force
        pack_into(_FORCE_TAIL, f, 4, seq, self._lo, self._hi, _FORCE_N, fx, fy, fz)
        pack_into("<I", f, _FORCE_END, crc32(self._force_crc))
        k = self._write(f)
        if k != _FORCE_LEN:                     # short: as _send with no retries
            if k:
                self._rest(self._force_mv, k, _FORCE_LEN, 0)
            else:
                self.dropped += 1

    def terrain(self, t_us, impact_t_us, label_index, probs):
        b = self._small
        n = len(probs)
        self._stamp(impact_t_us)
        struct.pack_into(protocol.TERRAIN_FMT, b, _H, self._lo, self._hi, label_index, n)
        o = _H + protocol.TERRAIN_SIZE
        for i in range(n):
            struct.pack_into(protocol.PROB_FMT, b, o, probs[i])
            o += 4
        self._send(protocol.TERRAIN, t_us, o - _H, b, self._small_mv, 0)

    def status(self, t_us, **fields):
        """The status; ``reference`` (a ``protocol.REF_*``, None: left out) and ``tares`` are
        the reference fields after the fault text (docs/protocol.md)."""
        fields.setdefault("link_dropped", self.dropped)
        text = fields.pop("fault_text", "")
        ref = fields.pop("reference", None)
        tares = fields.pop("tares", 0)
        values = [fields.pop(name, 0) for name in protocol.STATUS_FIELDS]
        if fields:
            raise TypeError("status() got unknown fields: %s" % ", ".join(fields))
        b = self._small
        struct.pack_into(protocol.STATUS_FMT, b, _H, *values)
        o = self._put_str(_H + protocol.STATUS_SIZE, text, protocol.FAULT_TEXT_MAX)
        if ref is not None:
            struct.pack_into(protocol.STATUS_REF_FMT, b, o, ref, tares & 0xFFFF)
            o += protocol.STATUS_REF_SIZE
        self._send(protocol.STATUS, t_us, o - _H, b, self._small_mv, 0)

    def hello(self, t_us, fw_version, profile, model_hashes, labels=protocol.TERRAIN_LABELS,
              reset=None):
        """Announce the firmware; ``model_hashes``: name -> hex digest (sha256 or a prefix);
        ``reset``: why the board last restarted ("watchdog", "power-on"...), sent after the
        models as one more str8 (docs/protocol.md)."""
        o = self._put_str(_H, fw_version, protocol.STR_MAX)
        o = self._put_str(o, profile, protocol.STR_MAX)
        o = self._put_count(o, len(labels))
        for label in labels:
            o = self._put_str(o, label, protocol.STR_MAX)
        o = self._put_count(o, len(model_hashes))
        for name in model_hashes:
            o = self._put_str(o, name, protocol.STR_MAX)
            digest = model_hashes[name]
            raw = binascii.unhexlify(digest) if isinstance(digest, str) else bytes(digest)
            o = self._put_bytes(o, raw[:protocol.HASH_MAX])
        if reset is not None:
            o = self._put_str(o, reset, protocol.STR_MAX)
        self._send(protocol.HELLO, t_us, o - _H, self._small, self._small_mv, 0)

    def frame(self, t_us, index, width, height, pixels):
        """Send one 8-bit gray image (``pixels``: width*height bytes) in chunks, losslessly."""
        total = width * height
        src = memoryview(pixels)
        if len(src) < total:
            raise ValueError("frame %d: %d bytes for %dx%d" % (index, len(src), width, height))
        b, mv = self._bulk_buffers()
        o = _H + protocol.FRAME_SIZE
        for off in range(0, total, protocol.CHUNK_MAX):
            k = min(protocol.CHUNK_MAX, total - off)
            struct.pack_into(protocol.FRAME_FMT, b, _H, index, width, height, off)
            b[o:o + k] = src[off:off + k]
            self._send(protocol.FRAME, t_us, protocol.FRAME_SIZE + k, b, mv, self._bulk_retries)

    def audio_clip(self, t_us, first_sample_t_us, samples, rate=16000):
        """Send raw int16 little-endian sample bytes (bytes or bytearray) in chunks."""
        src = memoryview(samples)
        total = len(src)
        b, mv = self._bulk_buffers()
        self._stamp(first_sample_t_us)
        lo, hi = self._lo, self._hi
        o = _H + protocol.AUDIO_SIZE
        for off in range(0, total, protocol.CHUNK_MAX):
            k = min(protocol.CHUNK_MAX, total - off)
            struct.pack_into(protocol.AUDIO_FMT, b, _H, lo, hi, rate, total, off)
            b[o:o + k] = src[off:off + k]
            self._send(protocol.AUDIO_CLIP, t_us, protocol.AUDIO_SIZE + k, b, mv,
                       self._bulk_retries)

    # -- host -> device -------------------------------------------------------------------

    def poll_request(self):
        """Return one pending request code (REQ_HELLO, REQ_STATUS, REQ_AUDIO_CLIP) or None."""
        n = self._rx_n
        if n < _RX_SIZE and self._port.any():
            data = self._port.read(_RX_SIZE - n)
            if data:
                k = len(data)
                self._rx[n:n + k] = data
                self._rx_n = n = n + k
        if n < 2:       # nothing to parse (the usual pass): no call into _take_request
            return None
        return self._take_request()

    # -- internals ------------------------------------------------------------------------

    def _take_request(self):
        rx = self._rx
        while self._rx_n >= 2:
            n = self._rx_n
            i = 0
            while i < n - 1 and not (rx[i] == protocol.SYNC0 and rx[i + 1] == protocol.SYNC1):
                i += 1
            if i:
                self._consume(i)
                continue
            if n < _REQUEST_LEN:
                return None
            code = None
            if (rx[2] == protocol.VERSION and rx[3] == protocol.REQUEST
                    and rx[10] == 1 and rx[11] == 0):
                crc = struct.unpack_from(protocol.CRC_FMT, rx, _H + 1)[0]
                if crc == binascii.crc32(memoryview(rx)[2:_H + 1]):
                    code = rx[_H]
            self._consume(_REQUEST_LEN if code is not None else 1)
            if code is not None:
                return code
        return None

    def _consume(self, k):
        n = self._rx_n - k
        self._rx[0:n] = self._rx[k:k + n]
        self._rx_n = n

    def _bulk_buffers(self):
        if self._bulk is None:
            self._bulk = bytearray(protocol.OVERHEAD + protocol.MAX_PAYLOAD)
            self._bulk_mv = memoryview(self._bulk)
        return self._bulk, self._bulk_mv

    def _stamp(self, t):
        """Set _lo/_hi to the 32-bit wire time of ticks_us reading t; advance on newer t."""
        d = ticks_diff(t, self._ticks)
        v = self._low + d
        w = self._wraps + (v >> 30)
        v &= _MASK
        if d > 0:
            self._ticks = t
            self._low = v
            self._wraps = w
        self._lo = v & 0xFFFF
        self._hi = ((w & 3) << 14) | (v >> 16)

    def _put_count(self, o, n):
        if n > 255:
            raise ValueError("hello: %d entries, at most 255" % n)
        if o + 1 > _H + _SMALL_PAYLOAD:
            raise ValueError("message does not fit the %d-byte link buffer" % _SMALL_PAYLOAD)
        self._small[o] = n
        return o + 1

    def _put_str(self, o, text, limit):
        return self._put_bytes(o, text.encode()[:limit])

    def _put_bytes(self, o, raw):
        k = len(raw)
        if o + 1 + k > _H + _SMALL_PAYLOAD:
            raise ValueError("message does not fit the %d-byte link buffer" % _SMALL_PAYLOAD)
        self._small[o] = k
        self._small[o + 1:o + 1 + k] = raw
        return o + 1 + k

    def _send(self, mtype, t_us, n, buf, mv, retries):
        self._stamp(t_us)
        size = protocol.seal(buf, mv[2:_H + n], mtype, self._seq, self._lo, self._hi, n)
        self._seq = (self._seq + 1) & 0xFFFF
        self._rest(mv, 0, size, retries)

    def _rest(self, mv, sent, size, retries):
        """Write ``mv[sent:size]``: what the port takes, again while it takes some; with none
        taken, retry up to ``retries`` ms, then count the message in ``dropped``."""
        while sent < size:
            k = self._port.write(mv[sent:size])
            if k:
                sent += k
            elif retries > 0:
                retries -= 1
                time.sleep_ms(1)
            else:
                self.dropped += 1
                return
