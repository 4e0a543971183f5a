"""CA-G, communication-aware greedy: the candidate of highest reward, ties at random.

Rewards within a relative 1e-9 of the maximum count as tied, so that two GP
backends that agree to rounding error make the same choice.
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import arg
from swarmsim.kernels import choice as kchoice
from swarmsim.planners.base import TIE_TOLERANCE, Planner


class GreedyCommsAware(Planner):
    """Choose the area of highest reward (ties uniformly at random)."""

    name = "cag"
    label = "CA-G"
    colour = "tab:blue"
    rule = kchoice.GREATEST

    def choose(self, rewards, valid, rng):
        u = rng.random(len(valid))
        return kchoice.greatest(arg(rewards, np.float64), arg(valid, bool), u, TIE_TOLERANCE)
