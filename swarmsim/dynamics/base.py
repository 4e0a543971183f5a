"""The interface of a map dynamics kind: the keys it uses, its checks, and how the mask changes.

A kind is one module with a subclass of :class:`MapDynamics`, registered in
:data:`swarmsim.dynamics.DYNAMICS`. The scenario model asks the kind which ``dynamics``
keys it uses (:attr:`MapDynamics.keys`) and to check the keys that depend on others
(:meth:`MapDynamics.check`); a run makes it (:meth:`MapDynamics.make`) and asks it for
the maps after every step (:meth:`MapDynamics.change`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from swarmsim.layouts import LAYOUTS
from swarmsim.world import MapKeys, quality_from_mask


class DynamicsKeys(Protocol):
    """The keys of the ``dynamics`` section (:class:`swarmsim.config.DynamicsConfig`; the scenario
    model imports this registry, so the kinds do not import the model)."""

    kind: str
    velocity: tuple[float, float]
    edges: str
    ratio_min: float
    ratio_max: float
    period: int
    every: int
    update_every: int
    schedule: tuple[tuple[int, str], ...]


class DynamicsScenario(Protocol):
    """The sections of a scenario (:class:`swarmsim.config.Scenario`) a kind reads."""

    comms: MapKeys
    dynamics: DynamicsKeys


class MapDynamics:
    """How the denied mask of a run changes; subclasses define :meth:`_mask`.

    ``keys`` are the ``dynamics`` keys the kind uses (giving another one a value other
    than its default is an error).
    """

    name = "base"
    keys: tuple[str, ...] = ()

    @classmethod
    def check(cls, scenario: DynamicsScenario) -> None:
        """Raise ValueError (``SECTION.NAME: reason``) when the keys do not make this kind's run."""

    @classmethod
    def make(cls, scenario: DynamicsScenario, denied: np.ndarray,
             schedule_maps: Sequence[np.ndarray] | None = None) -> MapDynamics | None:
        """The dynamics of a run from its initial denied mask (None: nothing ever changes)."""
        return cls(scenario, denied)

    def __init__(self, scenario: DynamicsScenario, denied: np.ndarray):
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


class LayoutChange(MapDynamics):
    """A kind that moves the denied cells of a generated layout (drift, grow, redraw)."""

    @classmethod
    def check(cls, scenario: DynamicsScenario) -> None:
        comms = scenario.comms
        if comms.map_file:
            raise ValueError(f"dynamics.kind: '{cls.name}' changes a generated layout, but comms.map_file is set "
                             "(a changing map from files is kind 'schedule')")
        if not LAYOUTS[comms.layout].denies:
            raise ValueError(f"dynamics.kind: '{cls.name}' needs denied cells; layout '{comms.layout}' has none")
