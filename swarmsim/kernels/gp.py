"""Kernels of the GP maps: factors kept in step with the stores, and predictions.

Each robot's GP holds its stored points in *factor order* (``px``, ``py``, ``y`` and the
factor ``L``; ``slot_of[p]`` is the store slot at factor position ``p`` and
``position[s]`` the factor position of slot ``s``, -1 if none; ``seen[s]`` the slot's
version when it joined). Syncing a robot whose store changed takes every slot written
since out of the factor and appends its new point at the end; then ``alpha = K^-1 y`` as
``L^-T z`` from ``z = L^-1 y``, which is kept with the factor and redone only from the first
position that changed (:func:`swarmsim.kernels.factor.solve`).
Mean and variance do not depend on the order of the points, but their last bits depend
on the history of syncs, so only the step syncs for good; a read of a map syncs a copy
(:class:`swarmsim.commsmap.BatchedGP`).

The mean at a point is ``k*^T alpha``; the variance ``variance - |L^-1 k*|^2`` (the
noise is not part of the predictive variance, as in scikit-learn).

Forgetting (docs/model.md, "Maps that forget"): ``pt`` holds the factor's observation
times. With ``max_age >= 0`` an observation expired at ``now`` leaves the factor and no
expired slot joins it, so a robot is synced when its store changed *or* an observation
in its factor expired. With ``rate = 1 / time_scale > 0`` every kernel entry is multiplied
by ``exp(-|t - t'| * rate)``: between stored points at their own times, and from a
predicted point at ``now``. ``max_age = -1`` and ``rate = 0`` are the paper's GP.

numba's compile cache keys a kernel on its own file only: a change to a helper compiled into
these kernels (:mod:`swarmsim.kernels.factor`, :mod:`swarmsim.kernels.matern`) takes effect in a
cache made before it only once this file changes too (or the cache is cleared).
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel
from swarmsim.kernels import factor, matern


@inner
def _expired(t: float, now: int, max_age: int) -> bool:
    """Whether an observation made at ``t`` is older than ``max_age`` (negative: never)."""
    return max_age >= 0 and now - t > max_age


@inner
def _has_expired(pt, n, now, max_age) -> bool:
    """Whether a factor of ``n`` points made at ``pt`` holds an expired one."""
    if max_age < 0:
        return False
    for p in range(n):
        if now - pt[p] > max_age:
            return True
    return False


@inner
def _leaves(s, t, slot_version, seen, now, max_age) -> bool:
    """Whether the factor's point of slot ``s``, observed at ``t``, leaves at a sync at ``now``:
    the slot was written since, or the observation expired."""
    return slot_version[s] != seen[s] or _expired(t, now, max_age)


@inner
def sync_robot(store_pos, store_value, store_time, count, slot_version, seen, px, py, pt, y, L, alpha, z, slot_of,
               position, n, scale, variance, noise, code, now, max_age, rate, scratch, kv) -> int:
    """Bring one robot's factor (``n`` points) in step with its store (``count`` slots): the
    slots written since it last saw them, and the observations expired at ``now``, leave;
    the kept slots not in it join.

    Returns the new factor size, or -1 if the kernel matrix is not positive definite.
    """
    first, kept = n, n  # the first position whose row of the factor changes; the points kept
    for p in range(n - 1, -1, -1):  # leaving, the last position first
        if _leaves(slot_of[p], pt[p], slot_version, seen, now, max_age):
            factor.remove(L, kept, p, scratch)
            first = p
            kept -= 1
    q = first  # the points kept move up over those leaving, in one pass
    for p in range(first, n):
        s = slot_of[p]
        if _leaves(s, pt[p], slot_version, seen, now, max_age):
            position[s] = -1
            continue
        px[q], py[q], pt[q], y[q], slot_of[q] = px[p], py[p], pt[p], y[p], s
        position[s] = q
        q += 1
    n = kept
    for s in range(count):  # joining, in slot order, at the end
        if position[s] >= 0 or _expired(store_time[s], now, max_age):
            continue
        x0, y0, t0 = store_pos[s, 0], store_pos[s, 1], float(store_time[s])
        matern.row(x0, y0, px, py, n, scale, variance, code, kv)
        matern.decay(t0, pt, n, rate, kv)
        if not factor.append(L, n, kv, variance + noise):
            return -1
        px[n], py[n], pt[n], y[n], slot_of[n] = x0, y0, t0, store_value[s], s
        position[s] = n
        seen[s] = slot_version[s]
        n += 1
    factor.solve(L, n, y, z, first, alpha)
    return n


@kernel("i8(i8[::1], f8[:, :, ::1], f8[:, ::1], i8[:, ::1], i8[::1], i8[::1], i8[:, ::1], i8[::1], i8[:, ::1], "
        "f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, :, ::1], f8[:, ::1], f8[:, ::1], i8[:, ::1], "
        "i8[:, ::1], i8[::1], f8, f8, f8, i8, i8, i8, f8)")
def sync(robots, store_pos, store_value, store_time, count, version, slot_version, fitted, seen, px, py, pt, y, L,
         alpha, z, slot_of, position, size, scale, variance, noise, code, now, max_age, rate):
    """Sync, for good, every robot of ``robots`` whose store version differs from its fitted one
    or whose factor holds an observation expired at ``now``.

    Returns the number of robots synced, or ``-1 - i`` if robot i's kernel matrix is not
    positive definite.
    """
    cap = store_pos.shape[1]
    scratch, kv = np.empty(cap), np.empty(cap)
    synced = 0
    for i in robots:
        done = sync_if_stale(i, store_pos, store_value, store_time, count, version, slot_version, fitted, seen, px,
                             py, pt, y, L, alpha, z, slot_of, position, size, scale, variance, noise, code, now,
                             max_age, rate, scratch, kv)
        if done < 0:
            return -1 - i
        synced += done
    return synced


@inner
def sync_if_stale(i, store_pos, store_value, store_time, count, version, slot_version, fitted, seen, px, py, pt, y,
                  L, alpha, z, slot_of, position, size, scale, variance, noise, code, now, max_age, rate, scratch,
                  kv) -> int:
    """Sync robot ``i`` if its store version differs from its fitted one or its factor holds an
    observation expired at ``now``: 1 if synced, 0 if not needed, -1 if not positive definite."""
    if fitted[i] == version[i] and not _has_expired(pt[i], size[i], now, max_age):
        return 0
    n = sync_robot(store_pos[i], store_value[i], store_time[i], count[i], slot_version[i], seen[i], px[i], py[i],
                   pt[i], y[i], L[i], alpha[i], z[i], slot_of[i], position[i], size[i], scale, variance, noise, code,
                   now, max_age, rate, scratch, kv)
    if n < 0:
        return -1
    size[i] = n
    fitted[i] = version[i]
    return 1


@inner(fastmath={"reassoc", "contract"})
def predict_robot(qx, qy, count, px, py, pt, L, alpha, n, scale, variance, code, now, rate, with_mean, with_std, ks,
                  kt, mean, var):
    """Mean (if ``with_mean``) and variance (if ``with_std``) of one robot's GP at the ``count``
    points ``qx, qy`` at time ``now``. ``ks`` is scratch of at least ``count x capacity``, ``kt``
    of ``capacity x padded(count)``; ``qx, qy`` hold ``padded(count)`` points (:func:`padded`).

    The mean alone takes each point's cross-covariances as a row of ``ks`` and a dot product
    with ``alpha``. With the variance they are columns of ``kt`` (one row per stored point),
    whose forward substitution is vectorised over the points
    (:func:`swarmsim.kernels.factor.solved_squares`); the mean is then summed in the order
    of the stored points.
    """
    if not with_std:
        if with_mean:
            for p in range(count):
                kp = ks[p]
                matern.row(qx[p], qy[p], px, py, n, scale, variance, code, kp)
                matern.decay(now, pt, n, rate, kp)
                mean[p] = factor.dot(kp, alpha, n)
        return
    m = padded(count)
    for j in range(n):
        row = kt[j]
        matern.row(px[j], py[j], qx, qy, m, scale, variance, code, row)  # |x - q| = |q - x|, bit for bit
        if rate != 0.0:
            d = matern.exp_neg(-abs(now - pt[j]) * rate)
            for p in range(m):
                row[p] *= d
    if with_mean:
        for p in range(count):
            mean[p] = 0.0
        for j in range(n):
            row, a = kt[j], alpha[j]
            for p in range(count):
                mean[p] += row[p] * a
    factor.solved_squares(L, n, kt, m, var)
    for p in range(count):
        var[p] = variance - var[p]


@inner
def padded(count: int) -> int:
    """``count`` rounded up to whole blocks of :data:`swarmsim.kernels.factor.POINTS`."""
    return (count + factor.POINTS - 1) // factor.POINTS * factor.POINTS


@inner
def pad(qx, qy, count: int) -> None:
    """Fill the last block's spare lanes of the points ``qx, qy`` (from ``count`` to
    :func:`padded`) with the last point: any point will do, their results are not read."""
    for p in range(count, padded(count)):
        qx[p], qy[p] = qx[count - 1], qy[count - 1]


@kernel("void(i8[::1], f8[:, :, ::1], i8[::1], b1[::1], b1[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], "
        "f8[:, :, ::1], f8[:, ::1], i8[::1], f8, f8, i8, f8, f8, f8[:, ::1], f8[:, ::1])", slp=True)
def predict(robots, points, counts, want_mean, want_std, px, py, pt, L, alpha, size, scale, variance, code, now,
            rate, mean, std):
    """GP of robot ``robots[r]`` (synced) at its first ``counts[r]`` points ``points[r]`` at time
    ``now``: the mean into ``mean[r]`` if ``want_mean[r]``, the std into ``std[r]`` if ``want_std[r]``."""
    most = points.shape[1]
    cap = px.shape[1]
    wide = padded(most)
    ks, kt = np.empty((most, cap)), np.empty((cap, wide))
    qx, qy, var = np.empty(wide), np.empty(wide), np.empty(wide)
    for r in range(len(robots)):
        i, count = robots[r], counts[r]
        if count == 0:
            continue
        for p in range(count):
            qx[p], qy[p] = points[r, p, 0], points[r, p, 1]
        pad(qx, qy, count)
        predict_robot(qx, qy, count, px[i], py[i], pt[i], L[i], alpha[i], size[i], scale, variance, code, now,
                      rate, want_mean[r], want_std[r], ks, kt, mean[r], var)
        if want_std[r]:
            for p in range(count):
                std[r, p] = math.sqrt(max(var[p], 0.0))
