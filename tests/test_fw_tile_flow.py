"""The firmware's tile-flow force input (board/lib/tile_flow.py) against the independent numpy
reference (``tools/train/tile_flow.py`` ``prepare`` / ``single``, lk60 geometry: 60x40, 6x8
tiles, margin 2, ridge 1e-3) on the same 60x40 frames, on the emulated ulab of every profile;
the reference's integer mean; zero features while it is taken; the restart; the sidecar's
``input.kind`` checks (docs/model_contract.md)."""
import copy
import os

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from tools.train import tile_flow as numpy_flow
from tests.test_fw_sidecar_fields import _DROP, _set
from tools.virtual_paw.camera import Camera

BOARD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "board")
PROFILES = ("4.4", "4.6", "5.0")
SPEC = {"kind": "tile_flow", "shape": [1, 96], "dtype": "float32",
        "resize": {"method": "area", "width": 60, "height": 40},
        "tile_flow": {"tiles": [6, 8], "margin": 2, "ridge": 0.001},
        "reference": {"frames": 8}}


def _board(name, profile):
    return boardlib.load(name, flash=BOARD, device=runtime.Device(profile))


def area60(frame, profile="4.4"):
    """The firmware's resize (``force.shrink``: OpenMV's area-average ``Image.scale``, emulated)
    of a 240x160 frame to 60x40, as uint8 (40, 60)."""
    from host_emulator.openmv import image
    force = _board("force", profile)
    img = image.Image(240, 160, image.GRAYSCALE, buffer=bytearray(frame.tobytes()))
    img = force.shrink(img, 60, 40, area=True)
    return np.frombuffer(bytes(img.bytearray()), np.uint8).reshape(40, 60).copy()


def numpy_features(ref, frame):
    prep = numpy_flow.prepare(ref, tiles=(6, 8), margin=2)
    return numpy_flow.features(*numpy_flow.single(frame, prep))


def board_features(flow, frame):
    return np.array(flow.compute(frame.tobytes()).tolist())


@pytest.fixture(scope="module")
def camera():
    return Camera(0)


@pytest.fixture(scope="module")
def unloaded(camera):
    return camera.render(rng=np.random.default_rng(1))


def _close(got, want):
    # every value up to the 2x2 solve is an exact integer on both sides; the solve is float32
    # on the board, float64 in numpy
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("shift", [(4, 0), (0, 4), (-4, 0), (0, -4), (2, 0), (0, -2)])
def test_a_known_shift_of_a_virtual_paw_frame_gives_the_numpy_features(profile, shift,
                                                                        unloaded):
    # shifted by whole pixels at 240x160 (a quarter of that at 60x40); np.roll's wrap stays
    # in the margin (2 px at 60x40 = 8 px)
    moved = np.roll(unloaded, (shift[1], shift[0]), axis=(0, 1))
    ref, frame = area60(unloaded, profile), area60(moved, profile)
    flow = _board("tile_flow", profile).TileFlow(SPEC)
    flow.set_reference(ref.tobytes())
    got = board_features(flow, frame)
    _close(got, numpy_features(ref, frame))
    # a whole pixel at 60x40 comes out as one (half a pixel overshoots: one linear step on
    # small dots), with its axis and sign
    for d, want in zip((np.median(got[:48]), np.median(got[48:])), shift):
        if want == 0:
            assert abs(d) < 0.05
        elif abs(want) == 4:
            assert d == pytest.approx(want / 4, abs=0.1)
        else:
            assert 0.4 < d / (want / 4) < 2.0


@pytest.mark.parametrize("profile", PROFILES)
def test_loaded_rendered_frames_against_a_k_frame_reference_give_the_numpy_features(profile,
                                                                                     camera):
    rng = np.random.default_rng(7)
    refs = [area60(camera.render(rng=rng), profile) for _ in range(8)]
    mean = ((np.sum(np.array(refs, np.int64), axis=0) + 4) // 8).astype(np.uint8)
    flow = _board("tile_flow", profile).TileFlow(SPEC)
    for i, r in enumerate(refs):
        assert flow.ready() is False
        assert flow.add(r.tobytes()) is (i == 7)
    for load in [(20.0, 10.0, 60.0, 5.0, 5.0, 0.0), (-40.0, 25.0, 120.0, 0.0, 0.0, 0.0),
                 (0.0, -30.0, 30.0, -5.0, 3.0, 2.0)]:
        frame = area60(camera.render(*load, rng=rng), profile)
        got = board_features(flow, frame)
        want = numpy_features(mean, frame)
        assert np.max(np.abs(want)) > 0.2         # a load that moves the dots
        _close(got, want)


@pytest.mark.parametrize("k", [1, 3, 6, 8, 64])
def test_the_reference_is_the_rounded_integer_mean_of_k_frames(k):
    rng = np.random.default_rng(k)
    frames = rng.integers(0, 256, (k, 40, 60)).astype(np.uint8)
    frames[:, 0, :] = 255                        # the largest sums
    frames[:, 1, :10] = np.arange(10)            # low ones
    flow = _board("tile_flow", "4.4").TileFlow(dict(SPEC, reference={"frames": k}))
    for f in frames:
        flow.add(f.tobytes())
    want = (frames.astype(np.int64).sum(axis=0) + k // 2) // k
    got = np.array(flow._acc.tolist())
    assert np.array_equal(got, want)


def test_features_are_zero_while_the_reference_is_taken_and_restart_retakes_it(unloaded,
                                                                               camera):
    flow = _board("tile_flow", "4.4").TileFlow(dict(SPEC, reference={"frames": 3}))
    ref = area60(unloaded)
    loaded = area60(camera.render(30.0, 0.0, 80.0, rng=np.random.default_rng(3)))
    assert not flow.ready()
    assert not np.any(board_features(flow, loaded))       # no reference: zero
    for i in range(3):
        flow.step(_u8(ref))
        assert flow.ready() is (i == 2)
        assert not np.any(np.array(flow.vector.tolist()))  # the reference frames: zero
    flow.step(_u8(loaded))
    first = np.array(flow.vector.tolist())
    _close(first, numpy_features(ref, loaded))
    flow.restart()
    assert not flow.ready() and not np.any(np.array(flow.vector.tolist()))
    for _ in range(3):
        flow.step(_u8(loaded))                 # retaken under the load: now its reference
    flow.step(_u8(loaded))
    assert np.max(np.abs(np.array(flow.vector.tolist()))) < 1e-4


def _u8(frame):
    from host_emulator.openmv.ulab import numpy as unp
    return unp.frombuffer(bytearray(frame.tobytes()), dtype=unp.uint8)


# the sidecar --------------------------------------------------------------------------

FORCE = {
    "contract": 1, "task": "force", "model": "force.tflite", "sha256": "0123456789abcdef" * 4,
    "input": copy.deepcopy(SPEC),
    "output": {"names": ["fx", "fy", "fz"], "units": "N",
               "scaling": {"min": [-66.0, -92.0, 2.0], "max": [75.0, 80.0, 133.0]}},
    "provenance": {},
}


@pytest.fixture(scope="module")
def side():
    return _board("sidecar", "4.4")


def _check(side, edits):
    c = copy.deepcopy(FORCE)
    for path, value in edits:
        _set(c, path, value)
    try:
        side.check(c, "force", "force.json")
    except side.SidecarError as e:
        return str(e)
    return None


def test_a_tile_flow_sidecar_is_accepted_without_pixel_scale(side):
    assert _check(side, []) is None
    assert _check(side, [("input.reference.offset", 7)]) is None     # not used: ignored


@pytest.mark.parametrize("edits, error", [
    ([("input.kind", "flow")], "input.kind='flow', needs pixels|tile_flow"),
    ([("input.kind", 1)], "input.kind=1, needs pixels|tile_flow"),
    ([("input.reference", _DROP)], "missing input.reference"),
    ([("input.reference", 8)], "input.reference must be an object"),
    ([("input.reference.frames", 0)], "input.reference.frames must be an integer in 1..64"),
    ([("input.reference.frames", 65)], "input.reference.frames must be an integer in 1..64"),
    ([("input.tile_flow", _DROP)], "missing input.tile_flow"),
    ([("input.tile_flow", [6, 8])], "input.tile_flow must be an object"),
    ([("input.tile_flow.tiles", [6])], "input.tile_flow.tiles must be [rows, cols]"),
    ([("input.tile_flow.tiles", [6, 0])], "input.tile_flow.tiles must be 2 integers in 1..16"),
    ([("input.tile_flow.tiles", [6, True])],
     "input.tile_flow.tiles must be 2 integers in 1..16"),
    ([("input.tile_flow.tiles", [12, 8]), ("input.shape", [1, 192])],
     "input.tile_flow: tiles of 7x3 px, need 4..32"),
    ([("input.tile_flow.margin", 0)], "input.tile_flow.margin must be an integer in 1..16"),
    ([("input.tile_flow.margin", _DROP)], "missing input.tile_flow.margin"),
    ([("input.tile_flow.ridge", 0)], "input.tile_flow.ridge must be in (0, 1]"),
    ([("input.tile_flow.ridge", float("nan"))],
     "input.tile_flow.ridge must be a finite number"),
    ([("input.shape", [1, 48])], "input.shape must be [1, 96] (input.tile_flow.tiles)"),
    ([("input.shape", [1, 40, 60, 1])], "input.shape must be [1, 96] (input.tile_flow.tiles)"),
    ([("input.resize.width", 240), ("input.resize.height", 160)],
     "input.resize 240x160, tile_flow takes <= 9600 px"),
])
def test_a_bad_tile_flow_field_is_one_line_naming_file_and_field(side, edits, error):
    assert _check(side, edits) == "force.json: " + error


def test_kind_pixels_is_todays_model_and_still_needs_its_fields(side):
    c = [("input", {"kind": "pixels", "shape": [1, 30, 45, 1], "dtype": "float32",
                    "pixel_scale": "x/255",
                    "resize": {"method": "nearest", "width": 45, "height": 30}})]
    assert _check(side, c) is None
    c[0][1].pop("pixel_scale")
    assert _check(side, c) == "force.json: missing input.pixel_scale"
    c[0][1]["pixel_scale"] = "x/255"
    c[0][1]["shape"] = [1, 96]
    assert _check(side, c) == "force.json: input.shape must be [1, 30, 45, 1] (input.resize)"
