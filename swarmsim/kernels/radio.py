"""Kernels of the radio: robots within range (a cell grid), and one step's message exchange.

:func:`pairs_within` gives the same pairs as ``scipy.spatial.cKDTree.query_pairs``
(``dx * dx + dy * dy <= r * r``, the test cKDTree makes) in ascending ``(i, j)`` order,
with the distances ``hypot(dx, dy)``; its cost grows with the number of robots, not
their square. :func:`exchange` turns the uniforms drawn for a step and the delivery
probabilities of the loss model into heartbeats, acknowledgements and eq.-1 obs_c.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel
from swarmsim.kernels.pcg import fill

_LARGE, _TINY, _EPS = 2.0 ** 511, 2.0 ** -511, 2.0 ** -54


@inner(inline="always")
def hypot(x, y):
    """``math.hypot(x, y)`` bit for bit, inlined: glibc's own algorithm (since 2.35, without FMA:
    ``sqrt(ax^2 + ay^2)`` less Borges' correction) for the common operands, and the library call itself
    for the rest (NaN, infinities, huge or tiny operands). About twice as fast in a loop as the call."""
    ax, ay = abs(x), abs(y)
    if ax < ay:
        ax, ay = ay, ax
    if not (ax <= _LARGE and ay >= _TINY):
        return math.hypot(x, y)
    if ay <= ax * _EPS:
        return ax + ay
    h = math.sqrt(ax * ax + ay * ay)
    if h <= 2.0 * ay:
        delta = h - ay
        t1 = ax * (2.0 * delta - ax)
        t2 = (delta - 2.0 * (ax - ay)) * delta
    else:
        delta = h - ax
        t1 = 2.0 * delta * (ax - 2.0 * ay)
        t2 = (4.0 * delta - ay) * ay + delta * delta
    return h - (t1 + t2) / (2.0 * h)


@kernel("f8[::1](f8[::1], f8[::1])")
def hypots(x, y):
    """:func:`hypot` elementwise (tests compare it with ``math.hypot``)."""
    out = np.empty(len(x))
    for k in range(len(x)):
        out[k] = hypot(x[k], y[k])
    return out


@inner(inline="always")
def _neighbours_above(i, positions, r2, cx, cy, nx, ny, start, members, found):
    """The robots j > i within range of robot i, ascending, into ``found``; returns how many.

    Every member of the nine cells is written and kept only if it qualifies (no branch on the
    test, which is not predictable), then the few kept are sorted by insertion."""
    xi, yi = positions[i, 0], positions[i, 1]
    count = 0
    y0, y1 = max(cy[i] - 1, 0), min(cy[i] + 2, ny)
    for gx in range(max(cx[i] - 1, 0), min(cx[i] + 2, nx)):
        for q in range(start[gx * ny + y0], start[gx * ny + y1]):  # a column's three cells, in a row
            j = members[q]
            dx = xi - positions[j, 0]
            dy = yi - positions[j, 1]
            found[count] = j
            count += (j > i) & (dx * dx + dy * dy <= r2)
    for a in range(1, count):  # found[:a] sorted; insert found[a]
        j = found[a]
        at = a
        while at > 0 and found[at - 1] > j:
            found[at] = found[at - 1]
            at -= 1
        found[at] = j
    return count


@inner
def _grown(a, used, size):
    """A copy of ``a[:used]`` in a buffer of ``size``."""
    out = np.empty(size, a.dtype)
    out[:used] = a[:used]
    return out


@inner
def _pairs(positions, radius):
    """Unordered pairs ``i < j`` at distance <= radius, sorted."""
    n = positions.shape[0]
    if n < 2:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    x0, x1 = positions[0, 0], positions[0, 0]
    y0, y1 = positions[0, 1], positions[0, 1]
    for k in range(n):
        x0, x1 = min(x0, positions[k, 0]), max(x1, positions[k, 0])
        y0, y1 = min(y0, positions[k, 1]), max(y1, positions[k, 1])
    cell = max(radius, 1e-9 * max(max(x1 - x0, y1 - y0), 1.0))
    nx = int((x1 - x0) / cell) + 1
    ny = int((y1 - y0) / cell) + 1
    cx, cy = np.empty(n, np.int64), np.empty(n, np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    for k in range(n):
        cx[k] = min(int((positions[k, 0] - x0) / cell), nx - 1)
        cy[k] = min(int((positions[k, 1] - y0) / cell), ny - 1)
        start[cx[k] * ny + cy[k] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    members = np.empty(n, np.int64)
    fill = start.copy()
    for k in range(n):  # ascending robot index within each cell
        c = cx[k] * ny + cy[k]
        members[fill[c]] = k
        fill[c] += 1
    r2 = radius * radius
    found = np.empty(n, np.int64)
    pi, pj = np.empty(4 * n, np.int64), np.empty(4 * n, np.int64)
    m = 0
    for i in range(n):  # one pass; the buffers double when full
        count = _neighbours_above(i, positions, r2, cx, cy, nx, ny, start, members, found)
        if m + count > len(pi):
            grown = max(2 * len(pi), m + count)
            pi, pj = _grown(pi, m, grown), _grown(pj, m, grown)
        for q in range(count):
            pi[m], pj[m] = i, found[q]
            m += 1
    return pi[:m].copy(), pj[:m].copy()


@inner
def _distances(pi, pj, positions):
    """The distance of each pair (``hypot``: the one distance of every pair search)."""
    pd = np.empty(len(pi))
    for q in range(len(pi)):
        i, j = pi[q], pj[q]
        pd[q] = hypot(positions[i, 0] - positions[j, 0], positions[i, 1] - positions[j, 1])
    return pd


@kernel("Tuple((i8[::1], i8[::1], f8[::1]))(f8[:, ::1], f8)")
def pairs_within(positions, radius):
    """Unordered pairs ``i < j`` at distance <= radius, sorted, with their distances."""
    pi, pj = _pairs(positions, radius)
    return pi, pj, _distances(pi, pj, positions)


@kernel("Tuple((i8[::1], i8[::1]))(f8[:, ::1], f8)")
def pairs_only(positions, radius):
    """The pairs of :func:`pairs_within` without their distances."""
    return _pairs(positions, radius)


@inner
def _moved_within(positions, built, limit):
    """Whether every robot is within ``limit`` of where it was in ``built`` (squared distances)."""
    limit2 = limit * limit
    for k in range(positions.shape[0]):
        dx = positions[k, 0] - built[k, 0]
        dy = positions[k, 1] - built[k, 1]
        if not dx * dx + dy * dy <= limit2:
            return False
    return True


@inner
def _pairs_among(cand_i, cand_j, positions, radius):
    """The body of :func:`pairs_among`."""
    r2 = radius * radius
    m = 0
    keep = np.empty(len(cand_i), np.int64)
    for k in range(len(cand_i)):
        i, j = cand_i[k], cand_j[k]
        dx = positions[i, 0] - positions[j, 0]
        dy = positions[i, 1] - positions[j, 1]
        if dx * dx + dy * dy <= r2:
            keep[m] = k
            m += 1
    pi, pj = cand_i[keep[:m]], cand_j[keep[:m]]
    return pi, pj, _distances(pi, pj, positions)


@kernel("Tuple((i8[::1], i8[::1], f8[::1]))(i8[::1], i8[::1], f8[:, ::1], f8)")
def pairs_among(cand_i, cand_j, positions, radius):
    """The candidate pairs (ascending ``i < j``) at distance <= radius, with their distances:
    the test and the distances of :func:`pairs_within`, so the same pairs wherever the
    candidates include them all."""
    return _pairs_among(cand_i, cand_j, positions, radius)


@kernel("Tuple((b1, i8[::1], i8[::1], f8[::1]))(i8[::1], i8[::1], f8[:, ::1], f8[:, ::1], f8, f8)")
def pairs_among_if_within(cand_i, cand_j, positions, built, limit, radius):
    """:func:`pairs_among` if every robot is within ``limit`` of where it was in ``built``
    (squared distances; True and the pairs), else False and no pairs: the candidates are to be
    rebuilt first."""
    if not _moved_within(positions, built, limit):
        empty = np.empty(0, np.int64)
        return False, empty, empty, np.empty(0)
    pi, pj, pd = _pairs_among(cand_i, cand_j, positions, radius)
    return True, pi, pj, pd


@inner
def _endpoint_quality(pair_i, pair_j, quality):
    """The body of :func:`endpoint_quality`."""
    m = len(pair_i)
    q_sender, q_receiver = np.empty(2 * m), np.empty(2 * m)
    for k in range(m):
        qi, qj = quality[pair_i[k]], quality[pair_j[k]]
        q_sender[k], q_receiver[k] = qi, qj
        q_sender[m + k], q_receiver[m + k] = qj, qi
    return q_sender, q_receiver


@kernel("Tuple((f8[::1], f8[::1]))(i8[::1], i8[::1], f8[::1])")
def endpoint_quality(pair_i, pair_j, quality):
    """q_c of the sender and of the receiver of every ordered pair (``i -> j``, then ``j -> i``)."""
    return _endpoint_quality(pair_i, pair_j, quality)


@inner
def _exchange(pair_i, pair_j, n, draws, p_heartbeat, p_ack, skip_empty):
    """The body of :func:`exchange` (and of :func:`delivered`)."""
    m = len(pair_i)
    sender, receiver = np.empty(2 * m, np.int64), np.empty(2 * m, np.int64)
    heartbeat, ack = np.empty(2 * m, np.bool_), np.empty(2 * m, np.bool_)
    got_s, got_r = np.empty(2 * m, np.int64), np.empty(2 * m, np.int64)
    acks, heard = np.zeros(n, np.int64), np.zeros(n, np.int64)
    got = n_acks = 0
    for k in range(2 * m):
        s, r = (pair_i[k], pair_j[k]) if k < m else (pair_j[k - m], pair_i[k - m])
        sender[k], receiver[k] = s, r
        hb = draws[0, k] < p_heartbeat[k]
        heartbeat[k] = hb
        ack[k] = hb and draws[1, k] < p_ack[k]
        n_acks += ack[k]
        if hb:
            got_s[got], got_r[got] = s, r
            got += 1
    # For robot a of pair k = (a, b): it hears b's heartbeat at m + k and gets b's ack of its
    # own heartbeat at k; for robot b the two halves swap.
    for k in range(m):
        a, b = pair_i[k], pair_j[k]
        acks[a] += ack[k]
        acks[b] += ack[m + k]
        heard[a] += heartbeat[m + k] or ack[k]
        heard[b] += heartbeat[k] or ack[m + k]
    obs_c = np.empty(n)
    for i in range(n):
        obs_c[i] = np.nan if skip_empty and heard[i] == 0 else acks[i] / max(heard[i], 1)
    return sender, receiver, heartbeat, ack, acks, heard, obs_c, got_s[:got].copy(), got_r[:got].copy(), n_acks


@kernel("Tuple((i8[::1], i8[::1], b1[::1], b1[::1], i8[::1], i8[::1], f8[::1], i8[::1], i8[::1], i8))"
        "(i8[::1], i8[::1], i8, f8[:, ::1], f8[::1], f8[::1], b1)")
def exchange(pair_i, pair_j, n, draws, p_heartbeat, p_ack, skip_empty):
    """One step of heartbeats and acknowledgements over the unordered pairs ``(pair_i, pair_j)``.

    Ordered pair ``k < m`` is ``pair_i[k] -> pair_j[k]`` and ``m + k`` the reverse; its
    heartbeat arrives if ``draws[0, k] < p_heartbeat[k]`` and its acknowledgement if that
    and ``draws[1, k] < p_ack[k]``. Returns (sender, receiver, heartbeat, ack,
    acks_received, heard, obs_c, the senders and receivers of the heartbeats that
    arrived, the number of acks that arrived); obs_c is acks / |acks U heartbeats|, 0
    where that union is empty, or NaN there if ``skip_empty``.
    """
    return _exchange(pair_i, pair_j, n, draws, p_heartbeat, p_ack, skip_empty)


#: The loss models whose delivery probabilities :func:`delivered` computes itself (the
#: built-in ``radio.loss_model`` values): q_c at the sender, or its product with q_c at the receiver.
SENDER, BOTH = 0, 1


@inner
def _delivered(pair_i, pair_j, quality, draws, rule, skip_empty):
    """The body of :func:`delivered`."""
    q_sender, q_receiver = _endpoint_quality(pair_i, pair_j, quality)
    if rule == SENDER:
        p_heartbeat, p_ack = q_sender, q_receiver
    else:
        p_heartbeat, p_ack = q_sender * q_receiver, q_receiver * q_sender
    out = _exchange(pair_i, pair_j, len(quality), draws, p_heartbeat, p_ack, skip_empty)
    return out[6], out[7], out[8], len(out[7]) + out[9]


@kernel("Tuple((f8[::1], i8[::1], i8[::1], i8))(i8[::1], i8[::1], f8[::1], f8[:, ::1], i8, b1)")
def delivered(pair_i, pair_j, quality, draws, rule, skip_empty):
    """What a step keeps of :func:`exchange` under the loss model ``rule`` (:data:`SENDER` or
    :data:`BOTH`), its probabilities computed here from ``quality`` (q_c at each robot): obs_c,
    the senders and receivers of the heartbeats that arrived, and the messages (heartbeats and
    acknowledgements) that arrived. The same draws give the same outcome as :func:`exchange`."""
    return _delivered(pair_i, pair_j, quality, draws, rule, skip_empty)


@inner
def draw_exchange(words, pairs):
    """The uniforms of one exchange over ``pairs`` unordered pairs, ``Generator.random((2, 2 * pairs))``
    of the stream ``words`` (:mod:`swarmsim.kernels.pcg`)."""
    draws = np.empty(4 * pairs)
    fill(words, draws)
    return draws.reshape((2, 2 * pairs))


@kernel("Tuple((f8[::1], i8[::1], i8[::1], i8))(i8[::1], i8[::1], f8[::1], u8[::1], i8, b1)")
def delivered_drawn(pair_i, pair_j, quality, words, rule, skip_empty):
    """:func:`delivered` with its uniforms drawn here from the stream ``words`` (the draws of
    ``Generator.random((2, 2 * len(pair_i)))``: the same outcome and the same stream after)."""
    return _delivered(pair_i, pair_j, quality, draw_exchange(words, len(pair_i)), rule, skip_empty)
