"""Between frames: sleep until the next one is due, wake for terrain blocks, collect the heap.

    idle = Idle(camera, mic, every_us=1000000)
    idle.mark()                 # terrain work or a status: no collection in this frame interval
    idle.idle()                 # until just before the next frame is due
    idle.collect()              # gc.collect(), timed; idle.heap_free after it

Scheduled audio callbacks run in ``sleep_ms`` on every release. While a terrain window is
pending the idle step wakes as each block is due by the ring's clock and does the audio work,
so that the window is finished as soon as its last block is in (not a frame later);
otherwise the detector's work waits for the next pass. The heap is collected once per
``every_us`` when there is time for it (``fits``). Overrunning the due time costs nothing:
the frame waits in its buffer.
"""
import gc
import time

GUARD_US = 1500         # the idle step stops this long before the next frame is due
GC_MARGIN_US = 1000     # an idle collection must end this long before the next frame

ticks_us = time.ticks_us
ticks_diff = time.ticks_diff
ticks_add = time.ticks_add
sleep_ms = time.sleep_ms


class Idle:
    def __init__(self, camera, mic, every_us):
        self.camera = camera
        self.mic = mic
        self.every = every_us
        self._busy = -1             # camera.frames when terrain work or a status last ran
        self.heap_free = 0          # gc.mem_free() right after the last collection
        self.t_gc = 0               # ticks_us of the last collection
        self._gc_us = 0             # how long it took (the next one's estimate)

    def mark(self):
        """Terrain work or the status ran in this frame interval: no collection in it."""
        self._busy = self.camera.frames

    def idle(self):
        """Until ``GUARD_US`` before the next frame is due (nothing before the first)."""
        cam = self.camera
        last = cam.last_frame
        if last is None:
            return
        due = ticks_add(last, cam.period - GUARD_US)
        mic = self.mic
        ring, terrain = mic.ring, mic.terrain
        while True:
            if ring.written != mic.seen:
                mic.work()              # a block came in since the last audio work
            now = ticks_us()
            ms = ticks_diff(due, now) // 1000
            if ms < 1:
                return
            wake = terrain is not None and terrain.start >= 0
            if not wake and ticks_diff(now, self.t_gc) >= self.every:
                if self.fits(due, now):
                    self.collect()
                    # then sleep (not snapshot: up to 4.7.x its wait would hold the next
                    # callbacks off too); what arrives meanwhile waits for the next pass
                    ms = ticks_diff(due, ticks_us()) // 1000
                    if ms > 0:
                        sleep_ms(ms)
                    return
                wake = self._busy != cam.frames and mic.audio is not None
            if not wake:
                sleep_ms(ms)
                return
            wait = ticks_diff(ring.arrival(ring.written), now) // 1000 + 1
            if wait < ms:           # until the next block is in (the ring's clock)
                ms = wait if wait > 0 else 1
            sleep_ms(ms)

    def fits(self, due, now):
        """A collection now neither delays the next frame nor a terrain message nor loses
        audio: no terrain window is pending or was worked on in this frame interval, no
        status went out in it (the two are each once a second: apart, not together), and,
        by the last collection's time, it ends before the next frame is due and before the
        block after next completes (the next block's callback waits while it runs: a second
        one would find its node still pending and be lost)."""
        terrain = self.mic.terrain
        if self._busy == self.camera.frames or terrain is not None and terrain.start >= 0:
            return False
        end = ticks_add(now, self._gc_us + GC_MARGIN_US)
        if ticks_diff(due, end) < 0:
            return False
        if self.mic.audio is None:
            return True
        ring = self.mic.ring
        n = ring.written
        return n > 0 and ticks_diff(ticks_add(ring.arrival(n - 1), 2 * ring.block_us), end) > 0

    def collect(self):
        """``gc.collect()``, timed (the next one's estimate); ``heap_free`` after it."""
        t0 = ticks_us()
        gc.collect()
        t1 = ticks_us()
        self.heap_free = gc.mem_free()
        self._gc_us = ticks_diff(t1, t0)
        self.t_gc = t1
