"""The wire files pawlink shares with the firmware (``board/lib/protocol.py`` and ``faults.py``)
stay within MicroPython: on the real unix port they take MicroPython's own ``const``, the
board's ``seal`` frames the same bytes as pawlink's ``encode`` (which calls it under CPython),
and the CPython fallback costs the board no heap (issue 15, point 1). What only the host needs
(encode, the type, request and fault names) is not on the board (issue 15, point 4).
Compilation by mpy-cross for the board: tests/test_fw_compile.py (every board file)."""
import json
import struct

from tests.helpers import REPO, run_board_micropython
from tools.pawlink.decoder import KINDS
from tools.pawlink.protocol import FAULT_BITS, REQUEST_NAMES, P, encode, fault_names

SCRIPT = """
import json, struct, micropython
import protocol, faults
buf = bytearray(protocol.OVERHEAD + 12)
struct.pack_into(protocol.FORCE_FMT, buf, protocol.HEADER_SIZE, 1.5, -2, 3)
n = protocol.seal(buf, memoryview(buf)[2:protocol.HEADER_SIZE + 12], protocol.FORCE, 7,
                  123456 & 0xFFFF, 123456 >> 16, 12)
frame = buf[:n]
consts = {}
for name in dir(protocol):
    value = getattr(protocol, name)
    if name.isupper() and isinstance(value, (int, str, bytes, tuple)):
        consts[name] = list(value) if isinstance(value, (bytes, tuple)) else value
bits = {}
for name in dir(faults):
    if name.isupper():
        bits[name] = getattr(faults, name)
host_only = [name for name in ("encode", "TYPE_NAMES", "REQUEST_NAMES") if hasattr(protocol, name)]
host_only += [name for name in ("names", "NAMES") if hasattr(faults, name)]
own = protocol.const is micropython.const and faults.const is micropython.const
print(json.dumps({"const": own, "frame": list(frame), "consts": consts, "bits": bits,
                  "host_only": host_only}))
"""

HEAP = """
import gc, json
gc.collect()
before = gc.mem_alloc()
import %s
gc.collect()
print(json.dumps(gc.mem_alloc() - before))
"""


def _cpython_consts():
    out = {}
    for name in dir(P):
        value = getattr(P, name)
        if name.isupper() and isinstance(value, (int, str, bytes, tuple)):
            out[name] = list(value) if isinstance(value, (bytes, tuple)) else value
    return out


def test_wire_files_run_on_micropython_with_its_own_const(tmp_path):
    mp = run_board_micropython(tmp_path, SCRIPT)
    assert mp["const"] is True
    frame = encode(P.FORCE, 7, 123456, struct.pack(P.FORCE_FMT, 1.5, -2, 3))
    assert mp["frame"] == list(frame)
    assert mp["consts"] == json.loads(json.dumps(_cpython_consts()))
    assert mp["host_only"] == []


def test_the_host_names_come_from_the_constants_the_board_has(tmp_path):
    """Request, message and fault names are the constants' names on the board's own import."""
    mp = run_board_micropython(tmp_path, SCRIPT)
    consts, bits = mp["consts"], mp["bits"]
    assert REQUEST_NAMES == {consts["REQ_" + n.upper()]: n for n in REQUEST_NAMES.values()}
    assert KINDS == {consts[n.upper()]: n for n in KINDS.values()}
    assert sorted(KINDS.values()) == ["audio_clip", "force", "frame", "hello", "request",
                                      "status", "terrain"]
    assert dict(FAULT_BITS) == {v: n.lower() for n, v in bits.items()}
    assert [b for b, _ in FAULT_BITS] == [1 << i for i in range(len(FAULT_BITS))]
    assert fault_names(0x9) == ["config", "camera"]


def test_the_cpython_fallback_is_the_identity_and_no_micropython_module_is_made():
    import sys

    assert "micropython" not in sys.modules
    assert P.const(0x5A) == 0x5A and P.SYNC1 == 0x5A and P.VERSION == 1


def test_the_const_fallback_costs_the_board_no_heap(tmp_path):
    src = (REPO / "board" / "lib" / "protocol.py").read_text()
    head, sep, tail = src.partition("try:\n    from micropython import const\nexcept ImportError:")
    assert sep, "board/lib/protocol.py: the const fallback is not where this test expects it"
    tail = tail.split("\n", 3)[3]        # drop the fallback's comment line and the def's 2 lines
    (tmp_path / "plain.py").write_text(head + "from micropython import const\n" + tail)
    (tmp_path / "fback.py").write_text(src)
    plain = run_board_micropython(tmp_path, HEAP % "plain")
    fallback = run_board_micropython(tmp_path, HEAP % "fback")
    assert fallback - plain <= 16, (plain, fallback)     # one GC block at most
