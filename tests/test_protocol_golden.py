"""Golden frames: fixed bytes written from docs/protocol.md, not produced by protocol.py.

Each frame below was laid out by hand from the spec's tables (little-endian, sync ``A5 5A``,
version 1, header of 12 bytes, CRC-32 of ``zlib.crc32`` over bytes 2 .. 12+n-1). The board's
``Link`` must write exactly these bytes (on the emulator and on the real MicroPython unix
port), its request reader must accept the golden request and nothing that differs from it in
one bit, and the host decoder must read them back into the values they were written from.
Round trips elsewhere (tests/test_protocol.py) take both sides from ``protocol.py``, so a
layout change made on both sides at once passes them; it fails here.
"""
import struct
import subprocess
import zlib
from pathlib import Path

import pytest

from host_emulator import boardlib, runtime
from host_emulator.profiles import NAMES as PROFILES
from tools.pawlink.decoder import Decoder, decode_bytes
from tools.pawlink.protocol import BOARD_DIR, REQUEST_NAMES, P, encode

ROOT = Path(__file__).resolve().parents[1]
MICROPYTHON = ROOT / ".venv" / "bin" / "micropython"
LABELS = ["gravel", "concrete", "leaves", "snow", "sand", "grass"]
HASH_TERRAIN = bytes(range(32))

HELLO = bytes.fromhex(
    "a5 5a 01 01"           # sync, version 1, type hello
    " 00 00"                # seq 0 (first frame after boot)
    " e8 03 00 00"          # t_us 1000
    " 70 00"                # length 112
    " 05 31 2e 30 2e 30"    # fw_version str8 "1.0.0"
    " 08 34 2e 34 2e 32 20 74 66"               # profile str8 "4.4.2 tf"
    " 06"                   # 6 labels
    " 06 67 72 61 76 65 6c 08 63 6f 6e 63 72 65 74 65 06 6c 65 61 76 65 73"
    " 04 73 6e 6f 77 04 73 61 6e 64 05 67 72 61 73 73"
    " 02"                   # 2 models
    " 05 66 6f 72 63 65 08 01 23 45 67 89 ab cd ef"        # "force", 8-byte hash prefix
    " 07 74 65 72 72 61 69 6e 20"                          # "terrain", 32-byte hash
    " 00 01 02 03 04 05 06 07 08 09 0a 0b 0c 0d 0e 0f"
    " 10 11 12 13 14 15 16 17 18 19 1a 1b 1c 1d 1e 1f"
    " bd a5 bb c0")         # crc32
FORCE = bytes.fromhex(
    "a5 5a 01 02 01 00"     # type force, seq 1
    " 4e 61 bc 00"          # t_us 12,345,678
    " 0c 00"                # length 12
    " 00 00 c0 3f 00 00 10 c0 00 00 c8 42"                 # fx 1.5, fy -2.25, fz 100.0
    " 55 6d 76 b1")
TERRAIN = bytes.fromhex(
    "a5 5a 01 03 02 00"     # type terrain, seq 2
    " 80 35 bd 00"          # t_us 12,400,000 (result ready)
    " 1e 00"                # length 6 + 4 * 6
    " 00 fd bb 00"          # impact_t_us 12,320,000
    " 02 06"                # label_index 2 (leaves), 6 probabilities
    " 00 00 00 00 00 00 80 3e 00 00 00 3f 00 00 00 3e 00 00 80 3d 00 00 80 3d"
    " 13 49 7a 20")         # 0, .25, .5, .125, .0625, .0625
STATUS = bytes.fromhex(
    "a5 5a 01 04 03 00"     # type status, seq 3
    " 40 5d c6 00"          # t_us 13,000,000
    " 3d 00"                # length 41 + 20
    " 00 00 2c 42"          # fps 43.0
    " f4 01 00 00 03 00 00 00 90 01 00 00 01 00 00 00"  # frames 500, dropped 3, blocks 400, lost 1
    " 02 00 00 00 00 00 01 00 00 00 00 00"                 # impacts 2, heap_free 65536, errors 0
    " 48 00 00 00 00 00 00 00"  # faults 0x48 (camera, audio_overrun), link 0
    " 14 61 75 64 69 6f 3a 20 31 20 62 6c 6f 63 6b 73 20 6c 6f 73 74"   # "audio: 1 blocks lost"
    " 13 f9 c6 ce")
FRAME = bytes.fromhex(
    "a5 5a 01 05 04 00"     # type frame, seq 4
    " 50 84 c6 00"          # t_us 13,010,000
    " 14 00"                # length 12 + 8
    " 03 00 00 00 04 00 02 00 00 00 00 00"                 # index 3, 4 x 2, offset 0
    " 0a 0b 0c 0d 0e 0f 10 11"                             # the 8 pixels
    " 54 da 59 55")
AUDIO = bytes.fromhex(
    "a5 5a 01 06 05 00"     # type audio_clip, seq 5
    " 60 ab c6 00"          # t_us 13,020,000
    " 12 00"                # length 14 + 4
    " e0 ae bb 00 80 3e 04 00 00 00 00 00 00 00"  # first sample 12,300,000, 16 kHz, 4 B, offset 0
    " 01 00 ff ff"          # samples 1, -1
    " 10 ae 8d 9a")
REQUEST = bytes.fromhex(
    "a5 5a 01 10"           # type request (host -> device)
    " 02 01"                # seq 0x0102 (the host's counter)
    " 00 00 00 00"          # t_us 0
    " 01 00 02"             # length 1, code 2 = status
    " c7 cc 37 80")
STREAM = HELLO + FORCE + TERRAIN + STATUS + FRAME + AUDIO

# What the board is asked to send: the calls that must produce STREAM, on both interpreters.
SEND = """
l = link.Link(port)
l._ticks = l._low = 0           # the link's clock origin: ticks_us 0 is wire time 0
l.hello(1000, "1.0.0", "4.4.2 tf", {"force": "0123456789abcdef", "terrain": bytes(range(32))},
        labels)
l.force(12345678, 1.5, -2.25, 100.0)
l.terrain(12400000, 12320000, 2, [0.0, 0.25, 0.5, 0.125, 0.0625, 0.0625])
l.status(13000000, fps=43.0, frames=500, frames_dropped=3, audio_blocks=400, audio_dropped=1,
         impacts=2, heap_free=65536, loop_errors=0, faults=0x48,
         fault_text="audio: 1 blocks lost")
l.frame(13010000, 3, 4, 2, bytes(range(10, 18)))
l.audio_clip(13020000, 12300000, b"\\x01\\x00\\xff\\xff")
"""


class BytePort:
    def __init__(self, incoming=b""):
        self.out = bytearray()
        self.incoming = bytearray(incoming)

    def write(self, buf):
        self.out += bytes(buf)
        return len(buf)

    def any(self):
        return len(self.incoming)

    def read(self, n):
        data = bytes(self.incoming[:n])
        del self.incoming[:n]
        return data or None


_LINK_MODULES = {}


def _link(profile, port):
    """A board Link on ``port``; the module is loaded once per profile (on its own device)."""
    if profile not in _LINK_MODULES:
        _LINK_MODULES[profile] = boardlib.load("link", flash=BOARD_DIR,
                                               device=runtime.Device(profile))
    return _LINK_MODULES[profile].Link(port)


def _board_stream(profile):
    port = BytePort()
    link = boardlib.load("link", flash=BOARD_DIR, device=runtime.Device(profile))
    exec(SEND, {"link": link, "port": port, "labels": tuple(LABELS)})
    return bytes(port.out)


def _frames(data):
    """Split a stream at its sync words (none of the golden payloads holds A5 5A)."""
    parts = data.split(b"\xa5\x5a")
    return [b"\xa5\x5a" + p for p in parts[1:]]


@pytest.mark.parametrize("profile", list(PROFILES))
def test_the_board_link_writes_the_golden_frames(profile):
    got = _board_stream(profile)
    for want, frame in zip(_frames(STREAM), _frames(got)):
        assert frame.hex(" ") == want.hex(" ")
    assert got == STREAM


def test_the_board_link_writes_the_golden_frames_under_micropython(tmp_path):
    script = tmp_path / "golden.py"
    script.write_text(
        "import sys\nsys.path.insert(0, %r)\nimport link\n"
        "class P:\n    def __init__(s): s.b = bytearray()\n"
        "    def write(s, d): s.b.extend(d); return len(d)\n"
        "port = P()\nlabels = %r\n%s\nsys.stdout.buffer.write(port.b)\n"
        % (str(Path(BOARD_DIR) / "lib"), tuple(LABELS), SEND))
    out = subprocess.run([str(MICROPYTHON), str(script)], capture_output=True, timeout=30)
    assert out.returncode == 0, out.stderr.decode()
    assert out.stdout == STREAM


def test_the_decoder_reads_the_golden_frames():
    msgs, stats = decode_bytes(STREAM + REQUEST)
    assert [m.kind for m in msgs] == ["hello", "force", "terrain", "status", "frame",
                                      "audio_clip", "request"]
    assert [m.seq for m in msgs] == [0, 1, 2, 3, 4, 5, 0x0102]
    assert [m.t_device_us for m in msgs[:6]] == [1000, 12345678, 12400000, 13000000, 13010000,
                                                 13020000]
    hello, force, terrain, status, frame, audio, request = msgs
    assert (hello.fw_version, hello.profile, hello.labels) == ("1.0.0", "4.4.2 tf", LABELS)
    assert hello.models == {"force": "0123456789abcdef", "terrain": HASH_TERRAIN.hex()}
    assert (force.fx, force.fy, force.fz) == (1.5, -2.25, 100.0)
    assert terrain.impact_t_us == 12320000 and terrain.label_index == 2
    assert terrain.label == "leaves" and terrain.probs == [0.0, 0.25, 0.5, 0.125, 0.0625, 0.0625]
    assert terrain.probabilities["grass"] == 0.0625
    assert {k: status.fields[k] for k in (
        "fps", "frames", "frames_dropped", "audio_blocks", "audio_dropped", "impacts",
        "heap_free", "loop_errors", "faults", "link_dropped", "fault_text")} == {
        "fps": 43.0, "frames": 500, "frames_dropped": 3, "audio_blocks": 400,
        "audio_dropped": 1, "impacts": 2, "heap_free": 65536, "loop_errors": 0,
        "faults": 0x48, "link_dropped": 0, "fault_text": "audio: 1 blocks lost"}
    assert status.fault_names == ["camera", "audio_overrun"]
    assert (frame.index, frame.width, frame.height, frame.pixels) == (3, 4, 2, bytes(range(10, 18)))
    assert (audio.first_sample_t_us, audio.rate, audio.samples) == (12300000, 16000,
                                                                    b"\x01\x00\xff\xff")
    assert (request.code, request.request) == (2, "status")
    assert stats.as_dict() == dict(stats.as_dict(), bytes=len(STREAM) + len(REQUEST),
                                   messages=7, crc_errors=0, header_errors=0, malformed=0,
                                   skipped_bytes=0, seq_gaps=1, lost=0x0102 - 6)


def test_one_flipped_bit_anywhere_in_a_golden_frame_loses_exactly_that_frame():
    for i in range(len(FORCE)):
        for bit in (0, 7):
            bad = bytearray(FORCE)
            bad[i] ^= 1 << bit
            dec = Decoder()
            msgs = dec.feed(HELLO + bytes(bad) + TERRAIN, final=True)
            assert [m.kind for m in msgs] == ["hello", "terrain"], (i, bit)
            s = dec.stats
            # a broken sync word is no candidate: its bytes are skipped; any other flip is a
            # bad header or a CRC error
            assert (s.crc_errors + s.header_errors >= 1 or i < 2) and s.malformed == 0, (i, bit)
            assert s.skipped_bytes >= len(FORCE) - P.HEADER_SIZE, (i, bit)
            assert s.lost == 1, (i, bit)    # seq 0 -> seq 2: seq 1 (this frame) is gone


@pytest.mark.parametrize("profile", list(PROFILES))
def test_the_board_takes_the_golden_request_and_nothing_one_bit_off(profile):
    link = _link(profile, BytePort(b"\x00\xa5" + REQUEST + REQUEST[:5]))
    assert link.poll_request() == 2
    assert link.poll_request() is None
    for i in range(len(REQUEST)):
        for bit in range(8):
            bad = bytearray(REQUEST)
            bad[i] ^= 1 << bit
            link = _link(profile, BytePort(bytes(bad)))
            assert link.poll_request() is None, (i, bit)
    assert 0x03 not in REQUEST          # no Ctrl-C byte from the host, ever (docs/protocol.md)


def test_the_link_time_runs_on_across_the_ticks_wrap():
    """ticks_us wraps at 2**30; the wire time goes on: 0x3FFFFFF0 then 0x10 is 2**30 + 0x10."""
    port = BytePort()
    link = _link("4.4", port)
    link._ticks = link._low = 0
    for t in (0x10000000, 0x20000000, 0x30000000, 0x3FFFFFF0, 0x10):
        link.force(t, 0.0, 0.0, 0.0)
    frames = _frames(bytes(port.out))
    assert [f[6:10].hex() for f in frames] == ["00000010", "00000020", "00000030", "f0ffff3f",
                                               "10000040"]


def _frame(mtype, payload, seq=0, t_us=0):
    """A frame with a valid CRC, packed here from the spec (not by protocol.py)."""
    body = bytes([1, mtype]) + struct.pack("<HIH", seq, t_us, len(payload)) + payload
    return b"\xa5\x5a" + body + struct.pack("<I", zlib.crc32(body))


# docs/protocol.md "Robustness rules": lengths each type can have (min, max)
LENGTHS = {0x01: (4, 4096), 0x02: (12, 12), 0x03: (6, 6 + 4 * 255), 0x04: (41, 41 + 255 + 3),
           0x05: (13, 12 + 4080), 0x06: (15, 14 + 4080), 0x10: (1, 1)}


@pytest.mark.parametrize("mtype", sorted(LENGTHS))
def test_a_length_its_type_cannot_have_is_a_bad_header(mtype):
    lo, hi = LENGTHS[mtype]
    for n, bad in ((lo - 1, True), (lo, False), (hi, False), (hi + 1, True)):
        if n < 0 or n > 4096 + 1:
            continue
        dec = Decoder()
        dec.feed(_frame(mtype, bytes(n)), final=True)
        assert (dec.stats.header_errors > 0) == bad, (mtype, n, dec.stats.as_dict())
        if not bad:
            assert dec.stats.crc_errors == 0 and dec.stats.skipped_bytes == 0, (mtype, n)


def test_decoded_messages_carry_their_type_and_a_readable_repr():
    msgs, _ = decode_bytes(STREAM + REQUEST)
    assert [m.type for m in msgs] == [1, 2, 3, 4, 5, 6, 0x10]
    assert [m.version for m in msgs] == [1] * 7 and all(m.t_host is None for m in msgs)
    assert [m.session for m in msgs] == [0] * 7
    force = msgs[1]
    assert repr(force) == "Message(force seq=1 t_us=12345678 %r)" % (force.fields,)
    with pytest.raises(AttributeError, match="^force message has no field 'speed'$"):
        force.speed


def test_the_decoder_keeps_the_last_hello_and_names_the_last_malformed_frame():
    dec = Decoder()
    assert dec.hello is None and dec.last_error is None and dec.session == 0
    dec.feed(HELLO)
    assert dec.hello["fw_version"] == "1.0.0" and dec.hello["labels"] == LABELS
    # a status whose fault text says 5 bytes where the payload has none left (CRC intact)
    bad = _frame(0x04, bytes(40) + b"\x05", seq=1)
    assert [m.kind for m in dec.feed(bad + TERRAIN)] == ["terrain"]
    assert dec.stats.malformed == 1
    assert dec.last_error == "status seq 1: string at 40 runs past the payload"


def test_request_codes_and_default_labels_are_the_specs():
    assert (P.REQ_HELLO, P.REQ_STATUS, P.REQ_AUDIO_CLIP, P.REQ_TARE) == (1, 2, 4, 5)
    assert REQUEST_NAMES == {1: "hello", 2: "status", 4: "audio_clip", 5: "tare"}
    for code in (1, 4, 5):
        frame = _frame(0x10, bytes([code]), seq=0x0102)
        assert 0x03 not in frame
        assert _link("4.4", BytePort(frame)).poll_request() == code
    # before any hello the decoder names the classes with protocol.TERRAIN_LABELS
    msgs, _ = decode_bytes(TERRAIN)
    assert msgs[0].label == "leaves" and list(msgs[0].probabilities) == LABELS


def test_hello_strings_stop_at_64_bytes_and_hashes_at_32():
    port = BytePort()
    link = _link("4.6", port)
    link.hello(0, "v" * 70, "p" * 64, {"force": bytes(range(40))}, ["x" * 65])
    (hello,), _ = decode_bytes(bytes(port.out))
    assert hello.fw_version == "v" * 64 and hello.profile == "p" * 64
    assert hello.labels == ["x" * 64] and hello.models == {"force": bytes(range(32)).hex()}


def test_encode_refuses_a_payload_over_4096_bytes():
    assert len(encode(P.FRAME, 0, 0, bytes(4096))) == 4096 + 16
    with pytest.raises(ValueError,
                       match="^pawlink.encode: payload of 4097 bytes exceeds MAX_PAYLOAD 4096$"):
        encode(P.FRAME, 0, 0, bytes(4097))


def test_a_frame_cut_off_at_the_end_of_a_file_is_counted_truncated_byte_for_byte():
    msgs, stats = decode_bytes(b"\x00\x01" + FORCE + STATUS[:30])
    assert [m.kind for m in msgs] == ["force"]
    assert stats.truncated == 1 and stats.skipped_bytes == 2 + 30 and stats.crc_errors == 0
    # fed in pieces without final, the partial frame waits for its remaining bytes
    dec = Decoder()
    assert [m.kind for m in dec.feed(STATUS[:30])] == [] and dec.stats.truncated == 0
    assert [m.kind for m in dec.feed(STATUS[30:])] == ["status"]
    assert dec.stats.skipped_bytes == 0


def _chunk(index, offset, data, w=4, h=2, seq=0):
    return _frame(0x05, struct.pack("<IHHI", index, w, h, offset) + data, seq=seq)


def test_frame_chunks_missing_or_out_of_place_count_as_incomplete_images():
    dec = Decoder()
    stream = [_chunk(1, 0, bytes(4)),           # image 1 never finishes ...
              _chunk(2, 0, bytes(4)),           # ... image 2 starts: 1 incomplete
              _chunk(2, 6, bytes(2)),           # a gap in image 2: 2 incomplete
              _chunk(3, 4, bytes(4)),           # chunks of images never started: no count
              _chunk(5, 4, bytes(4)),
              _chunk(4, 0, bytes(range(8)))]    # a whole image in one chunk
    msgs = []
    for seq, frame in enumerate(stream):
        msgs += dec.feed(frame[:4] + bytes([seq]) + frame[5:-4]
                         + struct.pack("<I", zlib.crc32(frame[2:4] + bytes([seq]) + frame[5:-4])))
    assert [(m.index, m.pixels) for m in msgs] == [(4, bytes(range(8)))]
    assert dec.stats.incomplete == 2 and dec.stats.malformed == 0 and dec.stats.lost == 0


def test_malformed_payloads_are_counted_each_and_named():
    dec = Decoder()
    frames = [_chunk(1, 4, bytes(8), seq=0),                        # 4 + 8 beyond 8 bytes
              _frame(0x03, struct.pack("<IBB", 0, 0, 2) + bytes(4), seq=1),   # 2 probs, 1 sent
              _frame(0x01, b"\x00\x00\x00\x00\x07", seq=2)]           # 1 byte after the models
    assert dec.feed(b"".join(frames)) == []
    assert dec.stats.malformed == 3 and dec.stats.messages == 0
    dec.feed(frames[0])
    assert dec.last_error == "frame seq 0: chunk at 4+8 beyond 8 bytes"
    dec.feed(frames[1])
    assert dec.last_error == "terrain seq 1: terrain payload is 10 bytes, layout says 14"


def test_a_hello_without_a_reset_cause_decodes_none_and_another_version_is_not_parsed():
    (hello,), _ = decode_bytes(HELLO)
    assert hello.fields.get("reset_cause") is None
    other = bytearray(FORCE)
    other[2] = 2
    other[-4:] = struct.pack("<I", zlib.crc32(bytes(other[2:-4])))
    (msg,), stats = decode_bytes(bytes(other))
    assert (msg.kind, msg.version, msg.fields, msg.t_device_us) == ("unsupported", 2,
                                                                    {"kind": "force"}, None)
    assert stats.version_mismatch == 1 and stats.messages == 0


def test_invalid_utf8_in_a_string_is_replaced_not_raised():
    payload = b"\x02\xff\xfe" + b"\x00" + b"\x00" + b"\x00"      # fw_version: 2 bad bytes
    (hello,), stats = decode_bytes(_frame(0x01, payload))
    assert hello.fw_version == "\ufffd\ufffd" and stats.malformed == 0


class StallingPort(BytePort):
    """Takes nothing for its first ``stalls`` writes (a full TX ring), then everything."""

    def __init__(self, stalls):
        super().__init__()
        self.stalls = stalls

    def write(self, buf):
        if self.stalls:
            self.stalls -= 1
            return 0
        return super().write(buf)


def test_frame_chunks_retry_a_full_port_for_up_to_bulk_retries_ms():
    """docs/protocol.md: frame and audio chunks retry for up to 200 ms; stream messages are
    offered once and counted in link_dropped."""
    port = StallingPort(150)
    link = _link("4.4", port)
    link.frame(0, 3, 4, 2, bytes(range(8)))
    (frame,), _ = decode_bytes(bytes(port.out))
    assert frame.pixels == bytes(range(8)) and link.dropped == 0
    port = StallingPort(250)                # longer than the 200 retries: the chunk is lost
    link = _link("4.4", port)
    link.frame(0, 3, 4, 2, bytes(range(8)))
    assert port.out == b"" and link.dropped == 1
    port = StallingPort(1)
    link = _link("4.4", port)
    link.force(0, 1.0, 2.0, 3.0)
    assert port.out == b"" and link.dropped == 1
    with pytest.raises(ValueError, match="^frame 3: 7 bytes for 4x2$"):
        link.frame(0, 3, 4, 2, bytes(7))


def test_a_hello_fills_the_256_byte_buffer_and_not_one_byte_more():
    # fw str8 + profile str8 + 1 label count + 1 model count: 4 + len(fw) + len(profile)
    port = BytePort()
    link = _link("4.4", port)
    labels = ["l" * 62] * 3                 # 3 x 63 = 189 bytes
    link.hello(0, "f" * 59, "", {}, labels)  # 1 + 59 + 1 + 1 + 189 + 1 = 252 ... + 4 below
    (hello,), _ = decode_bytes(bytes(port.out))
    assert len(bytes(port.out)) == 16 + 252
    link.hello(0, "f" * 63, "", {}, labels)  # 256: fits exactly
    with pytest.raises(ValueError, match="does not fit the 256-byte link buffer"):
        link.hello(0, "f" * 64, "", {}, labels)


def test_a_hello_overflowing_in_its_last_hash_or_count_is_refused():
    link = _link("4.4", BytePort())
    labels = ["l" * 62] * 3
    link.hello(0, "f" * 52, "", {"m": bytes(8)}, labels)        # 256 bytes: fits
    with pytest.raises(ValueError, match="does not fit the 256-byte link buffer"):
        link.hello(0, "f" * 53, "", {"m": bytes(8)}, labels)    # 257: the hash overflows
    with pytest.raises(ValueError, match="^hello: 256 entries, at most 255$"):
        link.hello(0, "", "", {}, [""] * 256)


def test_a_chunk_the_port_never_takes_is_given_up_after_200_ms():
    dev = runtime.Device("4.4")
    link = boardlib.load("link", flash=BOARD_DIR, device=dev).Link(StallingPort(10 ** 6))
    t0 = dev.now_us()
    link.frame(0, 3, 4, 2, bytes(range(8)))
    assert link.dropped == 1
    assert 200_000 <= dev.now_us() - t0 < 230_000
