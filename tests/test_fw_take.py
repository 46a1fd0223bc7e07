"""The take of a force reference (board/lib/take.py; tare v2, /work/notes/tare_design.md,
docs/protocol.md "Tare") under the emulated ulab of every profile: still frames added, a moved
frame left out and the take waiting, a tare resuming it, a start-over on a moved first frame
after the resume, a tare while one runs changing nothing; the threshold as the RMS difference
to the anchor at the frame's gain (the residual off its projection on the anchor: a frame of
the anchor times 1.03 is still, one with a dot moved is not); the old reference in use while
a take runs or waits (tile flow and pixels); zero features before the boot take completes; no
allocation per take frame; the sidecar's ``input.reference.still``."""
import copy
import os

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from tests.test_fw_sidecar_fields import FORCE as PIXEL_FORCE
from tests.test_fw_tile_flow import SPEC, area60, numpy_features
from tools.virtual_paw.camera import Camera

BOARD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "board")
PROFILES = ("4.4", "4.6", "5.0")
TAKING, READY, WAITING = 1, 2, 3        # protocol.REF_*


def _dev(profile):
    dev = runtime.Device(profile)
    runtime.set_device(dev)
    return dev


def _u8(frame):
    from host_emulator.openmv.ulab import numpy as unp
    return unp.frombuffer(bytearray(np.asarray(frame, np.uint8).tobytes()), dtype=unp.uint8)


def _sums(t):
    return np.array(t.sums.tolist(), np.int64)


def _frames(n, size=600, seed=0, noise=2):
    """A base pattern and ``n`` frames of it with +-``noise`` DN (RMS below ``noise``)."""
    rng = np.random.default_rng(seed)
    base = rng.integers(10, 246, size)
    return base, [base + rng.integers(-noise, noise + 1, size) for _ in range(n)]


@pytest.mark.parametrize("profile", PROFILES)
def test_still_frames_are_added_and_a_moved_frame_is_not_and_the_take_waits(profile):
    take = boardlib.load("take", flash=BOARD, device=_dev(profile))
    t = take.Take({"frames": 4}, 600)
    assert (t.state, t.n) == (TAKING, 0)
    base, still = _frames(3, seed=1)
    assert t.offer(_u8(base)) is False and t.n == 1             # the anchor
    assert t.offer(_u8(still[0])) is False and t.n == 2
    moved = np.roll(base, 7)
    assert t.offer(_u8(moved)) is False
    assert (t.state, t.n) == (WAITING, 2)
    assert np.array_equal(_sums(t), base + still[0])            # the moved frame: left out
    t.request()                                                 # resumed: still -> added
    assert t.state == TAKING
    assert t.offer(_u8(still[1])) is False and t.n == 3
    assert t.offer(_u8(still[2])) is True
    assert (t.state, t.n) == (READY, 4)
    assert np.array_equal(_sums(t), base + still[0] + still[1] + still[2])


@pytest.mark.parametrize("profile", PROFILES)
def test_a_moved_first_frame_after_the_resume_starts_the_take_over(profile):
    take = boardlib.load("take", flash=BOARD, device=_dev(profile))
    t = take.Take({"frames": 3, "still": 4.0}, 600)
    base, still = _frames(1, seed=2)
    t.offer(_u8(base))
    t.offer(_u8(still[0]))
    t.offer(_u8(np.roll(base, 5)))
    assert (t.state, t.n) == (WAITING, 2)
    t.request()
    other, others = _frames(2, seed=3)                  # the foot unloaded now: a new anchor
    assert t.offer(_u8(other)) is False
    assert (t.state, t.n) == (TAKING, 1)
    assert np.array_equal(np.array(t.anchor.tolist()), other)
    assert np.array_equal(_sums(t), other)
    assert t.offer(_u8(others[0])) is False and t.n == 2
    t.offer(_u8(base))                                  # the old anchor: moved against this one
    assert (t.state, t.n) == (WAITING, 2)               # (not a start-over: no resume pending)
    t.request()
    assert t.offer(_u8(others[1])) is True
    assert np.array_equal(_sums(t), other + others[0] + others[1])


def test_a_tare_while_a_take_runs_changes_nothing_and_one_begins_a_take_when_none_runs():
    take = boardlib.load("take", flash=BOARD, device=_dev("4.4"))
    t = take.Take({"frames": 2}, 600)
    base, still = _frames(3, seed=4)
    t.offer(_u8(base))
    t.request()
    assert (t.state, t.n, t.resumed) == (TAKING, 1, False)
    assert t.offer(_u8(still[0])) is True and t.state == READY
    t.request()                                         # a new take: its next frame the anchor
    assert (t.state, t.n) == (TAKING, 0)
    moved = np.roll(base, 9)
    assert t.offer(_u8(moved)) is False and t.n == 1
    assert np.array_equal(np.array(t.anchor.tolist()), moved)


@pytest.mark.parametrize("profile", PROFILES)
def test_a_frame_is_still_up_to_an_rms_residual_of_still_dn(profile):
    """A difference orthogonal to the anchor (pairs of equal anchor pixels, one up and one
    down) has no gain part: its RMS is the residual's, still up to ``still`` DN exactly."""
    take = boardlib.load("take", flash=BOARD, device=_dev(profile))
    side = boardlib.load("sidecar", flash=BOARD, device=runtime.Device(profile))
    n = 600
    base = np.repeat(np.random.default_rng(5).integers(0, 256, n // 2), 2)
    sign = np.where(np.arange(n) % 2, 1, -1)
    for still, spec in ((side.STILL_DEFAULT, {"frames": 2}), (2.5, {"frames": 2, "still": 2.5}),
                        (6, {"frames": 2, "still": 6}), (10, {"frames": 2, "still": 10})):
        d = int(still)
        anchor = np.clip(base, d + 2, 253 - d)          # +-(d + 1) stays in 0..255
        t = take.Take(spec, n)
        t.offer(_u8(anchor))
        at = anchor + sign * d                      # residual RMS d: at an integer threshold
        over = at.copy()
        over[0] += sign[0]                          # one pixel a DN further: just over
        if d == still:
            assert t.still(_u8(at)) is True, still
            assert t.still(_u8(over)) is False, still
        else:                                       # RMS d still, RMS d + 1 not
            assert t.still(_u8(at)) is True, still
            assert t.still(_u8(anchor + sign * (d + 1))) is False, still
    t = take.Take({"frames": 2}, n)                 # a black anchor: no gain to match
    t.offer(_u8(np.zeros(n)))
    assert t.still(_u8(np.full(n, 255))) is False
    t.offer(_u8(np.full(n, 255)))
    assert t.state == WAITING


@pytest.mark.parametrize("profile", PROFILES)
def test_the_frame_gain_does_not_count_and_a_moved_dot_does(profile, renders):
    """The measure the firmware uses (the anchor scaled to the frame's gain): an unloaded
    render at 60x40 times 1.03 or over 1.03 (a ~1-sigma exposure step of the virtual camera
    between two frames, rounded to DN) is still at the shipped threshold; the same frame with
    one dot's 5x5 pixels moved by one column is not, though its plain RMS difference (3.5 DN)
    is hardly more than the gain step's (2.9 DN): the gain-matched residuals are 0.29 and
    3.49 DN."""
    take = boardlib.load("take", flash=BOARD, device=_dev(profile))
    side = boardlib.load("sidecar", flash=BOARD, device=runtime.Device(profile))
    u0 = renders["unloaded"][0].astype(np.int64)
    t = take.Take({"frames": 3}, u0.size)
    t.offer(_u8(u0.ravel()))
    brighter = np.clip(np.rint(u0 * 1.03), 0, 255)
    darker = np.rint(u0 / 1.03)
    plain = float(np.sqrt(np.mean((brighter - u0) ** 2)))
    assert plain > side.STILL_DEFAULT                        # the plain difference: over it
    assert t.still(_u8(brighter.ravel())) is True
    assert t.still(_u8(darker.ravel())) is True
    # one dot: the brightest pixel's 5x5 patch, moved one column right
    r, c = np.unravel_index(np.argmax(u0[3:-3, 3:-3]), (u0.shape[0] - 6, u0.shape[1] - 6))
    r, c = r + 3, c + 3
    moved = u0.copy()
    moved[r - 2:r + 3, c - 1:c + 4] = u0[r - 2:r + 3, c - 2:c + 3]
    assert float(np.sqrt(np.mean((moved - u0) ** 2))) < 1.5 * plain
    assert t.still(_u8(moved.ravel())) is False
    assert t.still(_u8(np.clip(np.rint(moved * 1.03), 0, 255).ravel())) is False
    assert t.offer(_u8(brighter.ravel())) is False and t.n == 2          # added
    assert t.offer(_u8(moved.ravel())) is False and t.state == WAITING   # left out


@pytest.mark.parametrize("profile", PROFILES)
def test_the_check_borrows_a_work_buffer_and_leaves_its_bytes_zero(profile):
    """The tile flow lends its (36, 56) float work buffer to the check (heap: the take holds
    only its sums and anchor, 3 B a pixel); the check leaves the bytes it used at 0.0 (int16
    differences read as float32 can be NaN, and the lender clears a buffer by ``p -= p``)."""
    dev = _dev(profile)
    take = boardlib.load("take", flash=BOARD, device=dev)
    from host_emulator.openmv.ulab import numpy as unp
    work = unp.zeros((36, 56))
    work += 1.5
    before = dev.heap.used
    t = take.Take({"frames": 4}, 2400, work)
    lent = dev.heap.used - before
    own = take.Take({"frames": 4}, 2400)
    assert dev.heap.used - before - lent - lent >= 2 * 2400       # its own difference buffer
    assert 3 * 2400 <= lent < 3 * 2400 + 400
    base, frames = _frames(1, size=2400, seed=9)
    for x in (t, own):
        x.offer(_u8(base))
        assert x.offer(_u8(np.roll(base, 3))) is False and x.state == WAITING
    got = np.array(work.tolist())
    assert np.all(got.ravel()[:1200] == 0.0) and np.all(got.ravel()[1200:] == 1.5)


# the tile-flow input ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def renders():
    cam = Camera(0)
    return {"unloaded": [area60(cam.render(rng=np.random.default_rng(s))) for s in (1, 2, 4)],
            "loaded": area60(cam.render(20.0, -10.0, 80.0, rng=np.random.default_rng(3))),
            "light": area60(cam.render(5.0, 0.0, 30.0, rng=np.random.default_rng(6)))}


def _mean(frames):
    s = np.sum([f.astype(np.int64) for f in frames], axis=0)
    return ((s + len(frames) // 2) // len(frames)).astype(np.uint8)


def _features(flow, frame):
    flow.step(_u8(frame))
    return np.array(flow.vector.tolist())


def _close(got, want):
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("profile", PROFILES)
def test_the_old_tile_flow_reference_is_in_use_while_a_take_runs_and_waits(profile, renders):
    tf = boardlib.load("tile_flow", flash=BOARD, device=_dev(profile))
    flow = tf.TileFlow(dict(SPEC, reference={"frames": 2, "still": 4.0}))
    u0, u1, u2 = renders["unloaded"]
    loaded, light = renders["loaded"], renders["light"]
    assert not np.any(_features(flow, u0))              # boot: zero until the take completes
    assert flow.state() == TAKING
    assert not np.any(_features(flow, u1))              # its last frame: zero too
    assert flow.state() == READY
    r0 = _mean([u0, u1])
    _close(_features(flow, loaded), numpy_features(r0, loaded))
    flow.tare()
    assert flow.state() == TAKING
    _close(_features(flow, light), numpy_features(r0, light))     # the anchor: the old R used
    _close(_features(flow, loaded), numpy_features(r0, loaded))   # moved: left out, waits
    assert flow.state() == WAITING
    _close(_features(flow, loaded), numpy_features(r0, loaded))   # waiting: a plain frame
    flow.tare()
    _close(_features(flow, u2), numpy_features(r0, u2))   # moved from the anchor: starts over
    assert flow.state() == TAKING and flow._take.n == 1
    assert not np.any(_features(flow, u1))              # still: the take completes
    assert flow.state() == READY
    _close(_features(flow, loaded), numpy_features(_mean([u2, u1]), loaded))


@pytest.mark.parametrize("profile", PROFILES)
def test_a_moved_boot_frame_makes_the_boot_take_wait_with_zero_features(profile, renders):
    tf = boardlib.load("tile_flow", flash=BOARD, device=_dev(profile))
    flow = tf.TileFlow(dict(SPEC, reference={"frames": 3}))
    u0, u1, u2 = renders["unloaded"]
    loaded = renders["loaded"]
    for frame in (loaded, u0, u1):              # stance at boot: the anchor loaded
        assert not np.any(_features(flow, frame))
    assert flow.state() == WAITING and flow._take.n == 1
    assert not np.any(_features(flow, u2))      # waiting: still no reference
    flow.tare()                                 # in swing: u0 moved from the loaded anchor
    for frame in (u0, u1, u2):
        assert not np.any(_features(flow, frame))
    assert flow.state() == READY
    _close(_features(flow, loaded), numpy_features(_mean([u0, u1, u2]), loaded))


def test_the_estimator_reports_the_take_state(renders):
    from host_emulator.openmv import image
    dev = _dev("4.4")
    tf = boardlib.load("tile_flow", flash=BOARD, device=dev)

    class Model:        # the backend's interface: the input vector and predict_input
        def __init__(self):
            from host_emulator.openmv.ulab import numpy as unp
            self.v = unp.zeros((96,))

        def vector_input(self):
            return self.v

        def predict_input(self):
            return [0.5, 0.5, 0.5]

    contract = {"input": dict(SPEC, reference={"frames": 2}),
                "output": {"scaling": {"min": [0, 0, 0], "max": [2, 2, 2]}}}
    est = tf.TileFlowEstimator(contract, Model())

    def frame(small):
        big = np.repeat(np.repeat(small, 4, axis=0), 4, axis=1)   # area 4x4 -> small again
        return image.Image(240, 160, image.GRAYSCALE, buffer=bytearray(big.tobytes()))
    u0, u1, _ = renders["unloaded"]
    assert est.reference_state() == TAKING and est.reference_ready() is False
    est.estimate(frame(u0))
    est.estimate(frame(u1))
    assert est.reference_state() == READY and est.reference_ready() is True
    assert est.tare() is True and est.reference_state() == TAKING
    est.estimate(frame(u0))
    est.estimate(frame(renders["loaded"]))
    assert est.reference_state() == WAITING and est.reference_ready() is False


@pytest.mark.parametrize("profile", PROFILES)
def test_no_allocation_per_take_frame_of_the_tile_flow_input(profile, renders):
    dev = _dev(profile)
    tf = boardlib.load("tile_flow", flash=BOARD, device=dev)
    flow = tf.TileFlow(dict(SPEC, reference={"frames": 4}))
    u0, u1, _ = renders["unloaded"]
    frames = [_u8(u0), _u8(u1), _u8(renders["loaded"])]
    for px in frames[:2] * 2:
        flow.step(px)                           # the boot reference
    before = dev.heap.used
    for _ in range(3):
        flow.tare()
        for px in (frames[0], frames[1], frames[2]):    # anchor, still, moved (waits)
            flow.step(px)
        assert dev.heap.used == before
        flow.tare()
        for px in (frames[1], frames[0], frames[1]):    # resumed: completes
            flow.step(px)
        assert flow.ready()
        assert dev.heap.used == before


# the pixel input -------------------------------------------------------------------------

def _image(pixels):
    from host_emulator.openmv import image
    h, w = pixels.shape
    return image.Image(w, h, image.GRAYSCALE, buffer=bytearray(pixels.astype(np.uint8).tobytes()))


def _apply(ref, pixels):
    from host_emulator.openmv import image
    img = _image(pixels)
    ref.apply(img)
    return image.pixels(img).astype(np.int64)


@pytest.mark.parametrize("profile", PROFILES)
def test_the_old_pixel_reference_is_in_use_while_a_take_runs_and_waits(profile):
    reference = boardlib.load("reference", flash=BOARD, device=_dev(profile))
    rng = np.random.default_rng(8)
    boot = rng.integers(20, 236, (30, 45))
    swing = rng.integers(20, 236, (30, 45))
    ref = reference.Reference({"frames": 2, "offset": 128, "still": 4.0}, 45, 30)

    def diff(frame, r):
        return np.clip(frame - r + 128, 0, 255)
    assert np.all(_apply(ref, boot) == 128)             # boot: the offset until complete
    assert np.all(_apply(ref, boot + 1) == 128)
    assert ref.state() == READY
    r0 = (2 * boot + 1 + 1) // 2
    assert np.array_equal(_apply(ref, swing), diff(swing, r0))
    ref.tare()
    assert np.array_equal(_apply(ref, swing), diff(swing, r0))     # the anchor, the old R
    assert np.array_equal(_apply(ref, boot), diff(boot, r0))       # moved: waits
    assert ref.state() == WAITING
    ref.tare()
    r1 = (2 * swing - 2 + 1) // 2
    assert np.array_equal(_apply(ref, swing - 2), diff(swing - 2, r1))   # still: completes,
    assert ref.state() == READY                                         # the new R at once
    assert np.array_equal(_apply(ref, boot), diff(boot, r1))


@pytest.mark.parametrize("profile", PROFILES)
def test_no_allocation_per_take_frame_of_the_pixel_reference(profile):
    dev = _dev(profile)
    reference = boardlib.load("reference", flash=BOARD, device=dev)
    ref = reference.Reference({"frames": 3, "offset": 128}, 45, 30)
    a = np.random.default_rng(9).integers(50, 110, (30, 45))
    b = a + 1                                   # 1 DN up: mostly a gain, still
    moved = np.roll(a, 5, axis=1)               # the pattern moved: not still
    for p in (a, b, a):
        ref.apply(_image(p))
    assert ref.ready()
    imgs = [_image(p) for p in (a, b, moved, b) * 3]   # made first: apply changes them
    before = dev.heap.used
    for r in range(3):
        ref.tare()
        for img in imgs[4 * r:4 * r + 3]:       # anchor, still, moved (waits)
            ref.apply(img)
        assert ref.state() == WAITING and dev.heap.used == before
        ref.tare()
        ref.apply(imgs[4 * r + 3])              # resumed: completes
        assert ref.ready() and dev.heap.used == before


# the sidecar field ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def side():
    return boardlib.load("sidecar", flash=BOARD, device=runtime.Device("4.4"))


def _error(side, contract, still):
    c = copy.deepcopy(contract)
    c["input"]["reference"]["still"] = still
    try:
        side.check(c, "force", "force.json")
    except side.SidecarError as e:
        return str(e)
    return None


def _contracts():
    pixels = copy.deepcopy(PIXEL_FORCE)
    pixels["input"]["reference"] = {"frames": 8, "offset": 128}
    flow = copy.deepcopy(PIXEL_FORCE)
    flow["input"] = copy.deepcopy(SPEC)
    return pixels, flow


@pytest.mark.parametrize("still, error", [
    (4.0, None), (0.5, None), (255, None), (12, None),
    (0, "force.json: input.reference.still must be in (0, 255] DN"),
    (-1.0, "force.json: input.reference.still must be in (0, 255] DN"),
    (255.5, "force.json: input.reference.still must be in (0, 255] DN"),
    ("4", "force.json: input.reference.still must be a finite number"),
    (True, "force.json: input.reference.still must be a finite number"),
    (float("nan"), "force.json: input.reference.still must be a finite number"),
    (None, "force.json: input.reference.still must be a finite number"),
])
def test_the_sidecar_still_field_is_checked_with_one_line_errors(side, still, error):
    for contract in _contracts():
        assert _error(side, contract, still) == error


def test_without_still_the_default_applies(side):
    for contract in _contracts():
        assert side.check(contract, "force", "force.json") is None
        assert side.still(contract["input"]["reference"]) == side.STILL_DEFAULT
    assert 0 < side.STILL_DEFAULT <= 255        # its value and basis: T2 (docs/tare.md)
