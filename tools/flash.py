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
