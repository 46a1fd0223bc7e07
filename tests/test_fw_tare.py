"""The tare (REQ_TARE) in the firmware's parts under the emulator: ``Reference.tare`` makes
the next still frames the reference (not the boot frames), the old one in use meanwhile,
``ForceEstimator.tare`` / ``reference_ready`` / ``reference_state``, a model without a
reference unchanged by a tare, and the take frame's device time (whole-array operations: the
per-pixel loop took 11.2 ms of the 23 ms frame). The take itself: tests/test_fw_take.py; no
allocation per frame once a retaken reference is complete: tests/test_fw_reference.py (with the
boot take); the whole firmware answering the request: tests/test_fw_tare_app.py."""
from pathlib import Path

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from host_emulator.profiles import NAMES as PROFILES

REPO = Path(__file__).resolve().parents[1]
BOARD = str(REPO / "board")


def _image(pixels):
    from host_emulator.openmv import image
    h, w = pixels.shape
    return image.Image(w, h, image.GRAYSCALE, buffer=bytearray(pixels.astype(np.uint8).tobytes()))


def _pixels(img):
    from host_emulator.openmv import image
    return image.pixels(img).astype(np.int32)


def _mean(frames):
    n = len(frames)
    return (np.sum(frames, axis=0) + n // 2) // n


@pytest.mark.parametrize("profile", list(PROFILES))
def test_after_a_tare_the_next_still_frames_are_the_reference_not_the_boot_frames(profile):
    dev = runtime.Device(profile)
    runtime.set_device(dev)
    ref_mod = boardlib.load("reference", flash=BOARD, device=dev)
    rng = np.random.default_rng(5)
    boot = rng.integers(20, 236, (30, 45)).astype(np.int32)
    swing = rng.integers(20, 236, (30, 45)).astype(np.int32)
    swing[:8] = rng.integers(210, 256, (8, 45))         # far from the boot frames there
    noise = rng.integers(-2, 3, (9, 30, 45))            # RMS < 2 DN: still frames
    boots = np.clip(boot + noise[:5], 0, 255)
    swings = np.clip(swing + noise, 0, 255)
    ref = ref_mod.Reference({"frames": 5, "offset": 128, "still": 4.0}, 45, 30)
    for k in range(4):
        assert np.all(_pixels(_run(ref, boots[k])) == 128)     # boot: the offset
    assert not ref.ready()
    _run(ref, boots[4])                 # the boot reference's 5th frame
    assert ref.ready()
    old = _mean(boots)
    ref.tare()
    assert not ref.ready()
    for k in range(9):
        got = _pixels(_run(ref, swings[k]))
        r = old if k < 4 else _mean(swings[:5])     # the old one until the take completes
        assert np.array_equal(got, np.clip(swings[k] - r + 128, 0, 255)), (profile, k)
        assert ref.ready() == (k >= 4)


def _run(ref, pixels):
    img = _image(pixels)
    ref.apply(img)
    return img


def test_a_tare_while_a_take_runs_changes_nothing():
    dev = runtime.Device("4.4")
    runtime.set_device(dev)
    ref_mod = boardlib.load("reference", flash=BOARD, device=dev)
    rng = np.random.default_rng(6)
    base = rng.integers(20, 236, (30, 45)).astype(np.int32)
    frames = base + rng.integers(-2, 3, (3, 30, 45))
    ref = ref_mod.Reference({"frames": 3, "offset": 128, "still": 4.0}, 45, 30)
    _run(ref, frames[0])
    _run(ref, frames[1])
    ref.tare()                          # the boot take runs: its two frames kept
    _run(ref, frames[2])
    assert ref.ready()
    assert np.array_equal(_pixels(_run(ref, base)), np.clip(base - _mean(frames) + 128, 0, 255))


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_a_taking_frame_fits_the_frame_with_room(profile):
    """Device time of the take frames of the 45x30 reference (K = 8, still frames), central
    costs: the old per-pixel loop took 11,201 / 11,295 us a frame on 4.4 / 5.0, whole-array
    operations 882 / 921 (the mean rebuilt every frame); the take of v2: the anchor 265 / 287,
    a checked frame 392 / 431, the last (check and mean) 1,198 / 1,275; the gain-matched check
    of v3 (two dots more on a checked frame, the anchor's own once): the anchor 391 / 412, a
    checked frame 565 / 590, the last 1,329 / 1,387."""
    dev = runtime.Device(profile)
    runtime.set_device(dev)
    board = boardlib.board(BOARD, dev)
    ref_mod = board.module("reference")
    ref = ref_mod.Reference({"frames": 8, "offset": 128, "still": 4.0}, 45, 30)
    rng = np.random.default_rng(0)
    base = rng.integers(20, 236, (30, 45))
    spent = []
    with boardlib.accounting(dev, board):
        for _ in range(10):
            img = _image(base + rng.integers(-2, 3, (30, 45)))     # still frames
            t0 = dev.now_us()
            ref.apply(img)
            spent.append(dev.now_us() - t0)
    assert ref.ready()
    taking, taken = spent[:8], spent[8:]
    assert max(taking[:7]) < 650, taking        # 565 / 590 us
    assert taking[7] < 1500, taking             # 1,329 / 1,387 us
    assert max(taken) < 100, taken              # two image operations


class _Echo:
    """A model that returns three of its input pixels (what reached it), scaled to 0..1."""

    def predict_image(self, img):
        from host_emulator.openmv import image
        p = image.pixels(img).astype(np.float64) / 255.0
        return [p[0, 0], p[15, 20], p[29, 44]]


def _frame(level, lower=None):
    """A flat frame; with ``lower``, its lower half at that level (a pattern, not a gain: two
    flat frames are one gain apart, still to the take's gain-matched check)."""
    from host_emulator.openmv import image
    px = np.full((160, 240), level, np.uint8)
    if lower is not None:
        px[80:] = lower
    return image.Image(240, 160, image.GRAYSCALE, buffer=bytearray(px.tobytes()))


def _contract(reference=True):
    c = {"input": {"resize": {"method": "nearest", "width": 45, "height": 30}},
         "output": {"scaling": {"min": [0, 0, 0], "max": [255, 255, 255]}}}
    if reference:
        c["input"]["reference"] = {"frames": 2, "offset": 128, "still": 4.0}
    return c


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_the_estimator_tare_retakes_its_reference(profile):
    dev = runtime.Device(profile)
    runtime.set_device(dev)
    force = boardlib.load("force", flash=BOARD, device=dev)
    est = force.ForceEstimator(_contract(), _Echo())
    assert est.reference_ready() is False
    for _ in range(2):                  # the boot reference: under load (level 150)
        assert tuple(est.estimate(_frame(150))) == (128, 128, 128)
    assert est.reference_ready() is True and est.reference_state() == 2     # REF_READY
    assert round(est.estimate(_frame(100))[0]) == 78          # 100 - 150 + 128
    assert est.tare() is True
    assert est.reference_ready() is False and est.reference_state() == 1   # REF_TAKING
    assert round(est.estimate(_frame(100))[0]) == 78          # the take's anchor: the old one
    assert round(est.estimate(_frame(120, 60))[0]) == 98      # moved: left out, the take waits
    assert est.reference_state() == 3                         # REF_WAITING
    assert est.tare() is True                                 # resumed
    assert tuple(est.estimate(_frame(101))) == (128, 128, 128)   # still: the new one at once
    assert est.reference_ready() is True
    assert round(est.estimate(_frame(110))[0]) == 137         # 110 - 101 + 128

def test_a_tare_without_a_reference_changes_nothing():
    dev = runtime.Device("4.4")
    runtime.set_device(dev)
    force = boardlib.load("force", flash=BOARD, device=dev)
    est = force.ForceEstimator(_contract(reference=False), _Echo())
    assert est.reference_ready() is None
    assert round(est.estimate(_frame(90))[0]) == 90
    assert est.tare() is False
    assert est.reference is None and est.reference_ready() is None
    assert est.reference_state() is None
    assert round(est.estimate(_frame(90))[0]) == 90



MP_TAKE = """
import json, image
from ulab import numpy as np
import reference
ref = reference.Reference({"frames": 3, "offset": 128, "still": 4.0}, 45, 30)
ready = []
for k in range(7):
    if k == 3:
        ref.tare()
    ref.apply(image.Image(45, 30, image.GRAYSCALE))
    ready.append(ref.ready())
u = np.zeros(4, dtype=np.uint8)
u[:] = np.array([0.5, 1.49, 2.5, 254.5])
print(json.dumps({"ready": ready, "round": [u[i] for i in range(4)]}))
"""


def test_the_real_interpreter_takes_and_retakes_the_reference(tmp_path):
    """board/lib/reference.py runs on the MicroPython unix port with the budget's stand-ins
    (their image operations keep no pixels, so only the flow and ulab's conversion of the
    float quotient into uint8, C round(), are checked here; the pixels: the emulator, above)."""
    from tests.helpers import run_board_micropython
    got = run_board_micropython(tmp_path, MP_TAKE, heap="1M")
    assert got["ready"] == [False, False, True, False, False, True, True]
    assert got["round"] == [1, 1, 3, 255]
