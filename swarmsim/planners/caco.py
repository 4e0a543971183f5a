"""CA-Co, communication-aware coordinated: a candidate at random with probability reward / total.

Negative rewards count as 0; when every candidate's reward is 0 the choice is uniform.
"""

from __future__ import annotations

import numpy as np

from swarmsim.planners.base import Planner, pick_among


class CoordinatedCommsAware(Planner):
    """Choose an area with probability proportional to its (non-negative) reward."""

    name = "caco"

    def choose(self, rewards, valid, rng):
        u = rng.random(len(valid))
        weights = np.where(valid, np.maximum(rewards, 0.0), 0.0)
        total = weights.sum(axis=1)
        uniform = pick_among(valid, u)
        cum = np.cumsum(weights, axis=1)
        target = (u * total)[:, None]
        # first area whose cumulative weight exceeds u * total, among positive weights
        hit = (cum > target) & (weights > 0)
        # if rounding leaves u * total at or past the last cumulative sum, take the last positive area
        last = weights.shape[1] - 1 - np.argmax((weights > 0)[:, ::-1], axis=1)
        weighted = np.where(hit.any(axis=1), np.argmax(hit, axis=1), last)
        return np.where(total > 0, weighted, uniform)
