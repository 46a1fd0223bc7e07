"""The resampler alone: ``_resample.draw``/``resample`` called on numpy arrays (no Image, no
device, no profile) give the bytes of OpenMV's own ``imlib_draw_image`` pinned in
tests/data/imlib_resize_oracle.json (tools/imlib_oracle: draw.c at each tag compiled for the
host). tests/test_emu_resize_oracle.py checks the same pins through ``Image.scale`` and the
model-input path; this one shows the pixels come from the pure function."""
import hashlib
import json
import os

import numpy as np
import pytest

from host_emulator.openmv import _resample
from host_emulator.openmv._pixfmt import BLACK_BACKGROUND, GRAYSCALE
from tools.imlib_oracle import cases

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data",
                    "imlib_resize_oracle.json")

with open(DATA) as _f:
    PINNED = json.load(_f)["cases"]

# every case has one output for all the tags it runs on: the resampler has no profile
PARAMS = [pytest.param(case, PINNED[case["name"]][0], id=case["name"]) for case in cases.CASES]


def source(case):
    kind, w, h, seed = cases.INPUTS[case["input"]]
    return np.frombuffer(cases.pixels(kind, w, h, seed), np.uint8).reshape(h, w)


def call(case):
    """The resampler's arguments for a case, as the firmware computes them: scale/copy are
    ``py_image_to`` (float32 ``dst / roi`` scales, a floor(roi * scale) destination, hint
    plus BLACK_BACKGROUND); draw is the model-input draw at scale 1.0."""
    roi = tuple(case["roi"])
    dw, dh = case["dst"]
    if case["mode"] == "draw":
        return roi, np.float32(1.0), np.float32(1.0), case["hint"], dw, dh
    xs = np.float32(dw) / np.float32(roi[2])
    ys = np.float32(dh) / np.float32(roi[3])
    w = int(np.floor(np.float32(roi[2]) * xs))
    h = int(np.floor(np.float32(roi[3]) * ys))
    return roi, xs, ys, case["hint"] | BLACK_BACKGROUND, w, h


def test_the_cases_cover_every_method_and_both_modes():
    hints = {case["hint"] & 7 for case in cases.CASES}
    assert hints == {0, 1, 2, 4}                    # nearest, AREA, BILINEAR, BICUBIC
    assert {case["mode"] for case in cases.CASES} == {"scale", "copy", "draw"}
    assert all(len(PINNED[case["name"]]) == 1 for case in cases.CASES)


@pytest.mark.parametrize("case, pinned", PARAMS)
def test_draw_on_arrays_gives_imlib_draw_image_bytes(case, pinned):
    roi, xs, ys, hint, w, h = call(case)
    src = source(case)
    out = _resample.draw(src, GRAYSCALE, roi, xs, ys, hint, w, h, GRAYSCALE)
    assert [out.shape[1], out.shape[0]] == pinned["size"]
    assert out.dtype == np.uint8
    if "pixels" in pinned:
        want = np.frombuffer(bytes.fromhex(pinned["pixels"]), np.uint8).reshape(out.shape)
        bad = np.argwhere(out != want)
        assert not bad.size, "first differing pixel (x, y) = (%d, %d): %d, imlib %d" % (
            bad[0][1], bad[0][0], out[tuple(bad[0])], want[tuple(bad[0])])
    assert hashlib.sha256(out.tobytes()).hexdigest() == pinned["sha256"]


@pytest.mark.parametrize("case, pinned", PARAMS)
def test_resample_draws_the_whole_destination_and_leaves_the_source(case, pinned):
    roi, xs, ys, hint, w, h = call(case)
    src = source(case)
    before = src.copy()
    rows, cols, pix = _resample.resample(src, GRAYSCALE, roi, xs, ys, hint, w, h)
    assert pix.shape == (len(rows), len(cols)) and pix.dtype == np.uint8
    assert len(set(rows.tolist())) == len(rows) and set(rows.tolist()) <= set(range(h))
    assert len(set(cols.tolist())) == len(cols) and set(cols.tolist()) <= set(range(w))
    if case["mode"] != "draw":      # scale/copy fill their floor(roi * scale) destination
        assert (len(rows), len(cols)) == (h, w)
    # the model-input draw expands the ROI (SCALE_ASPECT_EXPAND) and centres it: what the
    # float32 floor leaves undrawn (97x61 -> 32x32: 31 rows) stays black
    out = np.zeros((h, w), np.uint8)
    out[rows[:, None], cols[None, :]] = pix
    assert hashlib.sha256(out.tobytes()).hexdigest() == pinned["sha256"]
    assert np.array_equal(src, before)
