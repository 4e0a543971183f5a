"""Random streams: one SeedSequence per run, spawned into named, independent streams.

Each subsystem draws from its own generator, named in :data:`STREAMS` (the one list of
names: :class:`Streams` refuses any other, so a typo cannot create a stream). A stream's seed is
derived from the run's SeedSequence and the stream's *name* (not its position),
so adding a new consumer of randomness never shifts the streams of the others.

Kernels draw from a stream without a Python call: :func:`state_words` aliases a PCG64
generator's state memory as four ``uint64`` words that :mod:`swarmsim.kernels.pcg` advances in
place, so the kernels' draws and the generator's own are one stream, bit for bit.
"""

from __future__ import annotations

import ctypes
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


def state_words(generator: np.random.Generator) -> np.ndarray | None:
    """The generator's PCG64 state as a writable ``uint64`` array of 4 over its own memory (the
    128-bit state's low and high halves, then the increment's), for :mod:`swarmsim.kernels.pcg`;
    None unless the bit generator is a ``PCG64`` whose memory holds exactly ``bit_generator.state``
    in that layout (callers then draw in Python).

    The array keeps the generator alive; it must never be copied as data (pickled, deep-copied):
    a copy would be a stream of its own. Make it again from the copied generator instead.
    """
    bits = getattr(generator, "bit_generator", None)
    if type(bits) is not np.random.PCG64:  # PCG64DXSM and any other bit generator: not this algorithm
        return None
    try:
        state = bits.state
        address = ctypes.c_void_p.from_address(bits.ctypes.state_address).value  # pcg64_state.pcg_state
        if state.get("bit_generator") != "PCG64" or not address:
            return None
        memory = (ctypes.c_uint64 * 4).from_address(address)
        words = np.frombuffer(memory, dtype=np.uint64)
    except (AttributeError, KeyError, TypeError, ValueError):
        return None
    mask = (1 << 64) - 1
    want = [state["state"]["state"], state["state"]["inc"]]
    if [int(w) for w in words] != [want[0] & mask, want[0] >> 64, want[1] & mask, want[1] >> 64]:
        return None
    memory.generator = generator  # the memory is the generator's: it lives as long as the array
    return words


class Streams:
    """All named generators of one run (the names of :data:`STREAMS`), created on first use.

    :meth:`words` gives a stream's state words for the kernels; copies and pickles of a
    ``Streams`` carry the generators only and make the words again from the copies.
    """

    def __init__(self, seed: int | np.random.SeedSequence):
        self.seed_sequence = as_seed_sequence(seed)
        self._cache: dict[str, np.random.Generator] = {}
        self._words: dict[str, np.ndarray | None] = {}

    def words(self, name: str) -> np.ndarray | None:
        """The state words of the named stream (:func:`state_words`; None: draw in Python)."""
        if name not in self._words:
            self._words[name] = state_words(getattr(self, name))
        return self._words[name]

    def __getstate__(self) -> dict:
        """The generators and the seed; not the words (views of the generators' memory)."""
        return {"seed_sequence": self.seed_sequence, "_cache": self._cache}

    def __setstate__(self, state: dict) -> None:
        self.seed_sequence = state["seed_sequence"]
        self._cache = dict(state["_cache"])
        self._words = {}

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
