"""The firmware's impact detector (board/lib/detector.py, default settings from paw_config) on
the virtual walk's microphone (tools.virtual_paw stimulus, its default SNR range)."""
import os

import numpy as np
import pytest

from host_emulator import boardlib, runtime
from host_emulator.openmv.ulab import numpy as unp

BOARD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "board")
SECONDS = 60
TOLERANCE_US = 20000


def _walk_onsets(profile, seed):
    dev = runtime.Device(profile)
    det_mod = boardlib.load("detector", flash=BOARD, device=dev)
    settings = boardlib.load("paw_config", flash=BOARD, device=dev).DEFAULTS["detector"]
    from tools.virtual_paw.stimulus import make
    walk = make(seed=seed)
    n = SECONDS * 16000 // 512 * 512
    audio = walk.audio(0, n)
    det = det_mod.Detector(**settings)
    onsets = []
    for b in range(n // 512):
        block = unp.frombuffer(bytearray(audio[512 * b:512 * (b + 1)].astype("<i2").tobytes()),
                               dtype=unp.int16)
        onset = det.process(block, 512 * b)
        if onset >= 0:
            onsets.append(onset * 1e6 / 16000)
    end = n * 1e6 / 16000 - 200000
    truth = [t for t, _ in walk.impacts() if t < end]
    return np.array(truth), np.array([o for o in onsets if o < end]), det


def _match(truth, onsets):
    used, errors = set(), []
    for t in truth:
        d = np.abs(onsets - t)
        free = [i for i in np.argsort(d) if i not in used and d[i] <= TOLERANCE_US]
        if free:
            used.add(free[0])
            errors.append(onsets[free[0]] - t)
    return len(errors), len(onsets) - len(used), np.array(errors)


@pytest.mark.parametrize("profile, seeds", [("4.4", (0, 1, 2)), ("4.6", (3,))])
def test_detector_finds_virtual_impacts_with_few_false_triggers(profile, seeds):
    found = false = total = 0
    errors = []
    for seed in seeds:
        truth, onsets, det = _walk_onsets(profile, seed)
        hit, extra, err = _match(truth, onsets)
        found += hit
        false += extra
        total += len(truth)
        errors.extend(err)
        assert det.onsets >= len(onsets)
    assert total > 60 * len(seeds)
    assert found / total >= 0.98, (found, total)
    assert false / max(1, found + false) <= 0.01, (false, found)
    errors = np.array(errors)
    # one onset per footstep, at the start of the sound: within a few ms of the true onset
    assert np.median(np.abs(errors)) < 2000 and np.max(errors) < 15000


def test_refractory_time_gives_one_onset_per_impact():
    dev = runtime.Device("4.4")
    det = boardlib.load("detector", flash=BOARD, device=dev).Detector(refractory_ms=300)
    rng = np.random.default_rng(1)
    x = rng.normal(0, 50, 16000)
    for start in (3000, 3000 + 2400, 3000 + 6000):          # 0, 150 ms and 375 ms apart
        t = np.arange(3000) / 16000
        x[start:start + 3000] += 8000 * np.exp(-t / 0.03) * np.sin(2 * np.pi * 900 * t)
    pcm = np.clip(x, -32768, 32767).astype(np.int16)
    onsets = [det.process(unp.frombuffer(bytearray(pcm[i:i + 512].tobytes()), dtype=unp.int16), i)
              for i in range(0, 16000 - 511, 512)]
    onsets = [o for o in onsets if o >= 0]
    assert len(onsets) == 2                     # the one 150 ms after the first is suppressed
    assert abs(onsets[0] - 3000) <= 4 and abs(onsets[1] - 9000) <= 4
