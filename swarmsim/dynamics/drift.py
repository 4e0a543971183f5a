"""``drift``: the initial mask translated by the whole part of ``velocity * t`` cells, wrapping
around the arena or, under ``reflect``, bouncing off the walls as one rigid body (its
bounding box stays inside)."""

from __future__ import annotations

import math

import numpy as np

from swarmsim.dynamics.base import DynamicsScenario, LayoutChange


def whole_cells(offset: float) -> int:
    """The whole part of an offset in cells, toward zero; within 1e-9 of a whole cell counts as it."""
    return int(math.copysign(math.floor(abs(offset) + 1e-9), offset))


def reflect_position(position: int, free: int) -> int:
    """An integer position folded into ``[0, free]`` by bouncing off both ends (0 if ``free`` is 0)."""
    if free <= 0:
        return 0
    k = position % (2 * free)
    return free - abs(free - k)


class Drift(LayoutChange):
    """The initial mask translated by whole cells, wrapping or reflecting at the walls."""

    name = "drift"
    keys = ("velocity", "edges", "update_every")

    def __init__(self, scenario: DynamicsScenario, denied: np.ndarray):
        super().__init__(scenario, denied)
        cfg = scenario.dynamics
        self.base = self.mask.copy()
        self.velocity = cfg.velocity
        self.reflect = cfg.edges == "reflect"
        self.update_every = cfg.update_every
        size = self.base.shape[0]
        self.low, self.free = [0, 0], [0, 0]
        for axis in (0, 1):
            span = np.flatnonzero(self.base.any(axis=1 - axis))
            if len(span):
                self.low[axis] = int(span[0])
                self.free[axis] = size - int(span[-1] - span[0] + 1)
        self.shift = (0, 0)

    def shift_at(self, t: int) -> tuple[int, int]:
        """Cells the mask is displaced by after ``t`` steps, per axis."""
        shift = []
        for axis in (0, 1):
            whole = whole_cells(self.velocity[axis] * t)
            if self.reflect:
                whole = reflect_position(self.low[axis] + whole, self.free[axis]) - self.low[axis]
            shift.append(whole % self.base.shape[0])
        return shift[0], shift[1]

    def _mask(self, t, rng):
        if t % self.update_every or not self.base.any():
            return None
        shift = self.shift_at(t)
        if shift == self.shift:
            return None
        self.shift = shift
        # Under reflect the bounding box stays inside the arena, so the roll never wraps a denied cell.
        return np.roll(self.base, shift, axis=(0, 1))
