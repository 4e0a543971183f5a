"""``redraw``: a fresh mask of the scenario's layout (same count) every ``dynamics.every`` steps."""

from __future__ import annotations

import numpy as np

from swarmsim.dynamics.base import DynamicsScenario, LayoutChange
from swarmsim.world import denied_mask


class Redraw(LayoutChange):
    """A fresh mask of the scenario's layout (same count) every ``dynamics.every`` steps."""

    name = "redraw"
    keys = ("every",)

    def __init__(self, scenario: DynamicsScenario, denied: np.ndarray):
        super().__init__(scenario, denied)
        self.every = scenario.dynamics.every
        self.comms = scenario.comms

    def _mask(self, t, rng):
        if t % self.every:
            return None
        return denied_mask(self.comms, self.mask.shape[0], rng)
