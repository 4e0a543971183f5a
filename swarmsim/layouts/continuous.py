"""The continuous layout: one 4-connected denied region, grown by random frontier expansion.

Under the ``grow`` dynamics the region grows at its outer frontier and shrinks at its
inner frontier without breaking apart.
"""

from __future__ import annotations

import numpy as np

from swarmsim.layouts.base import Layout


class Continuous(Layout):
    """One region of ``target`` cells (:func:`continuous_mask`)."""

    name = "continuous"
    label = "continuous"
    ignores = ("patch_size", "patch_shape")
    colour = "tab:blue"

    def draw(self, comms, size, target, rng):
        return continuous_mask(size, target, rng)

    def grow(self, mask, add, comms, rng):
        grow_region(mask, add, rng)

    def shrink(self, mask, remove, comms, rng):
        shrink_region(mask, remove, rng)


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


# Ring around a cell, in cyclic order: N, NE, E, SE, S, SW, W, NW as (dx, dy) on [x, y] maps.
# Consecutive ring cells are 4-adjacent to each other; the edge cells (even positions) to the centre.
_RING = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))


def _removable(code: int) -> bool:
    """Whether removing a cell with this ring pattern keeps its region's cells 4-connected locally.

    True when the ring's denied edge cells all lie in one run of consecutive denied ring
    cells: the paths through the removed cell can then go around it inside the ring.
    """
    bits = [(code >> k) & 1 for k in range(8)]
    if not any(bits[k] for k in (0, 2, 4, 6)) or all(bits):
        return True
    start = bits.index(0)  # walk the cycle from a free cell, labelling runs of denied cells
    run, runs = -1, {}
    for step in range(1, 9):
        k = (start + step) % 8
        if bits[k] and not bits[(k - 1) % 8]:
            run += 1
        if bits[k] and k % 2 == 0:
            runs[k] = run
    return len(set(runs.values())) == 1


_REMOVABLE = np.array([_removable(code) for code in range(256)])


def _shifted(mask: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """``out[x, y] = mask[x + dx, y + dy]``, False outside the arena."""
    padded = np.pad(mask, 1)
    size = mask.shape[0]
    return padded[1 + dx:1 + dx + size, 1 + dy:1 + dy + size]


def _touching(mask: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Cells of ``mask`` with a 4-neighbour (inside the arena) in ``other``."""
    near = np.zeros_like(mask)
    for dx, dy in _RING[::2]:
        near |= _shifted(other, dx, dy)
    return mask & near


def grow_region(mask: np.ndarray, add: int, rng: np.random.Generator) -> None:
    """Add ``add`` cells to a region in place, each uniform over its outer 4-neighbour frontier.

    An empty mask starts, as the continuous layout does, from a uniformly random cell.
    """
    size = mask.shape[0]
    if add <= 0:
        return
    if not mask.any():
        seed = divmod(int(rng.integers(size * size)), size)
        in_frontier = np.zeros_like(mask)
        in_frontier[seed] = True
        expand_region(mask, in_frontier, [seed], add, rng)
        return
    outer = _touching(~mask, mask)
    frontier = [(int(x), int(y)) for x, y in np.argwhere(outer)]
    expand_region(mask, mask | outer, frontier, add, rng)


def shrink_region(mask: np.ndarray, remove: int, rng: np.random.Generator) -> None:
    """Free ``remove`` cells of a region in place, one at a time, at its inner frontier.

    Each freed cell is uniform over the denied cells next to a free cell whose removal
    keeps the region locally 4-connected (so it never breaks apart); should there be
    none (a one-cell-thick ring), over the whole inner frontier.
    """
    size = mask.shape[0]
    code = np.zeros(mask.shape, dtype=np.intp)  # each cell's ring pattern, kept up to date
    for k, (dx, dy) in enumerate(_RING):
        code |= _shifted(mask, dx, dy).astype(np.intp) << k
    inner = _touching(mask, ~mask)
    candidates = inner & _REMOVABLE[code]
    for _ in range(min(remove, int(mask.sum()))):
        pool = candidates if candidates.any() else (inner if inner.any() else mask)
        flat = np.flatnonzero(pool)
        x, y = divmod(int(flat[int(rng.integers(len(flat)))]), size)
        mask[x, y] = inner[x, y] = candidates[x, y] = False
        for k, (dx, dy) in enumerate(_RING):
            nx, ny = x + dx, y + dy
            if 0 <= nx < size and 0 <= ny < size and mask[nx, ny]:
                code[nx, ny] &= ~(1 << ((k + 4) % 8))  # the freed cell sits opposite in their ring
                if k % 2 == 0:
                    inner[nx, ny] = True
                candidates[nx, ny] = inner[nx, ny] and _REMOVABLE[code[nx, ny]]
