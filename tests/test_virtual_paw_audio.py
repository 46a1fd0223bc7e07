"""The virtual paw's microphone: impact clips, overlap of the classes, the continuous stream."""
import numpy as np
import pytest

from tools.dataset import TERRAINS
from tools.virtual_paw import microphone
from tools.virtual_paw.microphone import SAMPLE_RATE, Stream

CLIPS_PER_CLASS = 20


@pytest.fixture(scope="module")
def clips():
    out = []
    for c, terrain in enumerate(TERRAINS):
        for k in range(CLIPS_PER_CLASS):
            x, info = microphone.clip(terrain, np.random.default_rng([11, c, k]))
            out.append((c, x, info))
    return out


def _mfcc_means(clips):
    import librosa
    feats = []
    for _, x, info in clips:
        w = x[info["onset"]:info["onset"] + 1000].astype(np.float32) / 32768.0
        m = librosa.feature.mfcc(y=w, sr=SAMPLE_RATE, n_fft=512, hop_length=160, n_mels=20,
                                 n_mfcc=13)
        feats.append(m.mean(axis=1))
    return np.array(feats)


def _cv(x, y, model):
    from sklearn.model_selection import StratifiedKFold, cross_val_score
    return cross_val_score(model, x, y, cv=StratifiedKFold(5, shuffle=True, random_state=0)).mean()


def _overlap(clips):
    from sklearn.linear_model import LogisticRegression
    from sklearn.naive_bayes import GaussianNB
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    x, y = _mfcc_means(clips), np.array([c for c, _, _ in clips])
    return (_cv(x, y, GaussianNB()),
            _cv(x, y, make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))))


def test_classes_overlap_like_real_ones(clips):
    """Mean MFCCs + Gaussian naive Bayes, 5-fold CV: clearly learnable, but not perfect."""
    gnb, logreg = _overlap(clips)
    assert 0.70 <= gnb <= 0.95
    assert 0.70 <= logreg <= 0.95


def test_calibrated_acoustics_overlap_as_the_papers_training_part_does():
    """With the acoustics fitted to Table II (docs/calibration.md: SPREAD 0.8, 3 patches per
    terrain 0.5 octave apart) the same check (librosa MFCCs, 16 training clips per class per
    fold) lands near the paper's searches on its 225 training clips (GNB 0.814, audioClassification
    .ipynb@667beef cell 24): measured 0.758 / 0.817; the default paw 0.80-0.86."""
    with microphone.spread(*microphone.CALIBRATED):
        clips = [(c, *microphone.clip(t, np.random.default_rng([11, c, k])))
                 for c, t in enumerate(TERRAINS) for k in range(CLIPS_PER_CLASS)]
        assert {info["patch"] for _, _, info in clips} == {0, 1, 2}
    assert (microphone.SPREAD, microphone.PATCHES) == (1.0, 1)       # restored
    gnb, logreg = _overlap(clips)
    assert 0.65 <= gnb <= 0.85, gnb
    assert 0.65 <= logreg <= 0.9, logreg


def test_loudness_alone_does_not_separate_the_classes(clips):
    from sklearn.naive_bayes import GaussianNB
    loud = [[np.log(np.abs(x[i["onset"]:i["onset"] + 1000].astype(float)).max() + 1),
             np.log(x[i["onset"]:i["onset"] + 1000].astype(float).std() + 1)] for _, x, i in clips]
    y = np.array([c for c, _, _ in clips])
    assert _cv(np.array(loud), y, GaussianNB()) < 0.45


def test_clip_has_one_clear_impact_between_0_2_and_0_6_s(clips):
    for _, x, info in clips:
        assert x.dtype == np.int16 and x.shape == (SAMPLE_RATE,)
        onset = info["onset"]
        assert 0.2 * SAMPLE_RATE <= onset < 0.6 * SAMPLE_RATE
        before = x[onset - 2000:onset - 100].astype(float).std()
        during = x[onset:onset + 1000].astype(float).std()
        assert during > 1.3 * before
        assert 3.0 <= info["snr_db"] <= 30.0


def test_snr_spans_a_range_and_strength_varies(clips):
    snr = [i["snr_db"] for _, _, i in clips]
    strength = [i["strength"] for _, _, i in clips]
    assert np.ptp(snr) > 20 and max(strength) / min(strength) > 5


def test_same_seed_same_bytes():
    a, _ = microphone.clip("leaves", np.random.default_rng(5))
    b, _ = microphone.clip("leaves", np.random.default_rng(5))
    c, _ = microphone.clip("leaves", np.random.default_rng(6))
    assert a.tobytes() == b.tobytes() and a.tobytes() != c.tobytes()


def test_hard_ground_rings_and_soft_ground_is_low_passed():
    """Concrete's energy sits in a few modal peaks (noise-like leaves and grass spread it);
    sand keeps its energy below ~1 kHz, concrete's centroid is well above."""
    def centroid_and_peak_share(terrain):
        out = []
        for k in range(10):
            w = microphone.impact_wave(terrain, np.random.default_rng([3, k]), 1.0)[:1500]
            s = np.abs(np.fft.rfft(w)) ** 2
            f = np.fft.rfftfreq(len(w), 1 / SAMPLE_RATE)
            top = np.sort(s)[::-1][:len(s) // 33]          # the strongest 3 % of bins
            out.append(((s * f).sum() / s.sum(), top.sum() / s.sum()))
        return np.median(out, axis=0)
    concrete, sand = centroid_and_peak_share("concrete"), centroid_and_peak_share("sand")
    grass, leaves = centroid_and_peak_share("grass"), centroid_and_peak_share("leaves")
    assert sand[0] < 1000 < 2000 < concrete[0]
    assert concrete[1] > 1.4 * grass[1] and concrete[1] > 2 * leaves[1]


def test_gain_clips_at_full_scale_without_wrapping():
    x = microphone.to_pcm(np.array([-3.0, -0.5, 0.0, 0.5, 3.0]), gain=2.0)
    assert x[0] == -32767 and x[-1] == 32767 and x[2] == 0
    assert 0 < x[3] < 32767 and x[1] == -x[3]


def test_impact_rejects_unknown_terrain():
    with pytest.raises(ValueError, match="unknown terrain 'mud'"):
        microphone.impact("mud", np.random.default_rng(0))


def test_stream_is_continuous_deterministic_and_has_the_impacts():
    events = [(6000, "concrete", 0.5), (14500, "leaves", 0.5), (30000, "gravel", 0.5)]
    a = Stream(1, lambda until: [e for e in events if e[0] < until])
    blocks = np.concatenate([a.read(k * 512, 512) for k in range(90)])
    b = Stream(1, lambda until: [e for e in events if e[0] < until])
    whole = b.read(0, 90 * 512)
    tail_first = Stream(1, lambda until: [e for e in events if e[0] < until])
    tail = tail_first.read(15000, 31080)             # starts inside the impact at 14500
    assert np.array_equal(blocks, whole) and np.array_equal(tail, whole[15000:])
    x = whole.astype(float)
    for onset, _, _ in events:
        assert x[onset:onset + 800].std() > 3 * x[onset - 1500:onset - 100].std()


def test_patches_shift_a_terrain_per_patch_and_are_off_by_default():
    plain, info = microphone.clip("gravel", np.random.default_rng([5, 0]))
    assert "patch" not in info                      # PATCHES 1: no extra draw, clips as before
    with microphone.spread(1.0, patches=3, octaves=0.4):
        assert microphone.patch_shift("gravel", 1) == microphone.patch_shift("gravel", 1) != 0
        shifts = {microphone.patch_shift(t, p) for t in TERRAINS for p in range(3)}
        assert len(shifts) == 18 and max(abs(s) for s in shifts) < 2.0
        seen = {microphone.clip("gravel", np.random.default_rng([5, k]))[1]["patch"]
                for k in range(30)}
    assert seen == {0, 1, 2}
    assert (microphone.SPREAD, microphone.PATCHES, microphone.PATCH_OCTAVES) == (1.0, 1, 0.0)
    again, _ = microphone.clip("gravel", np.random.default_rng([5, 0]))
    assert (again == plain).all()
