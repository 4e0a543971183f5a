"""DMMD, Direct Modulation of Majority-based Decisions (Valentini et al. 2015, 2016; Algorithm 3).

Same estimate as DC; robots broadcast their belief; g = rho_i, so a robot that
is more confident of its belief disseminates longer. At the end of D the robot
takes the majority over the latest belief of each distinct sender in B plus its
own. Ties keep its own belief (``dmmd.tie: keep``, default) or go to 1
(``dmmd.tie: one``, the paper's Algorithm 3 as printed).
"""

from __future__ import annotations

import numpy as np

from swarmsim.decision import DecisionState
from swarmsim.kernels.decision import MAJORITY_KEEP, MAJORITY_ONE
from swarmsim.strategies.base import Strategy, majority


class DirectModulationMajority(Strategy):
    """DMMD: dissemination time proportional to rho, then a local majority vote."""

    name = "dmmd"
    label = "DMMD"
    reads_sections = ("dmmd",)
    rule = MAJORITY_KEEP  # the hooks below, compiled (kernels/decision.decide)

    def rule_for(self, rule: int) -> int:
        return MAJORITY_ONE if self.scenario.dmmd.tie == "one" else MAJORITY_KEEP

    def end_exploration(self, d: DecisionState, idx: np.ndarray) -> np.ndarray:
        self.update_estimate_last_period(d, idx)
        return d.rho_at(idx)

    def end_dissemination(self, d: DecisionState, idx: np.ndarray, rng: np.random.Generator) -> None:
        d.belief[idx] = majority(d, idx, self.scenario.dmmd.tie)
