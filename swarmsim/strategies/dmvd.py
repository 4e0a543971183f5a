"""DMVD, Direct Modulation of Voter-based Decisions (Valentini et al. 2016).

Same estimate and modulation as DMMD (g = rho_i); at the end of D the robot
adopts the belief of one sender chosen uniformly from B (the voter model).
An empty B keeps the belief. Not in the paper: the natural first extra strategy.
"""

from __future__ import annotations

import numpy as np

from swarmsim.decision import DecisionState
from swarmsim.strategies.base import Strategy, pick_random_sender


class DirectModulationVoter(Strategy):
    """DMVD: dissemination time proportional to rho, then copy a random neighbour."""

    name = "dmvd"
    label = "DMVD"
    reads_sections = ()

    def end_exploration(self, d: DecisionState, idx: np.ndarray) -> np.ndarray:
        self.update_estimate_last_period(d, idx)
        return d.rho_at(idx)

    def end_dissemination(self, d: DecisionState, idx: np.ndarray, rng: np.random.Generator) -> None:
        chosen = pick_random_sender(d, idx, rng)
        ok = chosen >= 0
        d.belief[idx[ok]] = d.beliefs.opinion_of(idx[ok], chosen[ok])
