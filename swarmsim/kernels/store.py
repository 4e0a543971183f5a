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
over a store (squares, their least, counts, flags) have no branch, so that they run as vector
code: they read the positions' x and y as rows of their own (``xs``, ``ys``, kept beside the
positions, which the GP reads), so that a vector of slots is two plain loads, with no shuffles,
and no row is taken as a view (a view's reference count costs calls, offer after offer). The few
slots within a margin are then settled one by one, found by reading the flags eight at a time. A robot's offers are applied one after the
other, and most that are kept out are kept out by the slot that kept out (or took) the previous
one, which is tried first: such an offer needs no pass over the store.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel, trailing_zeros
from swarmsim.kernels.pcg import next_double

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
def _square(xs: np.ndarray, ys: np.ndarray, i: int, k: int, x: float, y: float) -> float:
    """The squared distance from ``(x, y)`` to point k of robot i (``xs[i, k]``, ``ys[i, k]``)."""
    dx = xs[i, k] - x
    dy = ys[i, k] - y
    return dx * dx + dy * dy


@inner(inline="always")
def _squares(xs: np.ndarray, ys: np.ndarray, i: int, n: int, x: float, y: float, out: np.ndarray) -> None:
    """``out[k]`` = squared distance from ``(x, y)`` to point k of robot i, for ``k < n``."""
    for k in range(n):
        out[k] = _square(xs, ys, i, k, x, y)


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
def _first_min(values: np.ndarray, i: int, n: int) -> int:
    """The first index of the smallest of ``values[i, :n]`` (n >= 1); the row is not taken as a
    view of its own (a view's reference count costs calls, offer after offer)."""
    a = b = c = d = values[i, 0]
    k = 0
    while k + 4 <= n:
        a = min(a, values[i, k])
        b = min(b, values[i, k + 1])
        c = min(c, values[i, k + 2])
        d = min(d, values[i, k + 3])
        k += 4
    while k < n:
        a = min(a, values[i, k])
        k += 1
    least = min(min(a, b), min(c, d))
    first = n  # the least index that holds it: a vector pass, cheaper than an early exit's branches
    for k in range(n):
        first = min(first, k if values[i, k] == least else n)
    return first


@inner(inline="always")
def _squares_counted(xs: np.ndarray, ys: np.ndarray, i: int, n: int, x: float, y: float, low: float, high: float,
                     out: np.ndarray) -> tuple:
    """:func:`_squares` into ``out``, and in the same pass how many are below ``low``, how many
    not above ``high``, and the last k whose square is below ``low`` (-1 if none)."""
    below = within = 0
    last = -1
    for k in range(n):
        square = _square(xs, ys, i, k, x, y)
        out[k] = square
        is_below = square < low
        below += is_below
        within += square <= high
        last = max(last, k if is_below else -1)
    return below, within, last


@inner(inline="always")
def _near(square: float, lo: float, hi: float, limit: float) -> bool:
    """Whether ``sqrt(square)`` is not greater than ``limit`` (``lo, hi``: its :func:`_low`, :func:`_high`)."""
    return square < lo or (square <= hi and not math.sqrt(square) > limit)


@inner(inline="always")
def _first_root(square: np.ndarray, n: int, d: float) -> int:
    """The first k < n with ``sqrt(square[k]) == d`` (-1 if none)."""
    hi = _high(d)
    for k in range(n):
        if square[k] <= hi and math.sqrt(square[k]) == d:
            return k
    return -1


@inner(inline="always")
def _nearest_distance(xs: np.ndarray, ys: np.ndarray, i: int, n: int, j: int, buffer: np.ndarray) -> float:
    """The distance from robot i's slot ``j`` to its nearest other slot (inf if none)."""
    _squares(xs, ys, i, n, xs[i, j], ys[i, j], buffer)
    buffer[j] = np.inf
    return math.sqrt(_least(buffer, n))


@inner(inline="always")
def _write(i, slot, x, y, v, t, xy, xs, ys, value, time, version, slot_version):
    xy[i, 2 * slot] = x
    xy[i, 2 * slot + 1] = y
    xs[i, slot] = x
    ys[i, slot] = y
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


@inner(inline="always")
def _log_offers(idx, points, values, t, u, words, held, capacity, log, pending):
    """The body of :func:`log_offers` (the draws ``u``) and of :func:`log_offers_drawn` (``words``)."""
    drawn = 0
    for m in range(len(idx)):
        i = idx[m]
        draw = np.nan
        if held[i] >= capacity:
            if len(words) == 4:
                draw = next_double(words)
            else:
                draw = u[drawn]
                drawn += 1
        else:
            held[i] += 1
        k = pending[i]
        log[i, k, 0] = points[m, 0]
        log[i, k, 1] = points[m, 1]
        log[i, k, 2] = values[m]
        log[i, k, 3] = t
        log[i, k, 4] = draw
        pending[i] = k + 1


@kernel("void(i8[::1], f8[:, ::1], f8[::1], i8, f8[::1], i8[::1], i8, f8[:, :, ::1], i8[::1])")
def log_offers(idx, points, values, t, u, held, capacity, log, pending):
    """Log offer m (robot ``idx[m]``: ``points[m]``, ``values[m]``, step t) as its robot's next
    pending record ``log[i, pending[i]] = (x, y, value, t, draw)``: a robot's pending offers lie
    together, in their order. The draw is the next of ``u`` (in the order of the robots that are
    full) or NaN where the store is not full (no draw); ``held`` (the counts once the offers are
    applied) goes one on, up to capacity."""
    _log_offers(idx, points, values, t, u, np.empty(0, np.uint64), held, capacity, log, pending)


@kernel("void(i8[::1], f8[:, ::1], f8[::1], i8, u8[::1], i8[::1], i8, f8[:, :, ::1], i8[::1])")
def log_offers_drawn(idx, points, values, t, words, held, capacity, log, pending):
    """:func:`log_offers` with each full robot's uniform drawn here, in turn, from the stream
    ``words`` (:mod:`swarmsim.kernels.pcg`): the draws of ``Generator.random(count_full(...))``."""
    _log_offers(idx, points, values, t, np.empty(0), words, held, capacity, log, pending)


@inner(inline="always")
def _offer(i, x, y, v, t, draw, xy, xs, ys, value, time, count, version, slot_version, nn, closest, max_age, hint, square,
           other, flag, words, lost):
    """Offer the point (x, y) with value v, observed at step t, to robot i's store (Algorithm 4);
    ``draw`` is its uniform if the store is full. ``xy``: the positions, ``(N, 2 capacity)``, written;
    ``xs``, ``ys``: their x and y, ``(N, capacity)`` each, written and read.
    ``closest[i]`` is the first slot of robot i's smallest nearest-neighbour distance (the
    closest pair), kept up to date with ``nn``. With ``max_age >= 0`` a full store replaces its
    oldest observation first if that is older than ``max_age`` steps (the first slot among
    equally old ones); Algorithm 4 decides otherwise. ``hint``: a slot likely near the point
    (-1: none), tried first; returns the next offer's. ``square``, ``other``, ``flag``,
    ``lost``: scratch."""
    n = count[i]
    if n < nn.shape[1]:  # append: the new point can only bring the others closer
        _squares(xs, ys, i, n, x, y, square)
        for k in range(n):
            if square[k] <= _high(nn[i, k]):
                nn[i, k] = min(nn[i, k], math.sqrt(square[k]))
        _write(i, n, x, y, v, t, xy, xs, ys, value, time, version, slot_version)
        nn[i, n] = math.sqrt(_least(square, n))
        count[i] = n + 1
        closest[i] = _first_min(nn, i, n + 1)
        return n
    slot = -1
    if max_age >= 0:
        oldest = _first_min(time, i, n)
        if t - time[i, oldest] > max_age:
            slot = oldest
    if slot < 0:
        a = closest[i]  # the first slot of the closest pair
        limit = nn[i, a]
        lo, hi = _low(limit), _high(limit)
        if 0 <= hint < n and _near(_square(xs, ys, i, hint, x, y), lo, hi, limit):  # kept out: no pass
            return hint
        below, within, last = _squares_counted(xs, ys, i, n, x, y, lo, hi, square)
        if below > 0:  # kept out (by any of them: ``last`` is the next offer's hint)
            return last
        k = -1
        while within > 0:  # no square below lo: the roots of those up to hi decide
            k += 1
            if square[k] <= hi:
                within -= 1
                if not math.sqrt(square[k]) > limit:
                    return k
        slot = a
        if not draw < 0.5:  # the first slot nearest to a
            _squares(xs, ys, i, n, xs[i, a], ys[i, a], other)
            other[a] = np.inf
            slot = _first_root(other, n, limit)  # nn[i, a] = limit is that distance, exactly
    else:
        _squares(xs, ys, i, n, x, y, square)
    # The slots whose nearest point was the replaced one (their distance to it equals nn)
    # are recomputed below; the others fold the new point's distance in. One vector pass
    # flags the slots within the margin of their nn from either point (the replaced slot
    # may flag itself); the flags are then read eight at a time (``words``: the same bytes,
    # zero past n), so that only the flagged slots cost a branch.
    sx, sy = xs[i, slot], ys[i, slot]
    square[slot] = np.inf
    for k in range(n):
        o = _square(xs, ys, i, k, sx, sy)
        other[k] = o
        flag[k] = min(o, square[k]) <= _high(nn[i, k])
    for k in range(n, 8 * ((n + 7) // 8)):
        flag[k] = False
    nlost = 0
    for w in range((n + 7) // 8):
        bits = words[w]
        while bits:
            k = 8 * w + (trailing_zeros(bits) >> 3)
            bits &= bits - np.uint64(1)
            if k != slot:
                high = _high(nn[i, k])
                if other[k] <= high and math.sqrt(other[k]) == nn[i, k]:
                    lost[nlost] = k
                    nlost += 1
                elif square[k] <= high:
                    nn[i, k] = min(nn[i, k], math.sqrt(square[k]))
    _write(i, slot, x, y, v, t, xy, xs, ys, value, time, version, slot_version)
    nn[i, slot] = math.sqrt(_least(square, n))
    for r in range(nlost):
        nn[i, lost[r]] = _nearest_distance(xs, ys, i, n, lost[r], other)
    closest[i] = _first_min(nn, i, n)
    return slot


@kernel("i8(i8[::1], i8[::1], f8[:, :, ::1], i8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], i8[:, ::1], i8[::1], i8[::1], "
        "i8[:, ::1], f8[:, ::1], i8[::1], i8, f8[::1], f8[::1], b1[::1], u8[::1], i8[::1])", _nrt=False)
def apply_logged(robots, pending, log, hints, xy, xs, ys, value, time, count, version, slot_version, nn_dist, closest,
                 max_age, square, other, flag, words, lost):
    """Apply the pending offers of ``robots`` (:func:`log_offers`), robot after robot, each robot's
    in their order (its store stays in cache, and its records lie together); the stores end as the
    same offers applied step by step would leave them (tests/test_commsmap.py). ``xy``: the
    positions, ``(N, 2 capacity)``; ``xs``, ``ys``: the same x and y apart, ``(N, capacity)``. ``hints[i]``: the slot that kept out (or took) robot i's last
    offer, tried first by the next (a robot's successive points are near each other), so that most
    offers kept out need no pass over the store. ``square``, ``other``, ``flag``, ``words``, ``lost``:
    scratch (:func:`swarmsim.store._scratch`; ``words`` is a view of ``flag``, zero-padded to whole words). Compiled without reference counts (it allocates nothing), which inlined
    helpers taking arrays would otherwise count offer after offer. Returns the number of offers
    applied."""
    capacity = value.shape[1]
    applied = 0
    for i in robots:
        waiting = pending[i]
        if waiting == 0:
            continue
        touched = 0  # the rows written only at a replacement, brought in at once (one miss each, overlapped)
        for k in range(0, capacity, 8):
            touched += slot_version[i, k] + time[i, k] + np.int64(value[i, k] > 0.0)
        lost[0] = touched
        hint = hints[i]
        for q in range(waiting):
            hint = _offer(i, log[i, q, 0], log[i, q, 1], log[i, q, 2], np.int64(log[i, q, 3]), log[i, q, 4], xy, xs, ys,
                          value, time, count, version, slot_version, nn_dist, closest, max_age, hint, square,
                          other, flag, words, lost)
        hints[i] = hint
        pending[i] = 0
        applied += waiting
    return applied
