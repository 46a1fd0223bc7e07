"""MFCCs of one impact window, by ulab matrix operations (docs/model_contract.md, features).

Equal to librosa with matched parameters, by construction of the same maths:
power spectrum ``|rfft(x * hann_periodic)|^2`` of frames of ``n_fft`` with hop ``hop`` and no
centring; ``librosa.filters.mel(sr, n_fft, n_mels, fmin, fmax, htk=True, norm=None)`` (edges
evenly spaced in HTK mel, triangles linear in Hz, peak 1); ``10*log10(max(mel, 1e-10))``
(``librosa.power_to_db(ref=1, amin=1e-10, top_db=None)``; computed as ``mel + 1e-10``, which in
float32 is ``mel`` itself for every ``mel >= 2**-9`` (half a unit in the last place is then above
1e-10) and 1e-10 for 0: the two differ only for energies in (0, 2**-9), which a frame of int16
samples reaches only next to digital silence); the log-mel vectors averaged over
the frames; DCT-II orthonormal, first ``n_mfcc`` rows (``librosa.feature.mfcc(S=...,
dct_type=2, norm='ortho')`` averaged over frames, as the DCT is linear).

    m = MFCC(features)          # features: the sidecar's "features" dict (or defaults)
    m.reset(); m.add_frame(x)   # x: n_fft int16 samples, as soon as they are in the ring
    m.coefficients()            # ndarray of n_mfcc floats, once the window's frames are in
                                # (the mel projection and the DCT run here)
    compute(window)             # one-shot, for training and tests

Two frames per FFT. A pair of real frames ``x1, x2`` (windowed) goes through one complex FFT,
``Z = fft(x1 + i x2)``; with ``R[k] = Z[n_fft - k]`` (the spectrum read backwards, ``re[n - lo:
n - hi:-1]``, a view) the two power spectra are ``4 |X1|^2 = (Zr + Rr)^2 + (Zi - Ri)^2`` and
``4 |X2|^2 = (Zr - Rr)^2 + (Zi + Ri)^2`` (the 1/4 is in the mel weights: a power of two, exact).
A window of 4 frames costs 2 FFTs instead of 4. The first frame of a pair is windowed as soon
as it arrives and waits in its buffer; the pair is transformed when the second one arrives (an
odd last frame is paired with zeros; its partner's column lies past the window's, left out).
Bins 0 and ``n_fft / 2`` carry no mel weight (every triangle is 0 at ``fmin >= 0`` and at
``fmax <= sr / 2``: a positive weight there is float rounding of the top edge), so ``k`` and
``n_fft - k`` never meet. Rounding: the FFT's error is relative to the pair's louder frame
(float32, ~1e-7 of it), so a quiet frame next to a loud one loses a few digits that a frame of
its own would keep; the features stay equal to librosa's to the tolerance of
``tests/test_fw_mfcc.py``.

Frames stacked. Each frame's power spectrum (bins ``lo..hi-1`` of the bank) goes into a column
of one ``(hi - lo) x n_frames`` buffer, and ``coefficients()`` projects the whole window on the
mel bank at once: one ``np.dot`` per block of neighbouring bands (``mel_blocks``, 13 blocks
for 4 frames, 575 multiply-accumulates per frame, the block views made once), one
``np.concatenate``, one ``+=``/``log10`` over all frames, ``np.sum(axis=1)`` and the DCT
(scaled by ``10 / n_frames`` once). Everything is in place into buffers made once
(``utils.from_int16_buffer(x, out=f); f *= win``, ``col += a``...; the slices of the pair's
bins made once too): every multi-block allocation makes ``gc_alloc``
scan the heap from its lowest free block (docs/device_time.md). What a window allocates: one
FFT's two arrays per pair (n_fft floats each), a few views, and at the end the blocks' energies
and the log-mel matrix. Sums are float32 products of the same weights (a block's zeros add
nothing). The FFT's two arrays need a hole on the heap: when even the automatic collection
finds none, the owner's ``spare`` block (the terrain task takes one at start-up, in the
unfragmented region, and again at each impact) is let go, collected and the FFT run again.

ulab facts relied on (ulab ``code/`` at each release's commit: 57de23c1 = 5.1.1 for v4.4.2,
65c941a8 = 6.5.2 for v4.5.6-9, 20f7259a = 6.7.3 for v4.6.x-v4.8.1, d1614433 = 6.12 for v5.0.0):
``np.fft.fft(re, im)`` takes the imaginary part as a second array and returns a tuple
``(re, im)`` of new float arrays on every one of them (``numpy/fft/fft_tools.c``: the tuple form
is compiled whenever complex support is off or ``ULAB_FFT_IS_NUMPY_COMPATIBLE`` is 0, which is
5.1.1's default; it reads its inputs through their strides, any dtype). ``utils.spectrogram``
is not used: from 6.5.5 its ``scratchpad=`` would keep the transform, but with
``ULAB_FFT_IS_NUMPY_COMPATIBLE`` 1 (the default of 6.7.3's and 6.12's ``ulab.h``, which the
4.6/5.0 builds keep) it takes no second (imaginary) argument, 6.5.2 has no keywords, and its
magnitude loop adds a ``sqrt`` per bin.
Slices with a negative step are views with negative strides (``ndarray_view_from_slices``,
``mp_obj_slice_indices``). ``a += b``, ``a *= b`` write into ``a`` through its strides, float
``a`` with an int16 ``b`` included (``ndarray_inplace_ams``; ``NDARRAY_HAS_INPLACE_*`` default 1
in ``ulab.h``). ``np.dot(matrix, matrix)`` of 2-D views follows both operands' strides
(``transform_dot``; 5.1.1's vector . matrix case is broken, so only matrix . matrix is used).
``utils.from_int16_buffer(x, out=f)`` converts the int16 buffer ``x`` (a dense int16 ndarray is
one: ``ndarray_get_buffer``) into the dense float ``f``, allocating nothing, from the first byte
(``code/utils/utils.c``, the same at all four commits; ``out`` at least as long).
At most 2 dimensions on v4.4; float32 everywhere.
"""
import array
import gc
import math

from ulab import numpy as np
from ulab import utils

DEFAULTS = {"sample_rate": 16000, "n_fft": 512, "hop": 160, "n_mels": 20, "n_mfcc": 13,
            "fmin": 0, "fmax": 8000, "window": 1000, "pre_trigger": 240}
AMIN = 1e-10


def hz_to_mel(f):
    return 2595.0 * math.log10(1.0 + f / 700.0)


def mel_to_hz(m):
    return 700.0 * (10.0 ** (m / 2595.0) - 1.0)


def _band(f0, f1, f2, sample_rate, n_fft, k0, out=None, at=0, scale=1.0):
    """First bin and count of the positive weights of the triangle (f0, f1, f2), scanning
    from bin ``k0``; the weights (times ``scale``) go to ``out[at:]`` when ``out`` is given.
    Bins 0 and ``n_fft / 2`` are left out: with ``0 <= fmin`` and ``fmax <= sr / 2``
    (sidecar.py) every triangle is 0 there, up to float rounding of the top edge."""
    first, count = k0, 0
    for k in range(max(k0, 1), n_fft // 2):
        f = k * sample_rate / n_fft
        w = min((f - f0) / (f1 - f0), (f2 - f) / (f2 - f1))
        if w > 0:
            if out is not None:
                out[at + count] = w * scale
            if not count:
                first = k
            count += 1
        elif count:
            break
    return first, count


def _edges(n_mels, fmin, fmax):
    lo, hi = hz_to_mel(fmin), hz_to_mel(fmax)

    def edge(i):
        return mel_to_hz(lo + (hi - lo) * i / (n_mels + 1))
    return edge


def _extent(sample_rate, n_fft, n_mels, edge):
    """(firsts, offsets): band ``m``'s first bin and the running count of its weights."""
    firsts = array.array("H", bytearray(2 * n_mels))
    offsets = array.array("H", bytearray(2 * (n_mels + 1)))
    k0 = 0
    for m in range(n_mels):
        first, count = _band(edge(m), edge(m + 1), edge(m + 2), sample_rate, n_fft, k0)
        if count:
            firsts[m] = k0 = first
        offsets[m + 1] = offsets[m] + count
    return firsts, offsets


# cost of one more block, in multiply-accumulates of all the stacked frames (per frame it is
# BLOCK_COST_MACS / n_frames): a dot call's fixed part, 1,664 instructions at the interpreter's
# CPI against 26.8 a multiply-accumulate at the kernel's (host_emulator/costs), ~100 in time.
# On the Cortex-M7 instrument (tools/armsim/mfcc_rows.py) coefficients() counted 130.6 k /
# 164.8 k instructions (4.4 / 5.0) with 180 (10 blocks, 680 a frame), 126.2 k / 156.5 k with 120
# (13 blocks, 575 a frame)
BLOCK_COST_MACS = 120


def mel_blocks(sample_rate, n_fft, n_mels, fmin, fmax, cost=BLOCK_COST_MACS, scale=1.0):
    """The HTK mel bank as dense blocks of neighbouring bands: a list of ``(lo, hi, matrix)``,
    the matrix holding its bands' weights over bins ``lo..hi-1`` (zeros elsewhere), so that
    ``np.dot(matrix, power[lo:hi])`` gives those bands' energies. The grouping minimises
    multiply-accumulates (of one frame) plus ``cost`` per block (dynamic programming over the
    bands); each band's positive weights (times ``scale``) are written straight into its block,
    so no per-band table is made."""
    edge = _edges(n_mels, fmin, fmax)
    firsts, offsets = _extent(sample_rate, n_fft, n_mels, edge)
    best = [0] * (n_mels + 1)   # best[i]: cost of bands 0..i-1
    cut = [0] * (n_mels + 1)
    for i in range(1, n_mels + 1):
        best[i] = -1
        lo, hi = n_fft, 0
        for j in range(i - 1, -1, -1):      # block j..i-1, its bins lo..hi-1
            lo = min(lo, firsts[j])
            hi = max(hi, firsts[j] + offsets[j + 1] - offsets[j])
            c = best[j] + (i - j) * max(1, hi - lo) + cost
            if best[i] < 0 or c < best[i]:
                best[i], cut[i] = c, j
    bounds = []
    i = n_mels
    while i > 0:
        bounds.append((cut[i], i))
        i = cut[i]
    blocks = []
    for a, b in reversed(bounds):
        lo, hi = n_fft, 0
        for m in range(a, b):
            lo = min(lo, firsts[m])
            hi = max(hi, firsts[m] + offsets[m + 1] - offsets[m])
        hi = max(hi, lo + 1)
        mat = np.zeros((b - a, hi - lo))
        for m in range(a, b):
            if offsets[m + 1] > offsets[m]:
                _band(edge(m), edge(m + 1), edge(m + 2), sample_rate, n_fft, firsts[m],
                      mat[m - a], firsts[m] - lo, scale)
        blocks.append((lo, hi, mat))
    return blocks


def dct_matrix(n_mfcc, n_mels):
    """DCT-II, orthonormal: row k = s_k cos(pi k (2n+1) / 2N), s_0 = sqrt(1/N), else sqrt(2/N)."""
    d = np.zeros((n_mfcc, n_mels))
    for k in range(n_mfcc):
        s = math.sqrt((1.0 if k == 0 else 2.0) / n_mels)
        for n in range(n_mels):
            d[k, n] = s * math.cos(math.pi * k * (2 * n + 1) / (2 * n_mels))
    return d


def hann(n):
    """Periodic Hann window of length n (scipy.signal.get_window('hann', n))."""
    w = np.zeros(n)
    for i in range(n):
        w[i] = 0.5 - 0.5 * math.cos(2.0 * math.pi * i / n)
    return w


class _Slices:
    """``_SLICE[a:b:c]`` is the slice object itself (MicroPython has no ``slice()`` call)."""

    def __getitem__(self, key):
        return key


_SLICE = _Slices()


class MFCC:
    """Averaged MFCCs of a window, fed one ``n_fft`` frame at a time (module docstring).

    Made once: the tables (window, mel blocks scaled by 1/4, DCT scaled by 10 / n_frames), two
    frame buffers (a pair's real and imaginary parts), the stacked power spectra and their block
    views.
    """

    def __init__(self, features=None):
        p = DEFAULTS if features is None else features
        self.n_fft = n = p["n_fft"]
        self.hop = p["hop"]
        self.window = p["window"]
        self.pre_trigger = p["pre_trigger"]
        self.n_mels = p["n_mels"]
        self.n_frames = nf = 1 + (self.window - self.n_fft) // self.hop
        self._win = hann(n)
        blocks = mel_blocks(p["sample_rate"], n, self.n_mels, p["fmin"], p["fmax"],
                            max(1, BLOCK_COST_MACS // nf), 0.25)    # the powers come out x4
        lo, hi = n, 0
        for b0, b1, mat in blocks:
            lo, hi = min(lo, b0), max(hi, b1)
        self._lo, self._hi = lo, hi
        self._k = _SLICE[lo:hi]                 # bins lo..hi-1, and n - lo..n - hi + 1
        self._nk = _SLICE[n - lo:n - hi:-1]     # (made once: no slice built per pair)
        self._odd = nf - 1 if nf % 2 else -1       # an odd last frame's index, paired with 0s
        cols = nf + nf % 2                          # its partner's column past the window's
        self._power = np.zeros((hi - lo, cols))    # column j: frame j's |X|^2, bins lo..hi-1
        self._cols = [self._power[:, j] for j in range(cols)]
        self._mats = tuple([mat for b0, b1, mat in blocks])
        self._views = tuple([self._power[b0 - lo:b1 - lo] for b0, b1, mat in blocks])
        self._dct = dct_matrix(p["n_mfcc"], self.n_mels) * (10.0 / nf)
        self._re = np.zeros(n)
        self._im = np.zeros(n)
        self._first = None          # the windowed first frame of a pair, waiting (in _re)
        self.frames = 0
        self.spare = None           # a block the owner keeps for the transform (add_frame)

    def reset(self):
        self._power -= self._power  # zero, in place (the column and block views stay valid)
        self._first = None
        self.frames = 0

    def add_frame(self, x):
        """Add one frame of ``n_fft`` int16 samples (a dense int16 ndarray, e.g. the audio
        ring's view, or any buffer of int16): windowed at once, transformed with the next one
        (an odd last frame with zeros). A float frame has twice the bytes: ulab refuses it
        ("out array is too small")."""
        j = self.frames
        if j >= self.n_frames:
            raise ValueError("mfcc.add_frame: the window has its %d frames; reset() first"
                             % self.n_frames)
        x1 = self._first
        x2 = self._re if x1 is None else self._im
        utils.from_int16_buffer(x, out=x2)  # the samples as floats, in place (nothing allocated)
        x2 *= self._win
        self.frames = j + 1
        if x1 is not None:          # the pair's second frame
            self._first = None
            self._pair(x1, x2, j - 1)
        elif j != self._odd:        # its first: waits for the second
            self._first = x2
        else:                       # an odd last frame, paired with zeros
            x1 = self._im
            x1 -= x1
            self._pair(x2, x1, j)

    def _pair(self, x1, x2, j):
        """Transform frames j (``x1``) and j + 1 (``x2``) as one, ``fft(x1 + i x2)``, and add
        their power spectra into columns j and j + 1 (zero since reset()); a method of its own
        so that ``add_frame``'s call state stays on the C stack (over 11 words MicroPython puts
        it on the GC heap: ``fun_bc_call``, ``py/objfun.c``).

        The transform's two new arrays need a hole on the heap: when even the automatic
        collection finds none, ``spare`` (a block the owner took at start-up, in the
        unfragmented region) is let go and collected, and the transform tried once more. Only
        ``+=`` / ``-=`` write into the columns and every result is read through the name it was
        computed under: the unix port's ulab stand-in (tools/mpstubs) makes ``*=`` a new array,
        ulab writes in place; both give the same columns."""
        try:
            re, im = np.fft.fft(x1, x2)
        except MemoryError:
            if self.spare is None:
                raise
            self.spare = None
            gc.collect()
            re, im = np.fft.fft(x1, x2)
        a = re[self._k]             # Zr[k], k = lo..hi-1
        b = re[self._nk]            # Zr[n - k]
        c = im[self._k]
        d = im[self._nk]
        a += b                      # Zr[k] + Zr[n - k]
        c -= d                      # Zi[k] - Zi[n - k]
        b += b
        b -= a                      # Zr[n - k] - Zr[k]: minus (Zr[k] - Zr[n - k]), same square
        d += d
        d += c                      # Zi[k] + Zi[n - k]
        b *= b
        d *= d
        q = self._cols[j + 1]
        q += b
        q += d                      # 4 |X2|^2
        a *= a
        c *= c
        p = self._cols[j]
        p += a
        p += c                      # 4 |X1|^2

    def coefficients(self):
        """n_mfcc MFCCs of the mean log-mel (dB) over the window's frames (all added)."""
        if self.frames != self.n_frames:
            raise ValueError("mfcc.coefficients: %d of the window's %d frames added"
                             % (self.frames, self.n_frames))
        e = np.concatenate(tuple(map(np.dot, self._mats, self._views)))
        e += AMIN                   # = max(e, AMIN) in float32 for e >= 2**-9 (module docstring)
        e = np.log10(e)
        if self._odd >= 0:
            e = e[:, :self._odd + 1]
        e = np.sum(e, axis=1)
        return np.dot(self._dct, e)


def compute(window, features=None):
    """MFCCs of one whole window as a list of floats.

    ``window``: int16 little-endian sample bytes (bytes, bytearray, ``array.array('h')``; what
    the host passes, e.g. ``samples.astype('<i2').tobytes()``), or a list / ndarray of int16
    sample values (made an int16 array here).
    """
    m = MFCC(features)
    if isinstance(window, (bytes, bytearray, array.array)):
        x = np.frombuffer(window, dtype=np.int16)
    else:
        x = np.array(window, dtype=np.int16)
    if len(x) < m.window:
        raise ValueError("mfcc.compute: %d samples, the window needs %d" % (len(x), m.window))
    for f in range(m.n_frames):
        start = f * m.hop
        m.add_frame(x[start:start + m.n_fft])
    return list(m.coefficients())
