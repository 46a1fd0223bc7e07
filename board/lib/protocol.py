"""TRACE Paw link protocol: framing, CRC and message layouts (spec: docs/protocol.md).

The one source of truth for both ends: the firmware packs with these layouts (``link.py``)
and the host client imports this very file under CPython (``tools/pawlink/protocol.py``; the
pawlink wheel carries it as ``pawlink/_wire.py``) and unpacks with the same format strings.
Only what the firmware uses is here: the host's encoder, the type and request names (the
constants' own names) live in ``tools/pawlink/protocol.py``, so they cost the board no heap.

Frame, little-endian::

    A5 5A | version u8 | type u8 | seq u16 | t_us u32 | length u16 | payload | crc32 u32

The CRC is CRC-32 (IEEE, as ``binascii.crc32``) over version..payload. ``binascii.crc32``
is compiled in on the stm32 port: it enables ``MICROPY_CONFIG_ROM_LEVEL_EXTRA_FEATURES``
(openmv/micropython ``ports/stm32/mpconfigport.h``), under which ``py/mpconfig.h`` turns on
``MICROPY_PY_BINASCII_CRC32``. A 32-bit time travels as two u16 halves (low first, the same
bytes as a u32) so the board packs it from small ints without allocating.
"""
try:
    from micropython import const
except ImportError:             # CPython (pawlink): const() is the identity there
    def const(x):
        return x
import binascii
import struct

VERSION = const(1)
SYNC = b"\xa5\x5a"
SYNC0 = const(0xA5)
SYNC1 = const(0x5A)

# sync0, sync1, version, type, seq, t_us low half, t_us high half, payload length
HEADER_FMT = "<BBBBHHHH"
HEADER_SIZE = const(12)
CRC_FMT = "<I"
CRC_SIZE = const(4)
OVERHEAD = const(16)
MAX_PAYLOAD = const(4096)

# Message types, device -> host.
HELLO = const(0x01)
FORCE = const(0x02)
TERRAIN = const(0x03)
STATUS = const(0x04)
FRAME = const(0x05)
AUDIO_CLIP = const(0x06)
# Host -> device.
REQUEST = const(0x10)

# Request codes (REQUEST payload). No 3: a 0x03 byte from the host is Ctrl-C to the board
# while main.py runs (usbd_cdc_receive raises KeyboardInterrupt), so hosts never send one.
REQ_HELLO = const(1)
REQ_STATUS = const(2)
REQ_AUDIO_CLIP = const(4)
REQ_TARE = const(5)     # retake the force model's unloaded reference (the foot in the air)
REQUEST_FMT = "<B"

# FORCE: force in N in the paw frame.
FORCE_FMT = "<fff"
FORCE_FIELDS = ("fx", "fy", "fz")

# TERRAIN: impact time (u32 as two halves), label index, probability count, then that many f32.
TERRAIN_FMT = "<HHBB"
TERRAIN_SIZE = const(6)
PROB_FMT = "<f"
TERRAIN_LABELS = ("gravel", "concrete", "leaves", "snow", "sand", "grass")

# STATUS: these fields in this order, then fault_text as str8 (u8 length + UTF-8 bytes).
STATUS_FMT = "<fIIIIIIIII"
STATUS_SIZE = const(40)
STATUS_FIELDS = ("fps", "frames", "frames_dropped", "audio_blocks", "audio_dropped", "impacts",
                 "heap_free", "loop_errors", "faults", "link_dropped")
FAULT_TEXT_MAX = const(60)
# then, from the first REQ_TARE on (a host that sends one reads them; older hosts never see
# them): the force reference's state (REF_*) u8 and the tares taken since boot u16
STATUS_REF_FMT = "<BH"
STATUS_REF_SIZE = const(3)
REF_NONE = const(0)         # no reference: a model without input.reference, or none loaded
REF_TAKING = const(1)       # a take running: its still frames being gathered (boot, tare)
REF_READY = const(2)
REF_WAITING = const(3)      # a take stopped at a frame that was not still; resumes at REQ_TARE

# HELLO: str8 fw_version, str8 profile, u8 n labels + n str8, u8 n models + n (str8 name,
# u8 hash length + raw hash bytes), then optionally str8 reset cause (firmware 1.1.0+).
STR_MAX = const(64)
HASH_MAX = const(32)

# FRAME chunk: frame index, width, height, byte offset of this chunk, then raw 8-bit gray.
FRAME_FMT = "<IHHI"
FRAME_SIZE = const(12)
# AUDIO_CLIP chunk: first sample time (two halves), sample rate, total bytes, byte offset,
# then raw int16 little-endian samples.
AUDIO_FMT = "<HHHII"
AUDIO_SIZE = const(14)
CHUNK_MAX = const(4080)     # data bytes per FRAME / AUDIO_CLIP chunk (payload <= MAX_PAYLOAD)


def seal(buf, crc_view, mtype, seq, t_lo, t_hi, n):
    """Frame the n payload bytes already at ``buf[HEADER_SIZE:]``; return the frame length.

    ``crc_view`` is ``memoryview(buf)[2:HEADER_SIZE + n]``, the bytes the CRC covers (made by
    the caller, who can keep one for a fixed-size message and so allocate nothing here).
    """
    struct.pack_into(HEADER_FMT, buf, 0, SYNC0, SYNC1, VERSION, mtype, seq, t_lo, t_hi, n)
    end = HEADER_SIZE + n
    struct.pack_into(CRC_FMT, buf, end, binascii.crc32(crc_view))
    return end + CRC_SIZE
