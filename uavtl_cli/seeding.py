"""Named random streams: every random choice in uavtl flows from (seed, stream[, more]).

NumPy's SeedSequence mixes the entropy words, so streams with different names never overlap and
adding a new stream never shifts an existing one.
"""

from __future__ import annotations

import zlib

import numpy as np


def stream_id(name: str) -> int:
    """A stable 32-bit number for a stream name (CRC32, identical on every platform)."""
    return zlib.crc32(name.encode())


def rng_for(seed: int, stream: str, *extra: int) -> np.random.Generator:
    """A NumPy generator for one named stream of one seed."""
    return np.random.default_rng(np.random.SeedSequence([seed, stream_id(stream), *extra]))
