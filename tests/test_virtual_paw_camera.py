"""The virtual paw's camera and contact model: measured on rendered frames, like a lab would."""
import numpy as np
import pytest
from scipy import ndimage

from tools.virtual_paw import elastic
from tools.virtual_paw.camera import Camera
from tools.virtual_paw.unit import Unit


@pytest.fixture(scope="module")
def cam():
    return Camera(0)


def blobs(cam, img):
    """Dot centroids (n, 2) as (x, y) and areas (n,) measured on a noise-free frame."""
    dark = img < 0.6 * cam.light
    lab, n = ndimage.label(dark)
    idx = np.arange(1, n + 1)
    cy, cx = np.array(ndimage.center_of_mass(dark, lab, idx)).T
    area = ndimage.sum_labels(dark, lab, idx)
    inside = (cx > 6) & (cx < 233) & (cy > 6) & (cy < 153)   # whole dots only
    return np.stack([cx, cy], 1)[inside], area[inside]


def matched(cam, pose, radius=None):
    """Rest and loaded centroids and areas of the same dots (nearest-neighbour match)."""
    p0, a0 = blobs(cam, cam.render())
    p1, a1 = blobs(cam, cam.render(*pose))
    d = np.linalg.norm(p0[:, None] - p1[None], axis=2)
    j = d.argmin(1)
    ok = d[np.arange(len(p0)), j] < 0.45 * cam.unit.lattice_pitch
    if radius is not None:
        c = cam.contact_centre(pose[3], pose[4])
        ok &= np.linalg.norm(p0 - c, axis=1) < radius
    return p0[ok], p1[j[ok]], a0[ok], a1[j[ok]]


def test_zero_force_gives_the_rest_pattern(cam):
    rest = cam.render()
    assert np.array_equal(cam.render(0, 0, 0, roll=30, pitch=-20, yaw=90), rest)
    xy, rad = cam.dots()
    assert np.allclose(xy, cam.to_image(cam.rest))
    p, _ = blobs(cam, rest)
    assert len(p) > 150          # a full triangular lattice is visible


def test_lattice_is_triangular(cam):
    p, _ = blobs(cam, cam.render())
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(d, np.inf)
    nn = np.sort(d, axis=1)[:, :6]
    inner = (p[:, 0] > 30) & (p[:, 0] < 210) & (p[:, 1] > 30) & (p[:, 1] < 130)
    pitch = cam.unit.lattice_pitch * cam.unit.camera_scale
    # six neighbours at one lattice pitch (placement jitter aside)
    assert np.median(nn[inner]) == pytest.approx(pitch, rel=0.08)
    assert np.median(nn[inner, 5] / nn[inner, 0]) < 1.25


@pytest.mark.parametrize("fx, fy", [(50, 0), (-50, 0), (0, 60), (0, -60), (40, -40)])
def test_dots_move_along_the_shear(cam, fx, fy):
    pose = (fx, fy, 20.0, 0.0, 0.0, 0.0)
    p0, p1, _, _ = matched(cam, pose, radius=45)
    mean = (p1 - p0).mean(0)
    want = cam.matrix @ np.array([fx, fy], np.float32)      # shear direction seen through the lens
    cos = mean @ want / np.linalg.norm(mean) / np.linalg.norm(want)
    assert np.linalg.norm(mean) > 1.5
    assert cos > 0.95


def test_shear_displacement_falls_off_away_from_contact(cam):
    pose = (60.0, 0.0, 20.0, 0.0, 0.0, 0.0)
    p0, p1, _, _ = matched(cam, pose)
    r = np.linalg.norm(p0 - cam.contact_centre(0, 0), axis=1)
    along = (p1 - p0) @ (cam.matrix @ np.array([1.0, 0.0], np.float32))
    assert along[r < 30].mean() > 2 * along[r > 90].mean() > 0


def _radial_and_area(cam, fz):
    pose = (0.0, 0.0, fz, 0.0, 0.0, 0.0)
    p0, p1, a0, a1 = matched(cam, pose, radius=60)
    c = cam.contact_centre(0, 0)
    out = p0 - c
    radial = np.einsum("ij,ij->i", p1 - p0, out / np.linalg.norm(out, axis=1, keepdims=True))
    return radial.mean(), (a1 / a0).mean()


def test_normal_load_pushes_dots_out_and_enlarges_them_monotonically_with_saturation(cam):
    loads = [5.0, 20.0, 45.0, 70.0, 100.0, 133.0]
    radial, area = np.array([_radial_and_area(cam, fz) for fz in loads]).T
    assert radial[0] > 0.2 and area[0] > 1.0
    assert np.all(np.diff(radial) > 0) and np.all(np.diff(area) > 0)
    per_newton = np.diff(area) / np.diff(loads)
    assert per_newton[-1] < 0.5 * per_newton[0]            # stiffening silicone saturates
    radial_per_newton = np.diff(radial) / np.diff(loads)
    assert radial_per_newton[-1] < 0.3 * radial_per_newton[0]
    assert elastic.normal_level(133) - elastic.normal_level(100) < \
        0.35 * (elastic.normal_level(40) - elastic.normal_level(10))


@pytest.mark.parametrize("roll, pitch", [(0, 25), (0, -25), (25, 0), (-25, 0), (20, 20)])
def test_contact_centre_follows_roll_and_pitch(cam, roll, pitch):
    pose = (0.0, 0.0, 80.0, roll, pitch, 0.0)
    p0, _, a0, a1 = matched(cam, pose)
    grow = np.clip(a1 / a0 - 1.0, 0.0, None) ** 2
    measured = (p0 * grow[:, None]).sum(0) / grow.sum()
    expect = cam.contact_centre(roll, pitch)
    centre = cam.contact_centre(0, 0)
    assert np.linalg.norm(measured - expect) < 8.0
    # and it moved the right way: along +x (image, through the lens) with pitch, +y with roll
    moved = np.linalg.inv(cam.matrix) @ (measured - centre)
    assert np.sign(moved[0]) == np.sign(pitch) or pitch == 0
    assert np.sign(moved[1]) == np.sign(roll) or roll == 0
    assert np.linalg.norm(moved) > 25


def test_same_seed_same_bytes_and_units_differ():
    a = Camera(3).render(10, -20, 70, 5, -5, 30, rng=np.random.default_rng(7))
    b = Camera(3).render(10, -20, 70, 5, -5, 30, rng=np.random.default_rng(7))
    assert a.tobytes() == b.tobytes()
    c = Camera(3).render(10, -20, 70, 5, -5, 30, rng=np.random.default_rng(8))
    assert np.abs(a.astype(int) - c).mean() > 0.5                 # sensor noise is per frame
    assert np.abs(a.astype(int) - c).mean() < 6


def test_units_differ_enough_to_matter():
    cams = [Camera(u) for u in range(4)]
    rest = [c.render() for c in cams]
    for i in range(1, 4):
        assert np.abs(rest[0].astype(int) - rest[i]).mean() > 15
    spread = {k: np.ptp([getattr(c.unit, k) for c in cams]) for k in
              ("lattice_pitch", "camera_rotation", "stiffness", "led_brightness")}
    assert spread["lattice_pitch"] > 0.5 and spread["camera_rotation"] > 2
    assert spread["stiffness"] > 0.05 and spread["led_brightness"] > 5
    assert np.abs(np.array(cams[0].unit.camera_offset) - cams[1].unit.camera_offset).max() > 1


def test_unit_parameters_stay_in_their_documented_ranges():
    units = [Unit(s) for s in range(50)]
    stiff = [u.stiffness for u in units]
    assert 0.8 <= min(stiff) and max(stiff) <= 1.2 and np.ptp(stiff) > 0.3
    assert all(10.5 <= u.lattice_pitch <= 13.5 and abs(u.camera_rotation) <= 8 for u in units)


def test_stiffer_unit_deforms_less(cam):
    soft = elastic.deform(cam.rest, 30, 0, 80, 0, 0, stiffness=0.8)
    hard = elastic.deform(cam.rest, 30, 0, 80, 0, 0, stiffness=1.2)
    assert np.abs(soft[0]).mean() > 1.1 * np.abs(hard[0]).mean()
    assert soft[1].max() > hard[1].max()


def test_batched_render_equals_single_frames(cam):
    poses = np.array([[0, 0, 0, 0, 0, 0], [20, -10, 60, 10, -5, 45]], float)
    batch = cam.render_batch(poses)
    assert batch.shape == (2, 160, 240) and batch.dtype == np.uint8
    assert np.array_equal(batch[1], cam.render(*poses[1]))


def test_the_paper_preset_raises_only_the_sensor_noise():
    """``make calibration``'s camera (preset "paper", docs/calibration.md): the same mean frame,
    the shot-noise variance times its gain; the default paw keeps sqrt(1 + 0.04 I)."""
    from tools.virtual_paw.camera import PRESETS
    default, paper = Camera(0), Camera(0, preset="paper")
    g = PRESETS["paper"]["noise_gain"]
    assert PRESETS["default"]["noise_gain"] == 1.0 and g > 1.0
    assert np.array_equal(default.render(10, -5, 60), paper.render(10, -5, 60))   # no rng
    flat = default.light > 150                                    # bright background pixels
    var = {}
    for name, c in (("default", default), ("paper", paper)):
        frames = np.stack([c.render(rng=np.random.default_rng(i)).astype(np.float64)
                           for i in range(40)])
        var[name] = frames.var(axis=0)[flat & (c.render() > 0.97 * c.light)].mean()
    # the same streams give both the same exposure jitter (2 %), which cancels here
    i = default.light[flat & (default.render() > 0.97 * default.light)].mean()
    assert var["paper"] - var["default"] == pytest.approx(0.04 * (g - 1.0) * i, rel=0.2)
    with pytest.raises(ValueError, match="camera preset 'x'"):
        Camera(0, preset="x")
