"""Kernels of motion: which robots plan, their new waypoints, and the steering controller.

They repeat the definitions' floating-point operations in the same order (``hypot``
for distances, inlined: :func:`swarmsim.kernels.radio.hypot`; the avoidance pushes added
first for every pair's lower index, then for its upper one), so that trajectories stay bit for bit what they were. Where a distance is
only compared with a bound, its square is compared first and the ``hypot`` taken only
within a relative margin of 1e-9 (the same answer: hypot is exact to an ulp).
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import inner, kernel
from swarmsim.kernels.choice import choose
from swarmsim.kernels.decision import DISSEMINATION
from swarmsim.kernels.pcg import fill
from swarmsim.kernels.radio import hypot


@inner
def _need_plan(positions, waypoints, has_waypoint, since_plan, tolerance, replan_after):
    """Robots without a waypoint, within ``tolerance`` of it, or ``replan_after`` steps past
    their last plan (ascending)."""
    n = positions.shape[0]
    out = np.empty(n, np.int64)
    low, high = tolerance * tolerance * (1.0 - 1e-9), tolerance * tolerance * (1.0 + 1e-9)
    k = 0
    for i in range(n):
        plan = not has_waypoint[i] or since_plan[i] >= replan_after
        if not plan:  # the gap's hypot only where its square is within a margin of the tolerance's
            dx, dy = waypoints[i, 0] - positions[i, 0], waypoints[i, 1] - positions[i, 1]
            square = dx * dx + dy * dy
            plan = square < low or (square <= high and hypot(dx, dy) <= tolerance)
        if plan:
            out[k] = i
            k += 1
    return out[:k].copy()


@kernel("Tuple((i8[::1], f8[:, ::1], b1[::1]))(f8[:, ::1], f8[:, ::1], b1[::1], i8[::1], f8, i8, i1[::1])")
def planning(positions, waypoints, has_waypoint, since_plan, tolerance, replan_after, state):
    """The robots that plan (without a waypoint, within ``tolerance`` of it, or ``replan_after``
    steps past their last plan; ascending), their positions and whether each is exploring (its
    ``state`` is not D: it plans with the GP's uncertainty)."""
    return _planning(positions, waypoints, has_waypoint, since_plan, tolerance, replan_after, state)


@inner
def _planning(positions, waypoints, has_waypoint, since_plan, tolerance, replan_after, state):
    """The body of :func:`planning`."""
    idx = _need_plan(positions, waypoints, has_waypoint, since_plan, tolerance, replan_after)
    here = np.empty((len(idx), 2))
    exploring = np.empty(len(idx), np.bool_)
    for r in range(len(idx)):
        here[r, 0], here[r, 1] = positions[idx[r], 0], positions[idx[r], 1]
        exploring[r] = state[idx[r]] != DISSEMINATION
    return idx, here, exploring


@kernel("b1[:, ::1](f8[:, ::1], f8[:, ::1], f8, i8)")
def candidate_flags(positions, centroids, size, centre):
    """Which areas (centroid offsets ``centroids``) each robot may choose: centroid inside
    ``[0, size]^2`` and not the area ``centre`` (-1: none excluded)."""
    return _candidate_flags(positions, centroids, size, centre)


@inner
def _candidate_flags(positions, centroids, size, centre):
    """The body of :func:`candidate_flags`."""
    k, areas = positions.shape[0], centroids.shape[0]
    out = np.empty((k, areas), np.bool_)
    for r in range(k):
        for a in range(areas):
            cx = positions[r, 0] + centroids[a, 0]
            cy = positions[r, 1] + centroids[a, 1]
            out[r, a] = cx >= 0.0 and cx <= size and cy >= 0.0 and cy <= size and a != centre
    return out


@kernel("void(i8[::1], f8[:, ::1], f8[:, ::1], i8[::1], b1[:, ::1], f8, f8, f8[:, ::1], b1[::1], i8[::1])")
def set_waypoints(idx, here, centroids, choice, valid, low, high, waypoints, has_waypoint, since_plan):
    """Robot ``idx[r]`` heads for the centroid of its chosen area (stays at ``here[r]`` if it
    has no candidate), clipped to ``[low, high]``; its plan counter restarts."""
    _set_waypoints(idx, here, centroids, choice, valid, low, high, waypoints, has_waypoint, since_plan)


@kernel("void(i8[::1], f8[:, ::1], f8[:, ::1], b1[:, ::1], u8[::1], i8, f8, f8[:, ::1], f8, f8, f8[:, ::1], b1[::1],"
        " i8[::1])")
def choose_waypoints(idx, here, rewards, valid, words, rule, tolerance, centroids, low, high, waypoints,
                     has_waypoint, since_plan):
    """A built-in planner's choice (``rule``, :func:`swarmsim.kernels.choice.choose`; one uniform per
    robot drawn here from the stream ``words``, :mod:`swarmsim.kernels.pcg`) and then
    :func:`set_waypoints`: the planner's call and the waypoints' in one."""
    _choose_waypoints(idx, here, rewards, valid, words, rule, tolerance, centroids, low, high, waypoints, has_waypoint,
                      since_plan)


@inner
def _choose_waypoints(idx, here, rewards, valid, words, rule, tolerance, centroids, low, high, waypoints, has_waypoint,
                      since_plan):
    """The body of :func:`choose_waypoints`."""
    u = np.empty(len(idx))
    fill(words, u)
    choice = choose(rule, rewards, valid, u, tolerance)
    _set_waypoints(idx, here, centroids, choice, valid, low, high, waypoints, has_waypoint, since_plan)


@inner
def _set_waypoints(idx, here, centroids, choice, valid, low, high, waypoints, has_waypoint, since_plan):
    """The body of :func:`set_waypoints`."""
    for r in range(len(idx)):
        i = idx[r]
        stuck = True
        for a in range(valid.shape[1]):
            stuck = stuck and not valid[r, a]
        for c in range(2):
            target = here[r, c] if stuck else here[r, c] + centroids[choice[r], c]
            waypoints[i, c] = min(max(target, low), high)
        has_waypoint[i] = True
        since_plan[i] = 0


@kernel("void(f8[:, ::1], f8[:, ::1], i8[::1], i8[::1], f8[::1], f8, f8, f8[:, ::1])")
def steer(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance, v):
    """Velocities toward the waypoints plus repulsion within ``avoid_distance``, capped at
    ``max_speed``, into ``v`` (N, 2) (see :func:`swarmsim.physics.steer`)."""
    _steer(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance, v)


@kernel("void(f8[:, ::1], f8[:, ::1], i8[::1], i8[::1], f8[::1], f8, f8, f8[:, ::1], i8[::1])")
def steer_and_count(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance, v, since_plan):
    """:func:`steer`, and every robot's plan counter one step on (the step's two calls after planning)."""
    _steer_and_count(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance, v, since_plan)


@inner
def _steer_and_count(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance, v, since_plan):
    """The body of :func:`steer_and_count`."""
    _steer(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance, v)
    for i in range(len(since_plan)):
        since_plan[i] += 1


@inner
def _steer(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance, v):
    n = positions.shape[0]
    for i in range(n):
        dx = waypoints[i, 0] - positions[i, 0]
        dy = waypoints[i, 1] - positions[i, 1]
        dist = hypot(dx, dy)
        if dist > 1e-12:
            s = min(dist, max_speed) / dist
            v[i, 0], v[i, 1] = dx * s, dy * s
        else:
            v[i, 0] = v[i, 1] = 0.0
    if avoid_distance > 0:
        for side in range(2):  # first every pair's i, then every pair's j (np.add.at order)
            for m in range(len(pair_d)):
                d = pair_d[m]
                if not (d < avoid_distance and d > 1e-12):
                    continue
                i, j = pair_i[m], pair_j[m]
                f = max_speed * (avoid_distance - d) / avoid_distance
                px = (positions[i, 0] - positions[j, 0]) / d * f
                py = (positions[i, 1] - positions[j, 1]) / d * f
                if side == 0:
                    v[i, 0] += px
                    v[i, 1] += py
                else:
                    v[j, 0] -= px
                    v[j, 1] -= py
    for i in range(n):
        norm = hypot(v[i, 0], v[i, 1])
        if norm > max_speed:
            scale = max_speed / max(norm, 1e-300)
            v[i, 0] *= scale
            v[i, 1] *= scale


@kernel("void(f8[::1], i8[::1], f8[:, ::1])")
def read_pairs(memory, at, out):
    """``out[k] = memory[at[k]], memory[at[k] + 1]`` (a body's position or velocity, :class:`swarmsim.physics.Arena`)."""
    for k in range(len(at)):
        out[k, 0], out[k, 1] = memory[at[k]], memory[at[k] + 1]


@kernel("void(f8[::1], i8[::1], f8[:, ::1])")
def write_pairs(memory, at, values):
    """``memory[at[k]], memory[at[k] + 1] = values[k]``: the inverse of :func:`read_pairs`."""
    for k in range(len(at)):
        memory[at[k]], memory[at[k] + 1] = values[k, 0], values[k, 1]
