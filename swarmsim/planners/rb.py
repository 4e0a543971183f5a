"""RB, the random baseline: a candidate area uniformly at random."""

from __future__ import annotations

from swarmsim.kernels import choice as kchoice
from swarmsim.planners.base import Planner, pick_among


class RandomBaseline(Planner):
    """Choose a candidate uniformly at random; no GP is consulted."""

    name = "rb"
    label = "RB"
    colour = "tab:grey"
    needs_rewards = False
    ignores = ("samples", "explore_reward")
    rule = kchoice.UNIFORM

    def choose(self, rewards, valid, rng):
        return pick_among(valid, rng.random(len(valid)))
