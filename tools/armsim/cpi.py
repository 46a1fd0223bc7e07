"""Cycles per instruction of the Cortex-M7 (``tools/armsim/derive.py``, step 3): from
published pystone and ulab FFT timings of STM32 boards, with the instruction counts of the
instrument."""

# --- cycles per instruction -------------------------------------------------------------
# Pystone instructions per pass on the instrument (Cortex-M7 build, MicroPython v1.27.0,
# object representation C, a fresh heap) and, for the MicroPython versions the published
# figures ran, upstream v1.13 on QEMU's mps2-an385 (Cortex-M3: the same Thumb-2 code; v1.27.0
# built the same way counts 29,256, so v1.13 executes 34,929 / 29,256 = 1.194 times the
# instructions of v1.27 per pass). v1.11 (the PYBv1.0 figure) does not boot on QEMU's boards
# here: its count is taken as v1.13's (an older release runs at least as many instructions per
# pass, so the CPI derived for it is an upper bound).
PYSTONE = {"v1.27_m7": 31067, "v1.27_m3": 29256, "v1.13_m3": 34929}
VERSION_FACTOR = PYSTONE["v1.13_m3"] / PYSTONE["v1.27_m3"]
PYSTONE_OLD = PYSTONE["v1.27_m7"] * VERSION_FACTOR
# ulab 1024-point FFT on the instrument, fresh heap, ulab configured as 5.1.1 (4.4 build):
FFT1024_CLEAN = 219616
CPI_REFS = {
    "interp_central": {
        "cycles": 400e6 / 5494.0, "instructions": PYSTONE_OLD,
        "source": "github.com/micropython/micropython/issues/6784 (comment of 2021-01-30): "
                  "STM32H750 (Cortex-M7) at 400 MHz, MicroPython 1.13, 'Pystone(1.2) time for "
                  "500 passes = 91ms ... 5494 pystones/second'"},
    "interp_pessimistic": {
        "cycles": 168e6 / 1847.56, "instructions": PYSTONE_OLD,
        "source": "github.com/micropython/micropython/pull/4858: PYBv1.0 (STM32F405, "
                  "Cortex-M4) at 168 MHz, MicroPython 1.11, run-perfbench misc_pystone.py "
                  "1847.56: an M7 no better per clock than an M4"},
    "kernel_pessimistic": {
        "cycles": 1985e-6 * 168e6, "instructions": FFT1024_CLEAN,
        "source": "github.com/v923z/micropython-ulab docs/manual/source/numpy-fft.rst: "
                  "1024-point np.fft.fft 'execution time: 1985 us' on pyboard v1.1 (168 MHz "
                  "M4): an M7 no better per clock than an M4"},
}


def cpi_table():
    c = {k: v["cycles"] / v["instructions"] for k, v in CPI_REFS.items()}
    # the M7's advantage per clock on the interpreter (H750 vs PYBv1.0, same instruction count)
    # applied to ulab's loops
    c["kernel_central"] = c["kernel_pessimistic"] * c["interp_central"] / c["interp_pessimistic"]
    out = {"central": {"interp": round(c["interp_central"], 3),
                       "kernel": round(c["kernel_central"], 3)},
           "pessimistic": {"interp": round(c["interp_pessimistic"], 3),
                           "kernel": round(c["kernel_pessimistic"], 3)},
           "sources": {k: dict(v, cpi=round(c[k], 3)) for k, v in CPI_REFS.items()},
           "kernel_central_rule": "kernel pessimistic x interp central / interp pessimistic "
                                  "(the M7/M4 per-clock ratio of pystone applied to ulab)",
           "pystone_instructions": dict(PYSTONE, version_factor=round(VERSION_FACTOR, 4))}
    return out

