"""Kernels of the planners' choices among the candidate areas (one uniform per robot each).

:func:`pick_among` is the uniform choice every planner falls back on; it gives the
``floor(u * count)``-th candidate (:func:`nth_true`; the first area where there is none,
which the simulation then ignores: such a robot stays where it is).
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import inner, kernel


@inner
def nth_true(mask, u, empty):
    """The random pick of planners and strategies alike: the ``floor(u * count)``-th True
    entry of ``mask`` (uniform among them for a uniform ``u`` in [0, 1)); ``empty`` when
    none is True."""
    count = 0
    for a in range(len(mask)):
        count += mask[a]
    if count == 0:
        return empty
    k = min(int(u * count), count - 1)
    for a in range(len(mask)):
        if mask[a]:
            if k == 0:
                return a
            k -= 1
    return empty


#: The built-in planners' choices (:attr:`swarmsim.planners.base.Planner.rule`): :func:`pick_among`,
#: :func:`greatest`, :func:`proportional`.
UNIFORM, GREATEST, PROPORTIONAL = 0, 1, 2


@inner
def choose(rule, rewards, valid, u, tolerance):
    """The choice of :data:`UNIFORM` (``rewards`` not read), :data:`GREATEST` or :data:`PROPORTIONAL`."""
    if rule == UNIFORM:
        return _pick_among(valid, u)
    if rule == GREATEST:
        return _greatest(rewards, valid, u, tolerance)
    return _proportional(rewards, valid, u)


@kernel("i8[::1](b1[:, ::1], f8[::1])")
def pick_among(mask, u):
    """Per row, the ``floor(u * count)``-th True entry of ``mask`` (uniform among them)."""
    return _pick_among(mask, u)


@inner
def _pick_among(mask, u):
    """The body of :func:`pick_among`."""
    out = np.empty(mask.shape[0], np.int64)
    for r in range(mask.shape[0]):
        out[r] = nth_true(mask[r], u[r], 0)
    return out


@kernel("i8[::1](f8[:, ::1], b1[:, ::1], f8[::1], f8)")
def greatest(rewards, valid, u, tolerance):
    """Per row, a candidate of greatest reward, uniform among those within ``tolerance *
    (|best| + 1)`` of the best."""
    return _greatest(rewards, valid, u, tolerance)


@inner
def _greatest(rewards, valid, u, tolerance):
    """The body of :func:`greatest`."""
    k, areas = rewards.shape
    out = np.empty(k, np.int64)
    tied = np.empty(areas, np.bool_)
    for r in range(k):
        best = -np.inf
        for a in range(areas):
            if valid[r, a]:
                best = max(best, rewards[r, a])
        floor = best - tolerance * (abs(best) + 1.0)
        for a in range(areas):
            tied[a] = valid[r, a] and rewards[r, a] >= floor
        out[r] = nth_true(tied, u[r], 0)
    return out


@kernel("i8[::1](f8[:, ::1], b1[:, ::1], f8[::1])")
def proportional(rewards, valid, u):
    """Per row, a candidate with probability proportional to its reward (negative counts as
    0); uniform among the candidates when every reward is 0."""
    return _proportional(rewards, valid, u)


@inner
def _proportional(rewards, valid, u):
    """The body of :func:`proportional`."""
    k, areas = rewards.shape
    out = np.empty(k, np.int64)
    weights = np.empty(areas)
    for r in range(k):
        total = 0.0
        for a in range(areas):
            weights[a] = max(rewards[r, a], 0.0) if valid[r, a] else 0.0
            total += weights[a]
        if not total > 0.0:
            out[r] = nth_true(valid[r], u[r], 0)
            continue
        target = u[r] * total
        chosen, cum = -1, 0.0
        for a in range(areas):
            if weights[a] > 0.0:
                cum += weights[a]
                chosen = a
                if cum > target:
                    break
        out[r] = chosen  # the last positive area if rounding left u * total past the sum
    return out
