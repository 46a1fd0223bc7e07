"""Preallocated ring of microphone samples, filled by the audio callback.

The callback (``ring.callback``, given to ``audio.start_streaming``) receives the same
bytearray of ``block`` int16 samples every time (``py_audio.c@v4.4.2``
``audio_task_callback``): 512 on every release by default, or what ``audio.init(samples=)``
asked for from v4.5.6 on (a multiple of 16, at most 512: ``py_audio.c@v4.6.20`` l.181-196,
``ports/stm32/modules/py_audio.c@v5.0.0`` l.203-213). The ring is made for one block size
(``AudioRing(blocks, block)``); a block of another length fails the slot copy and is counted
in ``errors``. It only copies them into the next slot, through slice objects made at
start-up (so no slice object is built per call), stamps the slot with ``time.ticks_us()`` and
counts the block. Small ints are immediate objects in MicroPython, so the callback allocates
nothing. Everything else (detector, MFCC) reads the ring from the main loop.

GC roots: up to v4.5.5 OpenMV keeps the callback and the PCM bytearray only in C statics that
the GC does not scan (docs/fidelity.md). The ring therefore keeps both itself: ``handler`` is
the one bound method to pass to ``start_streaming`` (a fresh ``ring.callback`` would be garbage
at once), and ``pcm`` holds the buffer from the first block on.

Sample times: the microphone's clock is exact (16 kHz from the MCU's own PLL), but a block's
callback runs late by however long the main loop took to reach a point where scheduled code
runs: up to a whole ``snapshot()`` wait on 4.x (docs/fidelity.md). So the ring does not take
the callback's time as the block's time. It keeps the arrival time of block ``_n0`` (``_t0``),
predicts block ``n`` at ``_t0 + (n - _n0) * block_us`` and moves ``_t0`` earlier whenever a block
arrives sooner than predicted: delivery delays are never negative, so the earliest arrival is
the least delayed one and the estimate converges to the DMA's own timing (within the loop's
shortest delivery delay, well under 1 ms, after the first blocks delivered while the loop
works rather than waits).

Lost blocks: a callback that runs a whole block period (``block_us``: 32 ms for 512 samples,
16 ms for 256) late means the driver's static node
was still pending when the next DMA half completed, so that block was lost (and the buffer now
holds the newest half). The ring then skips the lost blocks' positions (silence in their slots,
counted in ``dropped``), so sample numbers keep following the microphone's clock.

The callback never raises: it runs from a static scheduler node, unprotected, and an exception
there would leave MicroPython's scheduler locked for good (``py/scheduler.c``), silencing the
microphone. A failure is counted in ``errors`` instead.

Sample ``s`` (counted since streaming started) is ring position ``s % size``; it is still in
the ring while ``s >= ring.count - ring.size``.
"""
import time

from micropython import const
from ulab import numpy as np

BLOCK = const(512)          # the driver's default and largest block: PDM_BUFFER_SIZE / 2
RATE = const(16000)
REBASE = const(1024)        # blocks between clock rebases: products stay small ints


class Samples:
    """``n`` int16 samples made once for ``AudioRing.window``'s copies across the wrap: the
    bytes (``raw``, a bytearray the copy writes with one ``memcpy`` a side) and the int16
    ndarray over them (``samples``, what ``window`` returns). ulab's own slice assignment
    (``out[:a] = samples[i:]``) would first copy the values into a new array
    (``ndarray_assign_view``), ~120 instructions and 2 bytes of heap a sample."""

    def __init__(self, n):
        self.raw = bytearray(2 * n)
        self.samples = np.frombuffer(self.raw, dtype=np.int16)


class _Slicer:
    """``_Slicer()[a:b]`` is the slice object a:b (``slice(a, b)`` cannot be called on
    MicroPython: "can't create 'slice' instances")."""

    def __getitem__(self, key):
        return key


class AudioRing:
    """``blocks`` x ``block`` int16 samples (default 16 x 512: 512 ms, 16 kB)."""

    def __init__(self, blocks=16, block=BLOCK):
        if blocks <= 0 or blocks & (blocks - 1):
            raise ValueError("AudioRing: blocks must be a power of two")
        if block <= 0 or block % 16 or block > BLOCK:
            raise ValueError("AudioRing: block must be a multiple of 16 samples, at most 512")
        self.blocks = blocks
        self.block = block
        self.block_us = block * 1000000 // RATE         # exact: 16 samples are 1 ms
        self.size = blocks * block
        self.raw = bytearray(2 * self.size)
        self.samples = np.frombuffer(self.raw, dtype=np.int16)
        self._mv = memoryview(self.raw)
        cut = _Slicer()
        self._slots = [cut[2 * block * k:2 * block * (k + 1)] for k in range(blocks)]
        self._mask = blocks - 1
        self._t0 = 0                                    # arrival (ticks_us) of block _n0
        self._n0 = 0
        self.written = 0                                # blocks received since start
        self.errors = 0                                 # callbacks that failed (never raised)
        self.dropped = 0                                # blocks the driver lost (late callback)
        self._silence = bytearray(2 * block)
        self.pcm = None                                 # the driver's buffer (GC root, 4.4)
        self.handler = self.callback                    # the bound method C may hold unrooted

    @property
    def count(self):
        """Samples received since streaming started."""
        return self.written * self.block

    def callback(self, pcm):
        try:
            self._take(pcm)
        except Exception:   # must not leave the scheduler locked (docstring)
            self.errors += 1

    # The callback's work is split in three so that no call's state is over 11 words (a larger
    # one MicroPython puts on the GC heap, per call: docs/device_time.md "Call state on the
    # heap"); tests/test_fw_callback_state.py holds every callback to that.
    def _take(self, pcm):
        """Block ``pcm`` into the ring: the clock, lost blocks skipped, the slot copied."""
        self.pcm = pcm
        n = self.written
        now = time.ticks_us()
        if n == 0:
            self._t0 = now
        else:
            due = time.ticks_add(self._t0, (n - self._n0) * self.block_us)
            late = time.ticks_diff(now, due)
            if late < 0:                        # sooner than predicted: less delayed
                self._t0 = time.ticks_add(self._t0, late)
            elif late >= self.block_us:         # a whole block late: the driver lost blocks
                n = self._lose(n, late // self.block_us)
            if n - self._n0 >= REBASE:
                self._t0 = time.ticks_add(self._t0, REBASE * self.block_us)
                self._n0 += REBASE
        self._mv[self._slots[n & self._mask]] = pcm
        self.written = n + 1

    def _lose(self, n, lost):
        """Silence in the slots of the ``lost`` blocks from block ``n`` on (not stale audio);
        the block number after them."""
        self.dropped += lost
        while lost:
            self._mv[self._slots[n & self._mask]] = self._silence
            n += 1
            lost -= 1
        return n

    def block(self, n):
        """int16 view of block number ``n`` (still in the ring)."""
        b = self.block
        i = (n & self._mask) * b
        return self.samples[i:i + b]

    def window(self, start, n, out=None):
        """``n`` samples from sample ``start`` as an int16 ndarray: a view of the ring, or across
        the wrap a copy into ``out`` (a ``Samples(n)`` the caller made once; one is made here
        when it is missing or of another size), whose ``samples`` it returns."""
        i = start % self.size
        if i + n <= self.size:
            return self.samples[i:i + n]
        if out is None or len(out.raw) != 2 * n:
            out = Samples(n)
        self.copy_bytes(start, n, out.raw)
        return out.samples

    def copy_bytes(self, start, n, out):
        """Copy ``n`` samples from sample ``start`` as int16 bytes into bytearray ``out``."""
        i = 2 * (start % self.size)
        a = min(2 * n, 2 * self.size - i)
        out[:a] = self._mv[i:i + a]
        out[a:2 * n] = self._mv[:2 * n - a]
        return out

    def block_bytes(self, n):
        """The bytes of block number ``n`` (a memoryview into the ring)."""
        return self._mv[self._slots[n & self._mask]]

    def lost(self, start):
        """True when sample ``start`` has already been overwritten."""
        return start < self.count - self.size

    def arrival(self, n):
        """ticks_us when block ``n`` (one still in the ring) completed, from the ring's clock."""
        return time.ticks_add(self._t0, (n - self._n0) * self.block_us)

    def time_of(self, s):
        """ticks_us when sample ``s`` (one still in the ring) was taken."""
        b = self.block
        n = s // b
        late = (n + 1) * b - s
        return time.ticks_add(self.arrival(n), -(late * 1000000 // RATE))
