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

from swarmsim.jit import arg
from swarmsim.kernels import decision as kdecision
from swarmsim.kernels.decision import EXPLORATION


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
    b_has: np.ndarray  # bool (N, N): B[i] holds a message from sender j
    b_belief: np.ndarray  # int8 (N, N): latest opinion (belief or vote) of sender j recorded by i
    b_rho: np.ndarray  # float64 (N, N): latest estimate (rho) of sender j recorded by i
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
            b_has=np.zeros((count, count), dtype=bool),
            b_belief=np.zeros((count, count), dtype=np.int8),
            b_rho=np.zeros((count, count)),
            concentration=np.full(count, np.nan),
            locked=np.zeros(count, dtype=bool),
        )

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
    carried = d.belief if carried is None else carried
    return kdecision.record(arg(sender, np.int64), arg(receiver, np.int64), arg(carried, np.int8), d.state,
                            d.belief, d.estimate, d.b_has, d.b_belief, d.b_rho)


class DecisionLoop:
    """Drives one strategy through the E/D state machine for all robots."""

    def __init__(self, strategy, explore_steps: int, disseminate_steps: int):
        self.strategy = strategy
        self.explore_steps = int(explore_steps)
        self.disseminate_steps = int(disseminate_steps)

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
        taken = record_beliefs(d, sender, receiver, self.strategy.vote(d))
        if self.strategy.hears_beliefs and taken.any():
            self.strategy.on_beliefs(d, receiver[taken], sender[taken], t)
        end_e, end_d = kdecision.advance(d.state, d.phase_t, d.phase_len, d.samples_one, d.samples_total,
                                         arg(feature_samples, np.int8))

        if len(end_e):
            g = arg(self.strategy.end_exploration(d, end_e), np.float64)
            kdecision.begin_dissemination(end_e, g, d.g, d.state, d.phase_t, d.phase_len, self.disseminate_steps)

        if len(end_d):
            self.strategy.end_dissemination(d, end_d, rng)
            kdecision.begin_exploration(end_d, d.b_has, d.state, d.phase_t, d.phase_len, d.samples_one,
                                        d.samples_total, self.explore_steps)

        self.strategy.after_step(d, t)
