"""Outcomes of a run (docs/model.md): consensus, estimate error, trajectory hash, trace, map history."""

from __future__ import annotations

import hashlib
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from swarmsim.diagnostics import DIAGNOSTIC_FIELDS
from swarmsim.jit import arg
from swarmsim.kernels import diagnostics as kdiag
from swarmsim.kernels import world as kworld

TRACE_COLUMNS = ("t", "fraction_one", "fraction_d", "mean_obs_c", "messages_delivered", "locked_fraction",
                 *DIAGNOSTIC_FIELDS, "denied_ratio", "map_error")
#: The columns of :data:`TRACE_COLUMNS` that hold integers (the others hold floats, NaN where a
#: step has no value).
TRACE_INTEGERS = ("t", "messages_delivered")


def consensus_belief(beliefs: np.ndarray) -> int | None:
    """The common belief if every robot holds the same one, else None."""
    if len(beliefs) == 0:
        return None
    first = int(beliefs[0])
    if isinstance(beliefs, np.ndarray) and beliefs.dtype == np.int8 and beliefs.flags.c_contiguous:
        return first if kworld.all_equal(beliefs, beliefs[0]) else None
    return first if bool(np.all(np.asarray(beliefs) == first)) else None


def estimate_error(estimates: np.ndarray, true_ratio: float) -> float:
    """Median over robots of |estimate - true| / true (absolute error when true is 0)."""
    err = np.abs(np.asarray(estimates, dtype=float) - true_ratio)
    if true_ratio > 0:
        err = err / true_ratio
    return float(np.median(err))


#: The outcomes a result row can have: a run's (:func:`classify`), or ``error`` for a replicate
#: that failed.
OUTCOMES = ("correct", "incorrect", "none", "error")


def count_outcomes(rows: Iterable[Mapping]) -> Counter:
    """How many rows have each outcome (0 for an outcome that no row has)."""
    return Counter(row.get("outcome") for row in rows)


def classify(belief: int | None, dominant: int | None) -> str:
    """``correct``, ``incorrect`` or ``none`` (no consensus). With no dominant feature any consensus is incorrect."""
    if belief is None:
        return "none"
    return "correct" if dominant is not None and belief == dominant else "incorrect"


class TrajectoryHash:
    """A sha256 chain over every timestep's positions (float64), states (int8) and beliefs (int8).

    ``digest_t = sha256(digest_{t-1} || positions || states || beliefs)``, starting from 32
    zero bytes. Equal final digests mean identical trajectories. A step's bytes are kept in a
    buffer of :data:`PENDING_BYTES` and chained with the next ones' when it is full or the digest
    is read (the same chain: hashing a run's steps together costs less than one by one between
    its other work). A kernel may write a step's bytes itself (:meth:`room`, then :meth:`wrote`).
    The state is some 64 kB, so a simulation that holds it can be copied and pickled.
    """

    #: The size of the buffer of the steps' bytes not yet chained (larger if one step needs it).
    PENDING_BYTES = 1 << 16

    def __init__(self) -> None:
        self._digest = bytes(32)
        self._buffer = np.empty(self.PENDING_BYTES, dtype=np.uint8)
        self._blocks: list[int] = []  # the byte counts of the steps in the buffer, in order
        self._held = 0

    def update(self, positions: np.ndarray, states: np.ndarray, beliefs: np.ndarray) -> None:
        """Add one timestep (the arrays' bytes are copied)."""
        positions, states, beliefs = arg(positions, np.float64), arg(states, np.int8), arg(beliefs, np.int8)
        nbytes = positions.nbytes + states.nbytes + beliefs.nbytes
        kdiag.write_step(positions, states, beliefs, *self.room(nbytes))
        self.wrote(nbytes)

    def room(self, nbytes: int) -> tuple[np.ndarray, int]:
        """The buffer (uint8) and the offset at which the next step's ``nbytes`` bytes go."""
        if self._held + nbytes > len(self._buffer):
            self._chain()
            if nbytes > len(self._buffer):
                self._buffer = np.empty(nbytes, dtype=np.uint8)
        return self._buffer, self._held

    def wrote(self, nbytes: int) -> None:
        """Account for a step of ``nbytes`` bytes written at the offset :meth:`room` gave."""
        self._blocks.append(nbytes)
        self._held += nbytes

    def _chain(self) -> None:
        digest, at, data = self._digest, 0, memoryview(self._buffer)
        for nbytes in self._blocks:
            h = hashlib.sha256(digest)
            h.update(data[at:at + nbytes])
            digest = h.digest()
            at += nbytes
        self._digest, self._blocks, self._held = digest, [], 0

    def hexdigest(self) -> str:
        if self._blocks:
            self._chain()
        return self._digest.hex()


class MapHistory:
    """The map of a dynamic run at its start and after every change: steps and denied masks.

    q_c follows from a mask by the falloff of docs/model.md, except for scheduled map
    files, so ``keep_quality`` keeps q_c itself too. Masks are held bit-packed.
    """

    def __init__(self, keep_quality: bool = False):
        self.keep_quality = keep_quality
        self.steps: list[int] = []
        self._packed: list[np.ndarray] = []
        self._quality: list[np.ndarray] = []
        self._shape: tuple[int, int] = (0, 0)

    def record(self, t: int, denied: np.ndarray, quality: np.ndarray) -> None:
        """Keep the maps in force from step ``t`` on."""
        self._shape = denied.shape
        self.steps.append(int(t))
        self._packed.append(np.packbits(denied, axis=None))
        if self.keep_quality:
            self._quality.append(np.array(quality, dtype=np.float64))

    def __len__(self) -> int:
        return len(self.steps)

    def arrays(self) -> dict[str, np.ndarray]:
        """``step`` (K,), ``denied`` (K, size, size) and, if kept, ``quality`` (K, size, size)."""
        cells = self._shape[0] * self._shape[1]
        denied = np.array([np.unpackbits(p, count=cells).reshape(self._shape) for p in self._packed], dtype=bool)
        out = {"step": np.array(self.steps, dtype=np.int64), "denied": denied.reshape(len(self), *self._shape)}
        if self.keep_quality:
            out["quality"] = np.array(self._quality).reshape(len(self), *self._shape)
        return out


@dataclass
class Trace:
    """Per-timestep series of a run, one list per column of :data:`TRACE_COLUMNS` (and the
    :class:`MapHistory` of a dynamic run)."""

    columns: dict[str, list] = field(default_factory=lambda: {c: [] for c in TRACE_COLUMNS})
    maps: MapHistory | None = None  # the map history of a dynamic run

    def append(self, **row) -> None:
        for name in TRACE_COLUMNS:
            self.columns[name].append(row[name])

    def __len__(self) -> int:
        return len(self.columns["t"])

    def as_arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.columns.items()}

    def rows(self):
        """Iterate the trace as tuples in column order."""
        return zip(*(self.columns[c] for c in TRACE_COLUMNS), strict=True)

    def every(self, n: int) -> Trace:
        """The rows of every ``n``-th step (``t % n == 0``: the same steps in every replicate),
        without the map history: the trace of a batch replicate (``--trace-every n``)."""
        keep = [i for i, t in enumerate(self.columns["t"]) if t % n == 0]
        return Trace({c: [values[i] for i in keep] for c, values in self.columns.items()})


@dataclass(frozen=True)
class RunResult:
    """What a finished (or stopped) run reports."""

    seed: int
    outcome: str
    consensus_step: int | None
    consensus_belief: int | None
    correct: bool
    steps_run: int
    estimate_error: float
    trajectory_hash: str
    true_fill_ratio: float
    mean_estimate: float
    locked_fraction: float
    messages_delivered: int
    map_error: float
    mean_neighbours: float
    mean_neighbours_e: float
    mean_neighbours_d: float
    denied_fraction: float
    denied_fraction_e: float
    denied_fraction_d: float
    largest_cluster: float
    coverage: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def frozen(a: np.ndarray) -> np.ndarray:
    """A read-only copy of ``a`` (what a :class:`Snapshot` holds)."""
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Snapshot:
    """A read-only view of the run after ``t`` completed timesteps (all arrays are copies)."""

    t: int
    positions: np.ndarray  # (N, 2)
    waypoints: np.ndarray  # (N, 2)
    state: np.ndarray  # (N,) 0 = E, 1 = D
    belief: np.ndarray  # (N,)
    locked: np.ndarray  # (N,) bool (MFDM)
    concentration: np.ndarray  # (N,) NaN unless MFDM
    estimate: np.ndarray  # (N,) estimate of the feature-1 ratio
    obs_c: np.ndarray  # (N,) this step's observation, NaN where none
    store_count: np.ndarray  # (N,) observations held
    links: np.ndarray  # (M, 2) delivered heartbeats this step, (sender, receiver)
    messages_delivered: int
    fraction_one: float
    fraction_d: float
    consensus_step: int | None
    consensus_belief: int | None
    outcome: str | None  # None while the run goes on
    done: bool
    map_version: int  # 0 for the initial map, +1 at every change
    map_changed_at: int  # t of the last map change (0: the initial map)
    denied_ratio: float  # fraction of denied cells in the current map
