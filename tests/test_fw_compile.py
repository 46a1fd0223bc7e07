"""Every firmware file compiles with mpy-cross for the Nicla's Cortex-M7 (armv7emsp), into a
.mpy that every supported release imports (``make deploy MPY=1``)."""
import subprocess
from pathlib import Path

import pytest

from tools.flash import mpy_refusal

REPO = Path(__file__).resolve().parents[1]
MPY_CROSS = REPO / ".venv" / "bin" / "mpy-cross"
FILES = sorted([REPO / "board" / "main.py"] + list((REPO / "board" / "lib").glob("*.py")))

# sys.implementation._mpy of each release's Nicla build (py/persistentcode.h MPY_FILE_HEADER_INT:
# version 6 | (flags or sub-version | arch << 2) << 8; FPU=fpv5-sp-d16 in
# src/omv/boards/NICLAV/omv_boardconfig.mk@v4.4.2, so MP_NATIVE_ARCH_ARMV7EMSP = 7): 4.4 runs
# MicroPython 1.19 (flags 0), 4.6 1.24 and 5.0 1.27 (sub-version 3)
DEVICE_MPY = {"4.4": 6 | (0 | 7 << 2) << 8, "4.6": 6 | (3 | 7 << 2) << 8,
              "5.0": 6 | (3 | 7 << 2) << 8}


def loads_on(header, profile):
    return mpy_refusal(header, DEVICE_MPY[profile], sub_versioned=profile != "4.4")


@pytest.mark.skipif(not MPY_CROSS.exists(), reason="mpy-cross is not installed in .venv")
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_board_file_compiles_to_a_mpy_every_release_imports(path, tmp_path):
    out = subprocess.run([str(MPY_CROSS), "-march=armv7emsp", "-o", str(tmp_path / "x.mpy"),
                          str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    header = (tmp_path / "x.mpy").read_bytes()[:4]
    assert header == b"M\x06\x00\x1f"          # v6, bytecode only (no arch), 31-bit small ints
    for profile in DEVICE_MPY:
        assert loads_on(header, profile) is None, (profile, loads_on(header, profile))


def test_native_code_is_refused_by_44_and_loaded_from_46():
    native = bytes([ord("M"), 6, 3 | 7 << 2, 31])      # @micropython.native, mpy-cross 1.23+
    assert "incompatible .mpy file" in loads_on(native, "4.4")
    assert loads_on(native, "4.6") is None and loads_on(native, "5.0") is None
    old_sub = bytes([ord("M"), 6, 2 | 7 << 2, 31])     # native from mpy-cross 1.22 (6.2)
    assert "incompatible .mpy file" in loads_on(old_sub, "4.6")
    assert loads_on(bytes([ord("M"), 6, 0, 31]), "4.4") is None


def test_wrong_version_arch_and_small_int_bits_are_refused():
    assert "version 6" in loads_on(b"M\x05\x00\x1f", "4.6")       # mpy-cross 1.12-1.18
    assert "version 6" in loads_on(b"C\x06\x00\x1f", "4.4")
    x64 = bytes([ord("M"), 6, 3 | 2 << 2, 31])
    assert "incompatible .mpy arch (x64, the device runs armv7emsp)" == loads_on(x64, "5.0")
    dp = bytes([ord("M"), 6, 3 | 8 << 2, 31])                      # armv7emdp on an SP FPU
    assert "arch (armv7emdp" in loads_on(dp, "4.6")
    m0 = bytes([ord("M"), 6, 3 | 4 << 2, 31])                      # armv6m runs on the M7
    assert loads_on(m0, "4.6") is None
    assert "feature byte" in loads_on(b"M\x06\x00\x3f", "4.4")     # 63-bit small ints


def test_deploy_refuses_mpy_for_a_device_that_reports_no_mpy_version(tmp_path):
    # sys.implementation._mpy exists only with MICROPY_PERSISTENT_CODE_LOAD (py/modsys.c@887c134)
    from tools import deploy
    f = tmp_path / "a.mpy"
    f.write_bytes(b"M\x06\x00\x1f")
    with pytest.raises(deploy.DeployError, match=r"^lib/a\.mpy: OpenMV 4\.4\.2 reports no "):
        deploy.check_mpy([("lib/a.mpy", f)], {"mpy": None, "omv": [4, 4, 2], "profile": "4.4"})
    deploy.check_mpy([("lib/a.mpy", f)], {"mpy": DEVICE_MPY["4.4"], "omv": [4, 4, 2],
                                          "profile": "4.4"})
