"""World maps: the feature map and the communication-quality map q_c.

Both are ``size x size`` arrays indexed ``[x, y]`` (x first), one cell per unit
of the arena; a point ``(px, py)`` lies in cell ``(floor(px), floor(py))``.
Everything here is a pure function of a scenario and a random generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmsim.config import CommsConfig, Scenario
from swarmsim.jit import arg
from swarmsim.kernels import world as kworld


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


def continuous_mask(size: int, target: int, rng: np.random.Generator) -> np.ndarray:
    """One 4-connected region of ``target`` cells grown by random frontier expansion."""
    mask = np.zeros((size, size), dtype=bool)
    if target <= 0:
        return mask
    seed = divmod(int(rng.integers(size * size)), size)
    in_frontier = np.zeros((size, size), dtype=bool)
    in_frontier[seed] = True
    expand_region(mask, in_frontier, [seed], target, rng)
    return mask


def expand_region(mask: np.ndarray, in_frontier: np.ndarray, frontier: list, add: int,
                  rng: np.random.Generator) -> None:
    """Add ``add`` cells to ``mask`` in place, each drawn uniformly from the 4-neighbour frontier.

    ``frontier`` lists the candidate cells ``(x, y)`` and ``in_frontier`` marks every cell
    that is or ever was a candidate (the mask's cells included); both are updated in place.
    Stops early if the frontier runs out (the whole arena is in the mask).
    """
    size = mask.shape[0]
    for _ in range(add):
        if not frontier:
            return
        k = int(rng.integers(len(frontier)))
        frontier[k], frontier[-1] = frontier[-1], frontier[k]
        x, y = frontier.pop()
        mask[x, y] = True
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < size and 0 <= ny < size and not in_frontier[nx, ny]:
                in_frontier[nx, ny] = True
                frontier.append((nx, ny))


def patch_offsets(patch: int, shape: str) -> np.ndarray:
    """The cells ``(dx, dy)`` of a patch relative to its corner: a square or a disc of side ``patch``."""
    dx, dy = np.meshgrid(np.arange(patch), np.arange(patch), indexing="ij")
    offsets = np.stack([dx.ravel(), dy.ravel()], axis=1)
    if shape == "disc":
        centre = (patch - 1) / 2
        r2 = ((offsets - centre) ** 2).sum(axis=1)
        offsets = offsets[r2 <= (patch / 2) ** 2]
    return offsets


def distributed_mask(size: int, target: int, patch: int, shape: str, rng: np.random.Generator) -> np.ndarray:
    """Many small patches at random positions (overlaps allowed) until ``target`` cells are denied.

    A patch's corner is uniform over every position at which the patch overlaps the
    arena, and the patch is clipped at the walls, so every cell is equally likely to
    be covered. The last patch is trimmed cell by cell, in random order, so the count
    is exact.
    """
    mask = np.zeros((size, size), dtype=bool)
    add_patches(mask, target, patch, shape, rng)
    return mask


def add_patches(mask: np.ndarray, add: int, patch: int, shape: str, rng: np.random.Generator) -> None:
    """Deny ``add`` more cells of ``mask`` in place by patches placed as :func:`distributed_mask` places them."""
    size = mask.shape[0]
    patch = min(patch, size)
    offsets = patch_offsets(patch, shape)
    count = 0
    add = min(add, int((~mask).sum()))
    while count < add:
        corner = rng.integers(-(patch - 1), size, size=2)
        cells = offsets + corner
        cells = cells[np.all((cells >= 0) & (cells < size), axis=1)]
        new = cells[~mask[cells[:, 0], cells[:, 1]]]
        if len(new) == 0:
            continue
        if count + len(new) > add:
            new = new[rng.permutation(len(new))[: add - count]]
        mask[new[:, 0], new[:, 1]] = True
        count += len(new)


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


def denied_mask(comms: CommsConfig, size: int, rng: np.random.Generator) -> np.ndarray:
    """The denied cells of a generated layout, exactly ``round(denied_ratio * size**2)`` of them."""
    target = int(round(comms.denied_ratio * size * size))
    if comms.layout == "uniform" or target == 0:
        return np.zeros((size, size), dtype=bool)
    if comms.layout == "continuous":
        return continuous_mask(size, target, rng)
    return distributed_mask(size, target, comms.patch_size, comms.patch_shape, rng)


def checked_quality(quality: np.ndarray, size: int) -> np.ndarray:
    """A given q_c map as float64, checked for the arena's shape and values in [0, 1] (ValueError)."""
    quality = np.array(quality, dtype=np.float64)
    if quality.shape != (size, size):
        raise ValueError(f"communication map has shape {quality.shape}, the arena needs ({size}, {size})")
    if not np.all(np.isfinite(quality)) or quality.min() < 0 or quality.max() > 1:
        raise ValueError("communication map values must lie in [0, 1]")
    return quality


def make_world(scenario: Scenario, rng: np.random.Generator, quality: np.ndarray | None = None) -> WorldMaps:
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
