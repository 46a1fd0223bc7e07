"""Streaming decoder for the paw's link protocol (docs/protocol.md).

    dec = Decoder()
    for msg in dec.feed(chunk):         # any byte chunks, as they arrive
        print(msg.kind, msg.seq, msg.t_device_us, msg.fields)
    dec.feed(b"", final=True)           # at end of a file: settle what is left

Resynchronisation: every byte position is a sync candidate. A candidate whose header is
implausible (unknown type, a length its type cannot have) or whose CRC fails costs one byte,
and the scan goes on from the next byte, so every intact frame after any corruption is found.
Only a frame whose CRC checks moves the scan past its whole length. Random bytes never raise:
a frame whose CRC checks but whose payload does not parse counts as ``malformed``.

Continuity: ``seq`` gaps count lost messages; a hello with seq 0 marks a device restart (new
session: device time starts again). Device times (32 bits on the wire) are unwrapped into
``t_device_us``, a per-session monotonic microsecond count.
"""
import struct
import zlib

from .protocol import REFERENCE_NAMES, REQUEST_NAMES, P, fault_names

_HEADER = struct.Struct(P.HEADER_FMT)
_CRC = struct.Struct(P.CRC_FMT)
_FORCE = struct.Struct(P.FORCE_FMT)
_TERRAIN = struct.Struct(P.TERRAIN_FMT)
_STATUS = struct.Struct(P.STATUS_FMT)
_STATUS_REF = struct.Struct(P.STATUS_REF_FMT)
_FRAME = struct.Struct(P.FRAME_FMT)
_AUDIO = struct.Struct(P.AUDIO_FMT)
_PROB = struct.Struct(P.PROB_FMT)
# Payload lengths each kind can have in this version: a corrupted length field is caught in the
# header instead of holding the scan until up to 4 kB have arrived. The kinds the decoder knows
# are this table's; a kind's type code is the wire constant of its name (``"audio_clip"``:
# ``AUDIO_CLIP``) and ``_parse_<kind>`` reads its payload.
_LENGTHS = {
    "hello": (4, P.MAX_PAYLOAD),
    "force": (_FORCE.size, _FORCE.size),
    "terrain": (_TERRAIN.size, _TERRAIN.size + 4 * 255),
    "status": (_STATUS.size + 1, _STATUS.size + 1 + 255 + _STATUS_REF.size),
    "frame": (_FRAME.size + 1, _FRAME.size + P.CHUNK_MAX),
    "audio_clip": (_AUDIO.size + 1, _AUDIO.size + P.CHUNK_MAX),
    "request": (1, 1),
}
#: type code -> message kind, for every kind the decoder reads
KINDS = {getattr(P, kind.upper()): kind for kind in _LENGTHS}
_RANGES = {code: _LENGTHS[kind] for code, kind in KINDS.items()}


class MalformedPayload(ValueError):
    """A frame passed its CRC but its payload does not match the layout of its type."""


class Message:
    """One decoded message: ``kind``, ``seq``, device and host times, and its ``fields``.

    Fields are also attributes: ``msg.fx``, ``msg.label``, ``msg.heap_free``.
    """

    __slots__ = ("kind", "type", "version", "seq", "t_us", "t_device_us", "t_host", "session",
                 "fields")

    def __init__(self, kind, mtype, version, seq, t_us, t_device_us, session, fields):
        self.kind = kind
        self.type = mtype
        self.version = version
        self.seq = seq
        self.t_us = t_us
        self.t_device_us = t_device_us
        self.t_host = None
        self.session = session
        self.fields = fields

    def __getattr__(self, name):
        try:
            return self.fields[name]
        except KeyError:
            raise AttributeError("%s message has no field %r" % (self.kind, name)) from None

    def __repr__(self):
        return "Message(%s seq=%d t_us=%d %r)" % (self.kind, self.seq, self.t_us, self.fields)


class Stats:
    """Counters of what the decoder saw. ``lost`` counts messages missing from seq gaps."""

    NAMES = ("bytes", "messages", "crc_errors", "header_errors", "malformed", "skipped_bytes",
             "truncated", "seq_gaps", "lost", "restarts", "version_mismatch", "incomplete")

    def __init__(self):
        for name in self.NAMES:
            setattr(self, name, 0)

    def as_dict(self):
        return {name: getattr(self, name) for name in self.NAMES}

    def summary(self):
        return ("%d messages, %d CRC errors, %d bad headers, %d malformed, %d sequence gaps "
                "(%d messages lost), %d bytes skipped, %d restarts"
                % (self.messages, self.crc_errors, self.header_errors, self.malformed,
                   self.seq_gaps, self.lost, self.skipped_bytes, self.restarts))


class Decoder:
    """Feed bytes, get :class:`Message` objects; counts problems in :attr:`stats`."""

    def __init__(self):
        self.stats = Stats()
        self.labels = list(P.TERRAIN_LABELS)
        self.hello = None
        self.session = 0
        self.last_error = None
        self.other_version = None       # the protocol version of the last foreign message
        self._buf = bytearray()
        self._expect = None
        self._t32 = None
        self._t_ext = 0
        self._chunks = {}

    # -- public -----------------------------------------------------------------------------

    def feed(self, data, final=False):
        """Decode ``data`` appended to what is pending; with ``final`` drop any partial frame."""
        self.stats.bytes += len(data)
        buf = self._buf
        buf += data
        out = []
        pos = 0
        n = len(buf)
        while True:
            i = buf.find(P.SYNC, pos)
            if i < 0:
                keep = n - 1 if n and buf[-1] == P.SYNC0 and not final else n
                self.stats.skipped_bytes += keep - pos
                pos = keep
                break
            self.stats.skipped_bytes += i - pos
            pos = i
            if n - pos < P.HEADER_SIZE:
                if final:
                    self.stats.skipped_bytes += n - pos
                    pos = n
                break
            _, _, version, mtype, seq, t_lo, t_hi, length = _HEADER.unpack_from(buf, pos)
            if mtype not in _RANGES or length > P.MAX_PAYLOAD or (
                    version == P.VERSION
                    and not _RANGES[mtype][0] <= length <= _RANGES[mtype][1]):
                self.stats.header_errors += 1
                self.stats.skipped_bytes += 1
                pos += 1
                continue
            end = pos + P.HEADER_SIZE + length
            if n < end + P.CRC_SIZE:
                if final:
                    self.stats.truncated += 1
                    self.stats.skipped_bytes += 1
                    pos += 1
                    continue
                break
            if _CRC.unpack_from(buf, end)[0] != zlib.crc32(memoryview(buf)[pos + 2:end]):
                self.stats.crc_errors += 1
                self.stats.skipped_bytes += 1
                pos += 1
                continue
            payload = bytes(buf[pos + P.HEADER_SIZE:end])
            pos = end + P.CRC_SIZE
            msg = self._message(version, mtype, seq, t_lo | (t_hi << 16), payload)
            if msg is not None:
                out.append(msg)
        del buf[:pos]
        return out

    # -- internals --------------------------------------------------------------------------

    def _message(self, version, mtype, seq, t_us, payload):
        kind = KINDS[mtype]
        if version != P.VERSION:
            self.stats.version_mismatch += 1
            self.other_version = version
            return Message("unsupported", mtype, version, seq, t_us, None, self.session,
                           {"kind": kind})
        if mtype == P.HELLO and seq == 0 and self._expect is not None:
            self.session += 1
            self.stats.restarts += 1
            self._expect = None
            self._t32 = None
        self._continuity(seq)
        t_dev = self._unwrap(t_us, advance=True)
        try:
            fields = getattr(self, "_parse_" + kind)(payload)
        except (MalformedPayload, struct.error, IndexError, UnicodeDecodeError) as err:
            self.stats.malformed += 1
            self.last_error = "%s seq %d: %s" % (kind, seq, err)
            return None
        if fields is None:                  # a chunk of a frame or clip not yet complete
            return None
        self.stats.messages += 1
        return Message(kind, mtype, version, seq, t_us, t_dev, self.session, fields)

    def _continuity(self, seq):
        if self._expect is not None and seq != self._expect:
            gap = (seq - self._expect) & 0xFFFF
            self.stats.seq_gaps += 1
            if gap < 0x8000:
                self.stats.lost += gap
        self._expect = (seq + 1) & 0xFFFF

    def _unwrap(self, t32, advance=False):
        if self._t32 is None:
            ext = t32
        else:
            ext = self._t_ext + ((t32 - self._t32 + 0x80000000) & 0xFFFFFFFF) - 0x80000000
        if advance and (self._t32 is None or ext > self._t_ext):
            self._t32 = t32
            self._t_ext = ext
        return ext

    def _parse_force(self, payload):
        _exact(payload, _FORCE.size, "force")
        return dict(zip(P.FORCE_FIELDS, _FORCE.unpack(payload)))

    def _parse_terrain(self, payload):
        lo, hi, index, count = _TERRAIN.unpack_from(payload, 0)
        _exact(payload, _TERRAIN.size + count * _PROB.size, "terrain")
        probs = [_PROB.unpack_from(payload, _TERRAIN.size + 4 * k)[0] for k in range(count)]
        names = self.labels + ["class%d" % k
                               for k in range(len(self.labels), max(count, index + 1))]
        return {"impact_t_us": self._unwrap(lo | (hi << 16)), "label_index": index,
                "label": names[index], "probs": probs, "probabilities": dict(zip(names, probs))}

    def _parse_status(self, payload):
        fields = dict(zip(P.STATUS_FIELDS, _STATUS.unpack_from(payload, 0)))
        text, end = _str8(payload, _STATUS.size)
        reference = tares = None
        if end < len(payload):      # the reference fields: from the host's first REQ_TARE on
            code, tares = _STATUS_REF.unpack_from(payload, end)
            reference = REFERENCE_NAMES.get(code, "unknown")
            end += _STATUS_REF.size
        _exact(payload, end, "status")
        fields["fault_text"] = text
        fields["reference"] = reference
        fields["tares"] = tares
        fields["fault_names"] = fault_names(fields["faults"])
        return fields

    def _parse_hello(self, payload):
        fw, o = _str8(payload, 0)
        profile, o = _str8(payload, o)
        labels = []
        count = payload[o]
        o += 1
        for _ in range(count):
            label, o = _str8(payload, o)
            labels.append(label)
        models = {}
        count = payload[o]
        o += 1
        for _ in range(count):
            name, o = _str8(payload, o)
            raw, o = _bytes8(payload, o)
            models[name] = raw.hex()
        reset = None
        if o < len(payload):                # firmware 1.1+: why the board last restarted
            reset, o = _str8(payload, o)
        _exact(payload, o, "hello")
        if labels:
            self.labels = labels
        fields = {"protocol": P.VERSION, "fw_version": fw, "profile": profile,
                  "labels": labels, "models": models, "reset_cause": reset}
        self.hello = fields
        return fields

    def _parse_request(self, payload):
        _exact(payload, 1, "request")
        return {"code": payload[0], "request": REQUEST_NAMES.get(payload[0], "unknown")}

    def _parse_frame(self, payload):
        index, width, height, offset = _FRAME.unpack_from(payload, 0)
        data = payload[_FRAME.size:]
        done = self._gather(("frame", index), width * height, offset, data)
        if done is None:
            return None
        return {"index": index, "width": width, "height": height, "pixels": done}

    def _parse_audio_clip(self, payload):
        lo, hi, rate, total, offset = _AUDIO.unpack_from(payload, 0)
        data = payload[_AUDIO.size:]
        done = self._gather(("audio", lo, hi), total, offset, data)
        if done is None:
            return None
        return {"first_sample_t_us": self._unwrap(lo | (hi << 16)), "rate": rate,
                "samples": done}

    def _gather(self, key, total, offset, data):
        """Reassemble chunks; return the whole bytes when complete, else None."""
        if offset + len(data) > total:
            raise MalformedPayload("chunk at %d+%d beyond %d bytes" % (offset, len(data), total))
        if offset == 0:
            stale = [k for k in self._chunks if k[0] == key[0]]
            self.stats.incomplete += len(stale)
            for k in stale:
                del self._chunks[k]
            self._chunks[key] = [bytearray(total), 0]
        entry = self._chunks.get(key)
        if entry is None or entry[1] != offset:
            self._chunks.pop(key, None)
            self.stats.incomplete += entry is not None
            return None
        entry[0][offset:offset + len(data)] = data
        entry[1] += len(data)
        if entry[1] < total:
            return None
        del self._chunks[key]
        return bytes(entry[0])


def _exact(payload, size, kind):
    if len(payload) != size:
        raise MalformedPayload("%s payload is %d bytes, layout says %d"
                               % (kind, len(payload), size))


def _bytes8(payload, o):
    k = payload[o]
    if o + 1 + k > len(payload):
        raise MalformedPayload("string at %d runs past the payload" % o)
    return payload[o + 1:o + 1 + k], o + 1 + k


def _str8(payload, o):
    raw, o = _bytes8(payload, o)
    return raw.decode("utf-8", errors="replace"), o


def decode_bytes(data):
    """Decode a whole byte string; return (messages, stats)."""
    dec = Decoder()
    msgs = dec.feed(data, final=True)
    return msgs, dec.stats
