"""``np.random.default_rng([*prefix, index])`` for many indices, cheaply (host speed only).

Every camera frame of the virtual walk draws its exposure and noise offset from its own
stream, ``default_rng([seed, 1, index])``; building one costs ~10-30 us (NumPy's
``SeedSequence`` hashing and the PCG64 seeding), more than the two draws it serves. Here the
``SeedSequence`` hash (NumPy's ``bit_generator.pyx``: ``hashmix``/``mix`` over a 4-word pool,
then ``generate_state(4, uint64)``) runs vectorised over a block of indices, the PCG64 seeding
(``pcg64_set_seed``: state 0, ``inc = 2 seq + 1``, step, add the seed, step) in Python
integers, and one reused ``Generator`` takes each resulting state, so its draws are those of
a fresh ``default_rng`` bit for bit (``tests/test_virtual_paw_speed.py`` compares the states
and the draws). Words of 32 bits only: a prefix or an index of 2^32 or more, or a negative
one, goes to ``default_rng`` itself.
"""
import numpy as np

_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_M32 = 0xFFFFFFFF
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341
_M128 = (1 << 128) - 1
POOL = 4


def _constants(init, mult, n):
    """The hash constant before and after each of ``n`` successive hashmix calls."""
    out, h = [], init
    for _ in range(n):
        nxt = (h * mult) & _M32
        out.append((np.uint32(h), np.uint32(nxt)))
        h = nxt
    return out


_HASH_A = _constants(_INIT_A, _MULT_A, POOL + POOL * (POOL - 1))
_HASH_B = _constants(_INIT_B, _MULT_B, 2 * 4)


def _hashmix(value, k, table):
    before, after = table[k]
    value = (value ^ before) * after
    return value ^ (value >> np.uint32(16))


def _mix(x, y):
    r = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
    return r ^ (r >> np.uint32(16))


def pcg64_states(prefix, indices):
    """``[(state, inc), ...]``: the PCG64 state of ``default_rng([*prefix, i])`` for each of
    ``indices`` (every word in 0 .. 2^32 - 1, fewer than POOL words in all)."""
    idx = np.asarray(indices, np.uint32)
    words = [np.full(idx.shape, w, np.uint32) for w in prefix] + [idx]
    assert len(words) < POOL, "the fast path assumes fewer entropy words than the pool"
    with np.errstate(over="ignore"):
        k = 0
        pool = []
        for i in range(POOL):
            pool.append(_hashmix(words[i] if i < len(words) else np.zeros_like(idx), k, _HASH_A))
            k += 1
        for src in range(POOL):
            for dst in range(POOL):
                if src != dst:
                    pool[dst] = _mix(pool[dst], _hashmix(pool[src], k, _HASH_A))
                    k += 1
        out = [_hashmix(pool[i % POOL], i, _HASH_B) for i in range(8)]
    # the uint64 words of generate_state(4, uint64) (little-endian pairs), as Python ints
    u = [(out[2 * n].astype(np.uint64) | (out[2 * n + 1].astype(np.uint64) << np.uint64(32)))
         .tolist() for n in range(4)]
    states = []
    for u0, u1, u2, u3 in zip(*u):
        inc = (((u2 << 64) | u3) << 1 | 1) & _M128
        state = (inc + ((u0 << 64) | u1)) & _M128        # state 0 stepped is inc
        states.append(((state * _PCG_MULT + inc) & _M128, inc))
    return states


class Streams:
    """``streams.at(index)`` is a Generator in the state of ``default_rng([*prefix, index])``
    (the same Generator object every call: draw from it before the next ``at``)."""

    BLOCK = 64

    def __init__(self, prefix):
        self.prefix = tuple(int(p) for p in prefix)
        self._fast = all(0 <= p <= _M32 for p in self.prefix) and len(self.prefix) < POOL - 1
        self._bits = np.random.PCG64()
        self._gen = np.random.Generator(self._bits)
        self._first, self._states = 0, []

    def at(self, index):
        index = int(index)
        if not (self._fast and 0 <= index <= _M32):
            return np.random.default_rng([*self.prefix, index])
        j = index - self._first
        if not 0 <= j < len(self._states):
            stop = min(index + self.BLOCK, _M32 + 1)
            self._first, self._states = index, pcg64_states(self.prefix, range(index, stop))
            j = 0
        state, inc = self._states[j]
        self._bits.state = {"bit_generator": "PCG64", "state": {"state": state, "inc": inc},
                            "has_uint32": 0, "uinteger": 0}
        return self._gen
