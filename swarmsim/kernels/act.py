"""A step's work between two physics steps in one call: senses, decisions, plans and steering.

:func:`act` is :func:`swarmsim.kernels.sense.sense` (neighbours, the maps sampled and counted,
the radio exchange, the store's log), then :func:`swarmsim.kernels.decision.decide` over the
heartbeats delivered, then :func:`swarmsim.kernels.motion.planning` and, for the robots that plan,
:func:`~swarmsim.kernels.motion.candidate_flags` and
:func:`~swarmsim.kernels.motion.choose_waypoints`, then
:func:`~swarmsim.kernels.motion.steer_and_count`: the calls :class:`swarmsim.simulation.Simulation`
makes one by one where a part has no compiled form (``Simulation._sense_and_steer``), in the same
order, with the same draws from the same streams, so the same run. It serves the strategies with a
compiled rule and the planners that need no rewards and have a compiled choice (RB).
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import kernel
from swarmsim.kernels.decision import _decide
from swarmsim.kernels.motion import _candidate_flags, _choose_waypoints, _planning, _steer_and_count
from swarmsim.kernels.sense import _sense

#: What :func:`act` did: nothing (the neighbour candidates no longer hold: rebuild them first), the
#: senses and the decisions up to a full B (the caller goes on from ``start``), or everything.
NOTHING, DECIDING, DONE = 0, 1, 2


@kernel("Tuple((i8, i8, i8[::1], i8[::1], f8[::1], i1[::1], f8[::1], i8[::1], i8[::1], i8, i8))"
        "(i8[::1], i8[::1], f8[:, ::1], f8[:, ::1], f8, f8, f8[:, :, ::1], i1[::1], i1, i8[::1], i8[::1], u8[::1], i8,"
        " b1, i8, u8[::1], i8[::1], i8, f8[:, :, ::1], i8[::1],"
        " i1[::1], f8[::1], i8[:, ::1], i1[:, ::1], f8[:, ::1], i8[::1], i8[::1], i8[::1], i8[::1], i8[::1], f8[::1],"
        " i8, i8, i8,"
        " f8[:, ::1], b1[::1], i8[::1], f8, i8, f8[:, ::1], f8, i8, u8[::1], i8, f8, f8, f8,"
        " f8, f8, f8[:, ::1])")
def act(cand_i, cand_j, positions, built, limit, radius, packed, state, in_d, counts, sums, radio_words, rule,
        skip_empty, t, store_words, held, capacity, log, pending,
        belief, estimate, b_sender, b_opinion, b_rho, b_size, phase_t, phase_len, samples_one, samples_total, last_g,
        explore_steps, disseminate_steps, decision_rule,
        waypoints, has_waypoint, since_plan, tolerance, replan_after, centroids, size, centre, planner_words,
        choice_rule, tie_tolerance, low, high,
        max_speed, avoid_distance, velocity):
    """The senses (the first twenty arguments are :func:`~swarmsim.kernels.sense.sense`'s), the
    decisions (then :func:`~swarmsim.kernels.decision.decide`'s after the heartbeats and the
    features), the plans (:func:`~swarmsim.kernels.motion.planning`'s, the areas' centroids, the
    arena's size, the area left out (-1: none), the planner's stream, its rule and tie tolerance,
    the waypoints' bounds) and the steering into ``velocity`` (the speed and avoidance distance).

    Returns what was done (:data:`NOTHING`, :data:`DECIDING`, :data:`DONE`), where a full B
    stopped the decisions (``len`` of the heartbeats if it did not), the pairs and their
    distances, the features under the robots, obs_c, the heartbeats delivered (senders,
    receivers), the messages delivered and the offers logged."""
    within, pi, pj, pd, _, f, obs_c, got_s, got_r, messages, offers = _sense(
        cand_i, cand_j, positions, built, limit, radius, packed, state, in_d, counts, sums, radio_words, rule,
        skip_empty, t, store_words, held, capacity, log, pending)
    if not within:
        return NOTHING, 0, pi, pj, pd, f, obs_c, got_s, got_r, 0, 0
    start = _decide(got_s, got_r, state, belief, estimate, b_sender, b_opinion, b_rho, b_size, phase_t, phase_len,
                    samples_one, samples_total, f, last_g, explore_steps, disseminate_steps, decision_rule)
    if start < len(got_s):
        return DECIDING, start, pi, pj, pd, f, obs_c, got_s, got_r, messages, offers
    idx, here, _ = _planning(positions, waypoints, has_waypoint, since_plan, tolerance, replan_after, state)
    if len(idx):
        valid = _candidate_flags(here, centroids, size, centre)
        _choose_waypoints(idx, here, np.empty((0, 0)), valid, planner_words, choice_rule, tie_tolerance, centroids,
                          low, high, waypoints, has_waypoint, since_plan)
    _steer_and_count(positions, waypoints, pi, pj, pd, max_speed, avoid_distance, velocity, since_plan)
    return DONE, start, pi, pj, pd, f, obs_c, got_s, got_r, messages, offers
