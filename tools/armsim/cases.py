# Statement cases shared by the guest (tools/armsim/guest_bench.py runs them on the instrument)
# and the host (tools/armsim/derive.py classifies the same statements by CPython bytecode to fit
# the emulator's per-line costs).  Valid MicroPython and CPython; no imports here.
#
# Each case is (name, reps, setup, stmt): ``setup`` runs once in an enclosing function (its
# names are closure variables of the timed function, as in guest_bench's hand-written cases),
# ``stmt`` is the one line timed inside ``for _ in range(n):``.  Names bound by an augmented
# assignment in ``stmt`` are declared ``nonlocal``.  ``np`` is ulab's numpy, ``utils`` ulab's
# utils, ``math`` and ``G`` (a module-level int) are globals of the guest.

LINE_CASES = [
    # interpreted lines, more kinds than guest_bench's hand-written ones (for the fit)
    ("stmt_list_read", 500, "v = [1.0] * 16; i = 3", "x = v[i]"),
    ("stmt_float_add", 500, "x = 1.5; y = 2.5", "z = x + y"),
    ("stmt_float_aug", 500, "s = 0.5", "s += 1.5"),
    ("stmt_int_floordiv", 500, "x = 1000", "k = x // 3"),
    ("stmt_int_and", 500, "x = 1000", "k = x & 7"),
    ("stmt_unary_neg", 500, "y = 3", "x = -y"),
    ("stmt_tuple3", 500, "a = 1; b = 2; c = 3", "t = (a, b, c)"),
    ("stmt_attr_store", 500, "o = Obj(); y = 4", "o.count = y"),
    ("stmt_attr_attr", 500, "o = Obj(); o.inner = Obj()", "x = o.inner.count"),
    ("stmt_if_attr", 500, "o = Obj()", "if o.count:\n                pass"),
    ("stmt_dict_read", 500, "d = {'k': 1, 'j': 2}", "x = d['k']"),
    ("stmt_list_slice", 500, "v = [1, 2, 3, 4, 5, 6]", "w = v[1:3]"),
    ("stmt_call_py2", 500, "def f2(a, b):\n        return a\n    a = 1; b = 2", "k = f2(a, b)"),
    ("stmt_call_py0", 500, "def f0():\n        pass", "f0()"),
    ("stmt_call_int", 500, "x = 2.5", "k = int(x)"),
    ("stmt_call_abs", 500, "x = -2", "k = abs(x)"),
    ("stmt_list_append", 200, "l = []; x = 1", "l.append(x)"),
    ("stmt_global_arith", 500, "", "x = G + 1"),
    ("stmt_math_floor", 500, "x = 2.5", "k = math.floor(x)"),
    ("stmt_compare_float", 500, "x = 2.5; y = 1.5", "k = x < y"),
    ("stmt_max2", 500, "x = 2.5; y = 1.5", "k = max(x, y)"),
    ("stmt_alloc_bytearray16", 200, "", "b = bytearray(16)"),
    ("stmt_alloc_bytearray1024", 50, "", "b = bytearray(1024)"),
]

ULAB_CASES = [
    # ulab calls the firmware makes (or could make), at its sizes
    ("ulab_fft_1024", 5, "x = np.linspace(0, 1, 1024)", "re, im = np.fft.fft(x)"),
    ("ulab_mul_257", 16, "a = np.linspace(0, 1, 257); b = np.linspace(1, 2, 257)", "c = a * b"),
    ("ulab_mul_i16_f_512", 16, "a = np.zeros(512, dtype=np.int16); b = np.linspace(1, 2, 512)",
     "c = a * b"),
    ("ulab_gt_512", 16, "a = np.linspace(0, 1, 512); b = np.linspace(1, 2, 512)", "c = a > b"),
    ("ulab_imul_512", 16, "a = np.linspace(0, 1, 512); b = np.linspace(1, 1, 512)", "a *= b"),
    ("ulab_iadd_257", 16, "a = np.linspace(0, 1, 257); b = np.linspace(0, 0, 257)", "a += b"),
    ("ulab_iadd_20", 16, "a = np.linspace(0, 1, 20); b = np.linspace(0, 0, 20)", "a += b"),
    ("ulab_imul_scalar_512", 16, "a = np.linspace(0, 1, 512)", "a *= 1.0"),
    ("ulab_iadd_i16_512", 16, "a = np.zeros(512); b = np.zeros(512, dtype=np.int16)", "a += b"),
    ("ulab_array_from_i16_512", 16, "a = np.zeros(512, dtype=np.int16)",
     "c = np.array(a, dtype=np.float)"),
    ("ulab_copy_512", 16, "a = np.linspace(0, 1, 512)", "c = a.copy()"),
    ("ulab_assign_f_512", 16, "a = np.linspace(0, 1, 512); t = np.zeros(512)", "t[:] = a"),
    ("ulab_assign_i16_512", 16, "a = np.zeros(512, dtype=np.int16); t = np.zeros(512)",
     "t[:] = a"),
    ("ulab_dot_20x257_257", 16,
     "m = np.linspace(0, 1, 20 * 257).reshape((20, 257)); v = np.linspace(0, 1, 257)",
     "c = np.dot(m, v)"),
    ("ulab_dot_6x60_60", 16,
     "m = np.linspace(0, 1, 6 * 60).reshape((6, 60)); v = np.linspace(0, 1, 60)",
     "c = np.dot(m, v)"),
    ("ulab_dot_13x20_20", 16,
     "m = np.linspace(0, 1, 13 * 20).reshape((13, 20)); v = np.linspace(0, 1, 20)",
     "c = np.dot(m, v)"),
    ("ulab_sum_axis1_16x32", 16, "a = np.linspace(0, 1, 512).reshape((16, 32))",
     "c = np.sum(a, axis=1)"),
    ("ulab_sum_512", 16, "a = np.linspace(0, 1, 512)", "c = np.sum(a)"),
    ("ulab_sqrt_16", 16, "a = np.linspace(1, 2, 16)", "c = np.sqrt(a)"),
    ("ulab_sqrt_512", 16, "a = np.linspace(1, 2, 512)", "c = np.sqrt(a)"),
    ("ulab_max_16", 16, "a = np.linspace(1, 2, 16)", "c = np.max(a)"),
    ("ulab_max_512", 16, "a = np.linspace(1, 2, 512)", "c = np.max(a)"),
    ("ulab_min_16", 16, "a = np.linspace(1, 2, 16)", "c = np.min(a)"),
    ("ulab_maximum_512", 16, "a = np.linspace(0, 1, 512)", "c = np.maximum(a, 1e-10)"),
    ("ulab_reshape_view", 16, "a = np.linspace(0, 1, 512)", "c = a.reshape((16, 32))"),
    ("ulab_slice_step_512", 16, "a = np.linspace(0, 1, 512)", "c = a[::2]"),
    ("ulab_concatenate_3", 16, "a = np.linspace(0, 1, 7); b = np.linspace(0, 1, 6)",
     "c = np.concatenate((a, a, b))"),
    ("ulab_spectrogram_512", 5, "a = np.linspace(0, 1, 512)", "c = utils.spectrogram(a)"),
    ("ulab_abs_512", 16, "a = np.linspace(-1, 1, 512)", "c = abs(a)"),
    ("ulab_tolist_20", 16, "a = np.linspace(0, 1, 20)", "c = a.tolist()"),
    ("ulab_item_read_i16", 100, "a = np.zeros(512, dtype=np.int16); j = 7", "k = a[j]"),
    ("ulab_zeros_2d_16x32", 16, "", "c = np.zeros((16, 32))"),
    ("ulab_array_from_nd_5140", 3, "a = np.linspace(0, 1, 20 * 257).reshape((20, 257))",
     "c = np.array(a)"),
    ("ulab_list2d_to_ndarray_20x257", 2, "l = [[0.5] * 257 for _ in range(20)]",
     "c = np.array(l)"),
    # small sizes, so that fixed and per-element parts separate
    ("ulab_copy_32", 16, "a = np.linspace(0, 1, 32)", "c = a.copy()"),
    ("ulab_array_from_i16_32", 16, "a = np.zeros(32, dtype=np.int16)",
     "c = np.array(a, dtype=np.float)"),
    ("ulab_assign_f_32", 16, "a = np.linspace(0, 1, 32); t = np.zeros(32)", "t[:] = a"),
    ("ulab_abs_32", 16, "a = np.linspace(-1, 1, 32)", "c = abs(a)"),
    ("ulab_median_64", 16, "a = np.linspace(1, 2, 64)", "c = np.median(a)"),
    ("ulab_tolist_256", 8, "a = np.linspace(0, 1, 256)", "c = a.tolist()"),
    ("ulab_concatenate_2x256", 8, "a = np.linspace(0, 1, 256)", "c = np.concatenate((a, a))"),
    ("ulab_mul_scalar_512", 16, "a = np.linspace(0, 1, 512)", "c = a * 2.0"),
]

# guest_bench's hand-written ulab cases in the same form (timed again in a fresh heap)
ULAB_HANDWRITTEN = [
    ("ulab_fft_512", 5, "x = np.linspace(0, 1, 512)", "re, im = np.fft.fft(x)"),
    ("ulab_mul_32", 16, "a = np.linspace(0, 1, 32); b = np.linspace(1, 2, 32)", "c = a * b"),
    ("ulab_mul_512", 16, "a = np.linspace(0, 1, 512); b = np.linspace(1, 2, 512)", "c = a * b"),
    ("ulab_add_32", 16, "a = np.linspace(0, 1, 32); b = np.linspace(1, 2, 32)", "c = a + b"),
    ("ulab_add_512", 16, "a = np.linspace(0, 1, 512); b = np.linspace(1, 2, 512)", "c = a + b"),
    ("ulab_imul_scalar_1350", 16, "a = np.linspace(0, 1, 1350)", "a *= 1.0"),
    ("ulab_sum_16", 16, "a = np.linspace(1, 2, 16)", "s = np.sum(a)"),
    ("ulab_sum_256", 16, "a = np.linspace(1, 2, 256)", "s = np.sum(a)"),
    ("ulab_mean_32", 16, "a = np.linspace(1, 2, 32)", "s = np.mean(a)"),
    ("ulab_median_16", 16, "a = np.linspace(1, 2, 16)", "s = np.median(a)"),
    ("ulab_log10_20", 16, "a = np.linspace(1, 2, 20)", "s = np.log10(a)"),
    ("ulab_log10_512", 16, "a = np.linspace(1, 2, 512)", "s = np.log10(a)"),
    ("ulab_maximum_20", 16, "a = np.linspace(1, 2, 20)", "s = np.maximum(a, 1e-10)"),
    ("ulab_dot_13x20_20x1", 16, "d = np.zeros((13, 20)); m = np.zeros((20, 1))",
     "c = np.dot(d, m)"),
    ("ulab_slice_view_16", 16, "a = np.linspace(0, 1, 512); o = 100", "r = a[o:o + 16]"),
    ("ulab_frombuffer_int16_1024B", 16, "buf = bytearray(1024)",
     "x = np.frombuffer(buf, dtype=np.int16)"),
    ("ulab_frombuffer_uint8_1350B", 16, "buf = bytearray(1350)",
     "x = np.frombuffer(buf, dtype=np.uint8)"),
    ("ulab_assign_u8_to_float_1350", 8,
     "t = np.zeros(1350); src = np.frombuffer(bytearray(1350), dtype=np.uint8)", "t[:] = src"),
    ("ulab_list_to_ndarray_13", 16, "l = [float(i) for i in range(13)]", "x = np.array(l)"),
    ("ulab_list_to_ndarray_100", 16, "l = [float(i) for i in range(100)]", "x = np.array(l)"),
    ("ulab_list_to_ndarray_512", 8, "l = [float(i) for i in range(512)]", "x = np.array(l)"),
    ("ulab_zeros_16", 16, "size = 16", "x = np.zeros(size)"),
    ("ulab_zeros_512", 16, "size = 512", "x = np.zeros(size)"),
    ("line_ndarray_item_read", 100, "a = np.zeros(16); c = 3", "level = a[c]"),
    ("line_ndarray_item_write", 100, "a = np.zeros(16); c = 3", "a[c] = 1.5"),
]

# allocation: bytearray(n) in the benchmark's fragmented heap and in a fresh one
ALLOC_CASES = [("alloc_bytearray_%d" % n, reps, "n = %d" % n, "b = bytearray(n)")
               for n, reps in ((16, 64), (64, 64), (256, 32), (1024, 16), (2048, 8),
                               (4096, 4), (8192, 2), (20560, 1))]

# utils.from_int16_buffer (added after the tables above were measured: run last, so every case
# before them meets the heap it met then): into ``out=`` (what board/lib/mfcc.py's frames use:
# an int16 ndarray, as the audio ring gives, or a bytearray) and as a new array
INTBUFFER_CASES = [
    ("ulab_from_int16_out_32", 16, "b = bytearray(64); f = np.zeros(32)",
     "utils.from_int16_buffer(b, out=f)"),
    ("ulab_from_int16_out_512", 16, "b = bytearray(1024); f = np.zeros(512)",
     "utils.from_int16_buffer(b, out=f)"),
    ("ulab_from_int16_nd_out_512", 16, "a = np.zeros(512, dtype=np.int16); f = np.zeros(512)",
     "utils.from_int16_buffer(a, out=f)"),
    ("ulab_from_int16_out_1020", 16, "b = bytearray(2040); f = np.zeros((255, 4))",
     "utils.from_int16_buffer(b, out=f)"),
    ("ulab_from_int16_new_32", 16, "b = bytearray(64)", "c = utils.from_int16_buffer(b)"),
    ("ulab_from_int16_new_512", 16, "b = bytearray(1024)", "c = utils.from_int16_buffer(b)"),
]

# the FFT over sizes (added after INTBUFFER_CASES, run after them): the committed fft kind was
# fitted on 512 and 1024 points only; these separate the per-call part from the transform's
# work. Per size: the outputs' two allocations alone (two bytearrays of n floats, in the same
# heap: what gc_alloc's search costs there), then one argument (``re, im = np.fft.fft(x)``),
# two (the firmware's ``fft(x1, x2)``: a pair of real frames as one complex transform,
# board/lib/mfcc.py) and ``utils.spectrogram``; 5 reps at every size, as the committed FFT
# cases. Then small calls of kinds fitted on large sizes only (a dot of a few
# multiply-accumulates) and ``np.linalg.norm`` (the detector's chunk levels; the binary kind).
FFT_SIZES = (8, 16, 32, 64, 128, 256, 512, 1024, 2048)
FFT_CASES = [c for n in FFT_SIZES for c in (
    ("ulab_fft_alloc2_%d" % n, 5, "k = %d" % (4 * n), "a = bytearray(k); b = bytearray(k)"),
    ("ulab_fftn_%d" % n, 5, "x = np.linspace(0, 1, %d)" % n, "re, im = np.fft.fft(x)"),
    ("ulab_fft2n_%d" % n, 5, "x = np.linspace(0, 1, %d); y = np.linspace(1, 0, %d)" % (n, n),
     "re, im = np.fft.fft(x, y)"),
    ("ulab_spectrogramn_%d" % n, 5, "a = np.linspace(0, 1, %d)" % n,
     "c = utils.spectrogram(a)"))] + [
    ("ulab_dot_1x4_4x1", 16, "d = np.zeros((1, 4)); m = np.zeros((4, 1))", "c = np.dot(d, m)"),
    ("ulab_dot_4x16_16x1", 16, "d = np.zeros((4, 16)); m = np.zeros((16, 1))",
     "c = np.dot(d, m)"),
    ("ulab_norm_32", 16, "a = np.linspace(0, 1, 32)", "c = np.linalg.norm(a)"),
    ("ulab_norm_axis1_2x4", 16, "a = np.zeros(8, dtype=np.int16).reshape((2, 4))",
     "c = np.linalg.norm(a, axis=1)"),
    ("ulab_norm_axis1_16x32", 16, "a = np.zeros(512, dtype=np.int16).reshape((16, 32))",
     "c = np.linalg.norm(a, axis=1)"),
]

# the firmware's own calls at its shapes (added after FFT_CASES, run after them; python -m
# tools.armsim.firmware_calls lists what the emulator charges per frame and per MFCC window):
# the detector's chunk levels scaled in place, its floor's dot and its max / min of 16 levels,
# the audio ring's int16 slice and the detector's reshape; the MFCC pair's in-place calls on
# the spectrum's views (``re[lo:hi]``, ``re[n - lo:n - hi:-1]``: a negative step) and on the
# power buffer's columns (``P[:, j]``: stride 4), the window's reset (``P -= P``), the mel
# blocks' dots on row views of P, their concatenation (13 pieces), ``e += AMIN``, ``log10``
# and ``sum(axis=1)`` of the (20, 4) energies; terrain.py's standardisation (13 in place)
_SPEC = "re = np.linspace(0, 1, 512); a = re[1:256]; b = re[511:256:-1]"
_COLS = _SPEC + "; P = np.zeros((255, 4)); q = P[:, 1]"
_RING = "s = np.zeros(1000, dtype=np.int16); o = np.zeros(1000, dtype=np.int16)"
_TF = ("a = np.zeros((40, 60)); p = np.zeros((36, 56)); u = np.zeros((40, 60), dtype=np.uint8); "
       "f = u[2:38, 2:58]; g = a[2:38, 3:59]; c = np.zeros((36, 8)); v = p[:, 3::7]; "
       "s = np.zeros((12, 8)); t = np.zeros((12, 8)); w = c[2::6, :]; o = s[0:6, :]; "
       "q = np.zeros((6, 8)); x = np.zeros(2400); b = np.zeros(2400, dtype=np.uint8)")
FW_CASES = [
    ("fw_imul_scalar_16", 16, "s = np.linspace(0, 1, 16)", "s *= 0.17"),
    ("fw_dot_16_16", 16, "g = np.linspace(0, 1, 16); v = np.linspace(1, 2, 16)",
     "c = np.dot(g, v)"),
    ("fw_max_16", 16, "v = np.linspace(1, 2, 16)", "c = np.max(v)"),
    ("fw_min_16", 16, "v = np.linspace(1, 2, 16)", "c = np.min(v)"),
    ("fw_slice_i16_512", 16, "s = np.zeros(2048, dtype=np.int16); i = 100",
     "v = s[i:i + 512]"),
    ("fw_reshape_i16_16x32", 16, "v = np.zeros(512, dtype=np.int16)",
     "r = v.reshape((16, 32))"),
    ("fw_view_step_neg_255", 16, "re = np.linspace(0, 1, 512)", "b = re[511:256:-1]"),
    ("fw_view_col_255x4", 16, "P = np.zeros((255, 4))", "q = P[:, 1]"),
    ("fw_view_rows_255x4", 16, "P = np.zeros((255, 4))", "v = P[40:69]"),
    ("fw_iadd_view_neg_255", 16, _SPEC, "a += b"),
    ("fw_imul_scalar_neg_255", 16, _SPEC, "b *= -2.0"),
    ("fw_iadd_neg_view_255", 16, _SPEC, "b += a"),
    ("fw_imul_neg_neg_255", 16, _SPEC, "b *= b"),
    ("fw_imul_view_view_255", 16, _SPEC, "a *= a"),
    ("fw_iadd_col_neg_255", 16, _COLS, "q += b"),
    ("fw_iadd_col_view_255", 16, _COLS, "q += a"),
    ("fw_isub_self_255x4", 16, "P = np.zeros((255, 4))", "P -= P"),
    ("fw_imul_f_512", 16, "x = np.linspace(0, 1, 512); w = np.linspace(1, 0, 512)", "x *= w"),
    ("fw_dot_3x13_rows", 16, "m = np.zeros((3, 13)); P = np.zeros((255, 4)); v = P[0:13]",
     "c = np.dot(m, v)"),
    ("fw_dot_2x36_rows", 16, "m = np.zeros((2, 36)); P = np.zeros((255, 4)); v = P[95:131]",
     "c = np.dot(m, v)"),
    ("fw_dot_1x59_rows", 16, "m = np.zeros((1, 59)); P = np.zeros((255, 4)); v = P[196:255]",
     "c = np.dot(m, v)"),
    ("fw_concatenate_13x4", 16,
     "t = tuple([np.zeros((3, 4))] + [np.zeros((2, 4)) for _ in range(5)] + "
     "[np.zeros((1, 4)) for _ in range(7)])", "c = np.concatenate(t)"),
    ("fw_iadd_scalar_20x4", 16, "e = np.linspace(1, 2, 80).reshape((20, 4))", "e += 1e-10"),
    ("fw_log10_20x4", 16, "e = np.linspace(1, 2, 80).reshape((20, 4))", "c = np.log10(e)"),
    ("fw_sum_axis1_20x4", 16, "e = np.linspace(1, 2, 80).reshape((20, 4))",
     "c = np.sum(e, axis=1)"),
    ("fw_dot_13x20_20", 16, "d = np.zeros((13, 20)); e = np.linspace(0, 1, 20)",
     "c = np.dot(d, e)"),
    ("fw_isub_13", 16, "x = np.linspace(0, 1, 13); m = np.linspace(1, 2, 13)", "x -= m"),
    ("fw_idiv_13", 16, "x = np.linspace(0, 1, 13); s = np.linspace(1, 2, 13)", "x /= s"),
] + [   # added after the rows above were measured (last, so that those meet the heap they met)
    ("fw_iadd_neg_neg_255", 16, _SPEC, "b += b"),
    ("fw_isub_neg_view_255", 16, _SPEC, "b -= a"),
] + [   # the other mel blocks of the default features (mfcc.mel_blocks): (bands, bins) on rows
    ("fw_dot_%dx%d_rows" % (r, w), 16,
     "m = np.zeros((%d, %d)); P = np.zeros((255, 4)); v = P[100:%d]" % (r, w, 100 + w),
     "c = np.dot(m, v)")
    for r, w in ((2, 14), (2, 18), (2, 22), (2, 29), (1, 29), (1, 33), (1, 36), (1, 41),
                 (1, 47), (1, 53))
] + [   # sizes that depend on the data: the smallest and largest the firmware can make
    # the audio ring's copy across its wrap as it was made until b8cbf5f (ulab slice assignment,
    # 1..999 samples either side; now by bytes): kept as the assign kind's smallest and largest
    ("fw_assign_i16_wrap_1", 16, _RING, "o[:1] = s[999:]"),
    ("fw_assign_i16_wrap_999", 16, _RING, "o[1:] = s[:999]"),
    # the detector's chunks past the refractory time (detector._scan: 1..16 of 16)
    ("fw_max_view_1", 16, "l = np.linspace(1, 2, 16); r = l[15:]", "c = np.max(r)"),
    ("fw_min_view_1", 16, "l = np.linspace(1, 2, 16); r = l[15:]", "c = np.min(r)"),
    ("fw_dot_view_1", 16, "g = np.linspace(0, 1, 16); v = np.linspace(1, 2, 16); "
     "h = g[15:]; r = v[15:]", "c = np.dot(h, r)"),
    # the ml backend's (4.6 and 5.0: backend.predict_image / predict_vector): the outputs
    # flattened, terrain's 13 features made an array
    ("fw_flatten_1x3", 16, "o = np.zeros((1, 3))", "r = o.flatten()"),
    ("fw_flatten_1x6", 16, "o = np.zeros((1, 6))", "r = o.flatten()"),
    ("fw_array_nd_13", 16, "v = np.linspace(0, 1, 13)", "x = np.array(v)"),
] + [   # the tile-flow force input (board/lib/tile_flow.py, lk60: 60x40, 6x8 tiles of 6x7,
    # margin 2): per frame the (36, 56) work buffer against strided views of R and the frame,
    # the tile sums over (36, 8) / (6, 8) strided views, the (12, 8) solve; per reference the
    # sums of a frame, R's rounding and the (6, 8) coefficients
    ("fw_tf_imul_u8_view_36x56", 16, _TF, "p *= f"),
    ("fw_tf_iadd_view_36x56", 16, _TF, "p += g"),
    ("fw_tf_isub_self_36x56", 16, _TF, "p -= p"),
    ("fw_tf_iadd_cols_36x8", 16, _TF, "c += v"),
    ("fw_tf_iadd_rows_6x8", 16, _TF, "o += w"),
    ("fw_tf_imul_12x8", 16, _TF, "s *= t"),
    ("fw_tf_iadd_u8_2400", 16, _TF, "x += b"),
    ("fw_tf_iadd_scalar_40x60", 16, _TF, "a += 0.5"),
    ("fw_tf_imul_scalar_6x8", 16, _TF, "q *= 0.5"),
    ("fw_tf_div_6x8", 16, _TF, "r = q / o"),
] + [   # the solve's coefficients in place (tile_flow._coefficients)
    ("fw_tf_idiv_6x8", 16, _TF + "; d = np.linspace(1, 2, 48).reshape((6, 8))", "o /= d"),
] + [   # the take's stillness check (board/lib/take.py, 60x40): the int16 difference to the
    # anchor in place, its sum of squares by np.dot
    ("fw_take_isub_i16_u8_2400", 16, _TF + "; d = np.zeros(2400, dtype=np.int16)", "d -= b"),
    ("fw_take_dot_i16_2400", 16, "d = np.zeros(2400, dtype=np.int16)", "c = np.dot(d, d)"),
] + [   # the gain-matched check (tare v3): the difference's dot with the uint8 anchor per
    # checked frame, the anchor's own dot once per anchor
    ("fw_take_dot_i16_u8_2400", 16, "d = np.zeros(2400, dtype=np.int16); "
     "b = np.zeros(2400, dtype=np.uint8)", "c = np.dot(d, b)"),
    ("fw_take_dot_u8_2400", 16, "b = np.zeros(2400, dtype=np.uint8)", "c = np.dot(b, b)"),
]

CASES = LINE_CASES + ULAB_CASES + ALLOC_CASES + INTBUFFER_CASES + FFT_CASES + FW_CASES
# what guest_clean.py times in a fresh heap
CLEAN_CASES = ULAB_CASES + ULAB_HANDWRITTEN + ALLOC_CASES + [
    ("ulab_copy_5140", 2, "a = np.linspace(0, 1, 5140)", "c = a.copy()"),
    ("ulab_mul_5140", 2, "a = np.linspace(0, 1, 5140); b = np.linspace(0, 1, 5140)",
     "c = a * b"),
    ("ulab_list_to_ndarray_2570", 2, "l = [0.5] * 2570", "c = np.array(l)"),
] + INTBUFFER_CASES + FFT_CASES + FW_CASES


def source(setup, stmt):
    """The factory's source: ``_mk()`` returns ``run(n)`` timing ``stmt`` n times."""
    names = _augmented(stmt)
    body = "    " + setup.replace("; ", "\n    ") + "\n" if setup else ""
    decl = "        nonlocal %s\n" % ", ".join(names) if names else ""
    return ("def _mk():\n" + body + "    def run(n):\n" + decl
            + "        for _ in range(n):\n            " + stmt + "\n    return run\n")


def _augmented(stmt):
    first = stmt.split("\n")[0]
    for op in ("+=", "-=", "*=", "/="):
        if op in first:
            left = first.split(op)[0].strip()
            if left and all(ch.isalpha() or ch.isdigit() or ch == "_" for ch in left):
                return [left]
    return []
