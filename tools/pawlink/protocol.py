"""The wire format: the firmware's own ``board/lib/protocol.py`` and ``faults.py``, under CPython.

The firmware's files are the one definition of the link (docs/architecture.md, "One source of
truth"); they import under CPython through their ``const`` fallback, so nothing of the
emulator is involved. An installed pawlink carries them as ``pawlink/_wire.py`` and
``pawlink/_faults.py`` (the wheel's ``force-include`` in ``tools/pawlink/pyproject.toml``); in
the repository they are loaded from ``board/lib`` by path.

What only the host needs is derived here from those files rather than kept on the board (it
would cost the device heap) or written down a second time: ``encode`` frames with the
firmware's own ``seal``; a request's name is its ``REQ_*`` constant's, a status reference
state's its ``REF_*`` constant's, a fault bit's its constant's in ``faults.py``, in lower case
(message kinds: ``decoder.KINDS``, the same rule).
"""
import importlib
import importlib.util
import sys
from pathlib import Path

_HERE = Path(__file__).resolve().parent
_REPO_BOARD = _HERE.parents[1] / "board"

#: The repository's ``board`` folder (for tests and benchmarks that run the board's ``Link``),
#: None in an installed pawlink, which has only the two wire files.
BOARD_DIR = None if (_HERE / "_wire.py").is_file() else str(_REPO_BOARD)


def _board_module(name, alias):
    """The board module ``name``: the copy the wheel installed as ``alias``, or the repository's."""
    if (_HERE / (alias + ".py")).is_file():
        return importlib.import_module("." + alias, __package__)
    path = _REPO_BOARD / "lib" / (name + ".py")
    if not path.is_file():
        raise ImportError("pawlink: %s missing (neither an installed %s.py nor the repository's "
                          "board/lib)" % (path, alias))
    full = "%s.%s" % (__package__, alias)
    if full in sys.modules:
        return sys.modules[full]
    spec = importlib.util.spec_from_file_location(full, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[full] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[full]
        raise
    return module


P = _board_module("protocol", "_wire")
_faults = _board_module("faults", "_faults")


def encode(mtype, seq, t_us, payload):
    """One whole frame as bytes, sealed by the firmware's ``protocol.seal`` (host and tests)."""
    n = len(payload)
    if n > P.MAX_PAYLOAD:
        raise ValueError("pawlink.encode: payload of %d bytes exceeds MAX_PAYLOAD %d"
                         % (n, P.MAX_PAYLOAD))
    buf = bytearray(n + P.OVERHEAD)
    buf[P.HEADER_SIZE:P.HEADER_SIZE + n] = payload
    t_us &= 0xFFFFFFFF
    P.seal(buf, memoryview(buf)[2:P.HEADER_SIZE + n], mtype, seq & 0xFFFF, t_us & 0xFFFF,
           t_us >> 16, n)
    return bytes(buf)


def request_frame(code, seq):
    """``(frame, next seq)``: the request ``code`` framed with the first sequence number from
    ``seq`` on whose frame holds no 0x03 byte. While main.py runs, USB_VCP(0) is attached to
    the REPL and a 0x03 (Ctrl-C, the interrupt character pyexec sets) raises
    KeyboardInterrupt in the firmware (usbd_cdc_receive), which is why no request code is 3."""
    if code == 3:
        raise ValueError("request code 3 would be Ctrl-C to the board")
    for _ in range(64):
        frame = encode(P.REQUEST, seq, 0, bytes([code]))
        seq = (seq + 1) & 0xFFFF
        if 3 not in frame:
            break
    return frame, seq


def _named(module, prefix=""):
    """``(value, name)`` of ``module``'s upper-case int constants starting with ``prefix``, the
    name lower-cased without the prefix, in value order."""
    return sorted((value, name[len(prefix):].lower()) for name, value in vars(module).items()
                  if name.startswith(prefix) and name.isupper() and type(value) is int)


#: request code -> name ("hello", "status", "audio_clip", "tare"): the ``REQ_*`` constants
REQUEST_NAMES = dict(_named(P, "REQ_"))
#: status reference state -> name ("none", "taking", "ready", "waiting"): the ``REF_*``
#: constants
REFERENCE_NAMES = dict(_named(P, "REF_"))
#: ``(bit, name)`` of every fault bit of ``board/lib/faults.py``, lowest bit first
FAULT_BITS = tuple(_named(_faults))


def fault_names(bits):
    """Names of the fault bits set in ``bits``, lowest bit first (unknown bits are left out)."""
    return [name for bit, name in FAULT_BITS if bits & bit]
