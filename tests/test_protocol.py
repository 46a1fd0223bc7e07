"""Link protocol: the board's Link (through boardlib) against the host decoder.

Round trips of every message type, device-time extension across ticks wraps, requests,
corruption recovery and sequence accounting, all property-tested with hypothesis.
"""
import random
import struct
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from host_emulator import boardlib, runtime
from tools.pawlink.decoder import Decoder, decode_bytes
from tools.pawlink.protocol import BOARD_DIR, P, encode
from host_emulator.profiles import NAMES as PROFILES

ROOT = Path(__file__).resolve().parents[1]
MICROPYTHON = ROOT / ".venv" / "bin" / "micropython"
TICKS = 1 << 30
SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


class BytePort:
    """Stands in for pyb.USB_VCP: collects writes, serves queued host bytes."""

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


def board_link(port):
    """A board Link on a fresh emulated device."""
    dev = runtime.Device()
    link = boardlib.load("link", flash=BOARD_DIR, device=dev)
    return link.Link(port), dev


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


floats = st.floats(-1e4, 1e4, allow_nan=False, width=32)
names = st.text(st.characters(codec="ascii", categories=("L", "N")), min_size=1, max_size=12)
force_op = st.tuples(st.just("force"), st.tuples(floats, floats, floats))
terrain_op = st.tuples(st.just("terrain"), st.tuples(
    st.integers(0, 5), st.lists(st.floats(0, 1, width=32), min_size=6, max_size=6),
    st.integers(0, 90_000)))
status_op = st.tuples(st.just("status"), st.fixed_dictionaries({
    "fps": floats, "frames": st.integers(0, 2**31 - 1), "frames_dropped": st.integers(0, 9999),
    "audio_blocks": st.integers(0, 2**31 - 1), "audio_dropped": st.integers(0, 99),
    "impacts": st.integers(0, 9999), "heap_free": st.integers(0, 190_000),
    "loop_errors": st.integers(0, 99), "faults": st.integers(0, 0xFF),
    "fault_text": st.text(max_size=80)}))
hello_op = st.tuples(st.just("hello"), st.tuples(
    names, st.sampled_from(list(PROFILES)),
    st.dictionaries(names, st.binary(min_size=8, max_size=32).map(bytes.hex), max_size=3)))
frame_op = st.tuples(st.just("frame"), st.tuples(
    st.integers(0, 2**20), st.integers(1, 120), st.integers(1, 80), st.randoms()))
audio_op = st.tuples(st.just("audio_clip"), st.tuples(
    st.binary(min_size=2, max_size=9000).filter(lambda b: len(b) % 2 == 0),
    st.integers(0, 70_000)))
any_op = st.one_of(force_op, terrain_op, status_op, hello_op, frame_op, audio_op)
stream_op = st.one_of(force_op, terrain_op, status_op)


def play(ops, deltas):
    """Send ops through a board Link at ticks times advancing by deltas; return bytes, times."""
    port = BytePort()
    link, _ = board_link(port)
    t = link._ticks
    times = []
    for (kind, args), dt in zip(ops, deltas):
        t = (t + dt) % TICKS
        times.append(t)
        if kind == "force":
            link.force(t, *args)
        elif kind == "terrain":
            label, probs, age = args
            link.terrain(t, (t - age) % TICKS, label, probs)
        elif kind == "status":
            link.status(t, **args)
        elif kind == "hello":
            link.hello(t, *args)
        elif kind == "frame":
            index, w, h, rnd = args
            link.frame(t, index, w, h, bytes(rnd.getrandbits(8) for _ in range(w * h)))
        else:
            samples, age = args
            link.audio_clip(t, (t - age) % TICKS, samples)
    return bytes(port.out), times


def expected_fields(kind, args):
    if kind == "force":
        return dict(zip(("fx", "fy", "fz"), map(f32, args)))
    if kind == "terrain":
        label, probs, _ = args
        return {"label_index": label, "label": P.TERRAIN_LABELS[label],
                "probs": [f32(p) for p in probs]}
    if kind == "status":
        out = dict(args, fps=f32(args["fps"]), link_dropped=0)
        out["fault_text"] = args["fault_text"].encode()[:60].decode("utf-8", errors="replace")
        return out
    if kind == "hello":
        fw, profile, hashes = args
        return {"fw_version": fw, "profile": profile, "labels": list(P.TERRAIN_LABELS),
                "models": hashes, "protocol": P.VERSION}
    if kind == "frame":
        index, w, h, _ = args
        return {"index": index, "width": w, "height": h}
    return {"samples": args[0], "rate": 16000}


@SETTINGS
@given(st.lists(any_op, min_size=1, max_size=12), st.data())
def test_every_message_type_round_trips(ops, data):
    deltas = data.draw(st.lists(st.integers(1, 2**29 - 1), min_size=len(ops), max_size=len(ops)))
    stream, _ = play(ops, deltas)
    msgs, stats = decode_bytes(stream)
    assert [m.kind for m in msgs] == [kind for kind, _ in ops]
    assert stats.crc_errors == stats.header_errors == stats.seq_gaps == stats.skipped_bytes == 0
    t0 = msgs[0].t_device_us
    elapsed = 0
    for i, (msg, (kind, args)) in enumerate(zip(msgs, ops)):
        if i:
            elapsed += deltas[i]
        assert msg.t_device_us - t0 == elapsed
        for key, value in expected_fields(kind, args).items():
            assert msg.fields[key] == value, (kind, key)
        if kind == "terrain":
            assert msg.t_device_us - msg.impact_t_us == args[2]
        if kind == "audio_clip":
            assert msg.t_device_us - msg.first_sample_t_us == args[1]


def test_frame_pixels_are_lossless_over_chunks():
    rnd = random.Random(3)
    pixels = bytes(rnd.getrandbits(8) for _ in range(240 * 160))
    port = BytePort()
    link, _ = board_link(port)
    link.frame(link._ticks, 42, 240, 160, pixels)
    msgs, stats = decode_bytes(bytes(port.out))
    assert len(port.out) == 38400 + 10 * (P.OVERHEAD + P.FRAME_SIZE)
    assert [(m.kind, m.index, m.pixels == pixels) for m in msgs] == [("frame", 42, True)]
    assert stats.incomplete == 0


def test_time_counter_runs_on_past_ticks_wrap_and_2_32():
    port = BytePort()
    link, _ = board_link(port)
    t, step, sent = link._ticks, 2**29 - 7, 20      # 20 steps span > 2**32 us
    for _ in range(sent):
        t = (t + step) % TICKS
        link.force(t, 0.0, 0.0, 1.0)
    msgs, _ = decode_bytes(bytes(port.out))
    wire = [m.t_us for m in msgs]
    assert any(b < a for a, b in zip(wire, wire[1:]))              # the u32 wrapped
    assert [b.t_device_us - a.t_device_us for a, b in zip(msgs, msgs[1:])] == [step] * (sent - 1)


def test_status_rejects_unknown_field_and_truncates_text():
    port = BytePort()
    link, _ = board_link(port)
    with pytest.raises(TypeError, match="heapfree"):
        link.status(0, heapfree=3)
    link.status(0, fps=43.0, fault_text="x" * 200)
    (msg,), _ = decode_bytes(bytes(port.out))
    assert msg.fault_text == "x" * P.FAULT_TEXT_MAX and msg.fps == 43.0 and msg.frames == 0


def test_requests_are_read_through_garbage_and_bad_crc():
    good = [encode(P.REQUEST, i, 0, bytes([code]))
            for i, code in enumerate((P.REQ_HELLO, P.REQ_AUDIO_CLIP, P.REQ_STATUS))]
    bad = bytearray(good[0])
    bad[-1] ^= 0xFF
    port = BytePort(b"\x00\xa5junk" + good[0] + bytes(bad) + good[1] + b"\xa5\x5a" + good[2])
    link, _ = board_link(port)
    got = [link.poll_request() for _ in range(8)]
    assert got == [P.REQ_HELLO, P.REQ_AUDIO_CLIP, P.REQ_STATUS] + [None] * 5


def _stream(n, seed):
    rnd = random.Random(seed)
    ops = [rnd.choice([("force", (rnd.uniform(-5, 5), 0.5, rnd.uniform(0, 20))),
                       ("terrain", (rnd.randrange(6), [1 / 6] * 6, 1000)),
                       ("status", {"fps": 43.0, "frames": k, "fault_text": "camera"})])
           for k in range(n)]
    stream, _ = play(ops, [23_256] * n)
    bounds, pos = [], 0           # frame k spans stream[a:b]; walk the length fields
    while pos < len(stream):
        length = struct.unpack_from("<H", stream, pos + 10)[0]
        bounds.append((pos, pos + P.OVERHEAD + length))
        pos += P.OVERHEAD + length
    return stream, bounds


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.lists(st.tuples(
    st.sampled_from(["flip", "insert", "delete"]), st.floats(0, 1), st.binary(min_size=1,
                                                                          max_size=40)),
    min_size=1, max_size=8))
def test_every_intact_message_after_corruption_is_recovered(seed, edits):
    stream, bounds = _stream(40, seed)
    data = bytearray(stream)
    touched = set()
    # apply edits back to front so earlier positions stay valid; map them to frames
    places = sorted(((int(frac * (len(stream) - 1)), kind, blob) for kind, frac, blob in edits),
                    reverse=True)
    limit = len(stream)
    for pos, kind, blob in places:
        end = pos + (len(blob) if kind == "delete" else 1)
        if end > limit:                 # overlaps an edit already made: skip it
            continue
        limit = pos
        if kind == "flip":
            data[pos] ^= blob[0] | 1
        elif kind == "insert":
            data[pos:pos] = blob
        else:
            del data[pos:pos + len(blob)]
        touched |= {k for k, (a, b) in enumerate(bounds) if a < end and pos < b}
        if kind == "insert":
            touched |= {k for k, (a, b) in enumerate(bounds) if a < pos < b}
    msgs, stats = decode_bytes(bytes(data))
    got = [m.seq for m in msgs]
    intact = [k for k in range(len(bounds)) if k not in touched]
    assert set(intact) <= set(got) <= set(range(len(bounds)))
    assert got == sorted(set(got))
    if got:
        assert stats.lost == got[-1] - got[0] + 1 - len(got)
        assert stats.seq_gaps == sum(b - a > 1 for a, b in zip(got, got[1:]))


def test_single_bit_flip_in_a_payload_costs_exactly_that_message():
    stream, bounds = _stream(30, 7)
    data = bytearray(stream)
    a, b = bounds[12]
    data[a + P.HEADER_SIZE + 2] ^= 0x10
    msgs, stats = decode_bytes(bytes(data))
    assert [m.seq for m in msgs] == [k for k in range(30) if k != 12]
    assert (stats.crc_errors, stats.seq_gaps, stats.lost) == (1, 1, 1)


def test_random_bytes_between_frames_lose_nothing():
    rnd = random.Random(11)
    stream, bounds = _stream(60, 11)
    parts = []
    for a, b in bounds:
        noise = bytes(rnd.getrandbits(8) for _ in range(rnd.randrange(0, 64)))
        parts.append(noise.replace(b"\xa5", b"\x00") if rnd.random() < 0.5 else noise)
        parts.append(stream[a:b])
    msgs, stats = decode_bytes(b"".join(parts) + bytes(rnd.getrandbits(8) for _ in range(5000)))
    assert [m.seq for m in msgs[:60]] == list(range(60))
    assert stats.seq_gaps == 0 or msgs[60:]          # only a forged tail frame could add one


def test_fuzz_random_streams_decode_without_error_and_account_every_byte():
    rnd = random.Random(5)
    for _ in range(30):
        blob = bytes(rnd.getrandbits(8) for _ in range(rnd.randrange(0, 6000)))
        blob = blob.replace(b"\x01", b"\xa5\x5a\x01", 3)        # plant sync + version
        dec = Decoder()
        msgs = []
        for i in range(0, len(blob), 97):
            msgs += dec.feed(blob[i:i + 97])
        msgs += dec.feed(b"", final=True)
        assert msgs == [] and dec.stats.bytes == len(blob)
        assert dec.stats.skipped_bytes == len(blob)


def test_byte_by_byte_feeding_equals_whole_stream():
    stream, _ = _stream(25, 2)
    dec = Decoder()
    one = [m for i in range(len(stream)) for m in dec.feed(stream[i:i + 1])]
    whole, _ = decode_bytes(stream)
    assert [(m.seq, m.fields) for m in one] == [(m.seq, m.fields) for m in whole]


def test_sequence_gaps_and_restart_are_counted():
    stream, bounds = _stream(20, 4)
    cut = stream[:bounds[5][0]] + stream[bounds[8][0]:]        # drop seq 5, 6, 7
    restart = encode(P.HELLO, 0, 0, b"\x031.0\x034.4\x00\x00")
    force = encode(P.FORCE, 1, 10, struct.pack("<3f", 0, 0, 0))
    msgs, stats = decode_bytes(cut + restart + force)
    assert (stats.seq_gaps, stats.lost, stats.restarts) == (1, 3, 1)
    assert msgs[-1].session == 1 and msgs[-1].t_device_us == 10


def test_other_protocol_version_is_flagged_not_parsed():
    frame = bytearray(encode(P.FORCE, 0, 0, b"\x00" * 12))
    frame[2] = P.VERSION + 1
    frame[-4:] = struct.pack("<I", __import__("zlib").crc32(bytes(frame[2:-4])))
    (msg,), stats = decode_bytes(bytes(frame))
    assert msg.kind == "unsupported" and msg.version == P.VERSION + 1
    assert stats.version_mismatch == 1


@pytest.mark.skipif(not MICROPYTHON.exists(), reason="micropython unix port not in .venv")
def test_link_runs_under_real_micropython(tmp_path):
    script = tmp_path / "send.py"
    script.write_text(
        "import sys\nsys.path.insert(0, %r)\nimport link\n"
        "class P:\n    def __init__(s): s.b = bytearray()\n"
        "    def write(s, d): s.b.extend(d); return len(d)\n"
        "p = P()\nl = link.Link(p)\nt = l._ticks\n"
        "l.hello(t, '1.0', '4.4', {'force': '0011223344556677'})\n"
        "for i in range(50): l.force(t + i * 23256, i * 0.5, -1.0, 2.0)\n"
        "l.terrain(t + 50 * 23256, t, 3, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0])\n"
        "l.status(t + 51 * 23256, fps=43.0, frames=50, faults=8, fault_text='camera')\n"
        "sys.stdout.buffer.write(p.b)\n" % str(Path(BOARD_DIR) / "lib"))
    out = subprocess.run([str(MICROPYTHON), str(script)], capture_output=True, timeout=30,
                         check=True).stdout
    msgs, stats = decode_bytes(out)
    assert [m.kind for m in msgs] == ["hello"] + ["force"] * 50 + ["terrain", "status"]
    assert msgs[1 + 7].fx == 3.5 and msgs[-2].label == "snow"
    assert msgs[-2].t_device_us - msgs[-2].impact_t_us == 50 * 23256
    assert msgs[-1].fault_names == ["camera"] and stats.crc_errors == 0


@pytest.mark.skipif(not MICROPYTHON.exists(), reason="micropython unix port not in .venv")
def test_force_message_allocates_nothing_under_micropython(tmp_path):
    """On the unix port (64-bit small ints, so the CRC is no big int) the 43 Hz path is
    allocation-free; on the 32-bit board only the CRC's int remains."""
    script = tmp_path / "alloc.py"
    script.write_text(
        "import sys, gc\nsys.path.insert(0, %r)\nimport link\n"
        "class Null:\n    def write(s, d): return len(d)\n"
        "l = link.Link(Null())\nt = l._ticks\nl.force(t, 1.0, 2.0, 3.0)\n"
        "fx = 1.5\ni = 0\na = 0\ngc.collect()\na = gc.mem_alloc()\n"
        "while i < 200:\n    l.force(t, fx, fx, fx)\n    i += 1\n"
        "print(gc.mem_alloc() - a)\n" % str(Path(BOARD_DIR) / "lib"))
    out = subprocess.run([str(MICROPYTHON), str(script)], capture_output=True, text=True,
                         timeout=30, check=True).stdout
    assert int(out) == 0


class ScriptedPort:
    """A port whose writes take what ``caps`` says, one entry per call (then everything): a
    count (at most that many bytes taken, returned), 0, or None (nothing taken)."""

    def __init__(self, caps):
        self.caps = list(caps)
        self.out = bytearray()
        self.calls = 0

    def write(self, buf):
        self.calls += 1
        cap = self.caps.pop(0) if self.caps else len(buf)
        if not cap:
            return cap
        k = min(cap, len(buf))
        self.out += bytes(buf)[:k]
        return k


@pytest.mark.parametrize("caps, calls, taken, dropped", [
    ([28], 1, 28, 0), ([10], 2, 28, 0), ([10, 5], 3, 28, 0), ([None], 1, 0, 1), ([0], 1, 0, 1),
    ([10, None], 2, 10, 1), ([27, 0], 2, 27, 1), ([1] * 28, 28, 28, 0)])
def test_a_short_force_write_is_finished_while_the_port_takes_some_else_dropped(
        caps, calls, taken, dropped):
    """The force message's own path keeps the rule of every stream message (``_send`` with no
    retries): the remainder is offered again while the port takes some; a write that takes
    nothing drops the message (counted once) and is not retried."""
    whole = BytePort()
    ref, _ = board_link(whole)
    port = ScriptedPort(caps)
    link, _ = board_link(port)
    link._ticks, link._low = ref._ticks, ref._low       # the same clock
    ref.force(ref._ticks + 5, 1.5, -2.25, 30.125)
    link.force(link._ticks + 5, 1.5, -2.25, 30.125)
    assert (port.calls, bytes(port.out), link.dropped) == (calls, bytes(whole.out[:taken]),
                                                            dropped)
    link.force(link._ticks + 5, 0.0, 0.0, 0.0)         # the next one goes out whole, seq + 1
    msgs, _ = decode_bytes(bytes(port.out[taken:]))
    assert [(m.kind, m.seq) for m in msgs] == [("force", 1)]


def test_requests_read_in_pieces_go_through_the_fixed_receive_buffer():
    """The link's receive buffer is made once (64 bytes) and requests arriving a few bytes at a
    time are copied into it in place: it never grows, whatever the host sends."""
    frames = [encode(P.REQUEST, i, 0, bytes([code]))
              for i, code in enumerate((P.REQ_STATUS, P.REQ_HELLO, P.REQ_AUDIO_CLIP))]
    port = BytePort()
    link, _ = board_link(port)
    rx = link._rx
    size = len(rx)
    got = []
    stream = b"\x00junk" + b"".join(frames)
    for i in range(0, len(stream), 3):          # three bytes per loop pass
        port.incoming += stream[i:i + 3]
        got.append(link.poll_request())
    assert [g for g in got if g is not None] == [P.REQ_STATUS, P.REQ_HELLO, P.REQ_AUDIO_CLIP]
    assert link._rx is rx and len(rx) == size == 64
