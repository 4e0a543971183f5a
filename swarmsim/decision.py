"""The agent loop of the paper's Algorithm 1 (typos corrected, docs/model.md), over all robots.

Every robot is in exploration E (fixed ``explore_steps``) or dissemination D
(``max(1, round(disseminate_steps * g))`` steps, g from the strategy). Each
timestep, after the radio exchange:

1. beliefs carried by delivered heartbeats from senders in D are recorded in
   the receiver's set B (the latest message of each distinct sender), in either
   state of the receiver;
2. robots in E observe the feature under them and update their estimate;
3. at the end of E the strategy gives the modulation g and the robot enters D;
4. at the end of D the strategy updates the belief, B is cleared and the robot
   returns to E (the paper's line 16 is a typo: it says D).

The strategy itself (DC, DMMD, MFDM, ...) lives in :mod:`swarmsim.strategies`. The two
states, ``EXPLORATION`` and ``DISSEMINATION``, are defined once, in
:mod:`swarmsim.kernels.decision` (the compiled state machine needs them, and the kernels
import nothing of this module).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.mixins import NDArrayOperatorsMixin

from swarmsim.jit import arg
from swarmsim.kernels import decision as kdecision
from swarmsim.kernels.decision import EXPLORATION


def widened(rows: np.ndarray, slots: int) -> np.ndarray:
    """A copy of the per-robot rows ``rows`` (N, k) with ``slots`` >= k columns, zeros after k: the
    growth of a sparse per-robot table (B here, MFDM's memory)."""
    out = np.zeros((rows.shape[0], slots), dtype=rows.dtype)
    out[:, :rows.shape[1]] = rows
    return out


class BeliefSet:
    """The belief sets B of all robots, sparse: robot i's B is ``size[i]`` slots of
    ``sender[i]``, ``opinion[i]`` and ``rho[i]``, in the order the senders were first heard.

    Its memory is N x (the largest B held so far, doubled when a robot's B outgrows it), never
    N x N; clearing a B is ``size[i] = 0``. :meth:`opinion_of` and :meth:`rho_of` read
    entries by (receiver, sender); :class:`DenseView` gives the dense (N, N) reading.
    """

    def __init__(self, count: int, slots: int = 8):
        self.count = int(count)
        slots = max(1, min(int(slots), self.count))
        self.sender = np.zeros((count, slots), dtype=np.int64)
        self.opinion = np.zeros((count, slots), dtype=np.int8)
        self.rho = np.zeros((count, slots))
        self.size = np.zeros(count, dtype=np.int64)

    def grow(self) -> None:
        """Double the slots per robot (up to N), keeping every entry."""
        slots = min(2 * self.sender.shape[1], self.count)
        self.sender, self.opinion, self.rho = (widened(a, slots) for a in (self.sender, self.opinion, self.rho))

    def slots_of(self, receivers: np.ndarray, senders: np.ndarray) -> np.ndarray:
        """The slot of each (receiver, sender) pair, -1 where the sender is not in that B."""
        return kdecision.slots_of(arg(receivers, np.int64), arg(senders, np.int64), self.sender, self.size)

    def opinion_of(self, receivers: np.ndarray, senders: np.ndarray) -> np.ndarray:
        """The recorded opinion of each (receiver, sender) pair; every sender must be in that B."""
        receivers = arg(receivers, np.int64)
        return self.opinion[receivers, self.slots_of(receivers, senders)]

    def rho_of(self, receivers: np.ndarray, senders: np.ndarray) -> np.ndarray:
        """The recorded rho of each (receiver, sender) pair; every sender must be in that B."""
        receivers = arg(receivers, np.int64)
        return self.rho[receivers, self.slots_of(receivers, senders)]

    def put(self, receivers, senders, opinions, rhos=0.5) -> None:
        """Set entries of B (tests and tools; the loop records through :func:`record_beliefs`)."""
        receivers, senders = np.broadcast_arrays(np.atleast_1d(receivers), np.atleast_1d(senders))
        opinions, rhos = np.broadcast_to(opinions, receivers.shape), np.broadcast_to(rhos, receivers.shape)
        while int(self.size.max(initial=0)) + len(receivers) > self.sender.shape[1] < self.count:
            self.grow()
        kdecision.put(arg(receivers, np.int64), arg(senders, np.int64), arg(opinions, np.int8),
                      arg(rhos, np.float64), self.sender, self.opinion, self.rho, self.size)

    def dense(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows ``rows`` of B as dense (len(rows), N) has, opinion and rho arrays."""
        rows = arg(rows, np.int64)
        has = np.zeros((len(rows), self.count), dtype=bool)
        opinion = np.zeros((len(rows), self.count), dtype=np.int8)
        rho = np.zeros((len(rows), self.count))
        kdecision.dense_rows(rows, self.sender, self.opinion, self.rho, self.size, has, opinion, rho)
        return has, opinion, rho


class DenseView(NDArrayOperatorsMixin):
    """A read-only (N, N) reading of B (``d.b_has``, ``d.b_belief``, ``d.b_rho``): indexing it
    as a numpy array builds only the rows asked for; ``np.asarray`` builds all N x N."""

    def __init__(self, beliefs: BeliefSet, which: int):
        self._beliefs, self._which = beliefs, which

    @property
    def shape(self) -> tuple[int, int]:
        return (self._beliefs.count, self._beliefs.count)

    def __getitem__(self, key):
        key = key if isinstance(key, tuple) else (key,)
        rows = np.arange(self._beliefs.count)[key[0]]
        block = self._beliefs.dense(np.ravel(rows))[self._which]
        return block[(np.arange(block.shape[0]).reshape(np.shape(rows)), *key[1:])]

    def __setitem__(self, key, value):
        raise TypeError("B is read-only here: record with swarmsim.decision.record_beliefs or BeliefSet.put")

    def __array__(self, dtype=None, copy=None):
        block = self._beliefs.dense(np.arange(self._beliefs.count))[self._which]
        return block if dtype is None else block.astype(dtype)

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):  # operators: those of the dense array
        inputs = tuple(np.asarray(x) if isinstance(x, DenseView) else x for x in inputs)
        return getattr(ufunc, method)(*inputs, **kwargs)

    def __len__(self) -> int:
        return self._beliefs.count

    def __iter__(self):
        return iter(np.asarray(self))

    def __getattr__(self, name):  # .any(), .sum(), .copy(), ...: those of the dense array
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(np.asarray(self), name)


@dataclass
class DecisionState:
    """Per-robot decision arrays (structure of arrays over robots)."""

    state: np.ndarray  # int8, EXPLORATION or DISSEMINATION
    phase_t: np.ndarray  # int64, steps spent in the current state
    phase_len: np.ndarray  # int64, length of the current state
    belief: np.ndarray  # int8, 0 or 1
    samples_one: np.ndarray  # int64, feature-1 samples in the current E period
    samples_total: np.ndarray  # int64, samples in the current E period
    estimate: np.ndarray  # float64, the robot's estimate of the feature-1 ratio
    g: np.ndarray  # float64, last modulation
    beliefs: BeliefSet  # B: per robot, the latest opinion and rho of each distinct sender heard
    concentration: np.ndarray  # float64, MFDM's C (NaN for other strategies)
    locked: np.ndarray  # bool, MFDM's locked decision

    @classmethod
    def initial(cls, count: int, beliefs: np.ndarray, phase_t: np.ndarray, explore_steps: int) -> DecisionState:
        """Every robot in E with the given beliefs and E counters."""
        return cls(
            state=np.full(count, EXPLORATION, dtype=np.int8),
            phase_t=phase_t.astype(np.int64),
            phase_len=np.full(count, explore_steps, dtype=np.int64),
            belief=beliefs.astype(np.int8),
            samples_one=np.zeros(count, dtype=np.int64),
            samples_total=np.zeros(count, dtype=np.int64),
            estimate=np.full(count, 0.5),
            g=np.ones(count),
            beliefs=BeliefSet(count),
            concentration=np.full(count, np.nan),
            locked=np.zeros(count, dtype=bool),
        )

    @property
    def b_has(self) -> DenseView:
        """B as a read-only (N, N) view: ``b_has[i, j]``, robot i holds a message from sender j."""
        return DenseView(self.beliefs, 0)

    @property
    def b_belief(self) -> DenseView:
        """``b_belief[i, j]``: the latest opinion (belief or vote) of sender j in i's B (0 if none)."""
        return DenseView(self.beliefs, 1)

    @property
    def b_rho(self) -> DenseView:
        """``b_rho[i, j]``: the latest estimate (rho) of sender j in i's B (0 if none)."""
        return DenseView(self.beliefs, 2)

    @property
    def rho(self) -> np.ndarray:
        """The estimate of the ratio of the robot's *current* belief (DC's and DMMD's rho_i)."""
        return np.where(self.belief == 1, self.estimate, 1.0 - self.estimate)

    def rho_at(self, idx: np.ndarray) -> np.ndarray:
        """``rho[idx]``, computed for those robots only."""
        return kdecision.rho(arg(idx, np.int64), self.belief, self.estimate)


def initial_beliefs(count: int, mode: str, rng: np.random.Generator) -> np.ndarray:
    """Independent 50/50 beliefs (``random``) or exactly half of each, shuffled (``balanced``)."""
    if mode == "random":
        return (rng.random(count) < 0.5).astype(np.int8)
    beliefs = np.zeros(count, dtype=np.int8)
    beliefs[: count // 2] = 1
    if count % 2:
        beliefs[-1] = int(rng.random() < 0.5)
    return beliefs[rng.permutation(count)]


def initial_phases(count: int, mode: str, explore_steps: int, rng: np.random.Generator) -> np.ndarray:
    """E counters uniformly at random in the E period (``random``) or all zero (``zero``)."""
    if mode == "random":
        return rng.integers(0, explore_steps, size=count)
    return np.zeros(count, dtype=np.int64)


def record_beliefs(
    d: DecisionState, sender: np.ndarray, receiver: np.ndarray, carried: np.ndarray | None = None
) -> np.ndarray:
    """Record the opinions of delivered heartbeats whose sender is in D; returns the mask used.

    ``sender``/``receiver`` are the delivered heartbeats of this step; the sender's
    state, opinion and rho are those it broadcast at the start of the step. ``carried``
    (N,) is the opinion each robot's heartbeat carries (the strategy's
    :meth:`~swarmsim.strategies.base.Strategy.vote`); its belief when not given.
    """
    carried = arg(d.belief if carried is None else carried, np.int8)
    sender, receiver = arg(sender, np.int64), arg(receiver, np.int64)
    b = d.beliefs
    taken = np.empty(len(sender), dtype=bool)
    start = 0
    while True:  # a receiver's B full: grow B, record on from that heartbeat
        start = kdecision.record(sender, receiver, carried, d.state, d.belief, d.estimate, b.sender, b.opinion,
                                 b.rho, b.size, taken, start)
        if start == len(sender):
            return taken
        b.grow()


def _record_and_advance(d: DecisionState, sender: np.ndarray, receiver: np.ndarray, carried: np.ndarray,
                        features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`record_beliefs` and then ``kdecision.advance``, in one compiled call unless a B is full."""
    carried = arg(carried, np.int8)
    sender, receiver = arg(sender, np.int64), arg(receiver, np.int64)
    b = d.beliefs
    taken = np.empty(len(sender), dtype=bool)
    start, end_e, end_d = kdecision.record_and_advance(sender, receiver, carried, d.state, d.belief, d.estimate,
                                                       b.sender, b.opinion, b.rho, b.size, taken, d.phase_t,
                                                       d.phase_len, d.samples_one, d.samples_total, features)
    if start == len(sender):
        return end_e, end_d
    while start < len(sender):  # a receiver's B full: grow B, record on from that heartbeat
        b.grow()
        start = kdecision.record(sender, receiver, carried, d.state, d.belief, d.estimate, b.sender, b.opinion, b.rho,
                                 b.size, taken, start)
    return kdecision.advance(d.state, d.phase_t, d.phase_len, d.samples_one, d.samples_total, features)


class DecisionLoop:
    """Drives one strategy through the E/D state machine for all robots."""

    def __init__(self, strategy, explore_steps: int, disseminate_steps: int):
        self.strategy = strategy
        self.explore_steps = int(explore_steps)
        self.disseminate_steps = int(disseminate_steps)
        # a built-in strategy's hooks as one compiled call (None: the hooks), unless replaced on the instance
        compiled = getattr(strategy, "compiled_rule", None)
        self._rule = compiled() if compiled is not None else None
        self._hooks = vars(strategy) if hasattr(strategy, "__dict__") else {}

    def step(
        self,
        d: DecisionState,
        t: int,
        sender: np.ndarray,
        receiver: np.ndarray,
        feature_samples: np.ndarray,
        rng: np.random.Generator,
    ) -> None:
        """One timestep of decision work after the radio exchange (see module docstring)."""
        features = arg(feature_samples, np.int8)
        rule = self.compiled()
        if rule is not None:
            sender, receiver = arg(sender, np.int64), arg(receiver, np.int64)
            b = d.beliefs
            start = kdecision.decide(sender, receiver, d.state, d.belief, d.estimate, b.sender, b.opinion, b.rho,
                                     b.size, d.phase_t, d.phase_len, d.samples_one, d.samples_total, features, d.g,
                                     self.explore_steps, self.disseminate_steps, rule)
            if start < len(sender):
                self.resume(d, t, sender, receiver, features, start, rng)
            return
        if self.strategy.hears_beliefs:
            taken = record_beliefs(d, sender, receiver, self.strategy.vote(d))
            if taken.any():
                self.strategy.on_beliefs(d, receiver[taken], sender[taken], t)
            end_e, end_d = kdecision.advance(d.state, d.phase_t, d.phase_len, d.samples_one, d.samples_total, features)
        else:  # nothing between recording and advancing: one compiled call
            end_e, end_d = _record_and_advance(d, sender, receiver, self.strategy.vote(d), features)
        self._end_periods(d, t, end_e, end_d, rng)

    def compiled(self) -> int | None:
        """The strategy's compiled rule (:func:`swarmsim.kernels.decision.decide`), or None where its hooks
        must run: it has none, or one of them is replaced on the instance."""
        return self._rule if self._rule is not None and self._hooks.keys().isdisjoint(self.strategy.HOOKS) else None

    def resume(self, d: DecisionState, t: int, sender: np.ndarray, receiver: np.ndarray, features: np.ndarray,
               start: int, rng: np.random.Generator) -> None:
        """Go on where a full B stopped the compiled decisions at heartbeat ``start``: grow B, record
        the rest, then the hooks' way (``sender``, ``receiver``: int64; ``features``: int8)."""
        b = d.beliefs
        taken = np.empty(len(sender), dtype=bool)
        while start < len(sender):
            b.grow()
            start = kdecision.record(sender, receiver, d.belief, d.state, d.belief, d.estimate, b.sender, b.opinion,
                                     b.rho, b.size, taken, start)
        end_e, end_d = kdecision.advance(d.state, d.phase_t, d.phase_len, d.samples_one, d.samples_total, features)
        self._end_periods(d, t, end_e, end_d, rng)

    def _end_periods(self, d: DecisionState, t: int, end_e: np.ndarray, end_d: np.ndarray,
                     rng: np.random.Generator) -> None:
        """The hooks of the robots whose E or D period ended, and the strategy's :meth:`after_step`."""
        if len(end_e):
            g = arg(self.strategy.end_exploration(d, end_e), np.float64)
            kdecision.begin_dissemination(end_e, g, d.g, d.state, d.phase_t, d.phase_len, self.disseminate_steps)

        if len(end_d):
            self.strategy.end_dissemination(d, end_d, rng)
            kdecision.begin_exploration(end_d, d.beliefs.size, d.state, d.phase_t, d.phase_len, d.samples_one,
                                        d.samples_total, self.explore_steps)

        self.strategy.after_step(d, t)
