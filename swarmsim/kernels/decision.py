"""Kernels of the decision loop: recording received opinions, the E/D counters, and the
array work of the strategies' end-of-D updates (majority, a random sender of B).

:mod:`swarmsim.decision` (the state machine and B) and :mod:`swarmsim.strategies.base`
(the strategies' shared updates) own the state and call these; the arithmetic is
defined here only.
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import inner, kernel

#: The two states of the E/D machine (``DecisionState.state``), defined here once: the
#: compiled code needs them as constants, and :mod:`swarmsim.decision` imports them.
EXPLORATION, DISSEMINATION = 0, 1


# record and put allocate nothing and are compiled without reference counts (``_nrt=False``):
# a row of B handed to a helper would otherwise cost counting calls per heartbeat.


@inner
def find(row_sender, size, s):
    """The slot of sender ``s`` among the first ``size`` of one robot's B (-1 if absent)."""
    for k in range(size):
        if row_sender[k] == s:
            return k
    return -1


@inner
def _slot_for(b_sender, b_size, r, s):
    """The slot of sender ``s`` in robot ``r``'s B, appended if absent; -1 if it is absent and
    that B is full."""
    slot = find(b_sender[r], b_size[r], s)
    if slot < 0:
        slot = b_size[r]
        if slot == b_sender.shape[1]:
            return -1
        b_sender[r, slot] = s
        b_size[r] = slot + 1
    return slot


@inner
def _record(sender, receiver, carried, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, taken, start):
    """The body of :func:`record`."""
    for k in range(start, len(sender)):
        s, r = sender[k], receiver[k]
        if state[s] != DISSEMINATION:
            taken[k] = False
            continue
        slot = _slot_for(b_sender, b_size, r, s)
        if slot < 0:
            return k
        taken[k] = True
        b_opinion[r, slot] = carried[s]
        b_rho[r, slot] = estimate[s] if belief[s] == 1 else 1.0 - estimate[s]
    return len(sender)


@kernel("i8(i8[::1], i8[::1], ro(i1[::1]), i1[::1], i1[::1], f8[::1], i8[:, ::1], i1[:, ::1], f8[:, ::1], "
        "i8[::1], b1[::1], i8)", _nrt=False)
def record(sender, receiver, carried, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, taken, start):
    """Record in B the opinion and rho of every delivered heartbeat ``k >= start`` whose sender
    is in D (``taken[k]`` says which); rho is the estimate of the sender's belief.

    B holds, per robot, ``b_size`` slots of (sender, opinion, rho) in the order the senders
    were first heard. Returns ``len(sender)``, or the first k whose receiver's B is full: the
    caller then grows B and records from there.
    """
    return _record(sender, receiver, carried, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, taken,
                   start)


@kernel("void(i8[::1], i8[::1], i1[::1], f8[::1], i8[:, ::1], i1[:, ::1], f8[:, ::1], i8[::1])", _nrt=False)
def put(receivers, senders, opinions, rhos, b_sender, b_opinion, b_rho, b_size):
    """Set B's entries (receiver, sender) to the given opinions and rhos (B must have room)."""
    for k in range(len(receivers)):
        slot = _slot_for(b_sender, b_size, receivers[k], senders[k])
        b_opinion[receivers[k], slot] = opinions[k]
        b_rho[receivers[k], slot] = rhos[k]


@kernel("i8[::1](i8[::1], i8[::1], i8[:, ::1], i8[::1])")
def slots_of(receivers, senders, b_sender, b_size):
    """The slot of each (receiver, sender) in B, -1 where the receiver's B lacks the sender."""
    out = np.empty(len(receivers), np.int64)
    for k in range(len(receivers)):
        out[k] = find(b_sender[receivers[k]], b_size[receivers[k]], senders[k])
    return out


@kernel("void(i8[::1], i8[:, ::1], i1[:, ::1], f8[:, ::1], i8[::1], b1[:, ::1], i1[:, ::1], f8[:, ::1])")
def dense_rows(rows, b_sender, b_opinion, b_rho, b_size, has, opinion, rho):
    """Rows of B as dense (len(rows), N) arrays (zeros where a sender is absent)."""
    for r in range(len(rows)):
        i = rows[r]
        for k in range(b_size[i]):
            s = b_sender[i, k]
            has[r, s] = True
            opinion[r, s] = b_opinion[i, k]
            rho[r, s] = b_rho[i, k]


@inner
def _advance(state, phase_t, phase_len, samples_one, samples_total, features):
    """The body of :func:`advance`."""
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


@kernel("Tuple((i8[::1], i8[::1]))(i1[::1], i8[::1], i8[::1], i8[::1], i8[::1], ro(i1[::1]))")
def advance(state, phase_t, phase_len, samples_one, samples_total, features):
    """Samples of the robots in E, every counter one step on; returns the robots whose E
    and whose D period ended (ascending)."""
    return _advance(state, phase_t, phase_len, samples_one, samples_total, features)


@kernel("Tuple((i8, i8[::1], i8[::1]))(i8[::1], i8[::1], ro(i1[::1]), i1[::1], i1[::1], f8[::1], i8[:, ::1], "
        "i1[:, ::1], f8[:, ::1], i8[::1], b1[::1], i8[::1], i8[::1], i8[::1], i8[::1], ro(i1[::1]))")
def record_and_advance(sender, receiver, carried, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, taken,
                       phase_t, phase_len, samples_one, samples_total, features):
    """:func:`record` from the first heartbeat and then, if it recorded them all, :func:`advance`:
    returns record's result and advance's robots (none where it stopped at a full B: the caller
    grows B, records on and advances)."""
    start = _record(sender, receiver, carried, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, taken, 0)
    if start < len(sender):
        none = np.empty(0, np.int64)
        return start, none, none
    end_e, end_d = _advance(state, phase_t, phase_len, samples_one, samples_total, features)
    return start, end_e, end_d


@kernel("i1[::1](i8[::1], i1[::1], i1[::1], i1[:, ::1], i8[::1], b1)")
def majority(idx, belief, own, b_opinion, b_size, tie_one):
    """Per robot of ``idx``: the majority of the opinions in its B plus its own vote ``own``;
    a tie keeps its belief, or gives 1 if ``tie_one``."""
    out = np.empty(len(idx), np.int8)
    for r in range(len(idx)):
        out[r] = _majority_of(idx[r], own[r], belief, b_opinion, b_size, tie_one)
    return out


@kernel("i8[::1](i8[::1], f8[::1], i8[:, ::1], i8[::1])")
def random_sender(idx, u, b_sender, b_size):
    """Per robot of ``idx``: the ``floor(u * |B|)``-th sender of its B in ascending sender
    order (-1 if B is empty)."""
    out = np.empty(len(idx), np.int64)
    for r in range(len(idx)):
        i = idx[r]
        count = b_size[i]
        if count == 0:
            out[r] = -1
            continue
        rank = min(int(u[r] * count), count - 1)
        for k in range(count):  # the sender with exactly ``rank`` smaller ones (senders are distinct)
            s, below = b_sender[i, k], 0
            for q in range(count):
                below += b_sender[i, q] < s
            if below == rank:
                out[r] = s
                break
    return out


@inner(inline="always")
def _enter_d(i, g, last_g, state, phase_t, phase_len, disseminate_steps):
    """Robot ``i`` enters D for ``max(1, round(disseminate_steps * g))`` steps."""
    last_g[i] = g
    state[i] = DISSEMINATION
    phase_t[i] = 0
    phase_len[i] = max(1, round(disseminate_steps * g))


@inner(inline="always")
def _enter_e(i, b_size, state, phase_t, phase_len, samples_one, samples_total, explore_steps):
    """Robot ``i`` clears B and enters E (counters restart)."""
    b_size[i] = 0
    state[i] = EXPLORATION
    phase_t[i] = 0
    phase_len[i] = explore_steps
    samples_one[i] = 0
    samples_total[i] = 0


@kernel("void(i8[::1], f8[::1], f8[::1], i1[::1], i8[::1], i8[::1], i8)")
def begin_dissemination(idx, g, last_g, state, phase_t, phase_len, disseminate_steps):
    """Robots ``idx`` enter D for ``max(1, round(disseminate_steps * g))`` steps."""
    for r in range(len(idx)):
        _enter_d(idx[r], g[r], last_g, state, phase_t, phase_len, disseminate_steps)


@kernel("void(i8[::1], i8[::1], i1[::1], i8[::1], i8[::1], i8[::1], i8[::1], i8)")
def begin_exploration(idx, b_size, state, phase_t, phase_len, samples_one, samples_total, explore_steps):
    """Robots ``idx`` clear B and enter E (counters restart)."""
    for i in idx:
        _enter_e(i, b_size, state, phase_t, phase_len, samples_one, samples_total, explore_steps)


#: The compiled strategies of :func:`decide` (``Strategy.rule``): DMMD, its ties kept or given to 1.
MAJORITY_KEEP, MAJORITY_ONE = 0, 1


@inner(inline="always")
def _majority_of(i, own, belief, b_opinion, b_size, tie_one):
    """The majority of robot ``i``'s B plus its own vote ``own`` (the body of :func:`majority`)."""
    ones = zeros = 0
    for k in range(b_size[i]):
        if b_opinion[i, k] == 1:
            ones += 1
        elif b_opinion[i, k] == 0:
            zeros += 1
    ones += own == 1
    zeros += own == 0
    return 1 if ones > zeros else (0 if zeros > ones else (1 if tie_one else belief[i]))


@kernel("i8(i8[::1], i8[::1], i1[::1], i1[::1], f8[::1], i8[:, ::1], i1[:, ::1], f8[:, ::1], i8[::1], i8[::1], "
        "i8[::1], i8[::1], i8[::1], ro(i1[::1]), f8[::1], i8, i8, i8)")
def decide(sender, receiver, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, phase_t, phase_len,
           samples_one, samples_total, features, last_g, explore_steps, disseminate_steps, rule):
    """One step of a compiled strategy's decision work (``rule``: :data:`MAJORITY_KEEP` or
    :data:`MAJORITY_ONE`, DMMD): :func:`record_and_advance` of the heartbeats (votes: the beliefs),
    then, as the strategy's hooks would, the robots whose E ended take the estimate of that period
    and enter D for ``g = rho``, and those whose D ended take the majority of B and their own belief
    and enter E. Returns ``len(sender)``, or where a full B stopped the recording (nothing else done:
    the caller grows B and goes on as :class:`swarmsim.decision.DecisionLoop` does)."""
    return _decide(sender, receiver, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, phase_t, phase_len,
                   samples_one, samples_total, features, last_g, explore_steps, disseminate_steps, rule)


@inner
def _decide(sender, receiver, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, phase_t, phase_len,
            samples_one, samples_total, features, last_g, explore_steps, disseminate_steps, rule):
    """The body of :func:`decide`."""
    taken = np.empty(len(sender), np.bool_)
    start = _record(sender, receiver, belief, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, taken, 0)
    if start < len(sender):
        return start
    end_e, end_d = _advance(state, phase_t, phase_len, samples_one, samples_total, features)
    for i in end_e:  # estimate_last_period, rho, begin_dissemination
        if samples_total[i] > 0:
            estimate[i] = samples_one[i] / samples_total[i]
        g = estimate[i] if belief[i] == 1 else 1.0 - estimate[i]
        _enter_d(i, g, last_g, state, phase_t, phase_len, disseminate_steps)
    tie_one = rule == MAJORITY_ONE
    for i in end_d:  # majority, begin_exploration
        belief[i] = _majority_of(i, belief[i], belief, b_opinion, b_size, tie_one)
        _enter_e(i, b_size, state, phase_t, phase_len, samples_one, samples_total, explore_steps)
    return start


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
