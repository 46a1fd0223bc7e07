# ruff: noqa: F821, E402
# The rest of guest_bench.py's script: measure.py sends guest_bench.py and this file, from
# its first line after this header, to the instrument as one script (bench_script()), so
# it runs with guest_bench's names (timed, COLLECTED, T, MASK, np...) and compiles with it,
# as when the two were one file. Board code end to end in the benchmark's crowded heap,
# then gc.collect on a firmware-like heap. guest_board.py times the same board calls in a
# fresh heap with code of its own: sharing it would move what this heap holds when.

# --- board code end to end (board/lib as uploaded) ---
CASES = None        # the case factories and their closures: room for the board modules
_cases = _factory = None
import sys
sys.modules.pop("cases", None)
gc.collect()
print("S heap_free_before_board %d" % gc.mem_free())
import mfcc
import detector
import protocol
window = bytearray(2000)
for i in range(1000):
    v = int(3000 * math.sin(i * 0.37) + 500 * math.sin(i * 0.05))
    window[2 * i] = v & 0xFF; window[2 * i + 1] = (v >> 8) & 0xFF
m = mfcc.MFCC()
x = np.frombuffer(window, dtype=np.int16)
def _mfcc_frames(n):
    for _ in range(n):
        m.reset()
        for f in range(m.n_frames):
            s = f * m.hop
            m.add_frame(x[s:s + m.n_fft])
        c = m.coefficients()
print("S mfcc_n_frames %d" % m.n_frames)
def timed_fit(run, n):
    """timed(), with automatic collection on when the run does not fit the heap without."""
    try:
        return timed(run, n)
    except MemoryError:
        try:
            return timed(run, n, auto_gc=True)
        except MemoryError:     # 4.4: this heap (183 KiB) is full of the benchmark itself
            return None


def report(name, t, n):
    if t is None:
        print("X %s does not fit the heap" % name)
    else:
        print("R %s %d %d %d" % (name, t, n, COLLECTED[-1]))
report("board_mfcc_window", timed_fit(_mfcc_frames, 1), 1)
try:
    t = timed(lambda n: [mfcc.compute(window) for _ in range(n)], 1, auto_gc=True)
    print("R board_mfcc_compute %d %d %d" % (t, 1, COLLECTED[-1]))
except MemoryError:
    print("X board_mfcc_compute does not fit the heap")
det = detector.Detector()
blk = np.zeros(512, dtype=np.int16)
det.process(blk, 0)
def _det(n):
    f = 512
    for _ in range(n):
        det.process(blk, f); f += 512
report("board_detector_block_quiet", timed_fit(_det, 10), 10)
loud = np.zeros(512, dtype=np.int16)
for i in range(256, 512):
    loud[i] = 8000 if i % 2 else -8000
def _det_impact(n):
    f = 10 * 512 * 16      # past any refractory period
    for _ in range(n):
        d = detector.Detector()
        d.process(blk, f)
        t0 = T()
        d.process(loud, f + 512)
        _IMPACT.append((T() - t0) & MASK)
_IMPACT = []
report("board_detector_block_impact",
       None if timed_fit(_det_impact, 5) is None else sum(_IMPACT), 5)
buf = bytearray(64); cv = memoryview(buf)[2:protocol.HEADER_SIZE + 12]
def _seal(n):
    for _ in range(n):
        protocol.seal(buf, cv, 1, 2, 3, 4, 12)
t = timed(_seal, 50)
print("R board_protocol_seal_force %d %d %d" % (t, 50, COLLECTED[-1]))

# --- gc.collect on a heap like the firmware's (live ndarrays, lists, dicts, bytearrays) ---
def _collect_ticks(reps=5):
    t = 0
    for _ in range(reps):
        t0 = T(); gc.collect(); t += (T() - t0) & MASK
    return t, reps
live = None
gc.collect()
print("S heap_total %d" % (gc.mem_free() + gc.mem_alloc()))
print("S heap_alloc_base %d" % gc.mem_alloc())
t, r = _collect_ticks()
print("R gc_collect_base %d %d" % (t, r))
live = []
try:
    for k in range(40):
        live.append(np.zeros(128))
        live.append([float(j) for j in range(16)])
        live.append({"a": k, "b": [k, k + 1], "c": (k, 2.0)})
        live.append(bytearray(256))
except MemoryError:     # 4.4: as much as fits
    pass
gc.collect()
print("S heap_alloc_live %d" % gc.mem_alloc())
t, r = _collect_ticks()
print("R gc_collect_live %d %d" % (t, r))
print("S done 1")
