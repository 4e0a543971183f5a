"""Dynamic communication maps: the denied mask changes between steps (docs/model.md, "Dynamic maps").

:func:`make_dynamics` builds the dynamics of a scenario's ``dynamics.kind`` from the
run's initial denied mask (``None`` for ``static``, so a static run does no work per
step). After ``t`` completed steps the simulation calls :meth:`MapDynamics.change`,
which returns the new ``(denied, quality)`` maps, or ``None`` when nothing changed:

- ``drift``: the initial mask translated by the whole part of ``velocity * t`` cells,
  wrapping around the arena or, under ``reflect``, bouncing off the walls as one rigid
  body (its bounding box stays inside);
- ``grow``: the denied count follows a triangle wave between ``ratio_min`` and
  ``ratio_max`` that starts at ``comms.denied_ratio`` on its rising side; a continuous
  region grows at its outer frontier and shrinks at its inner frontier without breaking
  apart, distributed patches appear and vanish;
- ``redraw``: a fresh mask of the same layout every ``every`` steps;
- ``schedule``: given q_c maps at given steps.

Every random draw comes from the generator passed in (the run's ``maps`` stream); the
feature map never changes. Nothing here does I/O: scheduled maps arrive as arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swarmsim.config import Scenario
from swarmsim.layouts import LAYOUTS
from swarmsim.layouts.continuous import grow_region, shrink_region
from swarmsim.layouts.distributed import remove_patches
from swarmsim.world import checked_quality, denied_mask, quality_from_mask

__all__ = [
    "Drift", "Grow", "MapDynamics", "Redraw", "Schedule", "grow_ratio", "grow_region", "make_dynamics",
    "reflect_position", "remove_patches", "shrink_region", "whole_cells",
]

def whole_cells(offset: float) -> int:
    """The whole part of an offset in cells, toward zero; within 1e-9 of a whole cell counts as it."""
    return int(math.copysign(math.floor(abs(offset) + 1e-9), offset))


def reflect_position(position: int, free: int) -> int:
    """An integer position folded into ``[0, free]`` by bouncing off both ends (0 if ``free`` is 0)."""
    if free <= 0:
        return 0
    k = position % (2 * free)
    return free - abs(free - k)


class MapDynamics:
    """How the denied mask of a run changes; subclasses define :meth:`_mask`."""

    def __init__(self, scenario: Scenario, denied: np.ndarray):
        self.mask = np.array(denied, dtype=bool)
        self.edge_quality = scenario.comms.edge_quality
        self.falloff = scenario.comms.falloff

    def change(self, t: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
        """The maps ``(denied, quality)`` for the steps after ``t`` completed ones, or None if unchanged."""
        mask = self._mask(t, rng)
        if mask is None:
            return None
        self.mask = mask
        return mask.copy(), quality_from_mask(mask, self.edge_quality, self.falloff)

    def _mask(self, t: int, rng: np.random.Generator) -> np.ndarray | None:
        raise NotImplementedError


class Drift(MapDynamics):
    """The initial mask translated by whole cells, wrapping or reflecting at the walls."""

    def __init__(self, scenario: Scenario, denied: np.ndarray):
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


def grow_ratio(t: int, start: float, low: float, high: float, period: int) -> float:
    """The triangle wave between ``low`` and ``high``, ``period`` steps per cycle, at ``start`` for t = 0.

    It rises first (from ``start`` toward ``high``) unless ``start`` is ``high``.
    """
    if high <= low:
        return low
    phase = (start - low) / (high - low) / 2 + t / period
    x = phase % 1.0
    return low + (high - low) * (2 * x if x < 0.5 else 2 - 2 * x)


class Grow(MapDynamics):
    """The denied count follows :func:`grow_ratio`; regions grow and shrink, patches appear and vanish."""

    def __init__(self, scenario: Scenario, denied: np.ndarray):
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


class Redraw(MapDynamics):
    """A fresh mask of the scenario's layout (same count) every ``dynamics.every`` steps."""

    def __init__(self, scenario: Scenario, denied: np.ndarray):
        super().__init__(scenario, denied)
        self.every = scenario.dynamics.every
        self.comms = scenario.comms

    def _mask(self, t, rng):
        if t % self.every:
            return None
        return denied_mask(self.comms, self.mask.shape[0], rng)


class Schedule(MapDynamics):
    """Given q_c maps that take over after given steps (denied where q_c = 0, as for a map file)."""

    def __init__(self, scenario: Scenario, denied: np.ndarray, maps: Sequence[np.ndarray]):
        super().__init__(scenario, denied)
        steps = [step for step, _ in scenario.dynamics.schedule]
        if len(maps) != len(steps):
            raise ValueError(f"dynamics.schedule lists {len(steps)} maps, {len(maps)} were given")
        size = self.mask.shape[0]
        self.maps = dict(zip(steps, (checked_quality(q, size) for q in maps), strict=True))

    def change(self, t, rng):
        quality = self.maps.get(t)
        if quality is None:
            return None
        self.mask = quality <= 0.0
        return self.mask.copy(), quality.copy()


KINDS = {"drift": Drift, "grow": Grow, "redraw": Redraw}


def make_dynamics(scenario: Scenario, denied: np.ndarray,
                  schedule_maps: Sequence[np.ndarray] | None = None) -> MapDynamics | None:
    """The dynamics of ``scenario`` starting from the run's initial denied mask; None if static.

    ``schedule_maps`` are the q_c arrays of ``dynamics.schedule`` in its order
    (see :func:`swarmsim.mapfile.load_schedule_maps`).
    """
    kind = scenario.dynamics.kind
    if kind == "static":
        return None
    if kind == "schedule":
        if schedule_maps is None:
            raise ValueError("scenario sets dynamics.schedule: load its maps with "
                             "swarmsim.mapfile.load_schedule_maps and pass them as schedule_maps "
                             "(or use swarmsim.make_simulation)")
        return Schedule(scenario, denied, schedule_maps)
    return KINDS[kind](scenario, denied)
