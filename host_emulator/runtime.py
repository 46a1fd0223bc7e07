"""The emulated device: virtual clock, cost model, GC-heap and frame-buffer models, scheduler.

Every emulated OpenMV module talks to the one current :class:`Device` (``device()``). Board code
never sees this module; it only sees the OpenMV module names.

Contract used by the module shims (keep it stable):

- ``dev.now_us()`` -> int, device microseconds since boot (not wrapped; ``time`` wraps it).
- ``dev.charge(us)`` -> spend device time on work (called through ``dev.cost``).
- ``dev.cost`` -> :class:`CostModel`, e.g. ``dev.charge(dev.cost.ulab(n_elements))``.
- ``dev.wait_until(t_us)`` -> block (sleep, snapshot), delivering due scheduled callbacks.
- ``dev.schedule(fn, arg)`` -> micropython.schedule semantics (queue of 8).
- ``dev.heap.alloc(nbytes, what, owner=None)`` / ``dev.heap.free(token)``; with ``owner`` the
  block is freed when the owner object is garbage collected (weakref).
- ``dev.fb.alloc(nbytes, what, permanent=False)`` / ``dev.fb.free(token)``: fb_alloc stack.
- ``dev.profile`` -> :class:`host_emulator.profiles.Profile`.
- ``dev.stats`` -> dict of counters printed in the run summary.
"""

import heapq
import weakref

from host_emulator import profiles


class EmulatorMemoryError(MemoryError):
    """Raised like the board's MemoryError, with the board's message text."""


class CostModel:
    """Device-time cost of work on a Cortex-M7 at 480 MHz (microseconds).

    Calibration (``docs/emulator.md`` gives the derivation): the published force pass (capture
    + nearest-neighbour resize + 24,755-parameter float32 inference) takes about 0.9 ms; the
    published Table I gives 901 us for 24,179 multiply-accumulates, so TFLM float32 costs about
    0.030 us per MAC plus a fixed invoke overhead. MicroPython bytecode runs at roughly
    10-20 M simple bytecodes/s on this core, so one interpreted source line costs ~1 us.
    """

    line_us = 1.0               # one interpreted line of board code
    call_us = 4.0               # a call into a C function (ulab, image, tf) before its work
    ulab_elem_us = 0.012        # one float32 element operation in ulab
    fft_point_us = 0.06         # per point per log2(N) stage of ulab's radix-2 FFT
    tflm_mac_us = 0.030         # one float32 multiply-accumulate in TFLM (CMSIS-NN off)
    tflm_invoke_us = 60.0       # fixed per-invoke overhead (input conversion excluded)
    image_pixel_us = 0.010      # one output pixel of a resize / conversion
    byte_copy_us = 0.002        # one byte memcpy (snapshot DMA is free: it runs in parallel)
    usb_byte_us = 0.09          # one byte queued to USB_VCP (~11 MB/s full speed, optimistic)

    def ulab(self, n_elements, calls=1):
        return calls * self.call_us + n_elements * self.ulab_elem_us

    def fft(self, n_points):
        stages = max(1, (n_points - 1).bit_length())
        return self.call_us + n_points * stages * self.fft_point_us

    def tflm(self, macs):
        return self.tflm_invoke_us + macs * self.tflm_mac_us

    def image(self, pixels):
        return self.call_us + pixels * self.image_pixel_us


class HeapModel:
    """Bytes the board's GC heap would hold for objects the firmware puts there."""

    block = 16                  # MicroPython GC block size on 32-bit ports
    baseline = 12 * 1024        # interpreter state, module globals, qstrs after boot (estimate)

    def __init__(self, size):
        self.size = size
        self.used = self.baseline
        self.peak = self.used
        self._blocks = {}
        self._next = 1

    def _round(self, nbytes):
        return -(-int(nbytes) // self.block) * self.block

    def alloc(self, nbytes, what, owner=None):
        need = self._round(nbytes)
        if self.used + need > self.size:
            raise EmulatorMemoryError("memory allocation failed, allocating %d bytes" % nbytes)
        token = self._next
        self._next += 1
        self._blocks[token] = (need, what)
        self.used += need
        self.peak = max(self.peak, self.used)
        if owner is not None:
            weakref.finalize(owner, self.free, token)
        return token

    def free(self, token):
        entry = self._blocks.pop(token, None)
        if entry is not None:
            self.used -= entry[0]

    def mem_free(self):
        return self.size - self.used

    def largest(self, n=8):
        """The n largest live allocations as (bytes, what), for reports."""
        return sorted(self._blocks.values(), reverse=True)[:n]


class FrameBufferModel:
    """The frame buffer (one frame) and the fb_alloc stack that grows down from the top."""

    def __init__(self, fb_bytes, alloc_bytes):
        self.fb_bytes = fb_bytes
        self.alloc_bytes = alloc_bytes
        self.frame_bytes = 0
        self.stack = []             # (token, nbytes, what, permanent)
        self.peak = 0
        self._next = 1

    def capacity(self):
        """fb_alloc may use its own area plus what the current frame leaves of the FB."""
        return self.alloc_bytes + self.fb_bytes - self.frame_bytes

    def used(self):
        return sum(entry[1] for entry in self.stack)

    def set_frame(self, nbytes):
        self.frame_bytes = nbytes
        self.peak = max(self.peak, self.frame_bytes + self.used())

    def alloc(self, nbytes, what, permanent=False):
        if self.used() + nbytes > self.capacity():
            raise EmulatorMemoryError("Out of fast frame buffer stack memory")
        token = self._next
        self._next += 1
        self.stack.append((token, nbytes, what, permanent))
        self.peak = max(self.peak, self.frame_bytes + self.used())
        return token

    def free(self, token):
        self.stack = [entry for entry in self.stack if entry[0] != token]


class Device:
    """One emulated Nicla Vision: the state every emulated module shares."""

    SCHEDULE_DEPTH = 8          # micropython.schedule queue on stm32

    def __init__(self, profile="4.4", stimulus=None, cost=None):
        self.profile = profiles.get(profile) if isinstance(profile, str) else profile
        self.cost = cost or CostModel()
        self.heap = HeapModel(self.profile.heap_bytes)
        self.fb = FrameBufferModel(self.profile.fb_bytes, self.profile.fb_alloc_bytes)
        self.stimulus = stimulus
        self._t = 0.0
        self._queue = []        # pending scheduled callbacks, FIFO
        self._timers = []       # heap of (due_us, order, fire) for periodic sources
        self._order = 0
        self._dispatching = False
        self.stats = {"busy_us": 0.0}

    # clock -------------------------------------------------------------
    def now_us(self):
        return int(self._t)

    def charge(self, us):
        """Spend ``us`` of device time on work, then run callbacks that fell due."""
        self._t += us
        self.stats["busy_us"] += us
        self.poll()

    def wait_until(self, t_us):
        """Idle until ``t_us``, delivering scheduled callbacks at their due times."""
        while True:
            self._fire_timers(t_us)
            if self._queue and not self._dispatching:
                self._run_pending()
                continue
            if self._t >= t_us:
                return
            nxt = self._timers[0][0] if self._timers else t_us
            self._t = max(self._t, min(t_us, nxt))

    # events ------------------------------------------------------------
    def add_timer(self, due_us, fire):
        """Call ``fire(device)`` at device time ``due_us`` (used by periodic sources)."""
        self._order += 1
        heapq.heappush(self._timers, (due_us, self._order, fire))

    def _fire_timers(self, limit_us):
        while self._timers and self._timers[0][0] <= limit_us:
            due, _, fire = heapq.heappop(self._timers)
            if due > self._t:
                self._t = float(due)
            fire(self)

    def schedule(self, fn, arg):
        """micropython.schedule: queue fn(arg); RuntimeError when 8 are already pending."""
        if len(self._queue) >= self.SCHEDULE_DEPTH:
            raise RuntimeError("schedule queue full")
        self._queue.append((fn, arg))

    def poll(self):
        """Deliver timers due by now and pending callbacks (between statements)."""
        self._fire_timers(self._t)
        if self._queue and not self._dispatching:
            self._run_pending()

    def _run_pending(self):
        self._dispatching = True
        try:
            while self._queue:
                fn, arg = self._queue.pop(0)
                fn(arg)
        finally:
            self._dispatching = False


_current = None


def device():
    """The current device; one is created with the default profile on first use."""
    global _current
    if _current is None:
        _current = Device()
    return _current


def set_device(dev):
    """Make ``dev`` the current device (the runner and tests call this)."""
    global _current
    _current = dev
    return dev
