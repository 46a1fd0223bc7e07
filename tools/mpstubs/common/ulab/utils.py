"""Stand-in for ``ulab.utils``: ``spectrogram`` as in ulab 5.1.1 / 6.7.3.

``spectrogram(x)`` returns a new float array of the same length N holding |FFT(x)| over all
N bins (no window, no normalisation). The ``scratchpad=``, ``out=`` and ``log=`` keywords exist
from ulab 6.7.3 (profile 4.6); with ``out=`` no new array is made.
"""
import math
import _profile
from ulab import numpy as np


def spectrogram(x, im=None, **kw):
    if kw and not _profile.SPECTROGRAM_KWARGS:
        raise TypeError("function doesn't take keyword arguments")
    re, imag = np.fft.fft(x, im)
    out = kw.get("out")
    if out is None:
        out = re
    log = kw.get("log", False)
    r, i, o = re._d, imag._d, out._d
    for k in range(re.shape[0]):
        v = math.sqrt(r[k] * r[k] + i[k] * i[k])
        o[out._o + k * out.strides_e[0]] = math.log(v) if log else v
    return out
