"""The inference backend (board/lib/backend.py): which OpenMV generation and placement each
release gets, the supported releases at both ends of each range, and a model checked against
its sidecar (hash, input size) with one-line errors that name the file."""
import json
import os
import shutil

import pytest

from host_emulator import boardlib, runtime
from host_emulator.openmv import image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BOARD = os.path.join(ROOT, "board")
MODELS = os.path.join(ROOT, "models")
PIXELS = os.path.join(MODELS, "pixels")     # the pixel force model (45x30 image input)


def _flash(tmp_path, profile, pixels=False):
    """A flash with the firmware's lib and the shipped models (``pixels``: the force model of
    models/pixels instead of the shipped tile-flow one); backend and sidecar on it."""
    os.symlink(os.path.join(BOARD, "lib"), tmp_path / "lib")
    shutil.copytree(MODELS, tmp_path / "models",
                    ignore=shutil.ignore_patterns("reference", "pixels"))
    if pixels:
        for name in ("force.json", "force.tflite"):
            shutil.copy(os.path.join(PIXELS, name), tmp_path / "models" / name)
    dev = runtime.Device(profile)
    backend = boardlib.load("backend", flash=str(tmp_path), device=dev)
    side = boardlib.load("sidecar", flash=str(tmp_path), device=dev)
    return dev, backend, side


@pytest.mark.parametrize("pixels, inputs", [(True, 30 * 45), (False, 96)])
@pytest.mark.parametrize("profile, generation, to_fb", [
    ("4.4", "tf", True), ("4.6", "ml", True), ("5.0", "ml", False)])
def test_each_release_gets_its_generation_and_model_placement(tmp_path, profile, generation,
                                                              to_fb, pixels, inputs):
    # the pixel model (1,350 image inputs) and the shipped tile-flow one (96 features)
    dev, backend, side = _flash(tmp_path, profile, pixels)
    assert backend.GENERATION == generation and backend.LOAD_TO_FB is to_fb
    contract = side.read("models/force.json", "force")
    fb = dev.fb.used()
    model = backend.Model(contract)
    on_fb = dev.fb.used() - fb
    size = os.path.getsize(tmp_path / "models" / contract["model"])
    # up to 4.8.x the weights go to the frame buffer's fb_alloc stack, from 5.0 on the heap
    assert on_fb == (size if to_fb else 0)
    assert model.input_size == inputs and model.sha256 == contract["sha256"]


@pytest.mark.parametrize("version, supported", [
    ((4, 3, 99), False), ((4, 4, 0), True), ((4, 4, 2), True), ((4, 4, 3), False),
    ((4, 5, 2), False), ((4, 5, 5), False), ((4, 5, 6), True), ((4, 6, 20), True),
    ((4, 8, 99), True), ((4, 9, 0), False), ((4, 8, 100), False), ((5, 0, 0), True),
    ((5, 0, 99), True), ((5, 0, 100), False), ((5, 1, 0), False), ((6, 0, 0), False)])
def test_the_supported_releases_are_exactly_the_documented_ranges(version, supported):
    backend = boardlib.load("backend", flash=BOARD, device=runtime.Device("4.6"))
    want = None if supported else "firmware: OpenMV %d.%d.%d unsupported" % version
    assert backend.release_problem(version) == want


@pytest.mark.parametrize("profile", ["4.4", "4.6", "5.0"])
def test_the_running_release_is_supported(profile):
    backend = boardlib.load("backend", flash=BOARD, device=runtime.Device(profile))
    assert backend.release_problem() is None


@pytest.mark.parametrize("profile", ["4.4", "4.6"])
def test_a_model_that_is_not_the_sidecars_is_refused_by_name(tmp_path, profile):
    dev, backend, side = _flash(tmp_path, profile)
    contract = side.read("models/force.json", "force")
    with open(tmp_path / "models" / "force.tflite", "ab") as f:
        f.write(b"\0")
    with pytest.raises(backend.ModelError) as e:
        backend.Model(contract)
    digest = side.file_sha256("models/force.tflite")
    assert str(e.value) == "force.tflite: sha256 %s.. differs from sidecar" % digest[:8]
    os.remove(tmp_path / "models" / "force.tflite")
    with pytest.raises(backend.ModelError) as e:
        backend.Model(contract)
    assert str(e.value) == "force.tflite: missing"
    # a file that is no model at all, with the sidecar's hash made to match it
    (tmp_path / "models" / "force.tflite").write_bytes(b"not a flatbuffer" * 8)
    contract["sha256"] = side.file_sha256("models/force.tflite")
    with pytest.raises(backend.ModelError) as e:
        backend.Model(contract)
    assert str(e.value).startswith("force.tflite: load failed: ")


@pytest.mark.parametrize("profile", ["4.4", "4.6", "5.0"])
def test_a_sidecar_whose_input_size_is_not_the_models_is_refused(tmp_path, profile):
    dev, backend, side = _flash(tmp_path, profile, pixels=True)
    contract = side.read("models/force.json", "force")
    contract["input"]["shape"] = [1, 30, 44, 1]
    with pytest.raises(backend.ModelError) as e:
        backend.Model(contract)
    assert str(e.value) == "force.tflite: input has 1350 values, sidecar says 1320"


@pytest.mark.parametrize("profile", ["4.4", "4.6", "5.0"])
def test_a_tile_flow_sidecar_whose_input_size_is_not_the_models_is_refused(tmp_path, profile):
    # the shipped tile-flow model: 96 features, a sidecar that says 95
    dev, backend, side = _flash(tmp_path, profile)
    contract = side.read("models/force.json", "force")
    assert contract["input"]["kind"] == "tile_flow"
    contract["input"]["shape"] = [1, 95]
    with pytest.raises(backend.ModelError) as e:
        backend.Model(contract)
    assert str(e.value) == "force.tflite: input has 96 values, sidecar says 95"


@pytest.mark.parametrize("profile", ["4.6", "5.0"])
def test_an_image_of_another_size_is_refused_before_the_model_runs(tmp_path, profile):
    # the pixel path (the tile-flow model takes a vector, predict_vector)
    dev, backend, side = _flash(tmp_path, profile, pixels=True)
    model = backend.Model(side.read("models/force.json", "force"))
    with pytest.raises(backend.ModelError) as e:
        model.predict_image(image.Image(44, 30, image.GRAYSCALE))
    assert str(e.value) == "image 44x30 does not fill the 1350 model inputs"
    out = model.predict_image(image.Image(45, 30, image.GRAYSCALE))
    assert len(out) == 3 and model._img is None          # the frame is not kept


def _terrain_outputs(tmp_path, profile, values):
    dev, backend, side = _flash(tmp_path, profile)
    contract = side.read("models/terrain.json", "terrain")
    model = backend.Model(contract)
    assert (model._vec is not None) == (profile == "4.4")  # tf.regression's one buffer
    return [float(v) for v in model.predict_vector(values)]


def test_a_vector_gives_the_same_outputs_through_tf_and_ml(tmp_path):
    with open(os.path.join(MODELS, "terrain.json")) as f:
        n = json.load(f)["features"]["n_mfcc"]
    values = [((i * 7) % 5 - 2) * 0.75 for i in range(n)]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    tf_out = _terrain_outputs(tmp_path / "a", "4.4", values)
    ml_out = _terrain_outputs(tmp_path / "b", "4.6", values)
    assert len(tf_out) == len(ml_out) > 1
    assert tf_out == pytest.approx(ml_out, abs=1e-5)
