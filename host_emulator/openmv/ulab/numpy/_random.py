"""``ulab.numpy.random`` (ulab 6.5+, so profile 4.6 only; ``code/numpy/random/random.c``):
``Generator(seed)`` with ``random``, ``uniform`` and ``normal``. The board uses xoroshiro128++;
the emulator uses numpy's PCG64, so the numbers differ but the forms and dtypes do not.
"""

import numpy as _np

from host_emulator.openmv.ulab import _ndarray as _nd


def _shape(size):
    if size is None:
        return None
    return (size,) if type(size) is int else tuple(size)


class Generator:
    """A seeded random number generator (``Generator(seed=None)``)."""

    def __init__(self, seed=None):
        self._rng = _np.random.default_rng(seed)

    def _draw(self, host):
        if _np.ndim(host) == 0:
            return float(_np.float32(host))
        dev = _nd.device()
        res = _nd.new(_np.asarray(host, dtype=_np.float32), dev)
        _nd.charge(dev, res.size)
        return res

    def random(self, size=None, out=None):
        host = self._rng.random(_shape(size))
        if out is not None:
            out._a[...] = self._rng.random(out._a.shape)
            return out
        return self._draw(host)

    def uniform(self, low=0.0, high=1.0, size=None):
        return self._draw(self._rng.uniform(low, high, _shape(size)))

    def normal(self, loc=0.0, scale=1.0, size=None):
        return self._draw(self._rng.normal(loc, scale, _shape(size)))
