"""Named random streams: one `np.random.Generator` per sensor, event or disturbance.

Each stream is spawned from the run's seed with a spawn key derived from its name (what
`SeedSequence.spawn` does with consecutive integers), so adding a stream never changes
another stream's numbers, and the same seed gives the same numbers in any process.
"""

import zlib

import numpy as np


def stream(seed: int, name: str) -> np.random.Generator:
    """The generator for the stream `name` of the run seeded with `seed`."""
    key = zlib.crc32(name.encode("utf-8"))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(key,))))
