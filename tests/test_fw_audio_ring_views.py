"""The audio ring's reads across its wrap (board/lib/audio_ring.py): ``window`` copies into
the caller's buffer (no allocation per window), ``copy_bytes`` and ``block_bytes`` give the
samples of the blocks asked for."""
import os

from host_emulator import boardlib, runtime

BOARD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "board")


def _ring(blocks=4, fill=7):
    dev = runtime.Device("4.6")
    mod = boardlib.load("audio_ring", flash=BOARD, device=dev)
    ring = mod.AudioRing(blocks=blocks)
    samples = []
    for k in range(fill):                   # block k holds k * 1000 + i
        block = [k * 1000 + i for i in range(512)]
        dev.wait_until(dev.now_us() + 32000)
        ring.callback(b"".join(v.to_bytes(2, "little", signed=True) for v in block))
        samples += block
    return ring, samples, mod


def test_a_window_across_the_wrap_is_copied_into_the_callers_buffer():
    ring, samples, mod = _ring()
    out = mod.Samples(1000)
    start = 4 * 512 - 300                   # block 3 (the last slot) into block 4 (the first)
    got = ring.window(start, 1000, out)
    assert got is out.samples
    assert [int(v) for v in got] == samples[start:start + 1000]
    view = ring.window(4 * 512 + 10, 100)   # inside one pass of the ring: a view
    assert [int(v) for v in view] == samples[4 * 512 + 10:4 * 512 + 110]
    other = ring.window(start, 999, out)    # a buffer of another size: one of its own
    assert other is not out.samples and [int(v) for v in other] == samples[start:start + 999]


def test_a_window_across_the_wrap_needs_no_room_on_the_heap():
    """The copy across the wrap goes byte for byte into the caller's buffer (two memoryview
    slices): nothing of the window's size on the heap. Before, ulab's slice assignment into an
    int16 array copied the values into a new array first (ndarray_assign_view): a 2 kB hole
    needed for a 1,000-sample window, which the emulator now asks its heap model for too."""
    ring, samples, mod = _ring()
    out = mod.Samples(1000)
    heap = runtime.device().heap
    peak = heap.peak
    heap.peak = heap.used       # the peak from here on
    ring.window(4 * 512 - 300, 1000, out)
    assert heap.peak - heap.used < 200, heap.peak - heap.used
    heap.peak = max(peak, heap.peak)
    # the old way, on the same heap model: the values' copy needs the window's bytes
    target = mod.np.zeros(1000, dtype=mod.np.int16)
    heap.peak = heap.used
    target[:700] = ring.samples[:700]
    assert heap.peak - heap.used >= 2 * 700, heap.peak - heap.used


def test_copy_bytes_and_block_bytes_give_the_blocks_asked_for():
    ring, samples, _ = _ring()
    want = b"".join(v.to_bytes(2, "little", signed=True) for v in samples)
    out = bytearray(2 * 1500)
    start = 4 * 512 - 200                   # across the wrap
    ring.copy_bytes(start, 1500, out)
    assert bytes(out) == want[2 * start:2 * (start + 1500)]
    for n in (3, 4, 5, 6):
        assert bytes(ring.block_bytes(n)) == want[2 * 512 * n:2 * 512 * (n + 1)]
