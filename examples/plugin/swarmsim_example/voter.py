"""``weighted_voter``: at the end of D, copy the belief of one sender in B, chosen with
probability proportional to ``rho ** exponent`` (the sender's estimate of its own option,
as its heartbeat carried it). ``exponent: 0`` is the plain voter model (DMVD's rule); the
larger it is, the more the choice favours confident neighbours."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from swarmsim.plugins import Section, register_section, register_strategy
from swarmsim.strategies import Strategy


class WeightedVoterKeys(Section):
    """The ``weighted_voter`` section of a scenario."""

    exponent: float = Field(1.0, ge=0, le=50)


register_section("weighted_voter", WeightedVoterKeys)


@register_strategy
class WeightedVoter(Strategy):
    """Dissemination time proportional to rho (as DMVD), then a rho-weighted voter."""

    name = "weighted_voter"
    label = "WV"

    def __init__(self, scenario):
        super().__init__(scenario)
        self.exponent = scenario.weighted_voter.exponent

    def end_exploration(self, d, idx):
        self.update_estimate_last_period(d, idx)
        return d.rho_at(idx)

    def end_dissemination(self, d, idx, rng):
        weights = np.where(d.b_has[idx], d.b_rho[idx] ** self.exponent, 0.0)
        cumulative = np.cumsum(weights, axis=1)
        total = cumulative[:, -1]
        u = rng.random(len(idx))  # one draw per robot, heard anyone or not
        chosen = np.minimum((cumulative < (u * total)[:, None]).sum(axis=1), d.b_has.shape[1] - 1)
        ok = total > 0
        d.belief[idx[ok]] = d.b_belief[idx[ok], chosen[ok]]
