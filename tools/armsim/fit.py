"""The fits of ``tools/armsim/derive.py`` (steps 1 and 2): instructions per operation class
of an interpreted line, and ``fixed + per * units`` per kind of ulab (or other C) call; the
cases each is fitted on, and the checks."""
import numpy as np
from scipy.optimize import nnls

from host_emulator import bytecode_cost
from tools.armsim import cases as case_mod

FEATURES = tuple(c for c in bytecode_cost.CLASSES) + ("pycall",)
# the line cases the class weights are fitted on (pure interpreter: no ulab, no allocation
# outliers); the others are checks
LINE_FIT = ("loop_for", "loop_while", "line_int_arith", "line_float_arith",
            "line_float_math_call", "line_attr_rw", "line_attr_float_update", "line_method_call",
            "line_method_call_threshold", "line_func_call_c", "line_subscript_list",
            "line_alloc_list3", "line_alloc_tuple2", "line_if_compare",
            "line_global_load") + tuple(n for n, *_ in case_mod.LINE_CASES
                                         if n not in ("stmt_tuple3", "stmt_alloc_bytearray16",
                                                      "stmt_alloc_bytearray1024"))
# stmt_tuple3 (a 3-tuple of closure ints) counts ~20,000 instructions on every build where a
# 2-tuple counts 255 and a 3-list 451: an allocation that scanned a fragmented heap, left out.
# bytearray(n) is CPython's own on the host (no shim charges its allocation): checks only.
NET = "one line / call, for-loop iteration subtracted"

# ulab (and other C) call kinds: (case, units) measured; units=0 means a fixed cost only
KINDS = {
    "binary": [("ulab_mul_32", 32), ("ulab_mul_512", 512), ("ulab_add_32", 32),
               ("ulab_add_512", 512), ("ulab_mul_257", 257), ("ulab_mul_i16_f_512", 512),
               ("ulab_gt_512", 512), ("ulab_mul_scalar_512", 512), ("ulab_mul_5140", 5140)],
    # in place with an array operand; with the firmware's (cases.FW_CASES: the MFCC pair's
    # calls on strided views, the window's reset P -= P over (255, 4), terrain's 13)
    "inplace": [("ulab_imul_512", 512), ("ulab_iadd_257", 257), ("ulab_iadd_20", 20),
                ("ulab_iadd_i16_512", 512), ("fw_iadd_view_neg_255", 255),
                ("fw_iadd_neg_view_255", 255), ("fw_imul_neg_neg_255", 255),
                ("fw_imul_view_view_255", 255), ("fw_iadd_col_neg_255", 255),
                ("fw_iadd_col_view_255", 255), ("fw_isub_self_255x4", 1020),
                ("fw_imul_f_512", 512), ("fw_isub_13", 13), ("fw_idiv_13", 13),
                ("fw_iadd_neg_neg_255", 255), ("fw_isub_neg_view_255", 255)],
    # in place with a scalar operand (ulab makes the scalar an array first: ~900 instructions
    # more a call than an array operand at 16 elements); was ``inplace``
    "inplace_scalar": [("ulab_imul_scalar_512", 512), ("ulab_imul_scalar_1350", 1350),
                       ("fw_imul_scalar_16", 16), ("fw_imul_scalar_neg_255", 255),
                       ("fw_iadd_scalar_20x4", 80)],
    "math": [("ulab_log10_20", 20), ("ulab_log10_512", 512), ("ulab_sqrt_16", 16),
             ("ulab_sqrt_512", 512)],
    "unary": [("ulab_abs_32", 32), ("ulab_abs_512", 512)],
    "maximum": [("ulab_maximum_20", 20), ("ulab_maximum_512", 512)],
    "reduce": [("ulab_sum_16", 16), ("ulab_sum_256", 256), ("ulab_sum_512", 512),
               ("ulab_mean_32", 32), ("ulab_max_16", 16), ("ulab_max_512", 512),
               ("ulab_min_16", 16), ("ulab_sum_axis1_16x32", 512),
               ("fw_max_view_1", 1), ("fw_min_view_1", 1)],
    "median": [("ulab_median_16", 16), ("ulab_median_64", 64)],
    # the FFT over sizes (cases.FFT_CASES, units: points): fixed from the small sizes, the rest
    # per point and per point-stage (SWEEP_KINDS); the first table had ulab_fft_512 and
    # ulab_fft_1024 only (per point-stage, the intercept 47 k instructions at the interpreter's CPI)
    "fft": [("ulab_fftn_%d" % n, n) for n in case_mod.FFT_SIZES],
    # the imaginary input of fft(re, im) (the firmware's form): the two-argument call less the
    # one-argument call of the same size
    "fft_im": [("ulab_fft2n_%d" % n, n) for n in case_mod.FFT_SIZES],
    "dot": [("ulab_dot_13x20_20x1", 260), ("ulab_dot_13x20_20", 260), ("ulab_dot_6x60_60", 360),
            ("ulab_dot_20x257_257", 5140),
            # small dots (cases.FFT_CASES): the first fit's fixed part was above a 4-MAC call
            ("ulab_dot_1x4_4x1", 4), ("ulab_dot_4x16_16x1", 64),
            # the firmware's (cases.FW_CASES): the detector's floor, mel blocks on row views
            # of the power buffer, the DCT
            ("fw_dot_16_16", 16), ("fw_dot_3x13_rows", 156), ("fw_dot_2x36_rows", 288),
            ("fw_dot_1x59_rows", 236), ("fw_dot_13x20_20", 260),
            # the other ten mel blocks, and the detector's floor over its last chunk
            ("fw_dot_2x14_rows", 112), ("fw_dot_2x18_rows", 144), ("fw_dot_2x22_rows", 176),
            ("fw_dot_2x29_rows", 232), ("fw_dot_1x29_rows", 116), ("fw_dot_1x33_rows", 132),
            ("fw_dot_1x36_rows", 144), ("fw_dot_1x41_rows", 164), ("fw_dot_1x47_rows", 188),
            ("fw_dot_1x53_rows", 212), ("fw_dot_view_1", 1)],
    # np.linalg.norm (the detector's chunk levels; charged as ``binary`` before: 37-41
    # instructions an element where the instrument counts ~23)
    "norm": [("ulab_norm_32", 32), ("ulab_norm_axis1_2x4", 8), ("ulab_norm_axis1_16x32", 512)],
    "view": [("ulab_slice_view_16", 0), ("ulab_reshape_view", 0), ("ulab_slice_step_512", 0),
             # the firmware's (cases.FW_CASES): the ring's int16 slice, the detector's
             # reshape, the pair's negative-step slice, P's columns and row blocks
             ("fw_slice_i16_512", 0), ("fw_reshape_i16_16x32", 0), ("fw_view_step_neg_255", 0),
             ("fw_view_col_255x4", 0), ("fw_view_rows_255x4", 0)],
    "frombuffer": [("ulab_frombuffer_int16_1024B", 0), ("ulab_frombuffer_uint8_1350B", 0)],
    "copy": [("ulab_copy_32", 32), ("ulab_array_from_i16_32", 32),
             ("ulab_array_from_i16_512", 512), ("ulab_copy_512", 512),
             ("ulab_array_from_nd_5140", 5140), ("ulab_copy_5140", 5140),
             # the ml backend's outputs flattened, terrain's features made an array
             ("fw_flatten_1x3", 3), ("fw_flatten_1x6", 6), ("fw_array_nd_13", 13)],
    "assign": [("ulab_assign_f_32", 32), ("ulab_assign_f_512", 512),
               ("ulab_assign_i16_512", 512), ("ulab_assign_u8_to_float_1350", 1350),
               # int16 views, 1 and 999 samples (the audio ring's wrap copy until b8cbf5f)
               ("fw_assign_i16_wrap_1", 1), ("fw_assign_i16_wrap_999", 999)],
    "from_list": [("ulab_list_to_ndarray_13", 13), ("ulab_list_to_ndarray_100", 100),
                  ("ulab_list_to_ndarray_512", 512), ("ulab_list_to_ndarray_2570", 2570),
                  ("ulab_list2d_to_ndarray_20x257", 5140)],
    "create": [("ulab_zeros_16", 16), ("ulab_zeros_512", 512), ("ulab_zeros_2d_16x32", 512)],
    "tolist": [("ulab_tolist_20", 20), ("ulab_tolist_256", 256)],
    "concatenate": [("ulab_concatenate_3", 20), ("ulab_concatenate_2x256", 512)],
    "item_get": [("line_ndarray_item_read", 0), ("ulab_item_read_i16", 0)],
    "item_set": [("line_ndarray_item_write", 0)],
    # utils.from_int16_buffer (cases.INTBUFFER_CASES): into out= (nothing allocated), new array
    "intbuffer_out": [("ulab_from_int16_out_32", 32), ("ulab_from_int16_out_512", 512),
                      ("ulab_from_int16_nd_out_512", 512), ("ulab_from_int16_out_1020", 1020)],
    "intbuffer": [("ulab_from_int16_new_32", 32), ("ulab_from_int16_new_512", 512)],
}
UNITS = {"fft": "point-stage (n log2 n); per_point: point (n)", "dot": "multiply-accumulate"}
# kinds fitted over a sweep of sizes (cases.FFT_CASES): ``fft`` by _fit_fft (the transform
# from the call less its outputs' allocations; the fixed part the call's own and its outputs'
# allocation at FFT_ANCHOR_POINTS, from the committed FFT_ANCHOR row), ``fft_im`` and
# ``spectrogram`` by _fit_beyond (what the call costs beyond the one-argument FFT of its size:
# a fixed part from the sizes up to SWEEP_SMALL points, per point from SWEEP_FROM on)
SWEEP_KINDS = ("fft", "fft_im")
FFT_ANCHOR, FFT_ANCHOR_POINTS = "ulab_fft_512", 512
SWEEP_SMALL = 32
SWEEP_FROM = 256        # below it the two forms' allocations meet the holes differently
# kinds whose per-unit work is the interpreter's runtime (objects made or read per element)
# rather than a numeric loop: timed with the interpreter's CPI
INTERP_PER_UNIT = ("from_list", "tolist")
# a kind measured at one size only takes its fixed part from this kind
FIXED_FROM = {}
# fixed-only kinds charged at the largest of their cases, not the mean (the firmware's views
# are of several forms, each a call of its own: the harsher reading)
FIXED_MAX = ("view",)
# the firmware's calls at a size where a kind's two parameters miss it (the allocation of a
# small new result in a holed heap, per-row and per-piece work): each case's net count is
# kept in the kind as ``at`` {units: instructions}, and ``runtime.CostModel.ulab`` charges a
# call of exactly those units at least that much (docs/device_time.md, "The firmware's calls
# at their sizes")
# at the largest of its cases with those units (the harsher reading)
AT_CASES = {"math": [("fw_log10_20x4", 80)],
            "reduce": [("fw_sum_axis1_20x4", 80), ("ulab_max_16", 16), ("ulab_min_16", 16),
                       ("fw_max_16", 16), ("fw_min_16", 16)],
            "concatenate": [("fw_concatenate_13x4", 80)],
            # the tile-flow input's calls with a uint8 operand (board/lib/tile_flow.py: the
            # frame into the (36, 56) work buffer, a frame into the reference's sums): a
            # float-from-uint8 element costs ~15 % more than the kind's fit
            "inplace": [("fw_isub_self_255x4", 1020), ("fw_isub_13", 13), ("fw_idiv_13", 13),
                        ("fw_tf_imul_u8_view_36x56", 2016), ("fw_tf_iadd_u8_2400", 2400)],
            "binary": [("fw_tf_div_6x8", 48)],      # the tile-flow solve's (6, 8) divisions
            "dot": [("fw_dot_3x13_rows", 156), ("fw_dot_13x20_20", 260), ("fw_dot_view_1", 1)],
            "copy": [("fw_array_nd_13", 13)]}
CHECKS = {      # case -> [(kind, units), ...] the emulator charges for it besides its line
    "line_alloc_bytearray64": [], "stmt_alloc_bytearray16": [], "stmt_alloc_bytearray1024": [],
    "stmt_tuple3": [], "line_method_call_threshold": [],
    "line_int16_item_abs": [("item_get", 1)],
    "ulab_array_from_int16_slice_32": [("view", 1), ("copy", 32)],
    "ulab_band_power_4": [("binary", 4)] * 3,
    "ulab_band_power_16": [("binary", 16)] * 3,
    "ulab_band_power_32": [("binary", 32)] * 3,
    "ulab_spectrogram_512": [("fft", 512), ("spectrogram", 512)],
}



def fit_lines(ops, feats):
    names = [n for n in LINE_FIT if n in ops and n in feats]
    A, y = [], []
    loop = feats["loop_for"]
    for n in names:
        f = dict(feats[n])
        if ops[n].get("kind") == NET:
            for k, v in loop.items():
                f[k] = f.get(k, 0) - v
        A.append([f.get(k, 0) for k in FEATURES])
        y.append(ops[n]["instructions"])
    A, y = np.array(A, float), np.array(y, float)
    used = A.any(axis=0)
    w = np.zeros(len(FEATURES))
    # relative errors: a 70-instruction line counts as much as a 2,000-instruction one
    w[used], _ = nnls(A[:, used] / y[:, None], np.ones(len(y)))
    pred = A @ w
    fit = {n: {"measured": int(y[i]), "model": int(round(pred[i]))} for i, n in enumerate(names)}
    return dict(zip(FEATURES, (round(float(v), 1) for v in w))), fit


def _line_model(name, weights, ops, feats):
    f = dict(feats[name])
    if str(ops[name].get("kind", "")).startswith(NET):     # the fresh-heap rows too
        for k, v in feats["loop_for"].items():
            f[k] = f.get(k, 0) - v
    return sum(weights.get(k, 0.0) * v for k, v in f.items())


def fit_kinds(ops, weights, feats):
    """Kinds from one set of measurements (``ops``: name -> {"instructions"...})."""
    kinds = {}
    for kind, pts in KINDS.items():
        if kind in SWEEP_KINDS:
            fitted = (_fit_fft(pts, ops, weights, feats) if kind == "fft"
                      else _fit_beyond(kind, pts, ops, weights, feats))
            if fitted:
                kinds[kind] = fitted
            continue
        xs, ys, used = [], [], []
        for name, units in pts:
            if name not in ops or name not in feats:
                continue
            xs.append(units)
            ys.append(ops[name]["instructions"] - _line_model(name, weights, ops, feats))
            used.append(name)
        if not xs:
            continue
        xs, ys = np.array(xs, float), np.array(ys, float)
        if not xs.any():
            fixed = max(0.0, ys.max() if kind in FIXED_MAX else ys.mean())
            per = 0.0
        elif kind in FIXED_FROM and FIXED_FROM[kind] in kinds:
            fixed = kinds[FIXED_FROM[kind]]["fixed"]
            per = max(0.0, float(np.mean((ys - fixed) / xs)))
        elif len(set(xs)) == 1:
            fixed, per = 0.0, max(0.0, float(np.mean(ys / xs)))
        else:
            # relative least squares: small and large calls count alike
            wts = 1.0 / np.maximum(np.abs(ys), 100.0)
            (fixed, per), _ = nnls(np.stack([wts, xs * wts], axis=1), ys * wts)
        kinds[kind] = {"fixed": round(float(fixed)), "per": round(float(per), 2),
                       "unit": UNITS.get(kind, "element" if xs.any() else "call"),
                       "per_cpi": "interp" if kind in INTERP_PER_UNIT else "kernel",
                       "cases": {n: {"units": int(x), "measured_net_of_line": int(round(v))}
                                 for n, x, v in zip(used, xs, ys)}}
        at, at_cases = {}, {}
        for name, units in AT_CASES.get(kind, ()):
            if name not in ops or name not in feats:
                continue
            net = int(round(ops[name]["instructions"] - _line_model(name, weights, ops, feats)))
            at[str(units)] = max(at.get(str(units), 0), net)
            at_cases[name] = {"units": units, "measured_net_of_line": net}
        if at:
            kinds[kind]["at"] = at
            kinds[kind]["at_cases"] = at_cases
    # utils.spectrogram: an FFT plus its magnitude pass (over the sizes, or at 512 points)
    spec = [("ulab_spectrogramn_%d" % n, n) for n in case_mod.FFT_SIZES]
    if "fft" in kinds and kinds["fft"].get("per_point") is not None \
            and any(n in ops for n, _ in spec):
        kinds["spectrogram"] = _fit_beyond("spectrogram", spec, ops, weights, feats)
    elif "ulab_spectrogram_512" in ops and "fft" in kinds:
        rest = (ops["ulab_spectrogram_512"]["instructions"]
                - _line_model("ulab_spectrogram_512", weights, ops, feats)
                - kinds["fft"]["fixed"] - kinds["fft"].get("alloc", 0)
                - kinds["fft"].get("per_point", 0.0) * 512
                - kinds["fft"]["per"] * fft_units(512))
        kinds["spectrogram"] = {"fixed": 0, "per": round(max(0.0, rest) / 512, 2),
                                "unit": "element", "per_cpi": "kernel",
                                "cases": {"ulab_spectrogram_512": "minus the fft kind at 512"}}
    return kinds


def fft_units(n):
    """An n-point FFT's point-stages (n log2 n), as ``runtime.CostModel.fft`` counts them."""
    return n * max(1, (n - 1).bit_length())


def _net(name, ops, weights, feats):
    return ops[name]["instructions"] - _line_model(name, weights, ops, feats)


def _fit_fft(pts, ops, weights, feats):
    """The fft kind over the sweep (cases.FFT_CASES), ``fixed + alloc + per_point n + per n
    log2 n``:

    - ``fixed`` (the interpreter's CPI): the per-call part, the intercept of a line through
      the calls of up to SWEEP_SMALL points (their outputs fit the heap's small holes);
    - ``per_point``, ``per`` (the kernel's CPI): the transform, the call less its outputs' two
      allocations timed alone in the same heap (``ulab_fft_alloc2_<n>``), fitted as
      ``a + b n + c n log2 n`` in relative error over every size;
    - ``alloc`` (the kernel's CPI: it grows with the outputs, from ~3 k instructions at 64
      points to ~26 k at 128 and ~70 k at 512 in the sweep's heap): the search of ``gc_alloc``
      for the outputs' room, which depends on the heap's holes (a few hundred instructions in
      an empty heap, tens of thousands past the holes of the measuring script's fresh heap),
      taken where the committed tables measured it: the FFT_ANCHOR call (timed beside every
      other kind) less ``fixed`` and the transform's size part; charged in proportion to the
      points up to ``alloc_points`` (FFT_ANCHOR_POINTS), in full above."""
    xs, ys, small_x, small_y, used = [], [], [], [], []
    for name, units in pts:
        if name not in ops or name not in feats:
            continue
        call = _net(name, ops, weights, feats)
        if units <= SWEEP_SMALL:
            small_x.append(units)
            small_y.append(call)
        alloc = "ulab_fft_alloc2_%d" % units
        if alloc not in ops or alloc not in feats:
            continue
        xs.append(units)
        ys.append(call - _net(alloc, ops, weights, feats))
        used.append(name)
    if len(xs) < 3 or len(small_x) < 2 or FFT_ANCHOR not in ops or FFT_ANCHOR not in feats:
        return None
    xs, ys = np.array(xs, float), np.array(ys, float)
    A = np.stack([np.ones_like(xs), xs, xs * np.log2(xs)], axis=1)
    wts = 1.0 / np.maximum(np.abs(ys), 100.0)
    (a, b, c), _ = nnls(A * wts[:, None], ys * wts)
    fixed = max(0.0, float(np.polyfit(small_x, small_y, 1)[1]))
    n = FFT_ANCHOR_POINTS
    anchor = _net(FFT_ANCHOR, ops, weights, feats)
    alloc = max(0.0, anchor - fixed - b * n - c * fft_units(n))
    resid = (A @ np.array([a, b, c]) - ys) / np.maximum(np.abs(ys), 1.0)
    return {"fixed": round(fixed), "alloc": round(alloc), "alloc_points": n,
            "per": round(float(c), 2),
            "per_point": round(float(b), 2), "unit": UNITS["fft"], "per_cpi": "kernel",
            "fit": "fixed: intercept of the calls of %d-%d points; transform = call - its "
                   "outputs' allocations (ulab_fft_alloc2_<n>) = %.0f + %.2f n + %.2f n log2 n, "
                   "least squares in relative error over %d-%d points (residuals %+.0f..%+.0f "
                   "%%); alloc (kernel CPI) = %s (%d instructions net of its line) - fixed - "
                   "%.2f n - %.2f n log2 n at n = %d (tools/armsim/fit.py _fit_fft)" % (
                       min(small_x), SWEEP_SMALL, a, b, c, xs.min(), xs.max(),
                       100 * resid.min(), 100 * resid.max(), FFT_ANCHOR, anchor, b, c, n),
            "cases": dict({nm: {"units": int(x), "transform": int(round(v))}
                           for nm, x, v in zip(used, xs, ys)},
                          **{FFT_ANCHOR: {"units": n, "measured_net_of_line": int(round(anchor))}})}


def _fit_beyond(kind, pts, ops, weights, feats):
    """``fft_im`` / ``spectrogram`` over the sweep: the call less the one-argument FFT of the
    same size (measured, ``ulab_fftn_<n>``), ``fixed`` from the sizes up to SWEEP_SMALL points
    (none for ``spectrogram``: its arguments are the fft's), per point from SWEEP_FROM points
    on (relative least squares), at the kernel's CPI."""
    xs, ys, used = [], [], []
    for name, units in pts:
        base = "ulab_fftn_%d" % units
        if name not in ops or name not in feats or base not in ops or base not in feats:
            continue
        xs.append(units)
        ys.append(_net(name, ops, weights, feats) - _net(base, ops, weights, feats))
        used.append(name)
    if not xs:
        return None
    xs, ys = np.array(xs, float), np.array(ys, float)
    small, big = xs <= SWEEP_SMALL, xs >= SWEEP_FROM
    fixed = 0.0
    if kind != "spectrogram" and small.sum() >= 2:
        fixed = max(0.0, float(np.polyfit(xs[small], ys[small], 1)[1]))
    wts = 1.0 / np.maximum(np.abs(ys[big]), 100.0)
    (per,), _ = nnls((xs[big] * wts)[:, None], (ys[big] - fixed) * wts)
    return {"fixed": round(fixed), "per": round(float(per), 2), "unit": "element",
            "per_cpi": "kernel",
            "fit": "the call less ulab_fftn_<n> of the same size; fixed: intercept over %s "
                   "points, per point: least squares in relative error over %d-%d points "
                   "(tools/armsim/fit.py _fit_beyond)" % (
                       "no" if kind == "spectrogram" else "%d-%d" % (xs.min(), SWEEP_SMALL),
                       SWEEP_FROM, xs[big].max()),
            "cases": {nm: {"units": int(x), "beyond_fft": int(round(v))}
                      for nm, x, v in zip(used, xs, ys)}}


def checks(ops, weights, feats, kinds):
    out = {}
    for name, parts in CHECKS.items():
        if name not in ops or name not in feats:
            continue
        model = _line_model(name, weights, ops, feats)
        for kind, units in parts:
            k = kinds.get(kind)
            if k is None:
                continue
            if kind == "fft":       # units: points
                share = min(1.0, units / k.get("alloc_points", 1))
                model += (k["fixed"] + k.get("alloc", 0) * share + k.get("per_point", 0.0) * units
                          + k["per"] * fft_units(units))
            else:
                model += k["fixed"] * (1 if kind != "spectrogram" else 0) + k["per"] * units
        out[name] = {"measured": ops[name]["instructions"], "model": int(round(model))}
    return out

