"""The stand-in's ``ulab.numpy.fft`` (``code/numpy/fft/fft_tools.c``)."""
import math
from ulab.numpy._ndarray import float
from ulab.numpy._create import array, zeros


def fft(re, im=None):
    """Iterative radix-2 FFT; ulab returns the tuple (real, imaginary), both new float arrays."""
    n = re.shape[0]
    if len(re.shape) != 1 or n & (n - 1) or n == 0:
        raise ValueError("input array length must be power of 2")
    xr = array(re, float)
    xi = zeros((n,)) if im is None else array(im, float)
    r, i = xr._d, xi._d
    j = 0
    for k in range(1, n):
        bit = n >> 1
        while j & bit:
            j ^= bit
            bit >>= 1
        j |= bit
        if k < j:
            r[k], r[j] = r[j], r[k]
            i[k], i[j] = i[j], i[k]
    size = 2
    while size <= n:
        half = size >> 1
        ang = -2.0 * math.pi / size
        for m in range(half):
            wr = math.cos(ang * m)
            wi = math.sin(ang * m)
            for s in range(m, n, size):
                t = s + half
                tr = wr * r[t] - wi * i[t]
                ti = wr * i[t] + wi * r[t]
                r[t] = r[s] - tr
                i[t] = i[s] - ti
                r[s] += tr
                i[s] += ti
        size <<= 1
    return xr, xi

