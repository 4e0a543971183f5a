"""CA-G, communication-aware greedy: the candidate of highest reward, ties at random.

Rewards within a relative 1e-9 of the maximum count as tied, so that two GP
backends that agree to rounding error make the same choice.
"""

from __future__ import annotations

import numpy as np

from swarmsim.planners.base import TIE_TOLERANCE, Planner, pick_among


class GreedyCommsAware(Planner):
    """Choose the area of highest reward (ties uniformly at random)."""

    name = "cag"

    def choose(self, rewards, valid, rng):
        masked = np.where(valid, rewards, -np.inf)
        best = masked.max(axis=1, keepdims=True)
        tied = valid & (masked >= best - TIE_TOLERANCE * (np.abs(best) + 1.0))
        return pick_among(tied, rng.random(len(valid)))
