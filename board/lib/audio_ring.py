"""Preallocated ring of microphone samples, filled by the audio callback.

The callback (``ring.callback``, given to ``audio.start_streaming``) receives the same
1024-byte bytearray of 512 int16 samples every time (``../shared/research/openmv_api.md``
section 3). It only copies them into the next slot, through slice objects made at start-up
(so no slice object is built per call), stamps the slot with ``time.ticks_us()`` and counts the
block. Small ints are immediate objects in MicroPython, so the callback allocates nothing.
Everything else (detector, MFCC) reads the ring from the main loop.

Sample ``s`` (counted since streaming started) is ring position ``s % size``; it is still in
the ring while ``s >= ring.count - ring.size``.
"""
import array
import micropython
import time

from micropython import const
from ulab import numpy as np

BLOCK = const(512)
RATE = const(16000)


class _Slicer:
    """``_Slicer()[a:b]`` is the slice object a:b (``slice(a, b)`` cannot be called on
    MicroPython builds before 1.22: "can't create 'slice' instances")."""

    def __getitem__(self, key):
        return key


class AudioRing:
    """``blocks`` x 512 int16 samples (default 16: 512 ms, 16 kB)."""

    def __init__(self, blocks=16):
        if blocks & (blocks - 1):
            raise ValueError("AudioRing: blocks must be a power of two")
        self.blocks = blocks
        self.size = blocks * BLOCK
        self.raw = bytearray(2 * self.size)
        self.samples = np.frombuffer(self.raw, dtype=np.int16)
        self._mv = memoryview(self.raw)
        cut = _Slicer()
        self._slots = [cut[2 * BLOCK * k:2 * BLOCK * (k + 1)] for k in range(blocks)]
        self._mask = blocks - 1
        self.stamps = array.array("i", [0] * blocks)   # ticks_us when each slot was filled
        self.written = 0                                # blocks received since start
        self.wake_at = 0                                # block count that schedules ``wake``
        self.wake = None                                # set by the terrain task

    @property
    def count(self):
        """Samples received since streaming started."""
        return self.written * BLOCK

    def callback(self, pcm):
        k = self.written & self._mask
        self._mv[self._slots[k]] = pcm
        self.stamps[k] = time.ticks_us()
        self.written += 1
        if self.wake_at and self.written >= self.wake_at:
            self.wake_at = 0
            micropython.schedule(self.wake, 0)

    def block(self, n):
        """int16 view of block number ``n`` (still in the ring)."""
        i = (n & self._mask) * BLOCK
        return self.samples[i:i + BLOCK]

    def window(self, start, n, out=None):
        """``n`` samples from sample ``start``: a view, or a copy into ``out`` across the wrap."""
        i = start % self.size
        if i + n <= self.size:
            return self.samples[i:i + n]
        if out is None or len(out) != n:
            out = np.zeros(n, dtype=np.int16)
        a = self.size - i
        out[:a] = self.samples[i:]
        out[a:] = self.samples[:n - a]
        return out

    def copy_bytes(self, start, n, out):
        """Copy ``n`` samples from sample ``start`` as int16 bytes into bytearray ``out``."""
        i = 2 * (start % self.size)
        a = min(2 * n, 2 * self.size - i)
        out[:a] = self._mv[i:i + a]
        out[a:2 * n] = self._mv[:2 * n - a]
        return out

    def block_bytes(self, n):
        """The 1024 bytes of block number ``n`` (a memoryview into the ring)."""
        return self._mv[self._slots[n & self._mask]]

    def lost(self, start):
        """True when sample ``start`` has already been overwritten."""
        return start < self.count - self.size

    def time_of(self, s):
        """ticks_us when sample ``s`` was taken (from its block's arrival stamp)."""
        n = s // BLOCK
        late = (n + 1) * BLOCK - s
        return time.ticks_add(self.stamps[n & self._mask], -(late * 1000000 // RATE))
