"""Firmware configuration, model sidecars and fault bookkeeping (board code via boardlib)."""
import copy
import json
import os
from pathlib import Path

import pytest

from host_emulator import boardlib, runtime

REPO = Path(__file__).resolve().parents[1]
BOARD = str(REPO / "board")
SHARED = REPO.parent / "shared"


def _board(name):
    return boardlib.load(name, flash=BOARD, device=runtime.Device("4.4"))


def test_defaults_without_a_file(tmp_path):
    cfg_mod = _board("paw_config")
    cfg, problem = cfg_mod.load(str(tmp_path / "absent.json"))
    assert problem is None
    assert cfg == cfg_mod.DEFAULTS and cfg is not cfg_mod.DEFAULTS
    assert cfg["mode"] == "run" and cfg["link"] == "usb"
    assert cfg["tasks"] == {"force": True, "terrain": True}


def test_valid_entries_override_and_bad_ones_keep_their_default():
    cfg_mod = _board("paw_config")
    text = json.dumps({"link": "uart", "uart": {"baud": 115200},
                       "detector": {"ratio": "high", "refractory_ms": 250},
                       "tasks": {"terrain": False}, "collect": {"frame": "quarter"},
                       "detectr": {}})
    cfg, problem = cfg_mod.parse(text)
    assert cfg["link"] == "uart" and cfg["uart"] == {"id": 4, "baud": 115200}
    assert cfg["detector"]["refractory_ms"] == 250
    assert cfg["detector"]["ratio"] == cfg_mod.DEFAULTS["detector"]["ratio"]
    assert cfg["tasks"] == {"force": True, "terrain": False}
    assert cfg["collect"]["frame"] == "full"
    assert "detector.ratio must be a number" in problem
    assert "collect.frame must be one of full|half" in problem
    assert "unknown key detectr" in problem


def test_uart_id_may_be_a_number_or_lp1():
    cfg_mod = _board("paw_config")
    assert cfg_mod.parse('{"uart": {"id": "LP1"}}') == (dict(cfg_mod.DEFAULTS, uart={
        "id": "LP1", "baud": 921600}), None)
    cfg, problem = cfg_mod.parse('{"uart": {"id": "LP2"}}')
    assert cfg["uart"]["id"] == 4 and "uart.id must be a number" in problem


@pytest.mark.parametrize("text, why", [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "top level must be an object"),
    ('{"status_ms": 0}', "status_ms must be in 100..10000"),
    ('{"uart": {"id": 1.5}}', "uart.id must be an integer"),
    ('{"tasks": {"force": 1}}', "tasks.force must be true or false"),
    ('{"tasks": true}', "tasks must be an object"),
])
def test_malformed_config_is_reported_and_defaults_apply(text, why):
    cfg_mod = _board("paw_config")
    cfg, problem = cfg_mod.parse(text)
    assert problem.startswith("config.json: ") and why in problem
    assert cfg == cfg_mod.DEFAULTS


def _flash_with(tmp_path, name, contract, model_bytes=None):
    models = tmp_path / "models"
    models.mkdir(exist_ok=True)
    (models / name).write_text(json.dumps(contract))
    if model_bytes is not None:
        (models / contract["model"]).write_bytes(model_bytes)
    return "models/" + name         # relative: the cwd is the flash root on every release


def _reference(task):
    return json.loads((REPO / "models" / "reference" / (task + ".json")).read_text())


def test_reference_force_sidecar_is_accepted_and_names_its_model(tmp_path):
    side = _board("sidecar")
    contract = _reference("force")
    side.check(contract, "force", "force.json")
    assert contract["input"]["resize"] == {"method": "nearest", "width": 45, "height": 30}


def test_reference_terrain_sidecar_is_rejected_with_the_reason():
    side = _board("sidecar")
    with pytest.raises(side.SidecarError,
                       match=r"terrain.json: features.sample_rate=22050, needs 16000"):
        side.check(_reference("terrain"), "terrain", "terrain.json")


@pytest.mark.parametrize("edit, message", [
    (lambda c: c.pop("sha256"), "force.json: missing sha256"),
    (lambda c: c["input"]["resize"].update(method="bicubic"),
     "input.resize.method='bicubic', needs nearest"),
    (lambda c: c["input"]["resize"].update(width=0),
     "input.resize.width must be an integer in 1..240"),
    (lambda c: c["output"]["scaling"].update(max=[1, 2]),
     "output.scaling.max must be a list of 3 numbers"),
    (lambda c: c.update(task="terrain"), "task='terrain', needs force"),
    (lambda c: c.update(contract=2), "contract=2, needs 1"),
])
def test_force_sidecar_problems_name_the_field(edit, message):
    side = _board("sidecar")
    contract = copy.deepcopy(_reference("force"))
    edit(contract)
    with pytest.raises(side.SidecarError) as err:
        side.check(contract, "force", "force.json")
    assert message in str(err.value)


def test_terrain_features_are_checked():
    side = _board("sidecar")
    mfcc = _board("mfcc")
    contract = _reference("terrain")
    contract["features"] = dict(mfcc.DEFAULTS, mel="htk-linear-hz", log="10log10", dct="ortho",
                                standardise={"mean": [0.0] * 13, "std": [1.0] * 13})
    side.check(contract, "terrain", "terrain.json")
    contract["features"]["standardise"]["std"][4] = 0
    with pytest.raises(side.SidecarError, match="standardise.std has a zero"):
        side.check(contract, "terrain", "terrain.json")
    contract["features"]["standardise"]["std"] = [1.0] * 12
    with pytest.raises(side.SidecarError, match="standardise.std must be a list of 13 numbers"):
        side.check(contract, "terrain", "terrain.json")


def test_read_resolves_the_model_beside_the_sidecar_and_reports_bad_files(tmp_path):
    os.symlink(os.path.join(BOARD, "lib"), tmp_path / "lib")     # a flash with the firmware
    side = boardlib.load("sidecar", flash=str(tmp_path), device=runtime.Device("4.4"))
    path = _flash_with(tmp_path, "force.json", _reference("force"))
    assert side.read(path, "force")["model_path"] == "models/Model_30x45_0.tflite"
    (tmp_path / "models" / "bad.json").write_text("{")
    with pytest.raises(side.SidecarError, match="bad.json: not valid JSON"):
        side.read("models/bad.json", "force")
    with pytest.raises(side.SidecarError, match="gone.json: missing"):
        side.read("models/gone.json", "force")


def test_sha256_of_the_published_model_matches_its_sidecar():
    path = SHARED / "reference_models" / "trace_paw" / "Model_30x45_0.tflite"
    if not path.exists():
        pytest.skip("../shared/reference_models is absent")
    import hashlib
    assert hashlib.sha256(path.read_bytes()).hexdigest() == _reference("force")["sha256"]


def test_faults_keep_bits_and_newest_text_first():
    F = _board("faults")
    f = F.Faults()
    f.set(F.CONFIG, "config.json: not valid JSON")
    f.set(F.CAMERA, "camera: RuntimeError timeout")
    assert f.bits == F.CONFIG | F.CAMERA
    assert f.text().startswith("camera: RuntimeError timeout; config.json")
    assert len(f.text(20)) == 20
    f.clear(F.CAMERA)
    assert f.bits == F.CONFIG and f.text() == "config.json: not valid JSON"
