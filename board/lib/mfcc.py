"""MFCCs of one impact window, by ulab matrix operations (docs/model_contract.md, features).

Equal to librosa with matched parameters, by construction of the same maths:
power spectrum ``|rfft(x * hann_periodic)|^2`` of frames of ``n_fft`` with hop ``hop`` and no
centring; ``librosa.filters.mel(sr, n_fft, n_mels, fmin, fmax, htk=True, norm=None)`` (edges
evenly spaced in HTK mel, triangles linear in Hz, peak 1); ``10*log10(max(mel, 1e-10))``
(``librosa.power_to_db(ref=1, amin=1e-10, top_db=None)``); the log-mel vectors averaged over
the frames; DCT-II orthonormal, first ``n_mfcc`` rows (``librosa.feature.mfcc(S=...,
dct_type=2, norm='ortho')`` averaged over frames, as the DCT is linear).

    m = MFCC(features)          # features: the sidecar's "features" dict (or defaults)
    m.reset(); m.add_frame(x)   # x: n_fft int16/float samples, as soon as they are in the ring
    m.coefficients()            # ndarray of n_mfcc floats
    compute(window)             # one-shot, for training and tests

ulab facts relied on (``../shared/research/openmv_api.md`` section 6): ``np.fft.fft(re)``
returns a tuple (re, im) in the OpenMV builds; at most 2 dimensions on v4.4; float32.
"""
import array
import math

from ulab import numpy as np

DEFAULTS = {"sample_rate": 16000, "n_fft": 512, "hop": 160, "n_mels": 20, "n_mfcc": 13,
            "fmin": 0, "fmax": 8000, "window": 1000, "pre_trigger": 64}
AMIN = 1e-10


def hz_to_mel(f):
    return 2595.0 * math.log10(1.0 + f / 700.0)


def mel_to_hz(m):
    return 700.0 * (10.0 ** (m / 2595.0) - 1.0)


def mel_bank(sample_rate, n_fft, n_mels, fmin, fmax):
    """Compact HTK mel bank: list of (first bin, weights list), non-zero weights only."""
    lo, hi = hz_to_mel(fmin), hz_to_mel(fmax)
    edges = [mel_to_hz(lo + (hi - lo) * i / (n_mels + 1)) for i in range(n_mels + 2)]
    n_bins = n_fft // 2 + 1
    bank = []
    for m in range(n_mels):
        f0, f1, f2 = edges[m], edges[m + 1], edges[m + 2]
        first, weights = None, []
        for k in range(n_bins):
            f = k * sample_rate / n_fft
            w = min((f - f0) / (f1 - f0), (f2 - f) / (f2 - f1))
            if w > 0:
                if first is None:
                    first = k
                weights.append(w)
            elif first is not None:
                break
        bank.append((0 if first is None else first, weights))
    return bank


def dct_matrix(n_mfcc, n_mels):
    """DCT-II, orthonormal: row k = s_k cos(pi k (2n+1) / 2N), s_0 = sqrt(1/N), else sqrt(2/N)."""
    rows = []
    for k in range(n_mfcc):
        s = math.sqrt((1.0 if k == 0 else 2.0) / n_mels)
        rows.append([s * math.cos(math.pi * k * (2 * n + 1) / (2 * n_mels))
                     for n in range(n_mels)])
    return np.array(rows)


def hann(n):
    """Periodic Hann window of length n (scipy.signal.get_window('hann', n))."""
    return np.array([0.5 - 0.5 * math.cos(2.0 * math.pi * i / n) for i in range(n)])


class MFCC:
    """Averaged MFCCs of a window, fed one ``n_fft`` frame at a time."""

    def __init__(self, features=None):
        p = DEFAULTS if features is None else features
        self.n_fft = p["n_fft"]
        self.hop = p["hop"]
        self.window = p["window"]
        self.pre_trigger = p["pre_trigger"]
        self.n_mels = p["n_mels"]
        self.n_frames = 1 + (self.window - self.n_fft) // self.hop
        self._win = hann(self.n_fft)
        bank = mel_bank(p["sample_rate"], self.n_fft, self.n_mels, p["fmin"], p["fmax"])
        self._starts = [b[0] for b in bank]
        self._ends = [b[0] + len(b[1]) for b in bank]
        self._weights = [np.array(b[1]) for b in bank]
        self._dct = dct_matrix(p["n_mfcc"], self.n_mels)
        self._energy = np.zeros(self.n_mels)
        self._sum = np.zeros(self.n_mels)
        self.frames = 0

    def reset(self):
        self._sum = np.zeros(self.n_mels)
        self.frames = 0

    def add_frame(self, x):
        """Add the log-mel energies of one frame of ``n_fft`` samples."""
        re, im = np.fft.fft(x * self._win)
        power = re * re + im * im
        e = self._energy
        for m in range(self.n_mels):
            e[m] = np.sum(power[self._starts[m]:self._ends[m]] * self._weights[m])
        self._sum = self._sum + np.log10(np.maximum(e, AMIN))
        self.frames += 1

    def coefficients(self):
        """n_mfcc MFCCs of the mean log-mel (dB) over the frames added since reset()."""
        mean = (self._sum * (10.0 / self.frames)).reshape((self.n_mels, 1))
        return np.dot(self._dct, mean).flatten()


def compute(window, features=None):
    """MFCCs of one whole window as a list of floats.

    ``window``: int16 little-endian sample bytes (bytes, bytearray, ``array.array('h')``; what
    the host passes, e.g. ``samples.astype('<i2').tobytes()``), or a list / ndarray of values.
    """
    m = MFCC(features)
    if isinstance(window, (bytes, bytearray, array.array)):
        x = np.frombuffer(window, dtype=np.int16)
    else:
        x = np.array(window)
    if len(x) < m.window:
        raise ValueError("mfcc.compute: %d samples, the window needs %d" % (len(x), m.window))
    for f in range(m.n_frames):
        start = f * m.hop
        m.add_frame(x[start:start + m.n_fft])
    return list(m.coefficients())
