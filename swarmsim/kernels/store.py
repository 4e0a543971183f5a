"""Kernel of the observation store: Algorithm 4 for every robot that observed this step.

Distances are ``sqrt(dx * dx + dy * dy)``, always computed from the stored positions in
the same way, so that a distance recomputed later equals the one cached in ``nn_dist``
bit for bit. The nearest-neighbour distances are kept exactly and incrementally: a new
point can only bring the others closer, and only the slots whose nearest point was the
replaced one are recomputed from their positions.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel


@inner
def distances(pos: np.ndarray, n: int, x: float, y: float, out: np.ndarray) -> None:
    """``out[k]`` = distance from ``(x, y)`` to ``pos[k]`` for ``k < n``."""
    for k in range(n):
        dx = pos[k, 0] - x
        dy = pos[k, 1] - y
        out[k] = math.sqrt(dx * dx + dy * dy)


@inner
def _nearest_to_slot(pos: np.ndarray, n: int, j: int) -> tuple[int, float]:
    """The first slot nearest to slot ``j`` (other than ``j``) and its distance."""
    best, where = np.inf, -1
    xj, yj = pos[j, 0], pos[j, 1]
    for k in range(n):
        if k == j:
            continue
        dx = pos[k, 0] - xj
        dy = pos[k, 1] - yj
        d = math.sqrt(dx * dx + dy * dy)
        if d < best:
            best, where = d, k
    return where, best


@inner
def _farther_than(pos: np.ndarray, n: int, x: float, y: float, limit: float, out: np.ndarray) -> bool:
    """Whether ``(x, y)`` is farther than ``limit`` from each of the first n points; then
    ``out[:n]`` holds the distances (the scan stops at the first point within ``limit``)."""
    for k in range(n):
        dx = pos[k, 0] - x
        dy = pos[k, 1] - y
        d = math.sqrt(dx * dx + dy * dy)
        if not d > limit:
            return False
        out[k] = d
    return True


@inner
def _write(i, slot, x, y, v, t, pos, value, time, version, slot_version):
    pos[i, slot, 0] = x
    pos[i, slot, 1] = y
    value[i, slot] = v
    time[i, slot] = t
    version[i] += 1
    slot_version[i, slot] += 1


@kernel("i8(i8[::1], i8[::1], i8)")
def count_full(idx, count, capacity):
    """How many of the robots ``idx`` hold ``capacity`` observations (one uniform each)."""
    full = 0
    for i in idx:
        if count[i] >= capacity:
            full += 1
    return full


@inner
def _first_min(values: np.ndarray, n: int) -> int:
    """The first index of the smallest of ``values[:n]``."""
    a = 0
    for k in range(1, n):
        if values[k] < values[a]:
            a = k
    return a


@kernel("void(i8[::1], f8[:, ::1], f8[::1], i8, f8[::1], f8[:, :, ::1], f8[:, ::1], i8[:, ::1], "
        "i8[::1], i8[::1], i8[:, ::1], f8[:, ::1], i8[::1], i8)")
def add(idx, points, values, t, u, pos, value, time, count, version, slot_version, nn_dist, closest, max_age):
    """Offer ``points[m]`` (value ``values[m]``) to robot ``idx[m]``; ``u`` has one uniform per
    robot at capacity, in the order of ``idx``. Robots in ``idx`` are distinct. ``closest[i]``
    is the first slot of robot i's smallest nearest-neighbour distance (the closest pair),
    kept up to date with ``nn_dist``. With ``max_age >= 0`` a full store replaces its oldest
    observation first if that is older than ``max_age`` steps (the first slot among equally
    old ones); Algorithm 4 decides otherwise."""
    capacity = pos.shape[1]
    dist = np.empty(capacity)
    drawn = 0
    for m in range(len(idx)):
        i = idx[m]
        x, y, v = points[m, 0], points[m, 1], values[m]
        n = count[i]
        nn = nn_dist[i]
        if n < capacity:  # append
            distances(pos[i], n, x, y, dist)
            nearest = np.inf
            for k in range(n):
                nearest = min(nearest, dist[k])
                nn[k] = min(nn[k], dist[k])
            _write(i, n, x, y, v, t, pos, value, time, version, slot_version)
            nn[n] = nearest
            count[i] = n + 1
            closest[i] = _first_min(nn, n + 1)
            continue
        draw = u[drawn]
        drawn += 1
        slot = -1
        if max_age >= 0:
            oldest = _first_min(time[i], n)
            if t - time[i, oldest] > max_age:
                slot = oldest
                distances(pos[i], n, x, y, dist)
        if slot < 0:
            a = closest[i]  # the first slot of the closest pair
            if not _farther_than(pos[i], n, x, y, nn[a], dist):
                continue
            slot = a
            if not draw < 0.5:
                slot = _nearest_to_slot(pos[i], n, a)[0]
        # Slots whose nearest point was the replaced one (their distance to it equals nn).
        lost = np.zeros(n, dtype=np.bool_)
        old = np.empty(n)
        distances(pos[i], n, pos[i, slot, 0], pos[i, slot, 1], old)
        for k in range(n):
            lost[k] = k != slot and old[k] == nn[k]
        _write(i, slot, x, y, v, t, pos, value, time, version, slot_version)
        dist[slot] = np.inf
        nearest = np.inf
        for k in range(n):
            nn[k] = min(nn[k], dist[k])
            nearest = min(nearest, dist[k])
        nn[slot] = nearest
        for k in range(n):
            if lost[k]:
                nn[k] = _nearest_to_slot(pos[i], n, k)[1]
        closest[i] = _first_min(nn, n)
