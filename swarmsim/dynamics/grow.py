"""``grow``: the denied count follows a triangle wave between ``ratio_min`` and ``ratio_max``
that starts at ``comms.denied_ratio`` on its rising side; a continuous region grows at its
outer frontier and shrinks at its inner frontier without breaking apart, distributed
patches appear and vanish (the layout's own ``grow`` and ``shrink``)."""

from __future__ import annotations

import numpy as np

from swarmsim.dynamics.base import DynamicsScenario, LayoutChange
from swarmsim.layouts import LAYOUTS


def grow_ratio(t: int, start: float, low: float, high: float, period: int) -> float:
    """The triangle wave between ``low`` and ``high``, ``period`` steps per cycle, at ``start`` for t = 0.

    It rises first (from ``start`` toward ``high``) unless ``start`` is ``high``.
    """
    if high <= low:
        return low
    phase = (start - low) / (high - low) / 2 + t / period
    x = phase % 1.0
    return low + (high - low) * (2 * x if x < 0.5 else 2 - 2 * x)


class Grow(LayoutChange):
    """The denied count follows :func:`grow_ratio`; regions grow and shrink, patches appear and vanish."""

    name = "grow"
    keys = ("ratio_min", "ratio_max", "period", "update_every")

    @classmethod
    def check(cls, scenario: DynamicsScenario) -> None:
        super().check(scenario)
        dyn, comms = scenario.dynamics, scenario.comms
        if dyn.ratio_min > dyn.ratio_max:
            raise ValueError(f"dynamics.ratio_min: {dyn.ratio_min} is greater than dynamics.ratio_max "
                             f"{dyn.ratio_max}")
        if not dyn.ratio_min <= comms.denied_ratio <= dyn.ratio_max:
            raise ValueError(f"comms.denied_ratio: {comms.denied_ratio} lies outside [dynamics.ratio_min, "
                             f"dynamics.ratio_max] = [{dyn.ratio_min}, {dyn.ratio_max}]; the grow schedule "
                             "starts from it")

    def __init__(self, scenario: DynamicsScenario, denied: np.ndarray):
        super().__init__(scenario, denied)
        self.cfg = scenario.dynamics
        self.comms = scenario.comms
        self.cells = self.mask.size

    def target(self, t: int) -> int:
        """The denied cell count after ``t`` steps."""
        cfg = self.cfg
        ratio = grow_ratio(t, self.comms.denied_ratio, cfg.ratio_min, cfg.ratio_max, cfg.period)
        return int(round(ratio * self.cells))

    def _mask(self, t, rng):
        if t % self.cfg.update_every:
            return None
        diff = self.target(t) - int(self.mask.sum())
        if diff == 0:
            return None
        mask = self.mask.copy()
        layout = LAYOUTS[self.comms.layout]
        (layout.grow if diff > 0 else layout.shrink)(mask, abs(diff), self.comms, rng)
        return mask
