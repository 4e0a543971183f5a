"""Kernel of the observation store: Algorithm 4 for every robot that observed this step.

Distances are ``sqrt(dx * dx + dy * dy)``, always computed from the stored positions in
the same way, so that a distance recomputed later equals the one cached in ``nn_dist``
bit for bit. The nearest-neighbour distances are kept exactly and incrementally: a new
point can only bring the others closer, and only the slots whose nearest point was the
replaced one are recomputed from their positions.

Most comparisons need no square root: the kernels compare the squared distance
``dx * dx + dy * dy`` with the square of the distance it is compared to, widened by a
relative margin (:func:`_low`, :func:`_high`), and take the root only inside that margin. Because the
rounded root is monotone, the root of the smallest squared distance is the smallest
distance, and every result is the one the roots alone would give, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel

_MARGIN = 1e-9  # relative: far above the squares' rounding (1e-16), far below any real gap
_TINY = 1e-199  # absolute: where a square underflows, the root decides


@inner
def _low(limit: float) -> float:
    """A bound below which a squared distance's root is surely smaller than ``limit``."""
    return limit * limit * (1.0 - _MARGIN) - _TINY


@inner
def _high(near: float) -> float:
    """A bound above which a squared distance's root is surely greater than ``near``."""
    return near * near * (1.0 + _MARGIN) + _TINY


@inner
def _square(pos: np.ndarray, k: int, x: float, y: float) -> float:
    dx = pos[k, 0] - x
    dy = pos[k, 1] - y
    return dx * dx + dy * dy


@inner
def _squares(pos: np.ndarray, n: int, x: float, y: float, out: np.ndarray) -> None:
    """``out[k]`` = squared distance from ``(x, y)`` to ``pos[k]`` for ``k < n``."""
    for k in range(n):
        out[k] = _square(pos, k, x, y)


@inner
def _nearest_to_slot(pos: np.ndarray, n: int, j: int) -> tuple[int, float]:
    """The first slot nearest to slot ``j`` (other than ``j``) and its distance."""
    best, where = np.inf, -1
    hi = np.inf
    xj, yj = pos[j, 0], pos[j, 1]
    for k in range(n):
        if k == j:
            continue
        s = _square(pos, k, xj, yj)
        if s > hi:
            continue
        d = math.sqrt(s)
        if d < best:
            best, where = d, k
            hi = _high(best)
    return where, best


@inner
def _nearest_distance(pos: np.ndarray, n: int, j: int) -> float:
    """The distance from slot ``j`` to its nearest other slot (inf if none)."""
    xj, yj = pos[j, 0], pos[j, 1]
    least = np.inf
    for k in range(n):
        if k != j:
            least = min(least, _square(pos, k, xj, yj))
    return math.sqrt(least)


@inner
def _farther_than(pos: np.ndarray, n: int, x: float, y: float, limit: float, out: np.ndarray) -> bool:
    """Whether ``(x, y)`` is farther than ``limit`` from each of the first n points; then
    ``out[:n]`` holds the squared distances (the scan stops at the first point within ``limit``)."""
    lo, hi = _low(limit), _high(limit)
    for k in range(n):
        s = _square(pos, k, x, y)
        if s < lo or (s <= hi and not math.sqrt(s) > limit):
            return False
        out[k] = s
    return True


@inner
def _fold(nn: np.ndarray, n: int, square: np.ndarray, skip: int) -> float:
    """``nn[k] = min(nn[k], sqrt(square[k]))`` for ``k < n`` but ``skip``; returns the least
    distance ``sqrt(min square)`` over those k (inf if none)."""
    least = np.inf
    for k in range(n):
        if k == skip:
            continue
        s = square[k]
        least = min(least, s)
        if s <= _high(nn[k]):
            nn[k] = min(nn[k], math.sqrt(s))
    return math.sqrt(least)


@inner
def _earlier(value: float, at: int, other: float, where: int) -> tuple[float, int]:
    """The smaller of two (value, slot) pairs, the earlier slot on a tie (``at = -1``: none yet)."""
    if at < 0 or other < value or (other == value and where < at):
        return other, where
    return value, at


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
    square = np.empty(capacity)
    lost = np.empty(capacity, dtype=np.int64)
    drawn = 0
    for m in range(len(idx)):
        i = idx[m]
        x, y, v = points[m, 0], points[m, 1], values[m]
        n = count[i]
        nn = nn_dist[i]
        here = pos[i]
        if n < capacity:  # append
            _squares(here, n, x, y, square)
            nearest = _fold(nn, n, square, -1)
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
                _squares(here, n, x, y, square)
        if slot < 0:
            a = closest[i]  # the first slot of the closest pair
            if not _farther_than(here, n, x, y, nn[a], square):
                continue
            slot = a
            if not draw < 0.5:
                slot = _nearest_to_slot(here, n, a)[0]
        # One pass over the others: the slots whose nearest point was the replaced one (their
        # distance to it equals nn: recomputed below), then the new point's distances folded in.
        sx, sy = here[slot, 0], here[slot, 1]
        nlost = 0
        least = np.inf
        best, first = np.inf, -1  # the smallest nn among the slots kept, and its first slot
        for k in range(n):
            if k == slot:
                continue
            s = _square(here, k, sx, sy)
            near = nn[k]
            if s <= _high(near) and math.sqrt(s) == near:
                lost[nlost] = k
                nlost += 1
                continue
            s = square[k]
            least = min(least, s)
            if s <= _high(near):
                near = min(near, math.sqrt(s))
                nn[k] = near
            if near < best:
                best, first = near, k
        _write(i, slot, x, y, v, t, pos, value, time, version, slot_version)
        for r in range(nlost):  # their nearest may be the new point: fold it in first
            k = lost[r]
            s = square[k]
            least = min(least, s)
        nearest = math.sqrt(least)
        nn[slot] = nearest
        best, first = _earlier(best, first, nearest, slot)
        for r in range(nlost):
            k = lost[r]
            nn[k] = _nearest_distance(here, n, k)
            best, first = _earlier(best, first, nn[k], k)
        closest[i] = first
