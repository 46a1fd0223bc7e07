"""The flash image: what goes onto the board's flash, staged into a host folder.

    files = stage(out)                     # board/ + models/ as deploy writes them
    files = stage(out, mpy=True)           # lib/ compiled with mpy-cross (main.py stays source)

One stager for every consumer: ``tools.deploy`` copies the folder to a board with mpremote,
``tools.emulate`` and the tests boot it under the emulator, ``tools.budget`` measures it, and
``python -m host_emulator run board/main.py`` runs it (:func:`stage_for_emulator`, declared in
``pyproject.toml`` ``[tool.host_emulator.flash]``: the emulator imports no tool by name).

The layout is ``docs/architecture.md``'s ("Flash layout"), every path relative to the flash
root, which is the cwd at boot on every supported release though not the same absolute path
(``/`` on 4.4, ``/flash`` from 4.6 on: ``host_emulator/profiles.py`` ``flash_mount``)::

    main.py                 board/main.py
    lib/<name>.py|.mpy      board/lib/*.py
    config.json             board/config.json if there is one, or the ``config`` given
    models/<task>.json      the task's sidecar (docs/model_contract.md)
    models/<model>          the model file the sidecar names
"""
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TASKS = ("force", "terrain")
MPY_CROSS = [str(Path(sys.executable).parent / "mpy-cross")]


class FlashError(RuntimeError):
    """A flash image that cannot be staged (or deployed: ``tools.deploy.DeployError`` is this
    class); the one-line message names the file or step and says what to do."""


def sidecars(models=None):
    """``{task: Path}``: ``models/<task>.json``, else the reference sidecar for that task."""
    models = Path(models or REPO / "models")
    found = {}
    for task in TASKS:
        for path in (models / ("%s.json" % task), models / "reference" / ("%s.json" % task)):
            if path.is_file():
                found[task] = path
                break
    return found


def model_source(sidecar, missing_ok=False):
    """(flash name, host path) of the model a sidecar names (``source``, relative to the
    repository, wins over ``model``, beside the sidecar). ``sidecar``: a path, or a contract
    dict (which needs ``source``: it lies beside nothing). Raises FlashError for a model file
    that is not there, unless ``missing_ok``."""
    if isinstance(sidecar, dict):
        where, meta = "sidecar of task %r" % sidecar.get("task"), sidecar
    else:
        where = sidecar
        try:
            meta = json.loads(Path(sidecar).read_text())
        except (OSError, ValueError) as e:
            raise FlashError("%s: cannot read field 'model' (%s)" % (where, e)) from None
    if "model" not in meta:
        raise FlashError("%s: cannot read field 'model' (no such field)" % where)
    name = meta["model"]
    if "source" in meta:
        src = (REPO / meta["source"]).resolve()
    elif isinstance(sidecar, dict):
        raise FlashError("%s: a contract given as a dict needs a field 'source'" % where)
    else:
        src = Path(sidecar).parent / name
    if not src.is_file() and not missing_ok:
        raise FlashError("%s: model file %s not found" % (where, src))
    return name, src


def compile_mpy(src, dst):
    """``mpy-cross -march=armv7emsp`` (Cortex-M7 with single-precision FPU); raises on error."""
    out = subprocess.run(MPY_CROSS + ["-march=armv7emsp", "-o", str(dst), str(src)],
                         capture_output=True, text=True)
    if out.returncode:
        raise FlashError("mpy-cross %s: %s" % (src, (out.stderr or out.stdout).strip()))


# .mpy loading (``mp_raw_code_load``, ``py/persistentcode.c`` of the fork at v1.19-omv-r6
# (OpenMV v4.4.2, ``src/micropython@887c1343``), v1.24.62 (v4.6.20, ``@827c2b85``) and upstream
# v1.27.0 (v5.0.0's fork commit is not in the mirror)): byte 1 must be MPY_VERSION (6 on all
# three); byte 2 is the native arch << 2 plus, on 1.19, feature flags that must be 0, and from
# 1.20 a sub-version (3) checked only when the file has an arch (native code); byte 3, the
# small-int bits, at most the port's (31 on the Cortex-M7). The device's own value is
# ``sys.implementation._mpy``: version | (flags or sub-version | arch << 2) << 8.
ARCHS = ("none", "x86", "x64", "armv6", "armv6m", "armv7m", "armv7em", "armv7emsp",
         "armv7emdp")


def mpy_refusal(header, device_mpy, sub_versioned=True, small_int_bits=31):
    """Why a device whose ``sys.implementation._mpy`` is ``device_mpy`` would refuse to import
    a .mpy starting with ``header`` (its first 4 bytes), as the loader's error text, or None.
    ``sub_versioned``: MicroPython 1.20+ (OpenMV 4.5+); 1.19 (OpenMV 4.4) reads those two
    bits as feature flags that must be 0."""
    header = bytes(header[:4])
    if len(header) < 4 or header[0:1] != b"M" or header[1] != device_mpy & 0xFF:
        return "incompatible .mpy file (not a .mpy of version %d)" % (device_mpy & 0xFF)
    arch, low = header[2] >> 2, header[2] & 3
    dev_low, dev_arch = (device_mpy >> 8) & 3, (device_mpy >> 10) & 0x0F
    # 1.19: the flags, always, against MPY_FEATURE_FLAGS (0); 1.20+: for native code only
    want = dev_low if sub_versioned else 0
    if ((arch or not sub_versioned) and low != want) or header[3] > small_int_bits:
        return "incompatible .mpy file (feature byte 0x%02x, the device's 0x%02x)" % (
            header[2], (device_mpy >> 8) & 0xFF)
    thumb = 4 <= dev_arch <= 8                  # ARMV6M..ARMV7EMDP: any thumb arch up to its own
    if arch and not (4 <= arch <= dev_arch if thumb else arch == dev_arch):
        return "incompatible .mpy arch (%s, the device runs %s)" % (_arch(arch), _arch(dev_arch))
    return None


def _arch(code):
    return ARCHS[code] if code < len(ARCHS) else "arch %d" % code


def stage(out, board=None, models=None, mpy=False, chosen=None, config=None, missing_ok=False):
    """Write the flash image into ``out``; return ``[(flash path, host file)]`` in copy order.

    ``board``: the firmware folder (``main.py``, ``lib/``, maybe ``config.json``; default the
    repository's ``board/``). ``chosen``: ``{task: sidecar}`` (a path, or a contract dict written
    as JSON), default :func:`sidecars` of ``models``. ``config``: a dict written as
    ``config.json`` in place of the board's. ``missing_ok``: a sidecar whose model file is absent
    is staged without it (the firmware then reports the missing model) instead of raising."""
    board = Path(board or REPO / "board")
    out = Path(out)
    if not (board / "main.py").is_file():
        raise FlashError("%s: no main.py" % board)
    (out / "lib").mkdir(parents=True, exist_ok=True)
    (out / "models").mkdir(exist_ok=True)
    files = []
    shutil.copyfile(board / "main.py", out / "main.py")
    files.append(("main.py", out / "main.py"))
    for src in sorted((board / "lib").glob("*.py")):
        if mpy:
            dst = out / "lib" / (src.stem + ".mpy")
            compile_mpy(src, dst)
        else:
            dst = out / "lib" / src.name
            shutil.copyfile(src, dst)
        files.append(("lib/" + dst.name, dst))
    if config is not None:
        (out / "config.json").write_text(json.dumps(config))
        files.append(("config.json", out / "config.json"))
    elif (board / "config.json").is_file():
        shutil.copyfile(board / "config.json", out / "config.json")
        files.append(("config.json", out / "config.json"))
    for task, sidecar in sorted((sidecars(models) if chosen is None else chosen).items()):
        name, src = model_source(sidecar, missing_ok)
        if src.is_file():
            shutil.copyfile(src, out / "models" / name)
            files.append(("models/" + name, out / "models" / name))
        side = out / "models" / ("%s.json" % task)
        if isinstance(sidecar, dict):
            side.write_text(json.dumps(sidecar, indent=1))
        else:
            shutil.copyfile(sidecar, side)
        files.append(("models/%s.json" % task, side))
    return files


def stage_for_emulator(dest):
    """The repository's firmware and models, as deploy writes them (``.py``), into ``dest``:
    what ``python -m host_emulator run board/main.py`` boots (``pyproject.toml``)."""
    stage(dest)


def sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def tree(root):
    """``{flash path: sha256}`` of every file under ``root``, for comparing staged images."""
    root = Path(root)
    return {p.relative_to(root).as_posix(): sha256(p)
            for p in sorted(root.rglob("*")) if p.is_file()}
