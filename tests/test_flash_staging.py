"""One flash stager (issue 15): deploy, ``tools.emulate`` and ``python -m host_emulator run``
boot the same image, and the emulator's runner takes a staged flash without knowing the
repository (``host_emulator/staging.py``, ``pyproject.toml`` ``[tool.host_emulator.flash]``)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from host_emulator import runner, staging
from tools import deploy, emulate, flash
from tools.pawlink.decoder import decode_bytes

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable


def cli(*args, timeout=120):
    return subprocess.run([PY, "-m", "host_emulator", "run", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def own_firmware(tmp):
    """A firmware of its own: main.py, one lib module, a config.json, both tasks' sidecars."""
    board = tmp / "board"
    (board / "lib").mkdir(parents=True)
    (board / "main.py").write_text("import sys\nsys.path.append('lib')\nimport app\n")
    (board / "lib" / "app.py").write_text("X = 42\n")
    (board / "config.json").write_text('{"status_ms": 500}')
    models = tmp / "models"
    models.mkdir()
    for task in flash.TASKS:
        (models / (task + ".tflite")).write_bytes(task.encode() * 100)
        (models / (task + ".json")).write_text('{"task": "%s", "model": "%s.tflite"}'
                                               % (task, task))
    return board, models


def test_deploy_and_the_emulator_stage_byte_identical_trees(tmp_path):
    deploy.stage(tmp_path / "deploy")
    emulate.stage(str(tmp_path / "emulate"))
    deployed = flash.tree(tmp_path / "deploy")
    assert flash.tree(tmp_path / "emulate") == deployed
    assert {"main.py", "models/force.json", "models/terrain.json"} <= set(deployed)
    assert {"lib/" + p.name for p in (REPO / "board" / "lib").glob("*.py")} <= set(deployed)
    board, models = own_firmware(tmp_path)
    deploy.stage(tmp_path / "deploy2", board=board, models=models)
    emulate.stage(str(tmp_path / "emulate2"), board=board, models=str(models))
    assert flash.tree(tmp_path / "emulate2") == flash.tree(tmp_path / "deploy2") == {
        "main.py": flash.sha256(board / "main.py"),
        "lib/app.py": flash.sha256(board / "lib" / "app.py"),
        "config.json": flash.sha256(board / "config.json"),
        **{"models/%s.%s" % (t, ext): flash.sha256(models / ("%s.%s" % (t, ext)))
           for t in flash.TASKS for ext in ("json", "tflite")}}


def test_run_board_main_boots_the_flash_deploy_stages(tmp_path):
    assert staging.declared() == {str(REPO / "board" / "main.py"):
                                  "tools.flash:stage_for_emulator"}
    deploy.stage(tmp_path / "deploy")
    with staging.prepared(str(REPO / "board" / "main.py")) as (staged, script):
        assert script == os.path.join(staged, "main.py")
        assert flash.tree(staged) == flash.tree(tmp_path / "deploy")
    assert not os.path.exists(staged)               # a staged flash lives as long as its run
    with staging.prepared(str(tmp_path / "deploy" / "lib" / "app.py")) as (folder, script):
        assert folder == str(tmp_path / "deploy" / "lib")           # no stager: its own folder


def test_the_runner_runs_a_staged_flash(tmp_path):
    flash.stage(tmp_path / "flash")
    sent = bytearray()
    result = runner.run(flash=str(tmp_path / "flash"), seconds=1.2,
                        on_tx=lambda data, t_us: sent.extend(data))
    assert result.exit_code == 0, result.error
    hello = [m for m in decode_bytes(bytes(sent))[0] if m.kind == "hello"]
    assert hello and hello[0].fields["models"].keys() == {"force", "terrain"}


def test_the_cli_runs_a_staged_flash_and_board_main_alike(tmp_path):
    flash.stage(tmp_path / "flash")
    logs = []
    for args in (["--flash", tmp_path / "flash"], [REPO / "board" / "main.py"]):
        logs.append(tmp_path / ("serial%d.bin" % len(logs)))
        proc = cli(*args, "--seconds", "1.2", "--serial-log", logs[-1])
        assert proc.returncode == 0, proc.stderr
    first, second = ([m.fields for m in decode_bytes(log.read_bytes())[0] if m.kind == "hello"]
                     for log in logs)
    assert first and first == second                # same firmware, same models


def test_a_flash_that_cannot_be_run_is_one_line(tmp_path):
    proc = cli("--flash", tmp_path / "none")
    assert proc.returncode == 2
    assert proc.stderr == "error: --flash %s: no such folder\n" % (tmp_path / "none")
    proc = cli("--flash", tmp_path)
    assert proc.returncode == 2
    assert proc.stderr == "error: %s: no such script (the flash %s has no main.py)\n" % (
        tmp_path / "main.py", tmp_path)
    proc = cli()
    assert proc.returncode == 2 and proc.stderr == (
        "error: nothing to run: give a script or --flash DIR\n")


def test_a_stager_that_fails_names_the_script(tmp_path):
    main = tmp_path / "main.py"
    main.write_text("x = 1\n")

    def broken(dest):
        flash.stage(dest, board=tmp_path / "no_board")

    staging.register(str(main), broken)
    try:
        with pytest.raises(staging.FlashError, match="^%s$" % re.escape(
                "staging the flash of %s: %s: no main.py" % (main, tmp_path / "no_board"))):
            runner.run(str(main))
    finally:
        staging._STAGERS.pop(os.path.realpath(main))
