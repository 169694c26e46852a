"""Counter-keyed random streams for Numba kernels.

Each map cell gets its own xoshiro256+ stream, seeded through SplitMix64 from the key
(seed, band, cell). A cell is always computed by one thread from its own stream, so the maps are
bit-identical for any ``NUMBA_NUM_THREADS`` and any chunking of the cells.
"""

from __future__ import annotations

import numba as nb
import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)
_S11, _S17, _S45, _S19 = np.uint64(11), np.uint64(17), np.uint64(45), np.uint64(19)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2^-53


@nb.njit(cache=True, inline="always")
def splitmix64(x):
    """One SplitMix64 output for input ``x`` (a strong 64-bit mixer)."""
    z = x + _GOLDEN
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@nb.njit(cache=True)
def stream_key(seed, band_id):
    """Key of one (seed, band) pair; mixed so nearby seeds give unrelated streams."""
    return splitmix64(splitmix64(np.uint64(seed)) ^ np.uint64(band_id))


@nb.njit(cache=True, inline="always")
def seed_state(state, key, index):
    """Fill the 4-word xoshiro256+ state for stream ``index`` under ``key``."""
    x = splitmix64(key ^ (np.uint64(index) * _GOLDEN))
    for i in range(4):
        x = splitmix64(x + np.uint64(i))
        state[i] = x


@nb.njit(cache=True, inline="always")
def _rotl(x, k):
    return (x << k) | (x >> (np.uint64(64) - k))


@nb.njit(cache=True, inline="always")
def next_uniform(s):
    """A double in the open interval (0, 1) from the top 53 bits of xoshiro256+."""
    result = s[0] + s[3]
    t = s[1] << _S17
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = _rotl(s[3], _S45)
    # The top 53 bits fit an int64, whose conversion to double is one instruction.
    return (np.float64(np.int64(result >> _S11)) + 0.5) * _TO_UNIT


@nb.njit(cache=True)
def uniforms(key, index, n):
    """``n`` uniforms of one stream (for tests of the generator itself)."""
    s = np.empty(4, dtype=np.uint64)
    seed_state(s, np.uint64(key), index)
    out = np.empty(n)
    for i in range(n):
        out[i] = next_uniform(s)
    return out
