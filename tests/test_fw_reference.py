"""The reference frame of the unloaded sole (board/lib/reference.py) under the emulator.

The firmware's in-place difference (two saturating image operations on images made at boot)
must equal the host function training uses (tools/train/reference.py) pixel for pixel, on every
profile, once the reference is taken (before: the offset, a zero difference); the sidecar field
is checked with one-line errors; ForceEstimator applies it before the model.
"""
import copy
import json
from pathlib import Path

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from host_emulator.profiles import NAMES as PROFILES
from tools.train import reference as host_ref

REPO = Path(__file__).resolve().parents[1]
BOARD = str(REPO / "board")


def _image(device, pixels):
    from host_emulator.openmv import image
    h, w = pixels.shape
    return image.Image(w, h, image.GRAYSCALE, buffer=bytearray(pixels.astype(np.uint8).tobytes()))


@pytest.mark.parametrize("profile", list(PROFILES))
def test_difference_equals_the_host_function_after_capture_and_is_the_offset_during(profile):
    from host_emulator.openmv import image
    dev = runtime.Device(profile)
    ref_mod = boardlib.load("reference", flash=BOARD, device=dev)
    rng = np.random.default_rng(1)
    # bright and dark references, differences beyond +-128 (clamped) included; any frame is
    # still under still = 255 (the take's check: tests/test_fw_take.py)
    frames = rng.integers(0, 256, (7, 30, 45)).astype(np.int32)
    frames[:4, :10] = rng.integers(200, 256, (4, 10, 45))
    frames[:4, 10:20] = rng.integers(0, 40, (4, 10, 45))
    ref = ref_mod.Reference({"frames": 4, "offset": 128, "still": 255}, 45, 30)
    mean = (frames[:4].sum(axis=0) + 2) // 4
    for k in range(7):
        img = _image(dev, frames[k])
        out = ref.apply(img)
        assert out is img
        got = image.pixels(img).astype(np.int32)
        # before the boot take completes: the offset (zero difference); its last frame and
        # after: the difference from the mean of the four
        want = np.clip(frames[k] - mean + 128, 0, 255) if k >= 3 else np.full_like(got, 128)
        assert np.array_equal(got, want), (profile, k)
        assert ref.ready() == (k >= 3)
    x = frames[4:] * np.float32(1 / 255.0)
    host = host_ref.apply(x.astype(np.float32),
                          host_ref.from_inputs((frames[:4] / 255.0).astype(np.float32)))
    assert np.array_equal(host_ref.to_pixels(host), np.clip(frames[4:] - mean + 128, 0, 255))


def test_zero_difference_is_the_offset():
    dev = runtime.Device("4.4")
    ref_mod = boardlib.load("reference", flash=BOARD, device=dev)
    from host_emulator.openmv import image
    frame = np.random.default_rng(2).integers(0, 256, (30, 45))
    ref = ref_mod.Reference({"frames": 1, "offset": 128}, 45, 30)
    ref.apply(_image(dev, frame))
    img = _image(dev, frame)
    ref.apply(img)
    assert np.all(image.pixels(img) == 128)


def test_a_frame_of_another_size_is_refused_with_the_sizes():
    dev = runtime.Device("4.4")
    ref_mod = boardlib.load("reference", flash=BOARD, device=dev)
    ref = ref_mod.Reference({"frames": 2, "offset": 128}, 45, 30)
    with pytest.raises(ValueError, match="reference: frame 40x30, wanted 45x30"):
        ref.apply(_image(dev, np.zeros((30, 40))))


def _force_sidecar():
    return json.loads((REPO / "models" / "reference" / "force.json").read_text())


@pytest.mark.parametrize("value, message", [
    ([8], "force.json: input.reference must be an object"),
    ({"offset": 128}, "force.json: missing input.reference.frames"),
    ({"frames": 0, "offset": 128},
     "force.json: input.reference.frames must be an integer in 1..64"),
    ({"frames": 65, "offset": 128},
     "force.json: input.reference.frames must be an integer in 1..64"),
    ({"frames": 8, "offset": 100}, "force.json: input.reference.offset=100, needs 128"),
    ({"frames": 8}, "force.json: missing input.reference.offset"),
])
def test_sidecar_reference_field_errors_name_the_field(value, message):
    side = boardlib.load("sidecar", flash=BOARD, device=runtime.Device("4.4"))
    contract = copy.deepcopy(_force_sidecar())
    contract["input"]["reference"] = value
    with pytest.raises(side.SidecarError) as e:
        side.check(contract, "force", "force.json")
    assert str(e.value) == message


def test_sidecar_with_a_reference_is_accepted():
    side = boardlib.load("sidecar", flash=BOARD, device=runtime.Device("4.4"))
    contract = _force_sidecar()
    contract["input"]["reference"] = host_ref.spec()
    side.check(contract, "force", "force.json")


class _Echo:
    """A model that returns three of its input pixels (what reached it), scaled to 0..1."""

    def predict_image(self, img):
        from host_emulator.openmv import image
        p = image.pixels(img).astype(np.float64) / 255.0
        return [p[0, 0], p[15, 20], p[29, 44]]


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_force_estimator_feeds_the_model_the_difference(profile):
    dev = runtime.Device(profile)
    force = boardlib.load("force", flash=BOARD, device=dev)
    from host_emulator.openmv import image
    contract = {"input": {"resize": {"method": "nearest", "width": 45, "height": 30},
                          "reference": {"frames": 1, "offset": 128}},
                "output": {"scaling": {"min": [0, 0, 0], "max": [255, 255, 255]}}}
    est = force.ForceEstimator(contract, _Echo())
    rest = np.full((160, 240), 90, np.uint8)
    rest_img = image.Image(240, 160, image.GRAYSCALE, buffer=bytearray(rest.tobytes()))
    assert tuple(est.estimate(rest_img)) == (128, 128, 128)
    loaded = rest.copy()
    loaded[:, :] = 100
    fx, fy, fz = est.estimate(image.Image(240, 160, image.GRAYSCALE,
                                          buffer=bytearray(loaded.tobytes())))
    assert (round(fx), round(fy), round(fz)) == (138, 138, 138)
    contract["input"].pop("reference")
    plain = force.ForceEstimator(contract, _Echo())
    assert plain.reference is None
    fx, _, _ = plain.estimate(image.Image(240, 160, image.GRAYSCALE,
                                          buffer=bytearray(loaded.tobytes())))
    assert round(fx) == 100


@pytest.mark.parametrize("retaken", [False, True], ids=["taken", "retaken"])
@pytest.mark.parametrize("profile", list(PROFILES))
def test_nothing_is_allocated_per_frame_once_the_reference_is_complete(profile, retaken):
    """Once the boot take, or a second take a tare (REQ_TARE) began on a complete reference,
    is complete. ``apply`` changes the frame in place, so the next frame is not the one before:
    still = 255 lets every frame in (under the default, the second frame left the boot take
    waiting, and the test measured a waiting take)."""
    dev = runtime.Device(profile)
    runtime.set_device(dev)
    ref_mod = boardlib.load("reference", flash=BOARD, device=dev)
    ref = ref_mod.Reference({"frames": 2, "offset": 128, "still": 255}, 45, 30)
    img = _image(dev, np.full((30, 45), 77))
    for _ in range(2):
        ref.apply(img)
    assert ref.ready()
    if retaken:
        ref.tare()
        assert not ref.ready()
        for _ in range(2):
            ref.apply(img)
        assert ref.ready()
    before = dev.heap.used
    for _ in range(50):
        ref.apply(img)
    assert dev.heap.used == before
