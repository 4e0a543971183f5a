"""CA-Co, communication-aware coordinated: a candidate at random with probability reward / total.

Negative rewards count as 0; when every candidate's reward is 0 the choice is uniform
(:func:`swarmsim.kernels.choice.proportional`).
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import arg
from swarmsim.kernels import choice as kchoice
from swarmsim.planners.base import Planner


class CoordinatedCommsAware(Planner):
    """Choose an area with probability proportional to its (non-negative) reward."""

    name = "caco"
    label = "CA-Co"
    colour = "tab:orange"
    rule = kchoice.PROPORTIONAL

    def choose(self, rewards, valid, rng):
        u = rng.random(len(valid))
        return kchoice.proportional(arg(rewards, np.float64), arg(valid, bool), u)
