"""``schedule``: given q_c maps that take over after given steps (denied where q_c = 0, as for a
map file); the maps arrive as arrays (:func:`swarmsim.mapfile.load_schedule_maps` reads them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarmsim.dynamics.base import DynamicsScenario, MapDynamics
from swarmsim.world import checked_quality


class Schedule(MapDynamics):
    """Given q_c maps that take over after given steps (denied where q_c = 0, as for a map file)."""

    name = "schedule"
    keys = ("schedule",)

    @classmethod
    def check(cls, scenario: DynamicsScenario) -> None:
        if not scenario.dynamics.schedule:
            raise ValueError("dynamics.schedule: kind 'schedule' needs at least one [step, map_file] pair")

    @classmethod
    def make(cls, scenario: DynamicsScenario, denied: np.ndarray,
             schedule_maps: Sequence[np.ndarray] | None = None) -> Schedule:
        if schedule_maps is None:
            raise ValueError("scenario sets dynamics.schedule: load its maps with "
                             "swarmsim.mapfile.load_schedule_maps and pass them as schedule_maps "
                             "(or use swarmsim.make_simulation)")
        return cls(scenario, denied, schedule_maps)

    def __init__(self, scenario: DynamicsScenario, denied: np.ndarray, maps: Sequence[np.ndarray]):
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
