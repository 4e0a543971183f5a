"""Kernel of the planners' window rewards: lattice, validity, GP predictions and area sums, fused.

For each planning robot: the areas of its window that may be chosen (centroid inside
the arena, not the centre unless allowed), the lattice points of those areas that lie
inside the arena, the robot's GP at those points (every planning robot's GP is synced for
good first: this is the step) and the per-area sums of SPEC section 7: in E ``1 - sd`` (``certainty``) or
``sd`` (``uncertainty``) with ``sd = std / sqrt(variance)``; in D the mean clipped to
[0, 1]. Areas that may not be chosen get reward 0. Only the points that count are
predicted; each point's prediction does not depend on which others are predicted.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import kernel
from swarmsim.kernels import gp

CERTAINTY, UNCERTAINTY = 0, 1


@kernel("i8(i8[::1], f8[:, ::1], b1[::1], f8[:, ::1], f8[:, :, ::1], f8, i8, i8, "
        "f8[:, :, ::1], f8[:, ::1], i8[::1], i8[::1], i8[:, ::1], i8[::1], i8[:, ::1], "
        "f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], i8[:, ::1], i8[:, ::1], i8[::1], "
        "f8, f8, f8, i8, f8[:, ::1], b1[:, ::1])")
def window_rewards(idx, positions, exploring, centroids, lattice, size, centre, explore, store_pos, store_value,
                   count, version, slot_version, fitted, seen, px, py, y, L, alpha, slot_of, position, gp_size,
                   scale, variance, noise, code, rewards, valid):
    """Rewards ``(len(idx), A)`` and candidate flags of the robots ``idx`` (``exploring[r]``: in E).

    ``centroids (A, 2)`` and ``lattice (A, S, 2)`` are offsets from the robot; ``centre``
    is the index of the area that may not be chosen (-1: none). Returns the number of GP
    syncs, or ``-1 - i`` if robot i's kernel matrix is not positive definite.
    """
    areas, samples = lattice.shape[0], lattice.shape[1]
    cap = px.shape[1]
    most = areas * samples
    qx, qy, area_of = np.empty(most), np.empty(most), np.empty(most, np.int64)
    ks = np.empty((most, cap))
    mean, var = np.empty(most), np.empty(most)
    one = np.empty(1, np.int64)
    sd_max = math.sqrt(variance)
    synced = 0
    for r in range(len(idx)):
        i = idx[r]
        x, y0 = positions[r, 0], positions[r, 1]
        points = 0
        for a in range(areas):
            cx, cy = x + centroids[a, 0], y0 + centroids[a, 1]
            ok = cx >= 0.0 and cx <= size and cy >= 0.0 and cy <= size and a != centre
            valid[r, a] = ok
            rewards[r, a] = 0.0
            if not ok:
                continue
            for s in range(samples):
                qxs, qys = x + lattice[a, s, 0], y0 + lattice[a, s, 1]
                if qxs >= 0.0 and qxs <= size and qys >= 0.0 and qys <= size:
                    qx[points], qy[points], area_of[points] = qxs, qys, a
                    points += 1
        one[0] = i
        done = gp.sync(one, store_pos, store_value, count, version, slot_version, fitted, seen, px, py, y, L,
                       alpha, slot_of, position, gp_size, scale, variance, noise, code)
        if done < 0:
            return done
        synced += done
        if points == 0:
            continue
        gp.predict_robot(qx, qy, points, px[i], py[i], L[i], alpha[i], gp_size[i], scale, variance, code,
                         not exploring[r], exploring[r], ks, mean, var)  # E needs sd only, D the mean
        for p in range(points):
            if exploring[r]:
                sd = math.sqrt(max(var[p], 0.0)) / sd_max
                term = 1.0 - sd if explore == CERTAINTY else sd
            else:
                term = min(max(mean[p], 0.0), 1.0)
            rewards[r, area_of[p]] += term
    return synced
