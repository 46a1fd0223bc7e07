"""The cost model (host_emulator/costs/<profile>.json, runtime.CostModel): every number has a
source, the cost sets are selectable, and out of sample it reproduces the published board
script's timings (tools/benchmarks/published.py reads MCU_Testcode.py at run time; without
it those tests skip)."""
import json
import os

import pytest

from host_emulator import boardlib, runner, runtime
from host_emulator.profiles import NAMES as PROFILES
from tests import helpers
from tests.helpers import REPO
from tools.benchmarks import published

COSTS = os.path.join(REPO, "host_emulator", "costs")


@pytest.mark.parametrize("profile", list(PROFILES))
def test_every_constant_has_a_source(profile):
    with open(os.path.join(COSTS, "%s.json" % profile)) as f:
        data = json.load(f)
    assert data["cpu_hz"] == 400e6 and "OMV_MAX_CPU_FREQ" in data["cpu_source"]
    for key in ("interp_central", "interp_pessimistic", "kernel_pessimistic"):
        assert data["cpi"]["sources"][key]["source"]
    assert data["cpi"]["kernel_central_rule"]
    for costs in runtime.COST_SETS:
        for kind, k in data["kinds"][costs].items():
            assert k["cases"], (costs, kind)          # fitted to named instrument cases
    assert data["lines"]["fit"] and data["gc"]["points"]
    for section in ("fitted", "literature"):
        for key, entry in data[section].items():
            assert entry["source"] and hasattr(runtime.CostModel, key), key


def test_cost_sets_are_selectable_and_pessimistic_is_slower():
    central = runtime.CostModel("4.4", "central")
    pess = runtime.CostModel("4.4", "pessimistic")
    assert pess.interp_us > central.interp_us and pess.kernel_us > central.kernel_us
    assert pess.fft(512) > central.fft(512) and pess.ulab(512) > central.ulab(512)
    assert pess.tflm(24032) == central.tflm(24032)            # fitted to Table I, not measured
    with pytest.raises(ValueError, match="costs must be one of central, pessimistic"):
        runtime.CostModel("4.4", "optimistic")


def test_run_and_command_line_take_the_cost_set(tmp_path):
    script = tmp_path / "main.py"
    script.write_text("x = 0\nfor i in range(2000):\n    x += i * 1.5\n")
    times = {c: runner.run(str(script), seconds=1, costs=c).device.now_us()
             for c in runtime.COST_SETS}
    assert 0 < times["central"] < times["pessimistic"]
    from host_emulator.__main__ import main
    assert main(["run", str(script), "--costs", "pessimistic", "--seconds", "1"]) == 0


def test_a_line_costs_its_bytecode_by_class():
    """A float line costs more than an int line, a for line's range() call is charged once."""
    dev = runtime.Device("5.0", costs="instructions")
    cost = dev.cost
    ns = {}
    exec(compile("def f(n, x, y):\n    for i in range(n):\n        z = x * y + x\n    return z\n",
                 "<t>", "exec"), ns)
    code = ns["f"].__code__
    table = cost.line_costs(code)
    import dis
    body = next(i.offset for i in dis.get_instructions(code) if i.starts_line == 3)
    loop = next(i.offset for i in dis.get_instructions(code) if i.opname == "FOR_ITER")

    class Frame:        # what the tracer passes: locals of the first execution
        f_globals = {}

        def __init__(self, **kw):
            self.f_locals = kw
    as_int = table(body, Frame(x=2, y=3))
    as_float = table(body, Frame(x=2.0, y=3.0))
    assert as_float > as_int > 0
    c = cost.class_us
    assert table(loop, None) == pytest.approx(c["iter"] + c["load"])


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_board_mfcc_matches_the_instrument(profile):
    """Emulated instructions (cost set 'instructions') of the board's MFCC of one window vs the
    instrument's count for the same code in a fresh heap (tools/armsim/costs_<profile>.json)."""
    with open(os.path.join(REPO, "tools", "armsim", "costs_%s.json" % profile)) as f:
        measured = json.load(f)["clean_ops"]["board_mfcc_window"]["instructions"]
    from tools.benchmarks import firmware
    got = firmware.board_calls(profile, "instructions")["mfcc_window_ms"] * 1e3
    assert 0.8 * measured <= got <= 1.25 * measured, (got, measured)


needs_script = pytest.mark.skipif(not published.available(),
                                  reason="MCU_Testcode.py or the published model not available")


@needs_script
def test_published_force_pass_within_10_percent_of_the_paper():
    """capture + resize + inference ~0.9 ms (paper): TFLM is fitted to its Table I, the rest
    (snapshot, scale, output lines) comes from the table."""
    for costs in runtime.COST_SETS:
        ms = published.force_ms("4.4", costs)
        assert abs(ms / published.PAPER_FORCE_MS - 1) <= 0.10, (costs, ms)


@needs_script
def test_published_mfcc_is_within_40_percent_of_the_paper():
    """The instrument-derived part of the table, out of sample: the published MFCC (1,024
    samples, 4 frames of 512, 20 filters, its per-coefficient Python DCT) against the paper's
    15.2 ms. The central figure is ~20 ms (docs/device_time.md): within 40 %, not 20 %."""
    ms = published.mfcc_ms("4.4", "central")
    assert abs(ms / published.PAPER_MFCC_MS - 1) <= 0.40, ms
    assert published.mfcc_ms("4.4", "pessimistic") > ms


@needs_script
@pytest.mark.xfail(strict=True, reason="central costs give ~19.6 ms for the published MFCC, +29 % "
                   "over the paper's 15.2 ms (issue 13's 20 % criterion; docs/device_time.md)")
def test_published_mfcc_within_20_percent_of_the_paper():
    ms = published.mfcc_ms("4.4", "central")
    assert abs(ms / published.PAPER_MFCC_MS - 1) <= 0.20, ms


ARMSIM_44 = os.path.join("/work/build/armsim", "4.4", "firmware.elf")
needs_instrument = pytest.mark.skipif(
    not (os.path.isfile(ARMSIM_44) and __import__("shutil").which("qemu-system-arm")),
    reason="armsim instrument not built (tools/armsim/README.md)")


@needs_script
@needs_instrument
def test_published_mfcc_instructions_match_the_instrument():
    """The published MFCC run on the instrument (4.4 build; each statement of compute_mfcc
    timed, docs/device_time.md "Out of sample") against the emulator's instruction count:
    the emulator is 8-9 % over (its ulab kinds are fitted to cases with more allocation in the
    way), so the +31 % of the central figure is mostly cycles per instruction."""
    total, rows = published.instrument_breakdown(ARMSIM_44)
    emulated = published.mfcc_ms("4.4", "instructions") * 1e3
    assert 1.0 <= emulated / total <= 1.15, (emulated, total)
    tables = [n for _, src, _, n in rows if "compute_mel_filterbank(" in src
              or "compute_dct_matrix(" in src]
    assert len(tables) == 2 and min(tables) > 100_000       # both tables are built per call
    # the statements timed one by one add up to the untimed run (the rest: loop overhead)
    leaves = sum(n for _, src, _, n in rows if not src.startswith("for "))
    assert 0.9 * total <= leaves <= total


def test_tracer_charges_python_calls(tmp_path):
    """Entering a board function costs CostModel.call_py_us on top of its lines."""
    script = tmp_path / "main.py"
    script.write_text("import time\ndef f():\n    pass\nt0 = time.ticks_us()\n"
                      "for i in range(1000):\n    f()\n"
                      "print(time.ticks_diff(time.ticks_us(), t0))\n")
    dev = runtime.Device("4.4")
    runtime.set_device(dev)
    out = []
    board = boardlib.Board(str(tmp_path), dev)
    board.builtins["print"] = lambda *a, **k: out.append(a[0])
    board.run(str(script))
    c = dev.cost
    per = c.call_py_us + c.class_us["iter"] + 2 * c.class_us["global"] + c.class_us["call"]
    assert out[0] >= 1000 * per * 0.99


def _model_with(tmp_path, monkeypatch, fft, extra=None):
    """A CostModel of 4.4 whose table's central fft kind (and others in ``extra``) is given."""
    from host_emulator import cost_model
    with open(os.path.join(COSTS, "4.4.json")) as f:
        data = json.load(f)
    data["kinds"]["central"]["fft"] = fft
    data["kinds"]["central"].pop("fft_im", None)
    data["kinds"]["central"].update(extra or {})
    (tmp_path / "4.4.json").write_text(json.dumps(data))
    (tmp_path / "call_state.json").write_text(open(os.path.join(COSTS, "call_state.json")).read())
    monkeypatch.setattr(cost_model, "_COST_DIR", str(tmp_path))
    monkeypatch.setattr(cost_model, "_COST_DATA", {})
    return cost_model.CostModel("4.4", "instructions"), cost_model.CostModel("4.4", "central")


def test_the_fft_kind_reads_the_first_form_and_the_sweep_form(tmp_path, monkeypatch):
    """The first tables' fft kind is ``fixed + per x n log2 n``; the sweep's (tools/armsim/fit.py
    _fit_fft) adds ``per_point x n`` and ``alloc`` (in proportion to the points up to
    ``alloc_points``), both at the kernel's CPI, and ``fft_im`` for ``fft(re, im)``."""
    old = {"fixed": 47190, "per": 20.42, "unit": "point-stage (n log2 n)", "per_cpi": "kernel",
           "cases": {"ulab_fft_512": {}}}
    ins, cen = _model_with(tmp_path, monkeypatch, old)
    assert ins.fft(512) == pytest.approx(47190 + 20.42 * 512 * 9)
    assert ins.fft(512, True) == ins.fft(512)       # no fft_im kind in the first tables
    assert cen.fft(512) == pytest.approx(47190 * cen.interp_us + 20.42 * 4608 * cen.kernel_us)
    new = dict(old, fixed=2600, per=17.3, per_point=6.0, alloc=55600, alloc_points=512)
    im = {"fft_im": {"fixed": 1100, "per": 14.0, "unit": "element", "per_cpi": "kernel",
                     "cases": {"ulab_fft2n_512": {}}}}
    ins, cen = _model_with(tmp_path, monkeypatch, new, im)
    assert ins.fft(512) == pytest.approx(2600 + 55600 + 6.0 * 512 + 17.3 * 4608)
    assert ins.fft(8) == pytest.approx(2600 + 55600 * 8 / 512 + 6.0 * 8 + 17.3 * 24)
    assert ins.fft(2048) == pytest.approx(2600 + 55600 + 6.0 * 2048 + 17.3 * 2048 * 11)
    assert ins.fft(512, True) == pytest.approx(ins.fft(512) + 1100 + 14.0 * 512)
    assert cen.fft(512) == pytest.approx(
        2600 * cen.interp_us + (55600 + 6.0 * 512 + 17.3 * 4608) * cen.kernel_us)


def _statement_instructions(tmp_path, profile, setup, stmt):
    return helpers.statement_instructions(tmp_path, profile, setup, stmt)


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_the_fft_kind_follows_the_instrument_over_the_sizes(tmp_path, profile):
    """Fitted over 8..2048 points (cases.FFT_CASES) rather than at 512 and 1024 alone: the
    emulator charges the committed 512-point row, small calls within 25 % (the first kind
    charged an 8-point FFT 48 k instructions where the instrument counts ~5 k), and the
    two-argument form (the firmware's fft(x1, x2)) what the instrument counts."""
    with open(os.path.join(REPO, "tools", "armsim", "costs_%s.json" % profile)) as f:
        rows = json.load(f)["clean_ops"]
    want = {"ulab_fft_512": (512, False)}
    want.update(("ulab_fftn_%d" % n, (n, False)) for n in (8, 16, 32, 64))
    want.update(("ulab_fft2n_%d" % n, (n, True)) for n in (8, 16, 32, 64))
    for case, (n, two) in want.items():
        setup = "x = np.zeros(%d)\ny = np.zeros(%d)" % (n, n)
        stmt = "re, im = np.fft.fft(x, y)" if two else "re, im = np.fft.fft(x)"
        got = _statement_instructions(tmp_path, profile, setup, stmt)
        measured = rows[case]["instructions"]
        assert got == pytest.approx(measured, rel=0.25 if n < 512 else 0.02), (case, got)
    with open(os.path.join(COSTS, "%s.json" % profile)) as f:
        central = json.load(f)["kinds"]["central"]
    assert central["fft"]["fixed"] < 4000       # the per-call part, at the interpreter's CPI


def test_the_emulators_fft_charges_the_imaginary_input():
    from host_emulator.openmv.ulab import numpy as unp
    dev = runtime.Device("5.0", costs="instructions")
    runtime.set_device(dev)
    x, y = unp.zeros(512), unp.zeros(512)
    spent = []
    for args in ((x,), (x, y)):
        t0 = dev.now_us()
        unp.fft.fft(*args)
        spent.append(dev.now_us() - t0)
    assert spent[1] - spent[0] == pytest.approx(dev.cost.fft(512, True) - dev.cost.fft(512),
                                                abs=1)
    assert spent[1] > spent[0] + 5000


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
@pytest.mark.parametrize("case", ["ulab_dot_1x4_4x1", "ulab_dot_4x16_16x1", "ulab_norm_32",
                                  "ulab_norm_axis1_16x32"])
def test_small_dots_and_norms_cost_what_the_instrument_counts(tmp_path, profile, case):
    """The dot kind was fitted on 260 MACs and more (its fixed part above a 4-MAC call: +44-54 %
    there), np.linalg.norm was charged as a binary operation (+45-54 % at the detector's 16 x
    32): both from the rows of cases.FFT_CASES now, within 15 %."""
    from tools.armsim import cases
    setup, stmt = {n: (s, st) for n, _, s, st in cases.FFT_CASES}[case]
    with open(os.path.join(REPO, "tools", "armsim", "costs_%s.json" % profile)) as f:
        measured = json.load(f)["clean_ops"][case]["instructions"]
    got = _statement_instructions(tmp_path, profile, setup.replace("; ", "\n"), stmt)
    assert got == pytest.approx(measured, rel=0.15), got


def _fw_rows(profile):
    """The instrument's rows of the firmware's calls (tools/armsim/cases.FW_CASES), fresh heap
    and benchmark heap (4.4's benchmark borrowed at 4.6's ratio, as tools/armsim/derive.py)."""
    from tools.armsim import cases
    tables = {}
    for p in (profile, "4.6"):
        with open(os.path.join(REPO, "tools", "armsim", "costs_%s.json" % p)) as f:
            tables[p] = json.load(f)
    t, donor = tables[profile], tables["4.6"]
    for name, *_ in cases.FW_CASES:
        fresh = t["clean_ops"][name]["instructions"]
        if name in t["ops"]:
            bench = t["ops"][name]["instructions"]
        else:
            bench = fresh * max(1.0, donor["ops"][name]["instructions"]
                                / donor["clean_ops"][name]["instructions"])
        yield name, fresh, bench


@pytest.mark.parametrize("profile", list(PROFILES))
def test_the_firmwares_calls_are_not_charged_below_the_instrument(profile):
    """Each ulab call the firmware makes on its frame, detector, MFCC and terrain paths, at its
    shape (tools/armsim/cases.FW_CASES; python -m tools.armsim.firmware_calls lists them), is
    charged by the emulator (its line and its kinds, tools/armsim/firmware_calls.py) at no
    less than 90 % of the instrument's count in the same heap: central against the fresh
    heap, pessimistic against the benchmark's (docs/device_time.md, "The firmware's calls at
    their sizes"). Before the kinds were refitted: the concatenation of the mel blocks -63 %,
    log10 of the (20, 4) energies -57..-60 %, their sum(axis=1) -39..-78 %, an in-place call
    with a scalar -16..-42 %, the window's reset over (255, 4) -11..-15 %, a view -10..-14 %."""
    from tools.armsim import firmware_calls
    short = []
    for name, fresh, bench in _fw_rows(profile):
        for costs, measured in (("central", fresh), ("pessimistic", bench)):
            got = firmware_calls.model_instructions(profile, name, costs)
            if got < 0.9 * measured:
                short.append("%s %s: %d < %d" % (name, costs, got, measured))
    assert not short, short


@pytest.mark.parametrize("profile", list(PROFILES))
def test_every_run_time_call_of_the_firmware_is_measured_at_its_shape(profile):
    """Every ulab call the firmware makes after boot (a 3 device-s walk and an MFCC window;
    tools/armsim/firmware_calls.coverage) is charged as the kind, units and calls of an
    instrument case with a committed row, or, where the data decide its units (the ring's
    copy across its wrap, the detector's chunks past the refractory time), lies between two
    such cases: a call at a shape nobody measured is charged by a kind's two parameters,
    which miss small and strided calls (log10 over a (20, 2) view: 18.9 us of the table
    against 6.2 k instructions plus its allocation on the instrument). Before the cases of
    17 December, 22 of the calls of 4.4's walk and window had none (by site and units): nine
    mel-dot sizes (ten of the thirteen blocks), five of the ring's wrap copies (whose kind then
    charged 17 % under the instrument at one sample) and the detector's dot and max / min over
    fewer than 16 chunks (on 4.6 / 5.0 also the ml backend's flatten and array)."""
    from tools.armsim import firmware_calls
    rows = firmware_calls.coverage(profile)
    files = {site.split(":")[0] for site, *_ in rows}
    # the walk reached an impact's terrain step and the detector, the window its MFCC
    assert {"terrain.py", "detector.py", "mfcc.py", "tile_flow.py"} <= files, files
    missing = ["%s (%s, %d units, in %s) has no instrument case: add one to "
               "tools/armsim/cases.FW_CASES and measure it (python -m tools.armsim.add_kinds "
               "--cases firmware)" % (site, kind, units, function)
               for site, function, kind, units, calls, names in rows if not names]
    assert not missing, "\n".join(missing)


def test_the_cost_model_reads_tables_with_and_without_measured_sizes():
    """A kind's ``at`` (instructions measured at one size, the firmware's) raises a call of
    exactly those units to it, never lowers one; a table without ``at`` or without the
    ``inplace_scalar`` kind (the first tables) charges ``fixed + per x n`` and a scalar
    in-place call as ``inplace``."""
    from host_emulator import cost_model
    data = json.loads(json.dumps(cost_model.cost_data("4.4")))
    old = json.loads(json.dumps(data))
    for costs in runtime.COST_SETS:
        for k in old["kinds"][costs].values():
            k.pop("at", None)
        del old["kinds"][costs]["inplace_scalar"]
    saved = cost_model._COST_DATA.get("4.4")
    try:
        cost_model._COST_DATA["4.4"] = old
        first = runtime.CostModel("4.4", "instructions")
        cost_model._COST_DATA["4.4"] = data
        new = runtime.CostModel("4.4", "instructions")
    finally:
        cost_model._COST_DATA["4.4"] = saved
    k = data["kinds"]["central"]["concatenate"]
    assert first.ulab(80, kind="concatenate") == pytest.approx(k["fixed"] + 80 * k["per"])
    assert new.ulab(80, kind="concatenate") == pytest.approx(k["at"]["80"])
    assert new.ulab(81, kind="concatenate") == first.ulab(81, kind="concatenate")
    assert new.ulab(80, calls=2, kind="concatenate") == first.ulab(80, calls=2,
                                                                   kind="concatenate")
    assert first.ulab(16, kind="inplace_scalar") == first.ulab(16, kind="inplace")
    s = data["kinds"]["central"]["inplace_scalar"]
    assert new.ulab(16, kind="inplace_scalar") == pytest.approx(s["fixed"] + 16 * s["per"])


def test_an_in_place_call_with_a_scalar_is_its_own_kind():
    """ulab makes a scalar operand a one-element array first (``ndarray_binary_op``,
    ``code/ndarray.c``: ``ndarray_from_mp_obj``), so ``a *= 2.0`` is charged as
    ``inplace_scalar``, ``a *= b`` as ``inplace``."""
    from host_emulator.openmv.ulab import numpy as unp
    from tools.armsim import firmware_calls
    dev = runtime.Device("4.4", costs="instructions")
    runtime.set_device(dev)
    a, b = unp.zeros(16), unp.zeros(16)
    with firmware_calls.Recorder() as rec:
        a *= 2.0
        a *= b
    assert sorted(k[1] for k in rec.rows) == ["inplace", "inplace_scalar"]
