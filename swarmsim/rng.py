"""Random streams: one SeedSequence per run, spawned into named, independent streams.

Each subsystem draws from its own generator, named in :data:`STREAMS` (the one list of
names: :class:`Streams` refuses any other, so a typo cannot create a stream). A stream's seed is
derived from the run's SeedSequence and the stream's *name* (not its position),
so adding a new consumer of randomness never shifts the streams of the others.
"""

from __future__ import annotations

import zlib

import numpy as np

#: The names of a run's random streams.
STREAMS = ("maps", "placement", "beliefs", "radio", "strategy", "planner", "store")


def as_seed_sequence(seed: int | np.random.SeedSequence) -> np.random.SeedSequence:
    """Accept an int seed or a SeedSequence (e.g. a batch replicate's child)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    return np.random.SeedSequence(int(seed))


def replicate_seed(root: int, replicate: int) -> np.random.SeedSequence:
    """The SeedSequence of replicate ``i``: equal to ``SeedSequence(root).spawn(n)[i]`` for any n > i."""
    return np.random.SeedSequence(int(root), spawn_key=(int(replicate),))


def stream(seq: np.random.SeedSequence, name: str) -> np.random.Generator:
    """The generator of the named stream of a run."""
    key = zlib.crc32(name.encode("utf-8"))
    child = np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, key))
    return np.random.Generator(np.random.PCG64(child))


class Streams:
    """All named generators of one run (the names of :data:`STREAMS`), created on first use."""

    def __init__(self, seed: int | np.random.SeedSequence):
        self.seed_sequence = as_seed_sequence(seed)
        self._cache: dict[str, np.random.Generator] = {}

    def __getattr__(self, name: str) -> np.random.Generator:
        if name.startswith("_"):
            raise AttributeError(name)
        if name not in STREAMS:
            raise AttributeError(f"no random stream named {name!r}; the streams are {', '.join(STREAMS)}")
        if name not in self._cache:
            self._cache[name] = stream(self.seed_sequence, name)
        generator = self._cache[name]
        setattr(self, name, generator)  # later reads are plain attribute reads
        return generator
