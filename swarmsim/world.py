"""World maps: the feature map and the communication-quality map q_c.

Both are ``size x size`` arrays indexed ``[x, y]`` (x first), one cell per unit
of the arena; a point ``(px, py)`` lies in cell ``(floor(px), floor(py))``.
Everything here is a pure function of a scenario and a random generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swarmsim.jit import arg
from swarmsim.kernels import world as kworld
from swarmsim.layouts import LAYOUTS
from swarmsim.layouts.base import CommsKeys

__all__ = [
    "ArenaKeys", "FeatureKeys", "MapKeys", "WorldMaps", "WorldScenario", "cells_of", "checked_quality",
    "denied_mask", "feature_map", "make_world", "quality_from_mask", "sample_maps", "sample_maps_at",
]

# The keys the maps read, as Protocols: the scenario model (swarmsim.config) imports the
# dynamics registry, which draws its maps here, so the maps do not import the model.


class MapKeys(CommsKeys, Protocol):
    """The keys of the ``comms`` section the maps read (:class:`swarmsim.config.CommsConfig`)."""

    edge_quality: float
    falloff: float
    map_file: str | None


class ArenaKeys(Protocol):
    """The key of the ``arena`` section the maps read (:class:`swarmsim.config.ArenaConfig`)."""

    size: int


class FeatureKeys(Protocol):
    """The key of the ``features`` section the maps read (:class:`swarmsim.config.FeaturesConfig`)."""

    fill_ratio: float


class WorldScenario(Protocol):
    """The sections of a scenario (:class:`swarmsim.config.Scenario`) :func:`make_world` reads."""

    arena: ArenaKeys
    features: FeatureKeys
    comms: MapKeys


@dataclass(frozen=True)
class WorldMaps:
    """The static maps of one run."""

    features: np.ndarray  # int8 (size, size), 1 where feature 1 lies
    quality: np.ndarray  # float64 (size, size), q_c in [0, 1]
    denied: np.ndarray  # bool (size, size), q_c == 0 cells

    @property
    def size(self) -> int:
        return int(self.features.shape[0])

    @property
    def true_fill_ratio(self) -> float:
        """The fraction of cells that carry feature 1 (the ground truth)."""
        return float(self.features.mean())

    @property
    def dominant_feature(self) -> int | None:
        """1 or 0, whichever covers more cells; None when they tie exactly."""
        ones = int(self.features.sum())
        zeros = self.features.size - ones
        if ones == zeros:
            return None
        return 1 if ones > zeros else 0


def feature_map(size: int, fill_ratio: float, rng: np.random.Generator) -> np.ndarray:
    """Exactly ``round(fill_ratio * size**2)`` cells of feature 1 at random positions."""
    cells = size * size
    ones = int(round(fill_ratio * cells))
    flat = np.zeros(cells, dtype=np.int8)
    flat[rng.permutation(cells)[:ones]] = 1
    return flat.reshape(size, size)


def quality_from_mask(mask: np.ndarray, edge_quality: float, falloff: float) -> np.ndarray:
    """q = min(1, edge + (1 - edge) * d / falloff) outside the mask, 0 inside.

    d is the Euclidean distance (cell centre to cell centre) to the nearest denied cell.
    """
    if not mask.any():
        return np.ones(mask.shape, dtype=np.float64)
    distance = kworld.distance_to_mask(np.ascontiguousarray(mask, dtype=bool))
    quality = np.minimum(1.0, edge_quality + (1.0 - edge_quality) * distance / falloff)
    quality[mask] = 0.0
    return quality


def denied_mask(comms: CommsKeys, size: int, rng: np.random.Generator) -> np.ndarray:
    """The denied cells of a generated layout (:data:`swarmsim.layouts.LAYOUTS`), exactly ``round(denied_ratio * size**2)`` of them."""
    target = int(round(comms.denied_ratio * size * size))
    if target == 0:
        return np.zeros((size, size), dtype=bool)
    return LAYOUTS[comms.layout].draw(comms, size, target, rng)


def checked_quality(quality: np.ndarray, size: int) -> np.ndarray:
    """A given q_c map as float64, checked for the arena's shape and values in [0, 1] (ValueError)."""
    quality = np.array(quality, dtype=np.float64)
    if quality.shape != (size, size):
        raise ValueError(f"communication map has shape {quality.shape}, the arena needs ({size}, {size})")
    if not np.all(np.isfinite(quality)) or quality.min() < 0 or quality.max() > 1:
        raise ValueError("communication map values must lie in [0, 1]")
    return quality


def make_world(scenario: WorldScenario, rng: np.random.Generator, quality: np.ndarray | None = None) -> WorldMaps:
    """Build the maps of a run. ``quality`` replaces the generated q_c (a loaded map file)."""
    size = scenario.arena.size
    features = feature_map(size, scenario.features.fill_ratio, rng)
    if quality is None:
        mask = denied_mask(scenario.comms, size, rng)
        quality = quality_from_mask(mask, scenario.comms.edge_quality, scenario.comms.falloff)
    else:
        quality = checked_quality(quality, size)
    quality.setflags(write=False)
    features.setflags(write=False)
    denied = quality <= 0.0
    denied.setflags(write=False)
    return WorldMaps(features=features, quality=quality, denied=denied)


def cells_of(positions: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The grid cell ``(ix, iy)`` of each position, clipped to the arena."""
    return kworld.cells_of(arg(positions, np.float64), int(size))


def sample_maps(maps: WorldMaps, ix: np.ndarray, iy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q_c, the feature (int8) and the denied flag under robots in cells ``(ix, iy)``."""
    return kworld.sample(ix, iy, maps.quality, maps.features, maps.denied)


def sample_maps_at(maps: WorldMaps, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`sample_maps` at the cells of ``positions`` (N, 2) (:func:`cells_of`), in one call."""
    return kworld.sample_at(arg(positions, np.float64), maps.quality, maps.features, maps.denied)
