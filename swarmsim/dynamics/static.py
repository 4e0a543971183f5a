"""``static``: the paper's map, which never changes (no dynamics object, no work per step)."""

from __future__ import annotations

from swarmsim.dynamics.base import MapDynamics


class Static(MapDynamics):
    """The map stays as it was drawn (or loaded)."""

    name = "static"

    @classmethod
    def make(cls, scenario, denied, schedule_maps=None) -> None:
        return None
