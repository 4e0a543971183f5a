"""One step's radio exchange and the store's log of the observations it gives, in one call.

:func:`exchange_and_log` is :func:`swarmsim.kernels.radio.delivered_drawn` followed by
:func:`swarmsim.kernels.store.log_offers_drawn` for every robot that observed (obs_c not NaN),
at its position: the same draws from the two streams, in the same order, the same outcome.
:func:`sense` does the step's neighbour filter, map sampling and diagnostic counts first, in the
same call (a step that rebuilds its neighbour candidates, or samples the map error, makes the calls
one by one: the map error reads the store before the step's offers).
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import inner, kernel
from swarmsim.kernels.diagnostics import _count_step, _sample_packed
from swarmsim.kernels.radio import _delivered, _moved_within, _pairs_among, draw_exchange
from swarmsim.kernels.store import _log_offers


@kernel("Tuple((f8[::1], i8[::1], i8[::1], i8, i8))(i8[::1], i8[::1], f8[::1], u8[::1], i8, b1, f8[:, ::1], i8,"
        " u8[::1], i8[::1], i8, f8[:, :, ::1], i8[::1])")
def exchange_and_log(pair_i, pair_j, quality, radio_words, rule, skip_empty, positions, t, store_words, held,
                     capacity, log, pending):
    """The exchange over the pairs (its uniforms from ``radio_words``) and each observing robot's
    offer logged (its uniform, if its store is full, from ``store_words``): obs_c, the senders and
    receivers of the heartbeats delivered, the messages delivered, and the offers logged."""
    return _exchange_and_log(pair_i, pair_j, quality, radio_words, rule, skip_empty, positions, t, store_words, held,
                             capacity, log, pending)


@kernel("Tuple((b1, i8[::1], i8[::1], f8[::1], f8[::1], i1[::1], f8[::1], i8[::1], i8[::1], i8, i8))"
        "(i8[::1], i8[::1], f8[:, ::1], f8[:, ::1], f8, f8, f8[:, :, ::1], i1[::1], i1, i8[::1], i8[::1], u8[::1], i8,"
        " b1, i8, u8[::1], i8[::1], i8, f8[:, :, ::1], i8[::1])")
def sense(cand_i, cand_j, positions, built, limit, radius, packed, state, in_d, counts, sums, radio_words, rule,
          skip_empty, t, store_words, held, capacity, log, pending):
    """A step's senses in one call, while the neighbour candidates hold (every robot within ``limit``
    of ``built``; else False and nothing done): the pairs within ``radius`` among the candidates
    (:func:`swarmsim.kernels.radio.pairs_among_if_within`), the packed maps sampled there and the
    step's diagnostic counts (:func:`swarmsim.kernels.diagnostics.sample_packed_and_count`), and
    :func:`exchange_and_log` over those pairs. Returns True, the pairs and their distances, q_c and
    the features under the robots, obs_c, the heartbeats delivered, the messages and the offers."""
    return _sense(cand_i, cand_j, positions, built, limit, radius, packed, state, in_d, counts, sums, radio_words, rule,
                  skip_empty, t, store_words, held, capacity, log, pending)


@inner
def _sense(cand_i, cand_j, positions, built, limit, radius, packed, state, in_d, counts, sums, radio_words, rule,
           skip_empty, t, store_words, held, capacity, log, pending):
    """The body of :func:`sense`."""
    if not _moved_within(positions, built, limit):
        none, nothing = np.empty(0, np.int64), np.empty(0)
        return False, none, none, nothing, nothing, np.empty(0, np.int8), nothing, none, none, 0, 0
    pi, pj, pd = _pairs_among(cand_i, cand_j, positions, radius)
    q, f, on_denied = _sample_packed(positions, packed)
    _count_step(pi, pj, on_denied, state, in_d, counts, sums)
    obs_c, got_s, got_r, messages, offers = _exchange_and_log(pi, pj, q, radio_words, rule, skip_empty, positions, t,
                                                              store_words, held, capacity, log, pending)
    return True, pi, pj, pd, q, f, obs_c, got_s, got_r, messages, offers


@inner
def _exchange_and_log(pair_i, pair_j, quality, radio_words, rule, skip_empty, positions, t, store_words, held,
                      capacity, log, pending):
    """The body of :func:`exchange_and_log`."""
    obs_c, got_s, got_r, messages = _delivered(pair_i, pair_j, quality, draw_exchange(radio_words, len(pair_i)),
                                               rule, skip_empty)
    n = len(obs_c)
    idx = np.empty(n, np.int64)
    k = 0
    for i in range(n):
        if not math.isnan(obs_c[i]):
            idx[k] = i
            k += 1
    idx = idx[:k]
    points, values = np.empty((k, 2)), np.empty(k)
    for m in range(k):
        points[m, 0], points[m, 1], values[m] = positions[idx[m], 0], positions[idx[m], 1], obs_c[idx[m]]
    _log_offers(idx, points, values, t, np.empty(0), store_words, held, capacity, log, pending)
    return obs_c, got_s, got_r, messages, k
