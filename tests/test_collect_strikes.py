"""Strike segmentation on the virtual walk's microphone, fed as the collection firmware sends it."""
import numpy as np
import pytest

from tools.collect.strikes import BLOCK, RATE, StrikeSegmenter
from tools.virtual_paw.stimulus import make

SECONDS = 10
T0_US = 123456                  # device time of sample 0


@pytest.fixture(scope="module")
def walk():
    w = make(seed=11, terrain="snow")
    n = SECONDS * RATE // BLOCK * BLOCK
    return w, w.audio(0, n)


def _stamp(first_sample, rng):
    """Device time of a chunk's first sample as the firmware stamps it (callback jitter)."""
    return T0_US + first_sample * 1e6 / RATE + rng.uniform(-3000, 3000)


def _stream(audio, rng, skip=()):
    for b in range(len(audio) // BLOCK):
        if b not in skip:
            yield _stamp(b * BLOCK, rng), audio[b * BLOCK:(b + 1) * BLOCK]


def _requests(audio, rng, clip=15 * BLOCK, every=12 * BLOCK):
    for end in range(clip, len(audio) + 1, every):
        yield _stamp(end - clip, rng), audio[end - clip:end]


def _segment(chunks):
    seg = StrikeSegmenter()
    clips = [c for first, samples in chunks for c in seg.feed(first, samples)]
    return seg, clips


def _start(seg, info):
    """Sample number of a clip's first sample (the stream starts at sample 0 here)."""
    return round((info["t_us"] - seg.t0_us) * RATE / 1e6) - info["onset"]


def _check_clips(seg, clips, audio, impacts_us):
    for samples, info in clips:
        assert len(samples) == RATE
        start = _start(seg, info)
        np.testing.assert_array_equal(samples, audio[start:start + RATE])   # stitched exactly
        onset_us = (start + info["onset"]) * 1e6 / RATE
        assert min(abs(onset_us - t) for t in impacts_us) < 20000


def test_streamed_blocks_give_one_clip_per_footstep(walk):
    w, audio = walk
    impacts = [t for t, _ in w.impacts() if t < SECONDS * 1e6 - 0.8e6]
    seg, clips = _segment(_stream(audio, np.random.default_rng(0)))
    assert seg.gaps == 0 and seg.duplicates == 0
    assert len(clips) >= 0.9 * len(impacts) and len(clips) <= len(impacts)
    _check_clips(seg, clips, audio, impacts)
    assert all(0 <= info["onset"] <= 0.3 * RATE for _, info in clips)


def test_overlapping_requested_clips_stitch_to_the_same_stream(walk):
    w, audio = walk
    _, streamed = _segment(_stream(audio, np.random.default_rng(1)))
    seg, requested = _segment(_requests(audio, np.random.default_rng(2)))
    assert seg.gaps == 0
    n = min(len(streamed), len(requested))
    assert n >= len(streamed) - 1
    for (a, ia), (b, ib) in zip(streamed[:n], requested[:n]):
        np.testing.assert_array_equal(a, b)
        assert ia["onset"] == ib["onset"] and abs(ia["t_us"] - ib["t_us"]) < 6000


def test_lost_blocks_are_counted_and_no_clip_spans_them(walk):
    w, audio = walk
    impacts = [t for t, _ in w.impacts()]
    lost = {60, 61, 150, 200}
    seg, clips = _segment(_stream(audio, np.random.default_rng(3), skip=lost))
    assert seg.gaps == 3 and seg.gap_samples == 4 * BLOCK
    assert len(clips) + seg.cut + len(seg.pending) == seg.onsets     # every strike accounted for
    _check_clips(seg, clips, audio, impacts)
    for samples, info in clips:
        start = _start(seg, info)
        assert not any(start < (b + 1) * BLOCK and b * BLOCK < start + RATE for b in lost)


def test_audio_at_another_rate_is_refused():
    with pytest.raises(ValueError, match="8000 Hz"):
        StrikeSegmenter().feed(0, np.zeros(512, np.int16), rate=8000)
