"""The virtual paw's host-speed shortcuts give the numbers of the plain computation, bit for bit.

Each shortcut (docs/virtual_paw.md, "Host speed") is checked against the computation it stands
for, written the plain way: a fresh ``default_rng`` per frame, one ``gait.pose`` per frame, the
contact model through its named functions, the dots of every pose displaced, every dot's whole
13x13 patch in dot order and no lit-pattern cache (``tests/test_emu_speed.py``'s reference
render, on the dots checked here), each second of audio from all the events.
"""
import numpy as np
import pytest

from tools.virtual_paw import camera as camera_mod
from tools.virtual_paw import elastic, microphone, stimulus
from tools.virtual_paw.gait import FRAME_US, POSE
from tools.virtual_paw.seeding import Streams, pcg64_states

from tests.test_emu_speed import _reference_render as _render   # whole patches, no cache


def _deform(points, fx, fy, fz, roll, pitch, stiffness):
    """elastic.deform through contact_centre, contact_radius, normal_level, shear_level."""
    cx, cy = elastic.contact_centre(roll, pitch)
    d = points - np.array([cx, cy], dtype=points.dtype)
    r2 = np.einsum("ij,ij->i", d, d)
    decay = np.exp(-np.sqrt(r2) / elastic.DECAY)
    a = elastic.contact_radius(fz, stiffness)
    level_n = elastic.normal_level(fz, stiffness)
    u = d * (elastic.U_N * level_n * 2.0 * a * decay / (r2 + a * a))[:, None]
    scale = 1.0 + elastic.S_N * level_n * np.exp(-r2 / (2.0 * (1.3 * a) ** 2))
    q = np.hypot(fx, fy)
    if q > 0.0:
        qhat = np.array([fx / q, fy / q], dtype=points.dtype)
        a_t = a + 8.0
        rho2 = r2 + a_t * a_t
        amp = (elastic.U_T * elastic.shear_level(fx, fy, stiffness) * 2.0 * elastic.A_REF
               / (a + elastic.A_REF))
        w = amp * a_t / np.sqrt(rho2) * decay
        u += w[:, None] * (qhat + d * ((d @ qhat) / rho2)[:, None])
    return u, scale


def test_streams_are_fresh_default_rngs():
    for prefix in [(0, 1), (7, 1), (2**32 - 1, 1), (123456, 2), (5,)]:
        idx = list(range(70)) + [2**31, 2**32 - 1]
        for i, (state, inc) in zip(idx, pcg64_states(prefix, idx)):
            want = np.random.default_rng([*prefix, i]).bit_generator.state["state"]
            assert (state, inc) == (want["state"], want["inc"]), (prefix, i)
    streams = Streams((3, 1))
    # in order, backwards, across blocks, and past the 32-bit words (default_rng itself)
    for i in list(range(0, 140)) + [5, 64, 63, 2**32 - 1, 2**32, 10**12]:
        got, want = streams.at(i), np.random.default_rng([3, 1, i])
        assert (got.normal(0.0, 0.02), got.integers(1 << 18), got.random(3).tolist()) == \
            (want.normal(0.0, 0.02), want.integers(1 << 18), want.random(3).tolist()), i
    with pytest.raises(ValueError):                 # as default_rng([-1, 1, 0]) does
        Streams((-1, 1)).at(0)


def test_deform_is_its_named_steps():
    cam = camera_mod.Camera(2)
    rng = np.random.default_rng(8)
    poses = [(0.0, 0.0, 0.0, 10.0, -5.0), (-0.0, 0.0, -0.0, 0.0, 0.0), (0, 0, 3.0, 0, 0),
             (-30.0, 12.0, -2.0, 4.0, 4.0)] + [tuple(p) for p in rng.uniform(
                 [-70, -90, -5, -50, -40], [75, 80, 140, 50, 40], (30, 5))]
    for pose in poses:
        for got, want in zip(elastic.deform(cam.rest, *pose, cam.unit.stiffness),
                             _deform(cam.rest, *pose, cam.unit.stiffness)):
            assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), pose


@pytest.mark.parametrize("unit", [0, 5])
def test_frames_are_those_of_the_plain_render(unit):
    cam = camera_mod.Camera(unit)
    rng = np.random.default_rng(30 + unit)
    loaded = list(rng.uniform(-1, 1, (25, 6)) * [80, 90, 0, 50, 40, 180]
                  + [0, 0, 1, 0, 0, 0] * rng.uniform(0, 200, (25, 1)))
    unloaded = [np.array([0, 0, 0, 20, -10, 90.0]), np.array([-0.0, 0, -0.0, 0, 0, 0])]
    # unloaded frames between loaded ones, a loaded pose again after an unloaded one
    poses = [loaded[0], unloaded[0], loaded[0], loaded[1], loaded[1], unloaded[1]] + loaded
    for i, pose in enumerate(poses):
        got = cam.render(*pose, rng=np.random.default_rng([unit, i]))
        assert np.array_equal(got, _render(cam, *pose, rng=np.random.default_rng([unit, i]))), i
        assert np.array_equal(cam.render(*pose), _render(cam, *pose)), i
    for pose in poses:                      # the dots the render draws: of every pose
        du, scale = _deform(cam.rest, *pose[:5], cam.unit.stiffness)
        xy, rad = cam.dots(*pose)
        assert xy.tobytes() == cam.to_image(cam.rest + du).tobytes()
        assert rad.tobytes() == (cam.radius * scale * cam.unit.camera_scale).tobytes()
    xy, rad = cam.dots(0.0, 0.0, 0.0, 30.0, 20.0)
    assert not xy.flags.writeable and not rad.flags.writeable


def _plain_truth(walk, index, t_us):
    """Stimulus.truth_row as one gait.pose and one step lookup per frame."""
    pose = walk.gait.pose(t_us)[0]
    row = {"t_us": int(t_us)}
    row.update(zip(POSE, (float(v) for v in pose)))
    k = walk.gait.step_index(t_us)
    row["impact"] = int(k >= 0 and walk.gait.steps["t0"][k] > t_us - FRAME_US)
    row["terrain"] = walk.gait.step_terrain[max(k, 0)]
    return pose, row


def test_walk_frames_and_truth_are_those_of_one_pose_per_frame():
    walk, plain = stimulus.make(1, 7), stimulus.make(1, 7)
    # frames in order (the sensor's instants), one dropped frame's truth at a rounded
    # instant, a jump back, frames past a block of 64
    asks = [(i, int(i * FRAME_US)) for i in range(0, 150)]
    asks += [(151, int(round(152 * FRAME_US - FRAME_US))), (152, int(152 * FRAME_US)),
             (20, int(20 * FRAME_US)), (400, int(400 * FRAME_US)), (401, int(401 * FRAME_US))]
    for index, t_us in asks:
        pose, row = _plain_truth(plain, index, t_us)
        assert walk.truth_row(index, t_us) == row, index
        du, scale = _deform(plain.camera.rest, *pose[:5], plain.camera.unit.stiffness)
        assert walk.camera.dots(*pose)[0].tobytes() == \
            plain.camera.to_image(plain.camera.rest + du).tobytes()
        want = _render(plain.camera, *pose, rng=np.random.default_rng([7, 1, index]))
        assert np.array_equal(walk.frame(index, t_us), want), index
    assert walk.impacts() == plain.impacts()          # no step drawn sooner than before
    assert walk.gait.horizon_us() == plain.gait.horizon_us()


def _plain_chunk(walk, c):
    """Second ``c`` of the walk's microphone: background plus every touchdown's impact that
    overlaps it, all events looked at, no cache."""
    mic, rate = walk.microphone, microphone.SAMPLE_RATE
    x = microphone.background(np.random.default_rng([0xA0D1, walk.seed, 1, c]), rate,
                              mic.level, c * rate, mic.voice)
    touchdowns = walk.gait.touchdowns((c + 1) * 1e6)
    for k, (t, terrain, strength) in enumerate(touchdowns):
        onset = int(round(t * rate / 1e6))
        lo, hi = max(onset, c * rate), min(onset + microphone.IMPACT_SAMPLES, (c + 1) * rate)
        if lo < hi:
            w = microphone.impact_wave(terrain, np.random.default_rng([0xA0D1, walk.seed, 2, k]),
                                       strength)
            x[lo - c * rate:hi - c * rate] += w[lo - onset:hi - onset]
    return microphone.to_pcm(x, mic.gain)


def test_walk_audio_is_the_plain_stream_read_any_way():
    walk, plain = stimulus.make(0, 3, "grass"), stimulus.make(0, 3, "grass")
    want = np.concatenate([_plain_chunk(plain, c) for c in range(4)])
    blocks = np.concatenate([walk.audio(k * 512, 512) for k in range(94)])
    assert np.array_equal(blocks, want[:94 * 512])
    assert np.array_equal(walk.audio(15990, 40), want[15990:16030])     # back, across chunks
    assert np.array_equal(walk.audio(3 * 16000 + 7, 9000), want[3 * 16000 + 7:3 * 16000 + 9007])


def test_high_pass_sections_kept_are_those_designed_afresh():
    from scipy import signal
    for cutoff in (2000.0, 3000.0, 1234.5):
        fresh = signal.butter(2, cutoff, btype="highpass", fs=16000, output="sos")
        for _ in range(2):
            assert np.array_equal(microphone._highpass_sos(2, cutoff), fresh)
        x = np.random.default_rng(1).normal(0, 1, 4000)
        assert np.array_equal(microphone._highpass(x, cutoff), signal.sosfilt(fresh, x))
