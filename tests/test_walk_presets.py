"""The virtual walk's presets: ``virtual:walk,camera=P,acoustics=P`` (tools/virtual_paw).

The calibrated paw on the walk: the camera preset's sensor gain shows in the frames' noise,
the calibrated acoustics (microphone.CALIBRATED) in the impacts, deterministic for the seed
and preset, without leaking into another stimulus; the defaults are the walk as before.
"""
import numpy as np
import pytest

from host_emulator import stimulus
from tools.virtual_paw import camera as camera_mod, microphone, plugin  # noqa: F401 (registers)
from tools.virtual_paw.gait import FRAME_US, POSE
from tools.virtual_paw.seeding import Streams

SECONDS = 3


@pytest.mark.parametrize("spec, named", [
    ("virtual:walk,camera=bogus", "unknown camera preset 'bogus' (known: default, paper, "
                                  "paper-rig)"),
    ("virtual:walk,unit=1,acoustics=loud", "unknown acoustics preset 'loud' (known: default, "
                                           "paper)"),
])
def test_an_unknown_preset_is_one_line_naming_it(spec, named):
    with pytest.raises(stimulus.StimulusError) as err:
        stimulus.parse(spec)
    text = str(err.value)
    assert "\n" not in text and spec in text and named in text


def test_the_options_reach_the_stimulus():
    s = stimulus.parse("virtual:walk,unit=3,seed=2,camera=paper-rig,acoustics=paper")
    assert (s.unit, s.seed, s.camera.preset, s.camera.noise_gain) == (3, 2, "paper-rig", 2.0)
    assert s.microphone.acoustics == "paper"
    d = stimulus.parse("virtual:walk,unit=3,seed=2")
    assert (d.camera.preset, d.microphone.acoustics) == ("default", "default")


def _residual(s, index):
    """(frame - the noiseless frame at its exposure, sigma of the camera) of walk frame
    ``index``: the frame's own stream draws the exposure first (tools/virtual_paw/camera.py)."""
    t_us = int(index * FRAME_US)
    frame = s.frame(index, t_us).astype(np.float64)
    truth = s.truth_row(index, t_us)
    clean = s.camera.render(*[truth[k] for k in POSE]).astype(np.float64)
    exposure = np.exp(Streams((s.seed, 1)).at(index).normal(0.0, 0.02))
    return frame - clean * exposure, s.camera.sigma.astype(np.float64)


@pytest.mark.parametrize("preset", ["paper-rig", "paper"])
def test_calibrated_frames_differ_in_noise_as_the_preset_says(preset):
    base = stimulus.parse("virtual:walk,unit=0,seed=0")
    cal = stimulus.parse("virtual:walk,unit=0,seed=0,camera=%s" % preset)
    gain = camera_mod.PRESETS[preset]["noise_gain"]
    assert gain > 1.0
    for index in (5, 40, 97):
        r0, s0 = _residual(base, index)
        r1, s1 = _residual(cal, index)
        lit = (r0 < 254) & (r1 < 254)              # (clipping aside)
        # each walk's noise is its preset's: var = 1 + 0.04 G I (+ rounding, ~1/6 DN^2)
        for r, sig in ((r0, s0), (r1, s1)):
            assert np.mean(r[lit] ** 2) == pytest.approx(np.mean(sig[lit] ** 2) + 1 / 6, rel=0.05)
        # same pose, exposure and noise draw: the difference is the noise's scale alone
        ratio = np.mean(r1[lit] ** 2) / np.mean(r0[lit] ** 2)
        light = base.camera.light[lit]
        want = np.mean(1.0 + 0.04 * gain * light) / np.mean(1.0 + 0.04 * light)
        assert ratio == pytest.approx(want, rel=0.05)
        assert ratio > 1.5


def _audio(spec, seconds=SECONDS):
    return stimulus.parse(spec).audio(0, seconds * microphone.SAMPLE_RATE)


def test_same_seed_and_preset_give_the_same_audio_twice():
    spec = "virtual:walk,unit=0,seed=4,acoustics=paper"
    first = _audio(spec)
    assert np.array_equal(first, _audio(spec))
    # read in another order, in pieces
    s = stimulus.parse(spec)
    n = SECONDS * microphone.SAMPLE_RATE
    pieces = [s.audio(k, 512) for k in range(n - 512, -1, -512)][::-1]
    assert np.array_equal(np.concatenate(pieces), first[n % 512:])


def test_calibrated_acoustics_change_the_impacts_only_and_do_not_leak():
    spec = "virtual:walk,unit=0,seed=4"
    default = _audio(spec)
    cal = stimulus.parse(spec + ",acoustics=paper")
    other = stimulus.parse(spec)
    n = SECONDS * microphone.SAMPLE_RATE
    # interleaved reads of a calibrated and a default stimulus: each is its own
    mixed_cal, mixed_default = [], []
    for k in range(0, n, 512):
        mixed_cal.append(cal.audio(k, 512))
        mixed_default.append(other.audio(k, 512))
    assert np.array_equal(np.concatenate(mixed_default)[:n], default)
    assert (microphone.SPREAD, microphone.PATCHES, microphone.PATCH_OCTAVES,
            microphone._SHIFT) == (1.0, 1, 0.0, 0.0)
    calibrated = np.concatenate(mixed_cal)[:n]
    onsets = [int(round(t * microphone.SAMPLE_RATE / 1e6)) for t, _ in cal.impacts()]
    onsets = [o for o in onsets if o < n]
    assert onsets
    near = np.zeros(n, bool)
    for o in onsets:
        near[o:o + microphone.IMPACT_SAMPLES] = True
    # the background is the same; every impact sounds different
    assert np.array_equal(calibrated[~near], default[~near])
    for o in onsets:
        a = default[o:o + 400].astype(np.int64)
        b = calibrated[o:o + 400].astype(np.int64)
        assert np.abs(a - b).max() > 100


def test_the_calibrated_walk_impact_is_the_generators_synthesis():
    """An impact of the calibrated walk is microphone.clip's synthesis under CALIBRATED (the
    dataset generator's): the patch drawn first from the impact's stream, then the wave."""
    s = stimulus.parse("virtual:walk,unit=0,seed=4,acoustics=paper")
    s.audio(0, SECONDS * microphone.SAMPLE_RATE)
    onset, terrain, strength = s._events(SECONDS * microphone.SAMPLE_RATE)[0]
    rng = np.random.default_rng([0xA0D1, 4, 2, 0])
    with microphone.spread(*microphone.CALIBRATED):
        patch = int(rng.integers(microphone.PATCHES))
        microphone._SHIFT = microphone.patch_shift(terrain, patch)
        try:
            want = microphone.impact_wave(terrain, rng, strength)
        finally:
            microphone._SHIFT = 0.0
    assert np.array_equal(s.microphone._waves[0], want)


def test_the_walk_names_the_presets_in_its_spec_only_when_not_default():
    from tools.train import walk
    assert walk.spec(3, 1) == "virtual:walk,unit=3,seed=1"
    assert (walk.spec(3, 1, "paper-rig", "paper")
            == "virtual:walk,unit=3,seed=1,camera=paper-rig,acoustics=paper")


def test_tools_train_walk_refuses_an_unknown_preset(capsys):
    from tools.train.__main__ import main
    for option, value in (("--camera", "bogus"), ("--acoustics", "loud")):
        with pytest.raises(SystemExit) as err:
            main(["walk", "--models", "models", "--units", "0", option, value])
        assert err.value.code == 2
        assert "invalid choice: '%s'" % value in capsys.readouterr().err


def test_the_firmware_runs_on_the_calibrated_walk():
    from tools.train import walk
    row, = walk.walk("models", [0], seconds=2.0, camera="paper-rig", acoustics="paper")
    assert (row["camera"], row["acoustics"], row["frames_dropped"]) == ("paper-rig", "paper", 0)
    assert row["force_messages"] > 0 and row["impacts_true"] >= 1
