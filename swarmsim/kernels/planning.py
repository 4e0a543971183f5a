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

:func:`rewards` is all of it, and the GP's sync, robot by robot in one call (the batched
backend's planning step): a robot's factor is read once, right after its sync, and no
``(robots, points)`` temporaries are made. Each robot's arithmetic is that of the kernels
one after the other, so the results are the same bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel
from swarmsim.kernels import gp as kgp

CERTAINTY, UNCERTAINTY = 0, 1


@kernel("i8(f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8, i8, f8[:, :, ::1], i8[::1], i8[:, ::1], b1[:, ::1])")
def lattice(positions, centroids, offsets, size, centre, points, counts, area_of, valid):
    """The candidate areas of each robot and the lattice points that count (inside the arena,
    in an area that may be chosen): ``points[r, :counts[r]]`` and their areas ``area_of``.

    ``centroids (A, 2)`` and ``offsets (A, S, 2)`` are relative to the robot; ``centre`` is
    the area that may not be chosen (-1: none). Returns the largest count.
    """
    most = 0
    for r in range(positions.shape[0]):
        k = _lattice_row(positions[r, 0], positions[r, 1], centroids, offsets, size, centre, points[r, :, 0],
                         points[r, :, 1], area_of[r], valid[r])
        counts[r] = k
        most = max(most, k)
    return most


@inner
def _lattice_row(x, y, centroids, offsets, size, centre, qx, qy, area_of, valid) -> int:
    """:func:`lattice` of the robot at ``(x, y)``: its points into ``qx, qy``; returns their count."""
    areas, samples = offsets.shape[0], offsets.shape[1]
    k = 0
    for a in range(areas):
        cx, cy = x + centroids[a, 0], y + centroids[a, 1]
        ok = cx >= 0.0 and cx <= size and cy >= 0.0 and cy <= size and a != centre
        valid[a] = ok
        if not ok:
            continue
        for s in range(samples):
            px, py = x + offsets[a, s, 0], y + offsets[a, s, 1]
            if px >= 0.0 and px <= size and py >= 0.0 and py <= size:
                qx[k], qy[k], area_of[k] = px, py, a
                k += 1
    return k


@inner
def _term(exploring: bool, explore: int, sd: float, mean: float) -> float:
    """A point's reward: in E ``1 - sd`` or ``sd`` (``sd = std / sqrt(variance)``), in D the mean in [0, 1]."""
    if exploring:
        return 1.0 - sd if explore == CERTAINTY else sd
    return min(max(mean, 0.0), 1.0)


@kernel("void(f8[:, ::1], f8[:, ::1], i8[::1], i8[:, ::1], b1[::1], i8, f8, f8[:, ::1])")
def area_sums(mean, std, counts, area_of, exploring, explore, variance, rewards):
    """Per robot and area the reward of docs/model.md ("Planning") summed over its points (0 elsewhere)."""
    sd_max = math.sqrt(variance)
    rewards[:, :] = 0.0
    for r in range(len(counts)):
        for p in range(counts[r]):
            rewards[r, area_of[r, p]] += _term(exploring[r], explore, std[r, p] / sd_max, mean[r, p])


@kernel("i8(f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8, i8, i8[::1], b1[::1], i8, f8[:, :, ::1], f8[:, ::1], "
        "i8[:, ::1], i8[::1], i8[::1], i8[:, ::1], i8[::1], i8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], "
        "f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, ::1], i8[:, ::1], i8[:, ::1], i8[::1], f8, f8, f8, i8, i8, "
        "i8, f8, f8[:, ::1], b1[:, ::1])", slp=True)
def rewards(positions, centroids, offsets, size, centre, robots, exploring, explore, store_pos, store_value,
            store_time, count, version, slot_version, fitted, seen, px, py, pt, y, L, alpha, z, slot_of, position,
            gp_size, scale, variance, noise, code, now, max_age, rate, out, valid):
    """The whole planning step of robots ``robots`` at ``positions``, one robot at a time: its
    lattice points (:func:`lattice`), the sync of its GP, for good (:func:`swarmsim.kernels.gp.sync`),
    its prediction there at time ``now`` while its factor is in cache (the std if ``exploring[r]``,
    else the mean) and its area sums (:func:`area_sums`) into ``out[r]``. The same results as those
    kernels one after the other (robots are independent).

    Returns the number of robots synced, or ``-1 - i`` if robot i's kernel matrix is not positive
    definite (the robots before it planned).
    """
    most, cap = offsets.shape[0] * offsets.shape[1], px.shape[1]
    wide = kgp.padded(most)
    scratch, kv = np.empty(cap), np.empty(cap)
    ks, kt = np.empty((most, cap)), np.empty((cap, wide))
    qx, qy, mean, var = np.empty(wide), np.empty(wide), np.empty(wide), np.empty(wide)
    area_of = np.empty(most, dtype=np.int64)
    sd_max = math.sqrt(variance)
    synced = 0
    for r in range(len(robots)):
        i, e = robots[r], exploring[r]
        k = _lattice_row(positions[r, 0], positions[r, 1], centroids, offsets, size, centre, qx, qy, area_of,
                         valid[r])
        done = kgp.sync_if_stale(i, store_pos, store_value, store_time, count, version, slot_version, fitted, seen,
                                 px, py, pt, y, L, alpha, z, slot_of, position, gp_size, scale, variance, noise, code,
                                 now, max_age, rate, scratch, kv)
        if done < 0:
            return -1 - i
        synced += done
        row = out[r]
        row[:] = 0.0
        if k == 0:
            continue
        kgp.pad(qx, qy, k)
        kgp.predict_robot(qx, qy, k, px[i], py[i], pt[i], L[i], alpha[i], gp_size[i], scale, variance, code,
                          float(now), rate, not e, e, ks, kt, mean, var)
        for p in range(k):
            sd = math.sqrt(max(var[p], 0.0)) / sd_max if e else 0.0
            row[area_of[p]] += _term(e, explore, sd, mean[p])
    return synced
