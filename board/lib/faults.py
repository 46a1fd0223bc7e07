"""Fault bits and their latest texts, reported in every status message (docs/firmware.md).

    faults = Faults()
    faults.set(faults_mod.CAMERA, "snapshot: Frame capture has timed out.")
    faults.bits, faults.text()

A fault stays set until the condition that raised it clears it (``clear``); the text of the
most recent fault comes first, so the 60-character status field shows what changed last.
"""
from micropython import const

CONFIG = const(0x001)           # /config.json malformed: defaults in use
FORCE_MODEL = const(0x002)      # force sidecar or model missing, corrupt or rejected
TERRAIN_MODEL = const(0x004)    # terrain sidecar or model missing, corrupt or rejected
CAMERA = const(0x008)           # camera absent or capture failing: force paused
MICROPHONE = const(0x010)       # audio init/streaming failed: terrain paused
LOOP = const(0x020)             # an exception in the loop (counted in loop_errors)
AUDIO_OVERRUN = const(0x040)    # audio lost: a callback missed or the ring overwritten
HEAP = const(0x080)             # free heap below the low-water mark

NAMES = (
    (CONFIG, "config"),
    (FORCE_MODEL, "force_model"),
    (TERRAIN_MODEL, "terrain_model"),
    (CAMERA, "camera"),
    (MICROPHONE, "microphone"),
    (LOOP, "loop"),
    (AUDIO_OVERRUN, "audio_overrun"),
    (HEAP, "heap"),
)


def names(bits):
    """Names of the bits set in ``bits`` (host side decoding and tests)."""
    return [name for bit, name in NAMES if bits & bit]


class Faults:
    """The set of active faults: a bitmask plus one short text per bit."""

    def __init__(self):
        self.bits = 0
        self._texts = {}
        self._order = []

    def set(self, bit, text):
        if self._texts.get(bit) == text and self.bits & bit:
            return
        self.bits |= bit
        self._texts[bit] = text
        if bit in self._order:
            self._order.remove(bit)
        self._order.insert(0, bit)

    def clear(self, bit):
        if self.bits & bit:
            self.bits &= ~bit
            self._texts.pop(bit, None)
            self._order.remove(bit)

    def text(self, limit=60):
        """The active fault texts, newest first, joined and cut to ``limit`` characters."""
        out = "; ".join(self._texts[bit] for bit in self._order)
        return out[:limit]
