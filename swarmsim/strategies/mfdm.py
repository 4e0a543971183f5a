"""MFDM, the multi-feature decision making of Ebert et al. (2018) as the paper describes it.

- Estimate: rho_1 is the cumulative fraction of feature-1 samples over all E
  periods, rho_0 = 1 - rho_1; the modulation is g = max(rho_1, rho_0).
- Belief update at the end of D: the majority rule of DMMD (same ``dmmd.tie``).
  As SPEC defines it the robot's own vote is its belief, so nothing links the
  feature samples to the beliefs and the swarm's choice is a fair coin (see
  docs/model.md). ``mfdm.own_vote: estimate`` (not the default) makes the own
  vote the feature its cumulative estimate favours (rho_1 > 0.5 votes 1,
  rho_1 < 0.5 votes 0, exactly 0.5 votes its belief).
- Concentration C starts at ``mfdm.concentration_init`` (0.5). Whenever a robot
  takes a belief b from a sender it has not heard from in the last
  ``mfdm.memory`` (180) timesteps, C = (1 - rate) C + rate b with rate 0.1.
  "Heard from" means a belief was taken from that sender (it was in D); every
  such reception refreshes the memory. Several fresh senders in one step are
  applied in ascending sender order.
- Lock-in: when C has stayed <= ``lock_threshold`` (0.1) or >= 1 - threshold
  for ``lock_steps`` (30) consecutive timesteps on the same side, the robot
  locks its decision (its current belief) and never changes belief again; it
  keeps cycling E and D, broadcasting it.
"""

from __future__ import annotations

import numpy as np

from swarmsim.decision import DecisionState
from swarmsim.strategies.base import Strategy, majority

NEVER = np.iinfo(np.int64).min // 2


class MultiFeature(Strategy):
    """MFDM: cumulative estimate, confidence modulation, concentration and lock-in."""

    name = "mfdm"

    def setup(self, d: DecisionState) -> None:
        n = len(d.belief)
        cfg = self.scenario.mfdm
        d.concentration[:] = cfg.concentration_init
        self.cum_one = np.zeros(n, dtype=np.int64)
        self.cum_total = np.zeros(n, dtype=np.int64)
        self.last_heard = np.full((n, n), NEVER, dtype=np.int64)
        self.side = np.full(n, -1, dtype=np.int8)
        self.streak = np.zeros(n, dtype=np.int64)

    def end_exploration(self, d: DecisionState, idx: np.ndarray) -> np.ndarray:
        self.cum_one[idx] += d.samples_one[idx]
        self.cum_total[idx] += d.samples_total[idx]
        total = self.cum_total[idx]
        has = total > 0
        d.estimate[idx[has]] = self.cum_one[idx[has]] / total[has]
        return np.maximum(d.estimate[idx], 1.0 - d.estimate[idx])

    def end_dissemination(self, d: DecisionState, idx: np.ndarray, rng: np.random.Generator) -> None:
        free = idx[~d.locked[idx]]
        own = None
        if self.scenario.mfdm.own_vote == "estimate":
            est = d.estimate[free]
            own = np.where(est > 0.5, 1, np.where(est < 0.5, 0, d.belief[free])).astype(np.int8)
        d.belief[free] = majority(d, free, self.scenario.dmmd.tie, own)

    def on_beliefs(self, d: DecisionState, receivers: np.ndarray, senders: np.ndarray, t: int) -> None:
        cfg = self.scenario.mfdm
        fresh = (t - self.last_heard[receivers, senders]) > cfg.memory
        self.last_heard[receivers, senders] = t
        if not fresh.any():
            return
        r, s = receivers[fresh], senders[fresh]
        order = np.lexsort((s, r))
        rate = cfg.concentration_rate
        for k in order:
            d.concentration[r[k]] = (1.0 - rate) * d.concentration[r[k]] + rate * d.belief[s[k]]

    def after_step(self, d: DecisionState, t: int) -> None:
        cfg = self.scenario.mfdm
        c = d.concentration
        side = np.where(c <= cfg.lock_threshold, 0, np.where(c >= 1.0 - cfg.lock_threshold, 1, -1)).astype(np.int8)
        same = (side >= 0) & (side == self.side)
        self.streak = np.where(same, self.streak + 1, np.where(side >= 0, 1, 0))
        self.side = side
        d.locked |= self.streak >= cfg.lock_steps
