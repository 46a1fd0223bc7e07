"""A take: the K still frames a force reference is made of (the tare, docs/protocol.md).

Both force inputs (``tile_flow.TileFlow``, ``reference.Reference``) gather their reference
with one of these; what each makes of the sums is its own::

    t = Take(spec, w * h)       # spec: the sidecar's input.reference (frames K, still)
    t.offer(px)                 # a frame (flat uint8 ndarray of w*h) while t.state is TAKING:
                                # True when it completed the take (t.sums: K frames, t.n)
    t.request()                 # REQ_TARE

The take's first frame is its *anchor* (kept, uint8). A later frame is *still* when its RMS
difference to the anchor over the frame is at most ``still`` DN (``input.reference.still``,
``sidecar.STILL_DEFAULT`` when absent): a still frame is added to the sums; one that is not
is left out and the take *waits* (``state`` WAITING) until the next request, which resumes
it: its next frame is compared with the anchor, added when still, else the take starts over
with that frame as the new anchor (the robot says the foot is unloaded now). A request while
none is in progress (READY) begins one (n = 0); while one runs, it changes nothing. A take
begins at construction (boot). ``state`` is the protocol's REF_TAKING / REF_WAITING /
REF_READY (the status's ``reference`` field names the take).

The stillness check is whole-array ulab work on buffers made once, on take frames only: the
difference ``px - anchor`` in int16 (in place: ``d -= d``, ``+= px``, ``-= anchor``), its
square in place (``d *= d``: at most 255**2 = 65025, which C's ``*=`` stores in the int16
item as its low 16 bits, ``INPLACE_LOOP`` in ``code/ndarray_operators.h``; the same bytes
read through a uint16 view of the buffer are the exact squares), then ``np.sum`` of that
view, a C loop over the items (``numerical_sum_mean_std_ndarray`` in
``code/numpy/numerical.c`` of ulab 57de23c1 / 20f7259a / d1614433: a float running mean times
the length, rounded to an int: a small int, no allocation for a sum below 2**30). The sum is
compared with ``still**2 * w * h``. A 16-bit sum holds up to 64 frames of 255
(``sidecar.REFERENCE_MAX_FRAMES``). ``floats``: the difference buffer is made 4 bytes a pixel
and ``floats`` is a float view of it, the pixel reference's quotient (used only after the
check of the take's last frame; ``clear_floats`` zeroes its bytes first).
"""
from ulab import numpy as np

import protocol
import sidecar

TAKING = protocol.REF_TAKING
READY = protocol.REF_READY
WAITING = protocol.REF_WAITING


class Take:
    def __init__(self, spec, size, floats=False):
        self.frames = spec["frames"]
        still = sidecar.still(spec)
        self.size = size
        self.limit = still * still * size   # the sum of squared differences of a still frame
        self.sums = np.zeros(size, dtype=np.uint16)
        self.anchor = np.zeros(size, dtype=np.uint8)
        buf = bytearray(4 * size if floats else 2 * size)
        self._d = np.frombuffer(buf, dtype=np.int16, count=size)     # px - anchor, squared
        self._sq = np.frombuffer(buf, dtype=np.uint16, count=size)   # the squares, unsigned
        self.floats = np.frombuffer(buf, dtype=np.float) if floats else None
        self._z = np.frombuffer(buf, dtype=np.int16) if floats else None
        self.n = 0              # frames in the sums
        self.state = TAKING
        self.resumed = False    # a request resumed a waiting take: its next frame decides
        self.begin()

    def begin(self):
        """A new take: its next frame is the anchor."""
        self.n = 0
        self.state = TAKING
        self.resumed = False

    def request(self):
        """REQ_TARE: begin a take (none in progress), resume a waiting one, or nothing."""
        if self.state == READY:
            self.begin()
        elif self.state == WAITING:
            self.state = TAKING
            self.resumed = True

    def offer(self, px):
        """A frame of a running take: anchor, added (still), or left out (the take waits, or
        starts over on a resumed take); True when the take is complete."""
        if px.size != self.size:
            raise ValueError("take: frame of %d pixels, wanted %d" % (px.size, self.size))
        if self.n and not self.still(px):
            if not self.resumed:
                self.state = WAITING
                return False
            self.n = 0              # the robot says unloaded now: this frame, the new anchor
        self.resumed = False
        return self.add(px)

    def add(self, px):
        """Add the frame to the sums unchecked (the first is the anchor); True when complete."""
        if px.size != self.size:
            raise ValueError("take: frame of %d pixels, wanted %d" % (px.size, self.size))
        s = self.sums
        if not self.n:
            a = self.anchor
            a -= a
            a += px
            s -= s
        s += px                     # in place, uint16
        self.n += 1
        if self.n >= self.frames:
            self.state = READY
            return True
        return False

    def still(self, px):
        """Whether the RMS difference of ``px`` to the anchor is at most ``still`` DN."""
        d = self._d
        d -= d
        d += px
        d -= self.anchor
        d *= d                      # the squares' low 16 bits: exact through the uint16 view
        return np.sum(self._sq) <= self.limit

    def clear_floats(self):
        """Zero the bytes under ``floats`` (they hold int16 squares: not always finite)."""
        z = self._z
        z -= z
