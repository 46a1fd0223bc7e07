"""The frame-buffer model: frame buffers and fb_alloc (v4.x) or the UMA pool (v5.0).

Re-exported by ``host_emulator.runtime`` (``runtime.FrameBufferModel``); the device's is
``dev.fb``.
"""

from host_emulator.errors import EmulatorMemoryError


class FrameBufferModel:
    """The memory outside the GC heap: frame buffers and the scratch space of C code.

    Up to v4.8.x (``pool_bytes`` None) it is one region of ``fb_bytes + alloc_bytes``
    (``OMV_FB_SIZE`` + ``OMV_FB_ALLOC_SIZE``, ``.fb_memory`` in the linker script): the frame
    buffers from the bottom, the fb_alloc stack growing down from the top, and an allocation
    that would reach the frame buffers raises ``fail_text``. With one frame buffer fb_alloc may
    use everything above the current image (``framebuffer_total_buffer_size``); with 2 or 3 the
    buffers keep the size fixed when their count was set.

    From v5.0.0 (``pool_bytes``: ``OMV_UMA_BLOCK0_SIZE``) there is one TLSF memory pool
    (``common/umalloc.c``): the frame buffers are one persistent block of it
    (``framebuffer_resize``), the rest serves what fb_alloc used to (``uma_malloc``) and models
    that did not fit the GC heap; a failed request raises ``MemoryError("Out of memory")``
    (``uma_fail``). TLSF's good-fit search needs a free block larger than the request by its
    size-class rounding; fragmentation inside the pool is not modelled (kinder than the board).

    Byte counts are the requests as made (fb_alloc's 4-byte size word and cache-line padding,
    at most 36 bytes per allocation, are not added).
    """

    vbuffer = 32                # sizeof(vbuffer_t): its data[] is 32-byte aligned
    align = 32                  # FRAMEBUFFER_ALIGNMENT / OMV_CACHE_LINE_SIZE (Cortex-M7)
    tlsf_overhead = 3188 + 8    # sizeof(control_t) for FL_INDEX_MAX 30, SL 5 + pool overhead
    tlsf_header = 4             # block_header_overhead of a used TLSF block

    def __init__(self, fb_bytes, alloc_bytes, pool_bytes=None,
                 fail_text="Out of fast frame buffer stack memory", buffers_rule="fit"):
        self.fb_bytes = fb_bytes
        self.alloc_bytes = alloc_bytes
        self.pool_bytes = pool_bytes
        self.fail_text = fail_text if pool_bytes is None else "Out of memory"
        self.buffers_rule = buffers_rule
        self.frame_bytes = 0        # bytes of the current frame (set by the image shim)
        self.n_buffers = 1
        self.buffer_bytes = 0       # fixed size of each buffer once set_buffers chose 2 or 3
        self.pool_frames = 0        # v5.0: bytes of the persistent frame-buffer block
        self.stack = []             # (token, nbytes, what, permanent)
        self._used = 0              # sum of the stack's nbytes
        self.peak = 0
        self._next = 1

    @classmethod
    def for_profile(cls, profile):
        return cls(profile.fb_bytes, profile.fb_alloc_bytes, profile.memory_pool_bytes,
                   profile.fb_alloc_error, profile.fb_auto_buffers)

    def _aligned(self, n):
        return -(-int(n) // self.align) * self.align

    def region(self):
        """Bytes the frame buffers and the scratch allocations share."""
        if self.pool_bytes is not None:
            return self.pool_bytes - self.tlsf_overhead
        return self.fb_bytes + self.alloc_bytes

    def frames(self):
        """Bytes the frame buffers hold now."""
        if self.pool_bytes is not None:
            return self.pool_frames or (self.vbuffer + self._aligned(self.frame_bytes)
                                        if self.frame_bytes else 0)
        if self.n_buffers == 1:
            frame = self.frame_bytes
            if not frame:
                return 0
            align = self.align
            return self.vbuffer + -(-int(frame) // align) * align     # _aligned, inlined
        return self.n_buffers * (self.vbuffer + self.buffer_bytes)

    def capacity(self):
        """What the scratch allocations may use: the region minus the frame buffers."""
        return self.region() - self.frames()

    def used(self):
        if self._used is None:      # a non-int size: the sum in stack order, as ever
            return sum(entry[1] for entry in self.stack)
        return self._used

    def _note_peak(self):
        used = self._used
        total = self.frames() + (used if used is not None else self.used())
        if total > self.peak:
            self.peak = total

    def set_frame(self, nbytes):
        self.frame_bytes = nbytes
        self._note_peak()

    def _tlsf_need(self, nbytes):
        """Free bytes a TLSF request of ``nbytes`` needs: header, 4-byte rounding and the
        size-class rounding of ``mapping_search`` (SL_INDEX_COUNT_LOG2 = 5)."""
        size = -(-int(nbytes) // 4) * 4 + self.tlsf_header
        if size >= 1 << 7:
            size += (1 << (size.bit_length() - 1 - 5)) - 1
        return size

    def fits(self, nbytes):
        free = self.capacity() - self.used()
        if self.pool_bytes is not None:
            return self._tlsf_need(nbytes) <= free
        return nbytes <= free

    def alloc(self, nbytes, what, permanent=False):
        if not self.fits(nbytes):
            raise EmulatorMemoryError(self.fail_text)
        token = self._next
        self._next += 1
        self.stack.append((token, nbytes, what, permanent))
        if self._used is not None:
            self._used = self._used + nbytes if type(nbytes) is int else None
        self._note_peak()
        return token

    def free(self, token):
        stack = self.stack
        for i in range(len(stack) - 1, -1, -1):     # tokens are unique
            if stack[i][0] == token:
                if self._used is not None:
                    self._used -= stack[i][1]
                self.stack = stack[:i] + stack[i + 1:]
                return

    def set_buffers(self, count, frame_size):
        """Set the number of frame buffers for frames of up to ``frame_size`` bytes (the
        firmware passes w * h * 2 of the window); ``count`` -1 chooses as the release does on
        ``set_pixformat`` / ``set_framesize`` / ``set_windowing``. Returns the count, or
        raises ``ValueError`` where the firmware returns an error.

        - ``half`` (v4.4.2 ``framebuffer_auto_adjust_buffers``): 3, 2 or 1 buffers, the first
          count whose buffers leave fb_alloc at least as much as they take;
        - ``fit`` (v4.6.20 ``framebuffer_set_buffers``): as many as fit, at most 3;
        - ``pool`` (v5.0.0 ``omv_csi_set_framebuffers``): 3, 2 or 1, the first count whose
          block the pool can give (``framebuffer_resize``)."""
        frame = self._aligned(frame_size + self.vbuffer) - self.vbuffer
        if self.pool_bytes is not None:
            self.pool_frames = 0
            for n in ((3, 2, 1) if count == -1 else (count,)):
                queue = 2 * (12 + 4 * (n + 1))          # queue_calc_size, free + used queues
                block = n * (frame + self.vbuffer) + queue
                if self._tlsf_need(block) <= self.capacity() - self.used():
                    self.n_buffers, self.buffer_bytes, self.pool_frames = n, frame, block
                    self._note_peak()
                    return n
            raise ValueError("no room for %s frame buffer(s) of %d bytes in the pool"
                             % ("1-3" if count == -1 else count, frame))
        room = self.region() - self.used()                      # up to the fb_alloc pointer
        raw = min(room, self.fb_bytes) // self.align * self.align
        if self.buffers_rule == "half":
            for n in ((3, 2, 1) if count == -1 else (count,)):
                size = min(raw // n - self.vbuffer, frame) if n > 1 else raw - self.vbuffer
                total = n * (self.vbuffer + size)
                if n == 1 or room - total >= total:
                    break
        else:
            vsize = raw if count == 1 else frame + self.vbuffer
            n = min(raw // vsize, 3 if count == -1 else count)
            if n < 1:
                raise ValueError("no room for a frame buffer of %d bytes" % frame)
            size = vsize - self.vbuffer
        self.n_buffers = n
        self.buffer_bytes = size if n > 1 else 0
        self._note_peak()
        return n
