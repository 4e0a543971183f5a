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
distance, and every result is the one the roots alone would give, bit for bit. The passes
over a store (squares, their least, counts) have no branch, so that they run as vector code;
the few slots within a margin are then settled one by one.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel

_MARGIN = 1e-9  # relative: far above the squares' rounding (1e-16), far below any real gap
_TINY = 1e-199  # absolute: where a square underflows, the root decides


@inner(inline="always")
def _low(limit: float) -> float:
    """A bound below which a squared distance's root is surely smaller than ``limit``."""
    return limit * limit * (1.0 - _MARGIN) - _TINY


@inner(inline="always")
def _high(near: float) -> float:
    """A bound above which a squared distance's root is surely greater than ``near``."""
    return near * near * (1.0 + _MARGIN) + _TINY


@inner(inline="always")
def _squares(pos: np.ndarray, n: int, x: float, y: float, out: np.ndarray) -> None:
    """``out[k]`` = squared distance from ``(x, y)`` to ``pos[k]`` for ``k < n``."""
    for k in range(n):
        dx = pos[k, 0] - x
        dy = pos[k, 1] - y
        out[k] = dx * dx + dy * dy


@inner(inline="always")
def _least(values: np.ndarray, n: int) -> float:
    """The smallest of ``values[:n]`` (inf if n = 0); four running minima, so that the
    comparisons do not wait on each other (a min is exact in any order)."""
    a = b = c = d = np.inf
    k = 0
    while k + 4 <= n:
        a = min(a, values[k])
        b = min(b, values[k + 1])
        c = min(c, values[k + 2])
        d = min(d, values[k + 3])
        k += 4
    while k < n:
        a = min(a, values[k])
        k += 1
    return min(min(a, b), min(c, d))


@inner(inline="always")
def _first_min(values: np.ndarray, n: int) -> int:
    """The first index of the smallest of ``values[:n]`` (0 if n = 0)."""
    least = _least(values, n)
    for k in range(n):
        if values[k] == least:
            return k
    return 0


@inner(inline="always")
def _count_below(values: np.ndarray, n: int, bound: float) -> int:
    count = 0
    for k in range(n):
        count += values[k] <= bound
    return count


@inner(inline="always")
def _within(square: np.ndarray, n: int, limit: float) -> bool:
    """Whether some ``sqrt(square[k])`` (k < n) is not greater than ``limit``."""
    lo, hi = _low(limit), _high(limit)
    if _count_below(square, n, hi) == 0:
        return False
    for k in range(n):
        s = square[k]
        if s < lo or (s <= hi and not math.sqrt(s) > limit):
            return True
    return False


@inner(inline="always")
def _first_root(square: np.ndarray, n: int, d: float) -> int:
    """The first k < n with ``sqrt(square[k]) == d`` (-1 if none)."""
    hi = _high(d)
    for k in range(n):
        if square[k] <= hi and math.sqrt(square[k]) == d:
            return k
    return -1


@inner(inline="always")
def _nearest_distance(pos: np.ndarray, n: int, j: int, buffer: np.ndarray) -> float:
    """The distance from slot ``j`` to its nearest other slot (inf if none)."""
    _squares(pos, n, pos[j, 0], pos[j, 1], buffer)
    buffer[j] = np.inf
    return math.sqrt(_least(buffer, n))


@inner(inline="always")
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


@kernel("f8[::1](i8[::1], i8[::1], i8, f8[::1])")
def spread_draws(idx, held, capacity, u):
    """Each offer's uniform (NaN where the store is not full: no draw): ``u`` in the order of
    the full ones; then ``held`` (the counts once the offers are applied) one on, up to capacity."""
    out = np.full(len(idx), np.nan)
    drawn = 0
    for m in range(len(idx)):
        i = idx[m]
        if held[i] >= capacity:
            out[m] = u[drawn]
            drawn += 1
        else:
            held[i] += 1
    return out


@inner(inline="always")
def _offer(i, x, y, v, t, draw, pos, value, time, count, version, slot_version, nn_dist, closest, max_age, square,
           other, lost):
    """Offer the point (x, y) with value v, observed at step t, to robot i's store (Algorithm 4);
    ``draw`` is its uniform if the store is full. ``closest[i]`` is the first slot of robot i's
    smallest nearest-neighbour distance (the closest pair), kept up to date with ``nn_dist``.
    With ``max_age >= 0`` a full store replaces its oldest observation first if that is older
    than ``max_age`` steps (the first slot among equally old ones); Algorithm 4 decides
    otherwise. ``square``, ``other``, ``lost``: scratch."""
    capacity = pos.shape[1]
    n = count[i]
    nn = nn_dist[i]
    here = pos[i]
    _squares(here, n, x, y, square)
    if n < capacity:  # append: the new point can only bring the others closer
        for k in range(n):
            if square[k] <= _high(nn[k]):
                nn[k] = min(nn[k], math.sqrt(square[k]))
        _write(i, n, x, y, v, t, pos, value, time, version, slot_version)
        nn[n] = math.sqrt(_least(square, n))
        count[i] = n + 1
        closest[i] = _first_min(nn, n + 1)
        return
    slot = -1
    if max_age >= 0:
        oldest = _first_min(time[i], n)
        if t - time[i, oldest] > max_age:
            slot = oldest
    if slot < 0:
        a = closest[i]  # the first slot of the closest pair
        if _within(square, n, nn[a]):
            return
        slot = a
        if not draw < 0.5:  # the first slot nearest to a
            _squares(here, n, here[a, 0], here[a, 1], other)
            other[a] = np.inf
            slot = _first_root(other, n, math.sqrt(_least(other, n)))
    # The slots whose nearest point was the replaced one (their distance to it equals
    # nn) are recomputed below; the others fold the new point's distance in.
    _squares(here, n, here[slot, 0], here[slot, 1], other)
    other[slot] = square[slot] = np.inf
    near = 0  # the slots within the margin of their nn from either point, listed
    for k in range(n):
        high = _high(nn[k])
        lost[near] = k
        near += (other[k] <= high) | (square[k] <= high)
    nlost = 0
    for r in range(near):
        k = lost[r]
        if k == slot:
            continue
        if other[k] <= _high(nn[k]) and math.sqrt(other[k]) == nn[k]:
            lost[nlost] = k
            nlost += 1
        elif square[k] <= _high(nn[k]):
            nn[k] = min(nn[k], math.sqrt(square[k]))
    _write(i, slot, x, y, v, t, pos, value, time, version, slot_version)
    nn[slot] = math.sqrt(_least(square, n))
    for r in range(nlost):
        nn[lost[r]] = _nearest_distance(here, n, lost[r], other)
    closest[i] = _first_min(nn, n)


@kernel("void(i8[::1], f8[:, ::1], f8[::1], i8[::1], f8[::1], f8[:, :, ::1], f8[:, ::1], i8[:, ::1], "
        "i8[::1], i8[::1], i8[:, ::1], f8[:, ::1], i8[::1], i8)")
def add_logged(robots, points, values, times, draws, pos, value, time, count, version, slot_version, nn_dist,
               closest, max_age):
    """The offers of several steps at once: offer m goes to robot ``robots[m]`` at step
    ``times[m]`` with the uniform ``draws[m]`` (drawn if its store was full then). Each robot's
    offers are applied in their order here, robot after robot (its store stays in cache); the
    stores end as the same offers applied step by step would leave them (tests/test_commsmap.py)."""
    capacity = pos.shape[1]
    square, other, lost = np.empty(capacity), np.empty(capacity), np.empty(capacity, dtype=np.int64)
    start = np.zeros(count.shape[0] + 1, np.int64)
    for m in range(len(robots)):
        start[robots[m] + 1] += 1
    for i in range(count.shape[0]):
        start[i + 1] += start[i]
    order = np.empty(len(robots), np.int64)
    fill = start[:-1].copy()
    for m in range(len(robots)):
        order[fill[robots[m]]] = m
        fill[robots[m]] += 1
    for q in range(len(order)):
        m = order[q]
        _offer(robots[m], points[m, 0], points[m, 1], values[m], times[m], draws[m], pos, value, time, count,
               version, slot_version, nn_dist, closest, max_age, square, other, lost)
