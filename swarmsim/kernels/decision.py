"""Kernels of the decision loop: recording received opinions, the E/D counters, and the
array work of the strategies' end-of-D updates (majority, a random sender of B).

:mod:`swarmsim.decision` (the state machine and B) and :mod:`swarmsim.strategies.base`
(the strategies' shared updates) own the state and call these; the arithmetic is
defined here only.
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import kernel
from swarmsim.kernels.choice import nth_true

#: The two states of the E/D machine (``DecisionState.state``), defined here once: the
#: compiled code needs them as constants, and :mod:`swarmsim.decision` imports them.
EXPLORATION, DISSEMINATION = 0, 1


@kernel("b1[::1](i8[::1], i8[::1], ro(i1[::1]), i1[::1], i1[::1], f8[::1], b1[:, ::1], i1[:, ::1], f8[:, ::1])")
def record(sender, receiver, carried, state, belief, estimate, b_has, b_opinion, b_rho):
    """Record in B the opinion and rho of every delivered heartbeat whose sender is in D.

    Returns the mask of the heartbeats taken. rho is the estimate of the sender's belief.
    """
    taken = np.zeros(len(sender), np.bool_)
    for k in range(len(sender)):
        s, r = sender[k], receiver[k]
        if state[s] != DISSEMINATION:
            continue
        taken[k] = True
        b_has[r, s] = True
        b_opinion[r, s] = carried[s]
        b_rho[r, s] = estimate[s] if belief[s] == 1 else 1.0 - estimate[s]
    return taken


@kernel("Tuple((i8[::1], i8[::1]))(i1[::1], i8[::1], i8[::1], i8[::1], i8[::1], ro(i1[::1]))")
def advance(state, phase_t, phase_len, samples_one, samples_total, features):
    """Samples of the robots in E, every counter one step on; returns the robots whose E
    and whose D period ended (ascending)."""
    n = len(state)
    end_e, end_d = np.empty(n, np.int64), np.empty(n, np.int64)
    ne = nd = 0
    for i in range(n):
        exploring = state[i] == EXPLORATION
        if exploring:
            samples_one[i] += features[i]
            samples_total[i] += 1
        phase_t[i] += 1
        if phase_t[i] >= phase_len[i]:
            if exploring:
                end_e[ne] = i
                ne += 1
            else:
                end_d[nd] = i
                nd += 1
    return end_e[:ne].copy(), end_d[:nd].copy()


@kernel("i1[::1](i8[::1], i1[::1], i1[::1], b1[:, ::1], i1[:, ::1], b1)")
def majority(idx, belief, own, b_has, b_opinion, tie_one):
    """Per robot of ``idx``: the majority of the opinions in its B plus its own vote ``own``;
    a tie keeps its belief, or gives 1 if ``tie_one``."""
    out = np.empty(len(idx), np.int8)
    for r in range(len(idx)):
        i = idx[r]
        ones = zeros = 0
        has, opinion = b_has[i], b_opinion[i]
        for j in range(len(has)):
            if has[j]:
                if opinion[j] == 1:
                    ones += 1
                elif opinion[j] == 0:
                    zeros += 1
        ones += own[r] == 1
        zeros += own[r] == 0
        out[r] = 1 if ones > zeros else (0 if zeros > ones else (1 if tie_one else belief[i]))
    return out


@kernel("i8[::1](i8[::1], f8[::1], b1[:, ::1])")
def random_sender(idx, u, b_has):
    """Per robot of ``idx``: the ``floor(u * |B|)``-th sender of its B (-1 if B is empty)."""
    out = np.empty(len(idx), np.int64)
    for r in range(len(idx)):
        out[r] = nth_true(b_has[idx[r]], u[r], -1)
    return out


@kernel("void(i8[::1], f8[::1], f8[::1], i1[::1], i8[::1], i8[::1], i8)")
def begin_dissemination(idx, g, last_g, state, phase_t, phase_len, disseminate_steps):
    """Robots ``idx`` enter D for ``max(1, round(disseminate_steps * g))`` steps."""
    for r in range(len(idx)):
        i = idx[r]
        last_g[i] = g[r]
        state[i] = DISSEMINATION
        phase_t[i] = 0
        phase_len[i] = max(1, round(disseminate_steps * g[r]))


@kernel("void(i8[::1], b1[:, ::1], i1[::1], i8[::1], i8[::1], i8[::1], i8[::1], i8)")
def begin_exploration(idx, b_has, state, phase_t, phase_len, samples_one, samples_total, explore_steps):
    """Robots ``idx`` clear B and enter E (counters restart)."""
    for i in idx:
        b_has[i, :] = False
        state[i] = EXPLORATION
        phase_t[i] = 0
        phase_len[i] = explore_steps
        samples_one[i] = 0
        samples_total[i] = 0


@kernel("void(i8[::1], i8[::1], i8[::1], f8[::1])")
def estimate_last_period(idx, samples_one, samples_total, estimate):
    """estimate = the fraction of feature-1 samples of the E period just ended (kept if none)."""
    for i in idx:
        if samples_total[i] > 0:
            estimate[i] = samples_one[i] / samples_total[i]


@kernel("f8[::1](i8[::1], i1[::1], f8[::1])")
def rho(idx, belief, estimate):
    """The estimate of each robot's current belief: estimate if it believes 1, else 1 - estimate."""
    out = np.empty(len(idx))
    for r in range(len(idx)):
        i = idx[r]
        out[r] = estimate[i] if belief[i] == 1 else 1.0 - estimate[i]
    return out
