"""Firmware MFCCs (board/lib/mfcc.py, run on the emulator's ulab, both profiles) vs librosa, and
the device time of one window under the emulator's cost model.

Matched librosa parameters: 16 kHz, frames of 512 with hop 160 and ``center=False``, periodic
Hann window, power spectrum, ``librosa.filters.mel(sr=16000, n_fft=512, n_mels=20, fmin=0,
fmax=8000, htk=True, norm=None)``, ``power_to_db(ref=1, amin=1e-10, top_db=None)``,
``feature.mfcc(S=..., n_mfcc=13, dct_type=2, norm='ortho')``, averaged over the 4 frames.
"""
import os

import librosa     # pinned in requirements/emulator.txt: a broken install fails, never skips
import numpy as np
import pytest

from host_emulator import boardlib, runtime
from host_emulator.profiles import NAMES as PROFILES

BOARD = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "board")


def _board(name, profile):
    return boardlib.load(name, flash=BOARD, device=runtime.Device(profile))


def librosa_mfcc(x):
    y = np.asarray(x, dtype=np.float64)
    spec = np.abs(librosa.stft(y, n_fft=512, hop_length=160, center=False, window="hann")) ** 2
    mel = librosa.filters.mel(sr=16000, n_fft=512, n_mels=20, fmin=0, fmax=8000, htk=True,
                              norm=None)
    logmel = librosa.power_to_db(mel @ spec, ref=1.0, amin=1e-10, top_db=None)
    return librosa.feature.mfcc(S=logmel, n_mfcc=13, dct_type=2, norm="ortho").mean(axis=1)


def _signals():
    rng = np.random.default_rng(7)
    t = np.arange(1000) / 16000
    noise = rng.normal(0, 3000, 1000)
    tone = 8000 * np.sin(2 * np.pi * 440 * t) + 3000 * np.sin(2 * np.pi * 2500 * t)
    impact = 20000 * np.exp(-t / 0.01) * np.sin(2 * np.pi * 1200 * t) + rng.normal(0, 200, 1000)
    return {"noise": noise, "tones": tone, "impact": impact}


def _relative_errors(got, want):
    """Relative errors on the non-degenerate coefficients (|c| above 1e-3 of the largest)."""
    keep = np.abs(want) > 1e-3 * np.abs(want).max()
    return np.abs(got - want)[keep] / np.abs(want)[keep], keep


@pytest.mark.parametrize("profile", list(PROFILES))
@pytest.mark.parametrize("kind", ["noise", "tones", "impact"])
def test_mfcc_matches_librosa(profile, kind):
    mfcc = _board("mfcc", profile)
    x = np.clip(np.round(_signals()[kind]), -32768, 32767).astype(np.int16)
    got = np.array(mfcc.compute(x.astype("<i2").tobytes()))
    rel, keep = _relative_errors(got, librosa_mfcc(x))
    assert keep.sum() >= 10
    assert rel.max() <= 1e-3, (kind, rel)


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_the_mel_blocks_are_librosas_htk_bank(profile):
    """The blocks the firmware projects on (4 stacked frames: 13 blocks, 575 weights of which
    under a fifth are zeros), put back in place, are librosa's bank times the scale."""
    mfcc = _board("mfcc", profile)
    dense = np.zeros((20, 257))
    m = 0
    blocks = mfcc.mel_blocks(16000, 512, 20, 0, 8000, mfcc.BLOCK_COST_MACS // 4, 0.25)
    assert (len(blocks), sum(mat.size for _, _, mat in blocks)) == (13, 575)
    for lo, hi, mat in blocks:
        mat = np.array(mat.tolist())
        dense[m:m + len(mat), lo:hi] = mat
        m += len(mat)
    want = librosa.filters.mel(sr=16000, n_fft=512, n_mels=20, fmin=0, fmax=8000, htk=True,
                               norm=None)
    assert m == 20
    assert np.max(np.abs(4 * dense - want)) < 1e-6
    assert np.count_nonzero(want) >= 4 / 5 * 575
    assert not hasattr(mfcc, "mel_bank")        # host-only tables are not on the board


@pytest.mark.parametrize("profile", list(PROFILES))
def test_incremental_frames_from_the_ring_equal_one_shot(profile):
    """The terrain path (frames read from the audio ring across its wrap) gives compute()."""
    dev = runtime.Device(profile)
    mfcc = boardlib.load("mfcc", flash=BOARD, device=dev)
    ring_mod = boardlib.load("audio_ring", flash=BOARD, device=dev)
    ring = ring_mod.AudioRing(blocks=4)
    rng = np.random.default_rng(3)
    stream = rng.normal(0, 2500, 512 * 7).astype(np.int16)
    for k in range(7):
        ring.callback(bytearray(stream[512 * k:512 * (k + 1)].astype("<i2").tobytes()))
    start = 2048 - 300              # the window crosses the 2048-sample ring's wrap point
    m = mfcc.MFCC()
    for f in range(m.n_frames):
        m.add_frame(ring.window(start + f * m.hop, m.n_fft))
    got = np.array(list(m.coefficients()))
    want = np.array(mfcc.compute(stream[start:start + 1000].astype("<i2").tobytes()))
    assert np.max(np.abs(got - want)) < 1e-4


def test_compute_rejects_a_short_window():
    mfcc = _board("mfcc", "4.4")
    with pytest.raises(ValueError, match="999 samples, the window needs 1000"):
        mfcc.compute(bytes(2 * 999))


def _rel_err(mfcc, x, **features):
    p = dict(mfcc.DEFAULTS, **features)
    got = np.array(mfcc.compute(x.astype("<i2").tobytes(), p))
    rel, keep = _relative_errors(got, librosa_mfcc(x[:p["window"]]))
    assert keep.sum() >= 10
    return rel.max()


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
@pytest.mark.parametrize("window", [672, 832, 992, 1152])   # 2, 3, 4, 5 frames of 512, hop 160
def test_pairs_and_an_odd_last_frame_match_librosa(profile, window):
    """Frames go through the FFT two at a time; an odd last frame goes alone."""
    mfcc = _board("mfcc", profile)
    rng = np.random.default_rng(11)
    t = np.arange(window) / 16000
    x = (6000 * np.sin(2 * np.pi * 600 * t) * np.exp(-t / 0.03)
         + 2000 * np.sin(2 * np.pi * 3100 * t) + rng.normal(0, 800, window))
    x = np.clip(np.round(x), -32768, 32767).astype(np.int16)
    assert _rel_err(mfcc, x, window=window) <= 1e-3


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_a_quiet_frame_paired_with_a_loud_one_matches_librosa(profile):
    """Frame 0 is microphone noise (3 LSB), frame 1 (same FFT) a full-scale impact: the pair's
    rounding is relative to the loud frame, still within the tolerance."""
    mfcc = _board("mfcc", profile)
    rng = np.random.default_rng(12)
    x = rng.normal(0, 3, 1000)
    t = np.arange(1000 - 512) / 16000
    x[512:] += 30000 * np.exp(-t / 0.01) * np.sin(2 * np.pi * 1500 * t)
    x = np.clip(np.round(x), -32768, 32767).astype(np.int16)
    assert _rel_err(mfcc, x) <= 1e-3


def test_a_frame_past_the_window_is_refused():
    mfcc = _board("mfcc", "4.4")
    m = mfcc.MFCC()
    x = mfcc.np.zeros(512, dtype=mfcc.np.int16)
    for _ in range(m.n_frames):
        m.add_frame(x)
    with pytest.raises(ValueError, match="the window has its 4 frames; reset"):
        m.add_frame(x)
    m.reset()
    m.add_frame(x)


def test_a_partial_window_is_refused():
    mfcc = _board("mfcc", "4.4")
    m = mfcc.MFCC()
    x = mfcc.np.zeros(512, dtype=mfcc.np.int16)
    for _ in range(m.n_frames - 1):
        m.add_frame(x)
    with pytest.raises(ValueError, match="3 of the window's 4 frames added"):
        m.coefficients()


def test_a_float_frame_is_refused():
    """Frames are int16 samples: a float frame has twice the bytes (ulab's own error)."""
    mfcc = _board("mfcc", "4.4")
    with pytest.raises(ValueError, match="out array is too small"):
        mfcc.MFCC().add_frame(mfcc.np.zeros(512))


def window_device_ms(profile, costs):
    """Emulated device time (ms) of what the terrain task asks of the MFCC per impact window:
    reset(), 4 frames (int16 views, as the ring gives them), coefficients()."""
    from host_emulator.openmv.ulab import numpy as unp
    dev = runtime.Device(profile, costs=costs)
    board = boardlib.board(BOARD, dev)
    runtime.set_device(dev)
    mfcc = board.module("mfcc")
    rng = np.random.default_rng(5)
    x = unp.array(np.clip(rng.normal(0, 3000, 1000), -32768, 32767).astype(np.int16).tolist(),
                  dtype=unp.int16)
    with boardlib.accounting(dev, board):
        m = mfcc.MFCC()
        frames = [x[f * m.hop:f * m.hop + m.n_fft] for f in range(m.n_frames)]
        t0 = dev.now_us()
        m.reset()
        for f in frames:
            m.add_frame(f)
        m.coefficients()
        return (dev.now_us() - t0) / 1e3


# after utils.from_int16_buffer(out=), the pair's slices made once, 13 mel blocks, e += AMIN,
# add_frame and coefficients() with their call state on the C stack (docs/device_time.md), at
# 0065bcd (call state charged) with the fresh-heap kinds net of the loop once (fit._line_model):
# central 4.4 2.067 ms, 5.0 2.133 ms; pessimistic 3.500 / 3.565 (were 2.160 / 2.240 and
# 3.682 / 3.795 ms; 3.6 / 3.7 ms central before the two-frame FFTs). With the fft kind fitted
# over 8..2048 points (tools/armsim/fit.py _fit_fft: the per-call part at the interpreter's
# CPI, the transform and its outputs' allocation at the kernel's), fft(re, im)'s imaginary
# input charged (fft_im) and the dot kind refitted with 4- and 64-MAC calls: central 1.922 /
# 1.978 ms, pessimistic 3.119 / 3.171 ms. With the kinds the window calls measured at its
# shapes (tools/armsim/cases.FW_CASES: the mel blocks' concatenation and log10 of (20, 4) at
# the instrument's counts, in-place calls with a scalar a kind of their own, views at the
# largest of their forms; docs/device_time.md "The firmware's calls at their sizes"): central
# 2.044 / 2.105 ms, pessimistic 3.416 / 3.510 ms. With the pair's B and D made by additions
# (b += b; b -= a: the sign of B flips, its square is the same to the bit; four scalar calls
# fewer) and every mel block's dot measured at its shape (the dot kind refitted on them):
# central 2.028 / 2.089 ms, pessimistic 3.381 / 3.474 ms.
WINDOW_CENTRAL_MS = {"4.4": 2.029, "5.0": 2.090}
WINDOW_PESSIMISTIC_MS = {"4.4": 3.382, "5.0": 3.475}
WINDOW_TARGET_MS = 2.0


@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_window_device_time_is_pinned(profile):
    """The cost model is deterministic: a change that makes the MFCC slower fails here."""
    central = window_device_ms(profile, "central")
    assert central <= WINDOW_CENTRAL_MS[profile], central
    pessimistic = window_device_ms(profile, "pessimistic")
    assert pessimistic <= WINDOW_PESSIMISTIC_MS[profile], pessimistic


@pytest.mark.xfail(strict=True, reason="2.028 / 2.089 ms central on 4.4 / 5.0 since the "
                   "kinds were measured at the firmware's shapes (docs/device_time.md, 'The "
                   "firmware's calls at their sizes'; 'The window at ulab's floor'); "
                   "1.922 / 1.978 ms under the kinder table")
@pytest.mark.parametrize("profile", ["4.4", "5.0"])
def test_window_within_2_ms_central(profile):
    """Issue 13's target (docs/device_time.md, the MFCC of a window)."""
    assert window_device_ms(profile, "central") <= WINDOW_TARGET_MS


ARMSIM = "/work/build/armsim/%s/firmware.elf"


@pytest.mark.parametrize("profile", ["4.4", "4.6", "5.0"])
def test_the_real_interpreter_and_ulab_give_the_same_mfccs(profile):
    """board/lib/mfcc.py on MicroPython + ulab built for a Cortex-M7 (tools/armsim, the
    profile's ulab version and configuration) against the emulator, on the same samples."""
    import shutil
    if not (os.path.isfile(ARMSIM % profile) and shutil.which("qemu-system-arm")):
        pytest.skip("armsim instrument not built (tools/armsim/README.md)")
    from tools.armsim import run
    x = np.clip(np.round(_signals()["impact"]), -32768, 32767).astype("<i2").tobytes()
    with open(os.path.join(BOARD, "lib", "mfcc.py")) as f:
        files = {"mfcc.py": f.read()}
    out = run.run(ARMSIM % profile, "import mfcc\nprint(' '.join('%%.7g' %% c for c in "
                  "mfcc.compute(%r)))\n" % x, files)
    got = np.array([float(v) for v in out.split()])
    want = np.array(_board("mfcc", profile).compute(x))
    assert len(got) == 13
    assert np.max(np.abs(got - want)) <= 1e-4 * np.abs(want).max(), (got, want)
