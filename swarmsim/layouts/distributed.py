"""The distributed layout: many small square or disc patches at random positions.

Patches may overlap and are clipped at the walls; the last one is trimmed so the denied
count is exact. Under the ``grow`` dynamics patches appear and vanish.
"""

from __future__ import annotations

import numpy as np

from swarmsim.layouts.base import Layout


class Distributed(Layout):
    """Patches of ``comms.patch_size`` and ``comms.patch_shape`` (:func:`distributed_mask`)."""

    name = "distributed"
    label = "distributed"
    colour = "tab:red"

    def draw(self, comms, size, target, rng):
        return distributed_mask(size, target, comms.patch_size, comms.patch_shape, rng)

    def grow(self, mask, add, comms, rng):
        add_patches(mask, add, comms.patch_size, comms.patch_shape, rng)

    def shrink(self, mask, remove, comms, rng):
        remove_patches(mask, remove, comms.patch_size, comms.patch_shape, rng)

    def check(self, comms, size):
        """Patches that fit the arena and at least one whole patch.

        A patch wider than the arena would be clipped silently, and a patch with more cells
        than the ``round(denied_ratio * size**2)`` denied cells asked for would be trimmed
        to less than one patch: neither is the "many, small" areas the layout stands for.
        """
        patch = comms.patch_size
        if patch > size:
            raise ValueError(f"comms.patch_size: {patch} is larger than the arena (arena.size {size})")
        target = int(round(comms.denied_ratio * size * size))
        cells = len(patch_offsets(patch, comms.patch_shape))
        if 0 < target < cells:
            fits = max((p for p in range(1, patch) if len(patch_offsets(p, comms.patch_shape)) <= target),
                       default=None)
            hint = f"; use comms.patch_size {fits} or less" if fits else ""
            raise ValueError(
                f"comms.patch_size: one {patch}x{patch} {comms.patch_shape} patch has {cells} cells, more than "
                f"the {target} denied cells comms.denied_ratio {comms.denied_ratio:g} asks for in a {size}x{size} "
                f"arena{hint}"
            )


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
    _set_by_patches(mask, add, patch, shape, rng, True)


def remove_patches(mask: np.ndarray, remove: int, patch: int, shape: str, rng: np.random.Generator) -> None:
    """Free ``remove`` denied cells in place by patch footprints, the mirror of :func:`add_patches`.

    A footprint is placed as a new patch would be; the denied cells under it are freed (none:
    another footprint is drawn), the last footprint trimmed cell by cell in random order.
    """
    _set_by_patches(mask, remove, patch, shape, rng, False)


def _set_by_patches(mask: np.ndarray, count: int, patch: int, shape: str, rng: np.random.Generator,
                    value: bool) -> None:
    """Set ``count`` cells of ``mask`` that are not ``value`` to ``value``, a patch footprint at a
    time: a corner uniform over every position that overlaps the arena, clipped at the walls,
    redrawn when it covers no such cell, the last one trimmed cell by cell in random order."""
    size = mask.shape[0]
    patch = min(patch, size)
    offsets = patch_offsets(patch, shape)
    done = 0
    count = min(count, int((mask != value).sum()))
    while done < count:
        cells = offsets + rng.integers(-(patch - 1), size, size=2)
        cells = cells[np.all((cells >= 0) & (cells < size), axis=1)]
        changed = cells[mask[cells[:, 0], cells[:, 1]] != value]
        if len(changed) == 0:
            continue
        if done + len(changed) > count:
            changed = changed[rng.permutation(len(changed))[: count - done]]
        mask[changed[:, 0], changed[:, 1]] = value
        done += len(changed)
