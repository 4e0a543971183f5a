"""Kernels of the GP maps: factors kept in step with the stores, and predictions.

Each robot's GP holds its stored points in *factor order* (``px``, ``py``, ``y`` and the
factor ``L``; ``slot_of[p]`` is the store slot at factor position ``p`` and
``position[s]`` the factor position of slot ``s``, -1 if none; ``seen[s]`` the slot's
version when it joined). Syncing a robot whose store changed takes every slot written
since out of the factor and appends its new point at the end; then ``alpha = K^-1 y``.
Mean and variance do not depend on the order of the points, but their last bits depend
on the history of syncs, so only the step syncs for good; a read of a map syncs a copy
(:class:`swarmsim.commsmap.BatchedGP`).

The mean at a point is ``k*^T alpha``; the variance ``variance - |L^-1 k*|^2`` (the
noise is not part of the predictive variance, as in scikit-learn).
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel
from swarmsim.kernels import factor, matern


@inner
def sync_robot(store_pos, store_value, count, slot_version, seen, px, py, y, L, alpha, slot_of, position, n,
               scale, variance, noise, code, scratch, kv) -> int:
    """Bring one robot's factor (``n`` points) in step with its store (``count`` slots).

    Returns the new factor size, or -1 if the kernel matrix is not positive definite.
    """
    for p in range(n - 1, -1, -1):  # leaving, the last position first
        s = slot_of[p]
        if slot_version[s] != seen[s]:
            factor.remove(L, n, p, scratch)
            for q in range(p, n - 1):
                px[q], py[q], y[q], slot_of[q] = px[q + 1], py[q + 1], y[q + 1], slot_of[q + 1]
                position[slot_of[q]] = q
            position[s] = -1
            n -= 1
    for s in range(count):  # joining, in slot order, at the end
        if position[s] >= 0:
            continue
        x0, y0 = store_pos[s, 0], store_pos[s, 1]
        matern.row(x0, y0, px, py, n, scale, variance, code, kv)
        if not factor.append(L, n, kv, variance + noise):
            return -1
        px[n], py[n], y[n], slot_of[n] = x0, y0, store_value[s], s
        position[s] = n
        seen[s] = slot_version[s]
        n += 1
    factor.solve(L, n, y, alpha)
    return n


@kernel("i8(i8[::1], f8[:, :, ::1], f8[:, ::1], i8[::1], i8[::1], i8[:, ::1], i8[::1], i8[:, ::1], "
        "f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], i8[:, ::1], i8[:, ::1], i8[::1], "
        "f8, f8, f8, i8)")
def sync(robots, store_pos, store_value, count, version, slot_version, fitted, seen, px, py, y, L, alpha,
         slot_of, position, size, scale, variance, noise, code):
    """Sync, for good, every robot of ``robots`` whose store version differs from its fitted one.

    Returns the number of robots synced, or ``-1 - i`` if robot i's kernel matrix is not
    positive definite.
    """
    cap = store_pos.shape[1]
    scratch, kv = np.empty(cap), np.empty(cap)
    synced = 0
    for i in robots:
        if fitted[i] == version[i]:
            continue
        n = sync_robot(store_pos[i], store_value[i], count[i], slot_version[i], seen[i], px[i], py[i], y[i],
                       L[i], alpha[i], slot_of[i], position[i], size[i], scale, variance, noise, code,
                       scratch, kv)
        if n < 0:
            return -1 - i
        size[i] = n
        fitted[i] = version[i]
        synced += 1
    return synced


@inner(fastmath={"reassoc", "contract"})
def predict_robot(qx, qy, count, px, py, L, alpha, n, scale, variance, code, with_mean, with_std, ks, mean, var):
    """Mean (if ``with_mean``) and variance (if ``with_std``) of one robot's GP at the ``count``
    points ``qx, qy``. ``ks`` is scratch of at least ``count x capacity``.
    """
    for p in range(count):
        kp = ks[p]
        matern.row(qx[p], qy[p], px, py, n, scale, variance, code, kp)
        if with_mean:
            mean[p] = factor.dot(kp, alpha, n)
    if with_std:
        factor.sum_of_squares_solved(L, n, ks, count, var)
        for p in range(count):
            var[p] = variance - var[p]


@kernel("void(i8[::1], f8[:, :, ::1], i8[::1], b1[::1], b1[::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], "
        "f8[:, ::1], i8[::1], f8, f8, i8, f8[:, ::1], f8[:, ::1])")
def predict(robots, points, counts, want_mean, want_std, px, py, L, alpha, size, scale, variance, code, mean, std):
    """GP of robot ``robots[r]`` (synced) at its first ``counts[r]`` points ``points[r]``: the
    mean into ``mean[r]`` if ``want_mean[r]``, the std into ``std[r]`` if ``want_std[r]``."""
    most = points.shape[1]
    ks = np.empty((most, px.shape[1]))
    qx, qy, var = np.empty(most), np.empty(most), np.empty(most)
    for r in range(len(robots)):
        i, count = robots[r], counts[r]
        for p in range(count):
            qx[p], qy[p] = points[r, p, 0], points[r, p, 1]
        predict_robot(qx, qy, count, px[i], py[i], L[i], alpha[i], size[i], scale, variance, code,
                      want_mean[r], want_std[r], ks, mean[r], var)
        if want_std[r]:
            for p in range(count):
                std[r, p] = math.sqrt(max(var[p], 0.0))
