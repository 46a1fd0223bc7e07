# Guest side of tools/armsim/measure.py, ON the instrument (MicroPython + ulab + armsim); the
# script goes on in guest_bench_board.py (measure.bench_script() sends the two as one). Prints
# "R <name> <ticks> <n> [0]" per case (25 MHz SysTick ticks under -icount, n repetitions), "S
# <name> <value>" for other figures. A case's factory sets up outside the timed run(n); the loop's
# own cost is case "loop_for", subtracted on the host; timed runs have gc.disable() in force.
import gc
import math
import struct
import binascii
import armsim
from ulab import numpy as np

T = armsim.ticks
MASK = 0x3FFFFFFF
CASES = []


def case(name, n):
    def deco(f):
        CASES.append((name, f, n))
        return f
    return deco


COLLECTED = []


def timed(run, n, auto_gc=False):
    """Ticks of run(n) with automatic collection off (a MemoryError says the reps do not fit
    the heap): collections are measured on their own, below."""
    gc.collect()
    if not auto_gc:
        gc.disable()
    try:
        t0 = T()
        run(n)
        t = (T() - t0) & MASK
    finally:
        gc.enable()
    COLLECTED.append(1 if auto_gc else 0)
    return t


# --- calibration: armsim.spin(n) executes 2n instructions (subs/bne) ---
for n in (0, 200000):
    print("R spin_%d %d %d" % (n, timed(armsim.spin, n), n))

# --- pystone (tests/perf_bench/misc_pystone.py of the MicroPython checkout) ---
import misc_pystone as ps
ps.Setup()
for n in (20, 220):
    print("R pystone_%d %d %d" % (n, timed(ps.Proc0, n), n))
del ps


# --- interpreted lines, by kind (each case: one such line per loop iteration) ---
@case("loop_for", 500)
def _():
    def run(n):
        for _ in range(n):
            pass
    return run


@case("loop_while", 500)
def _():
    def run(n):
        j = 0
        while j < n:
            j += 1
    return run


@case("line_int_arith", 500)
def _():
    def run(n):
        a = 5; b = 7
        for _ in range(n):
            c = a * b + a
    return run


@case("line_float_arith", 500)
def _():
    def run(n):
        x = 1.5; y = 2.5; w = 0.25
        for _ in range(n):
            z = x * y + w
    return run


@case("line_float_math_call", 500)
def _():
    def run(n):
        x = 2.5
        for _ in range(n):
            z = math.sqrt(x)
    return run


class _Obj:
    def __init__(self):
        self.floor = 10.0
        self.alpha = 0.05
        self.count = 0

    def meth(self, x):
        return x

    def threshold(self):
        return max(3.0 * self.floor, 100)


@case("line_attr_rw", 500)
def _():
    o = _Obj()
    def run(n):
        for _ in range(n):
            o.count += 1
    return run


@case("line_attr_float_update", 500)
def _():
    o = _Obj()
    def run(n):
        level = 12.0
        for _ in range(n):
            o.floor += o.alpha * (level - o.floor)
    return run


@case("line_method_call", 500)
def _():
    o = _Obj()
    def run(n):
        for _ in range(n):
            o.meth(1)
    return run


@case("line_method_call_threshold", 500)
def _():
    o = _Obj()
    def run(n):
        for _ in range(n):
            t = o.threshold()
    return run


@case("line_func_call_c", 500)
def _():
    b = bytearray(10)
    def run(n):
        for _ in range(n):
            k = len(b)
    return run


@case("line_subscript_list", 500)
def _():
    v = [0.0] * 16; s = [1.0] * 16
    def run(n):
        i = 3
        for _ in range(n):
            v[i] = s[i]
    return run


@case("line_alloc_bytearray64", 500)
def _():
    def run(n):
        for _ in range(n):
            b = bytearray(64)
    return run


@case("line_alloc_list3", 500)
def _():
    def run(n):
        a = 1; b = 2; c = 3
        for _ in range(n):
            lst = [a, b, c]
    return run


@case("line_alloc_tuple2", 500)
def _():
    def run(n):
        a = 1; b = 2
        for _ in range(n):
            t = (a, b)
    return run


@case("line_if_compare", 500)
def _():
    def run(n):
        s = 5; q = 3
        for _ in range(n):
            if s < q:
                pass
    return run


@case("line_global_load", 500)
def _():
    def run(n):
        for _ in range(n):
            g = MASK
    return run


@case("line_ndarray_item_read", 100)
def _():
    a = np.zeros(16)
    def run(n):
        c = 3
        for _ in range(n):
            level = a[c]
    return run


@case("line_ndarray_item_write", 100)
def _():
    a = np.zeros(16)
    def run(n):
        c = 3
        for _ in range(n):
            a[c] = 1.5
    return run


@case("line_int16_item_abs", 100)
def _():
    a = np.zeros(512, dtype=np.int16)
    def run(n):
        j = 7; thr = 100.0
        for _ in range(n):
            k = abs(int(a[j])) <= thr
    return run


# --- ulab calls at the firmware's sizes ---
def _ulab(name, n, make, reps=16):
    @case(name, reps)
    def _():
        return make()


def _mk_fft():
    x = np.array([math.sin(i * 0.1) for i in range(512)])
    def run(n):
        for _ in range(n):
            re, im = np.fft.fft(x)
    return run
_ulab("ulab_fft_512", 0, _mk_fft, 5)


def _mk_binop(size, op):
    a = np.linspace(0, 1, size); b = np.linspace(1, 2, size)
    if op == "mul":
        def run(n):
            for _ in range(n):
                c = a * b
    elif op == "add":
        def run(n):
            for _ in range(n):
                c = a + b
    elif op == "mul_scalar_inplace":
        def run(n):
            for _ in range(n):
                c = a
                c *= 1.0
    elif op == "power_band":
        def run(n):
            for _ in range(n):
                c = (a * a + b * b) * a
    return run


for size in (32, 512):
    _ulab("ulab_mul_%d" % size, 0, lambda s=size: _mk_binop(s, "mul"))
    _ulab("ulab_add_%d" % size, 0, lambda s=size: _mk_binop(s, "add"))
_ulab("ulab_imul_scalar_1350", 0, lambda: _mk_binop(1350, "mul_scalar_inplace"))
for size in (4, 16, 32):
    _ulab("ulab_band_power_%d" % size, 0, lambda s=size: _mk_binop(s, "power_band"))


def _mk_reduce(size, fn):
    a = np.linspace(1, 2, size)
    def run(n):
        for _ in range(n):
            s = fn(a)
    return run


_ulab("ulab_sum_16", 0, lambda: _mk_reduce(16, np.sum))
_ulab("ulab_sum_256", 0, lambda: _mk_reduce(256, np.sum))
_ulab("ulab_mean_32", 0, lambda: _mk_reduce(32, np.mean))
_ulab("ulab_median_16", 0, lambda: _mk_reduce(16, np.median))
_ulab("ulab_log10_20", 0, lambda: _mk_reduce(20, np.log10))
_ulab("ulab_log10_512", 0, lambda: _mk_reduce(512, np.log10))
_ulab("ulab_maximum_20", 0, lambda: _mk_reduce(20, lambda a: np.maximum(a, 1e-10)))


def _mk_dot():
    d = np.linspace(0, 1, 13 * 20).reshape((13, 20)); m = np.linspace(0, 1, 20).reshape((20, 1))
    def run(n):
        for _ in range(n):
            c = np.dot(d, m)
    return run
_ulab("ulab_dot_13x20_20x1", 0, _mk_dot)


def _mk_slice(size):
    a = np.linspace(0, 1, 512)
    def run(n):
        o = 100
        for _ in range(n):
            r = a[o:o + size]
    return run
_ulab("ulab_slice_view_16", 0, lambda: _mk_slice(16))


def _mk_frombuffer(nbytes, dtype):
    buf = bytearray(nbytes)
    def run(n):
        for _ in range(n):
            x = np.frombuffer(buf, dtype=dtype)
    return run
_ulab("ulab_frombuffer_int16_1024B", 0, lambda: _mk_frombuffer(1024, np.int16))
_ulab("ulab_frombuffer_uint8_1350B", 0, lambda: _mk_frombuffer(1350, np.uint8))


def _mk_fill_from_u8():
    t = np.zeros(1350); src = np.frombuffer(bytearray(1350), dtype=np.uint8)
    def run(n):
        for _ in range(n):
            t[:] = src
    return run
_ulab("ulab_assign_u8_to_float_1350", 0, _mk_fill_from_u8)


def _mk_array_i16_slice(size):
    blk = np.zeros(512, dtype=np.int16)
    def run(n):
        c = 3
        for _ in range(n):
            x = np.array(blk[c * size:(c + 1) * size], dtype=np.float)
    return run
_ulab("ulab_array_from_int16_slice_32", 0, lambda: _mk_array_i16_slice(32))


def _mk_list_to_nd(size):
    lst = [float(i) for i in range(size)]
    def run(n):
        for _ in range(n):
            x = np.array(lst)
    return run
for size in (13, 100, 512):
    _ulab("ulab_list_to_ndarray_%d" % size, 0, lambda s=size: _mk_list_to_nd(s))


def _mk_zeros(size):
    def run(n):
        for _ in range(n):
            x = np.zeros(size)
    return run
_ulab("ulab_zeros_16", 0, lambda: _mk_zeros(16))
_ulab("ulab_zeros_512", 0, lambda: _mk_zeros(512))


# --- struct / binascii, as protocol.py and link.py use them ---
@case("struct_pack_into_force_fff", 200)
def _():
    b = bytearray(64)
    def run(n):
        for _ in range(n):
            struct.pack_into("<fff", b, 12, 1.0, 2.0, 3.0)
    return run


@case("struct_pack_into_header", 200)
def _():
    b = bytearray(64)
    def run(n):
        for _ in range(n):
            struct.pack_into("<BBBBHHHH", b, 0, 0xA5, 0x5A, 1, 2, 3, 4, 5, 6)
    return run


@case("crc32_22B", 200)
def _():
    b = bytearray(40); v = memoryview(b)[2:24]
    def run(n):
        for _ in range(n):
            c = binascii.crc32(v)
    return run


@case("crc32_1024B", 20)
def _():
    b = bytearray(1026); v = memoryview(b)[2:]
    def run(n):
        for _ in range(n):
            c = binascii.crc32(v)
    return run


# --- statement cases shared with the host (tools/armsim/cases.py) ---
import cases as _cases
from ulab import utils
G = 12345
Obj = _Obj
def _factory(setup, stmt):
    def make():     # compiled only when the case runs: the 4.4 heap is small
        ns = {"np": np, "utils": utils, "math": math, "G": G, "Obj": Obj}
        exec(_cases.source(setup, stmt), ns)
        return ns["_mk"]()
    return make
for _name, _reps, _setup, _stmt in _cases.CASES:
    CASES.append((_name, _factory(_setup, _stmt), _reps))


for name, f, n in CASES:
    t = run = None
    try:
        run = f()
    except MemoryError:     # the set-up itself does not fit (4.4)
        n = 0
    while t is None and n:  # fewer repetitions when they do not fit the heap (4.4: 183 KiB)
        try:
            t = timed(run, n)
        except MemoryError:
            if n <= 1:
                break
            n //= 2
    if t is None:
        print("X %s does not fit the heap" % name)
        del run
        continue
    print("R %s %d %d %d" % (name, t, n, COLLECTED[-1]))
    del run

