"""A take: the K still frames a force reference is made of (the tare, docs/protocol.md).

Both force inputs (``tile_flow.TileFlow``, ``reference.Reference``) gather their reference
with one of these; what each makes of the sums is its own::

    t = Take(spec, w * h)       # spec: the sidecar's input.reference (frames K, still)
    t.offer(px)                 # a frame (flat uint8 ndarray of w*h) while t.state is TAKING:
                                # True when it completed the take (t.sums: K frames, t.n)
    t.request()                 # REQ_TARE

The take's first frame is its *anchor* (kept, uint8). A later frame is *still* when its RMS
difference to the anchor *at the frame's gain* is at most ``still`` DN (``input.reference.still``,
``sidecar.STILL_DEFAULT`` when absent): with ``d = px - anchor`` over the frame, the residual
energy of ``d`` once its projection on the anchor is removed, ``d.d - (d.a)**2 / (a.a)``
(the same as ``px`` against the anchor scaled by the best gain ``px.a / a.a``), is at most
``still**2 * size``. The camera's per-frame exposure gain (a whole frame a few per cent
brighter or darker) then does not count; a load, which moves the dots, does (docs/tare.md).
A still frame is added to the sums; one that is not is left out and the take *waits*
(``state`` WAITING) until the next request, which resumes it: its next frame is compared with
the anchor, added when still, else the take starts over with that frame as the new anchor
(the robot says the foot is unloaded now). A request while none is in progress (READY) begins
one (n = 0); while one runs, it changes nothing. A take begins at construction (boot).
``state`` is the protocol's REF_TAKING / REF_WAITING / REF_READY (the status's ``reference``
field names the take).

The stillness check is whole-array ulab work on buffers made once, on take frames only: the
difference ``px - anchor`` in int16 (in place: ``d -= d``, ``+= px``, ``-= anchor``; int16
with a uint8 operand stays int16, ``UNWRAP_INPLACE_OPERATOR`` in ``code/ndarray_operators.h``
of ulab 57de23c1 / 20f7259a / d1614433), then two dots, ``np.dot(d, d)`` and ``np.dot(d, a)``,
and the anchor's own ``np.dot(a, a)`` once per anchor (when it is taken). ``transform_dot``
(``code/numpy/transform.c`` of the same three commits) takes any two non-complex dtypes
(each operand read through its own ``ndarray_get_float_function``: int16 with uint8, uint8
with uint8 are accepted at 4.4, 4.6 and 5.0 alike), adds ``func1(a[k]) * func2(b[k])`` into
one ``mp_float_t`` (float32 on the board) in index order and returns a float for two vectors
(its one-element result array is garbage at once). Every product is an integer of at most
255 * 255 < 2**24, so exact; a float sum of them is exact while it stays below 2**24:
``d.d`` near the limit (``still**2 * size``: 6,936 at 1.7 DN and 60x40) always; ``d.a`` of a
still frame (a few per cent of ``a.a``) at 60x40 too, not of a loaded one; ``a.a`` (up to
2400 * 255**2) not: its relative error is at most ~1.4e-4 at 60x40 (sequential float32 sum
of 2,400 terms; typically ~1e-6), which moves the residual of a 3-sigma gain step by under
2 % of the limit at 1.7 DN (about 0.015 DN of RMS): beneath the margin docs/tare.md gives.
The residual ``dd - da * (da / aa)`` is then MicroPython float arithmetic (float32 on the
board). A black anchor (``a.a`` = 0) has no gain to match: the check is then ``d.d`` alone.
A 16-bit sum holds up to 64 frames of 255 (``sidecar.REFERENCE_MAX_FRAMES``). The difference
needs its buffer only during the check: ``work`` (a dense float ndarray of at least 2 bytes a
pixel: the tile flow's work buffer) lends its bytes, else the take makes its own; with
``floats`` it is a float ndarray of the frame's size, ``floats``, the pixel reference's
quotient (used after the check of the take's last frame). The check zeroes the difference on
the way in (the lender's floats are there) and on the way out (int16 bytes read as float32
are not always finite, and the lender clears a buffer by ``buf -= buf``): the bytes it leaves
read as 0.0. The int16 view of another array's bytes goes through ``tobytes()``, a bytearray
by reference for a dense array (``ndarray_tobytes`` in ``code/ndarray.c``,
``NDARRAY_HAS_TOBYTES`` on by default in ``code/ulab.h``), made once; every buffer is ulab's,
so the heap model sees it.
"""
from ulab import numpy as np

import protocol
import sidecar

TAKING = protocol.REF_TAKING
READY = protocol.REF_READY
WAITING = protocol.REF_WAITING


class Take:
    def __init__(self, spec, size, work=None, floats=False):
        self.frames = spec["frames"]
        still = sidecar.still(spec)
        self.size = size
        self.limit = still * still * size   # the residual energy of a still frame
        self.aa = 0.0                       # the anchor's a.a (its own dot, per anchor)
        self.sums = np.zeros(size, dtype=np.uint16)
        self.anchor = np.zeros(size, dtype=np.uint8)
        self.floats = None
        if floats:
            self.floats = np.zeros(size, dtype=np.float)
            work = self.floats
        raw = None if work is None else work.tobytes()      # the same bytes, by reference
        if raw is None or len(raw) < 2 * size:
            self._d = np.zeros(size, dtype=np.int16)        # px - anchor
        else:
            self._d = np.frombuffer(raw, dtype=np.int16, count=size)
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
            self.aa = np.dot(a, a)  # uint8 . uint8: a float (transform_dot)
            s -= s
        s += px                     # in place, uint16
        self.n += 1
        if self.n >= self.frames:
            self.state = READY
            return True
        return False

    def still(self, px):
        """Whether the RMS difference of ``px`` to the anchor at ``px``'s gain (the residual
        of ``d = px - a`` off its projection on the anchor ``a``) is at most ``still`` DN."""
        d = self._d
        a = self.anchor
        d -= d
        d += px
        d -= a
        r = np.dot(d, d)            # int16 . int16
        aa = self.aa
        if aa > 0:
            da = np.dot(d, a)       # int16 . uint8
            r -= da * (da / aa)
        d -= d                      # its bytes read as 0.0 by the lender
        return r <= self.limit
