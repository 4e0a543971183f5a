"""DC, Direct Comparison of option quality (Valentini et al. 2016; paper Algorithm 2).

The estimate rho_i is the fraction of the last E period's samples that show the
robot's current belief; robots broadcast belief and rho; g = 1. At the end of D
a robot picks one (belief, rho) uniformly from B and adopts that belief if its
rho is strictly greater than its own. An empty B keeps the belief.
"""

from __future__ import annotations

import numpy as np

from swarmsim.decision import DecisionState
from swarmsim.strategies.base import Strategy, pick_random_sender


class DirectComparison(Strategy):
    """DC: adopt a random neighbour's belief when its estimate is strictly better."""

    name = "dc"
    label = "DC"
    reads_sections = ()

    def end_dissemination(self, d: DecisionState, idx: np.ndarray, rng: np.random.Generator) -> None:
        chosen = pick_random_sender(d, idx, rng)
        ok = chosen >= 0
        rows, cols = idx[ok], chosen[ok]
        better = d.beliefs.rho_of(rows, cols) > d.rho_at(rows)
        d.belief[rows[better]] = d.beliefs.opinion_of(rows[better], cols[better])
