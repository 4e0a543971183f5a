"""One step's radio exchange and the store's log of the observations it gives, in one call.

:func:`exchange_and_log` is :func:`swarmsim.kernels.radio.delivered_drawn` followed by
:func:`swarmsim.kernels.store.log_offers_drawn` for every robot that observed (obs_c not NaN),
at its position: the same draws from the two streams, in the same order, the same outcome.
"""

from __future__ import annotations

import math

import numpy as np

from swarmsim.jit import kernel
from swarmsim.kernels.radio import _delivered, draw_exchange
from swarmsim.kernels.store import _log_offers


@kernel("Tuple((f8[::1], i8[::1], i8[::1], i8, i8))(i8[::1], i8[::1], f8[::1], u8[::1], i8, b1, f8[:, ::1], i8,"
        " u8[::1], i8[::1], i8, f8[:, :, ::1], i8[::1])")
def exchange_and_log(pair_i, pair_j, quality, radio_words, rule, skip_empty, positions, t, store_words, held,
                     capacity, log, pending):
    """The exchange over the pairs (its uniforms from ``radio_words``) and each observing robot's
    offer logged (its uniform, if its store is full, from ``store_words``): obs_c, the senders and
    receivers of the heartbeats delivered, the messages delivered, and the offers logged."""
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
