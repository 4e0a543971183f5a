"""Kernels of the planners' window rewards: the lattice points that count, and the area sums.

For each planning robot :func:`lattice` gives the areas of its window that may be chosen
(centroid inside the arena, not the centre unless allowed) and the lattice points of
those areas that lie inside the arena; the GP predicts there
(:func:`swarmsim.kernels.gp.predict`: in E the std, in D the mean); :func:`area_sums`
adds up the rewards of docs/model.md ("Planning") per area: in E ``1 - sd``
(``certainty``) or ``sd`` (``uncertainty``) with ``sd = std / sqrt(variance)``, in D the
mean clipped to [0, 1].
Areas that may not be chosen get reward 0. Only the points that count are predicted;
each point's prediction does not depend on which others are predicted.
"""

from __future__ import annotations

import math

from swarmsim.jit import kernel

CERTAINTY, UNCERTAINTY = 0, 1


@kernel("i8(f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8, i8, f8[:, :, ::1], i8[::1], i8[:, ::1], b1[:, ::1])")
def lattice(positions, centroids, offsets, size, centre, points, counts, area_of, valid):
    """The candidate areas of each robot and the lattice points that count (inside the arena,
    in an area that may be chosen): ``points[r, :counts[r]]`` and their areas ``area_of``.

    ``centroids (A, 2)`` and ``offsets (A, S, 2)`` are relative to the robot; ``centre`` is
    the area that may not be chosen (-1: none). Returns the largest count.
    """
    areas, samples = offsets.shape[0], offsets.shape[1]
    most = 0
    for r in range(positions.shape[0]):
        x, y = positions[r, 0], positions[r, 1]
        k = 0
        for a in range(areas):
            cx, cy = x + centroids[a, 0], y + centroids[a, 1]
            ok = cx >= 0.0 and cx <= size and cy >= 0.0 and cy <= size and a != centre
            valid[r, a] = ok
            if not ok:
                continue
            for s in range(samples):
                qx, qy = x + offsets[a, s, 0], y + offsets[a, s, 1]
                if qx >= 0.0 and qx <= size and qy >= 0.0 and qy <= size:
                    points[r, k, 0], points[r, k, 1], area_of[r, k] = qx, qy, a
                    k += 1
        counts[r] = k
        most = max(most, k)
    return most


@kernel("void(f8[:, ::1], f8[:, ::1], i8[::1], i8[:, ::1], b1[::1], i8, f8, f8[:, ::1])")
def area_sums(mean, std, counts, area_of, exploring, explore, variance, rewards):
    """Per robot and area the reward of docs/model.md ("Planning") summed over its points (0 elsewhere)."""
    sd_max = math.sqrt(variance)
    rewards[:, :] = 0.0
    for r in range(len(counts)):
        for p in range(counts[r]):
            if exploring[r]:
                sd = std[r, p] / sd_max
                term = 1.0 - sd if explore == CERTAINTY else sd
            else:
                term = min(max(mean[r, p], 0.0), 1.0)
            rewards[r, area_of[r, p]] += term
