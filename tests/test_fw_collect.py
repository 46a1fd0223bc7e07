"""Collection mode (``"mode": "collect"``): raw frames and audio for the data-collection rig."""
from pathlib import Path

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from tools import emulate
from tools.virtual_paw.stimulus import make
from host_emulator.profiles import NAMES as PROFILES

REPO = Path(__file__).resolve().parents[1]
FRAME_US = 1e6 / 43


def _index(t_us):
    return int(round(t_us / FRAME_US - 0.25))


@pytest.mark.parametrize("profile", list(PROFILES))
def test_full_frames_are_lossless_and_audio_streams_gapless(profile):
    cfg = {"mode": "collect", "collect": {"frame": "full", "audio": "stream"}}
    result, rec, _ = emulate.run(profile, seconds=2.5, stimulus="virtual:walk,seed=5", config=cfg)
    assert result.error is None
    walk = make(seed=5)
    frames = rec.of("frame")
    assert len(frames) >= 40
    for m in frames[::9]:
        assert (m.width, m.height) == (240, 160)
        k = _index(m.t_device_us)
        want = walk.frame(k, int(k * FRAME_US))
        assert np.array_equal(np.frombuffer(m.pixels, np.uint8).reshape(160, 240), want)
    clips = rec.of("audio_clip")
    assert len(clips) >= 60
    audio = np.concatenate([np.frombuffer(c.samples, "<i2") for c in clips])
    start = int(round(clips[0].first_sample_t_us * 16000 / 1e6))
    assert np.array_equal(audio, walk.audio(start, len(audio)))
    starts = np.array([c.first_sample_t_us for c in clips], dtype=np.int64)
    # one block = 32 ms, no gaps; stamps are callback times (delivery jitter under 1 ms)
    assert np.all(np.abs(np.diff(starts) - 32000) <= 1000)
    assert rec.of("force") == [] and rec.of("terrain") == []


def test_half_frames_and_clip_on_request():
    P = boardlib.load("protocol", flash=str(REPO / "board"), device=runtime.Device("4.4"))
    cfg = {"mode": "collect", "collect": {"frame": "half"}}
    from tools.pawlink.protocol import encode
    rx = [(2_000_000, encode(P.REQUEST, 0, 0, bytes([P.REQ_AUDIO_CLIP])))]
    result, rec, _ = emulate.run("4.4", seconds=2.5, stimulus="virtual:walk,seed=6", config=cfg,
                                 rx=rx)
    walk = make(seed=6)
    frames = rec.of("frame")
    assert len(frames) >= 80 and result.summary["frames_dropped"] == 0
    m = frames[-1]
    k = _index(m.t_device_us)
    assert (m.width, m.height) == (120, 80)
    want = walk.frame(k, int(k * FRAME_US))[::2, ::2]
    assert np.array_equal(np.frombuffer(m.pixels, np.uint8).reshape(80, 120), want)
    clips = rec.of("audio_clip")
    assert len(clips) == 1
    samples = np.frombuffer(clips[0].samples, "<i2")
    assert len(samples) == 7680
    start = int(round(clips[0].first_sample_t_us * 16000 / 1e6))
    assert np.array_equal(samples, walk.audio(start, len(samples)))
    assert 2_000_000 - 600_000 < clips[0].first_sample_t_us < 2_000_000
