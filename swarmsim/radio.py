"""Radio: neighbours in range, heartbeats, acknowledgements, packet loss and obs_c.

Every timestep every robot broadcasts a heartbeat. For each ordered pair
(sender s, receiver r) within ``range`` the heartbeat arrives with probability
q_c(s) (loss model ``sender``) or q_c(s) * q_c(r) (``both``). Each received
heartbeat is answered by an acknowledgement r -> s, which arrives with
probability q_c(r) (``sender``) or q_c(r) * q_c(s) (``both``).

Robot i's communication-quality observation (paper eq. 1) is
``|acks received by i| / |acks received by i  U  heartbeats received by i|``
over robot ids. When the union is empty (i heard nobody and nobody answered it)
the rule ``radio.empty_observation`` decides: ``zero`` records obs_c = 0 (its
broadcast went unanswered, so the success it observed is 0), ``skip`` records
nothing (NaN).

Neighbour search uses a cell grid, so its cost grows with N, never N^2. The exchange
itself is a compiled kernel; the loss model only gives the delivery probabilities. A
simulation's :class:`Radio` keeps of each step what the step needs, in one compiled call
for the built-in loss models.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarmsim.jit import arg
from swarmsim.kernels import radio as kradio
from swarmsim.kernels import sense as ksense
from swarmsim.loss_models import LOSS_MODELS


@dataclass(slots=True)
class Neighbours:
    """Unordered pairs ``i < j`` within some radius, sorted, with their distances."""

    i: np.ndarray
    j: np.ndarray
    distance: np.ndarray

    def within(self, radius: float) -> Neighbours:
        """The subset of pairs at distance <= radius."""
        keep = self.distance <= radius
        return Neighbours(self.i[keep], self.j[keep], self.distance[keep])

    def __len__(self) -> int:
        return len(self.i)


def neighbour_pairs(positions: np.ndarray, radius: float) -> Neighbours:
    """All unordered pairs of robots at distance <= radius, in ascending ``(i, j)`` order.

    The pairs are those of ``cKDTree.query_pairs`` (``dx^2 + dy^2 <= radius^2``), found on a
    cell grid (:func:`swarmsim.kernels.radio.pairs_within`); distances are ``hypot``.
    """
    i, j, distance = kradio.pairs_within(arg(positions, np.float64), float(radius))
    return Neighbours(i, j, distance)


class NeighbourSearch:
    """:func:`neighbour_pairs` at one radius, step after step, from a list of candidates.

    The candidates are the pairs within ``radius + skin`` of the positions at the last
    rebuild; while no robot has moved ``skin / 2`` from there (a small margin less), they
    include every pair within ``radius``, so filtering them gives exactly the pairs,
    order and distances of :func:`neighbour_pairs`. Otherwise the list is rebuilt.
    """

    def __init__(self, radius: float, skin: float | None = None):
        self.radius = float(radius)
        self.skin = self.radius if skin is None else float(skin)
        self._limit = 0.5 * self.skin * (1.0 - 1e-6)
        self._built: np.ndarray | None = None
        self._cand_i = self._cand_j = np.empty(0, dtype=np.int64)
        self.rebuilds = 0

    def candidates(self, positions: np.ndarray) -> tuple | None:
        """What :func:`swarmsim.kernels.sense.sense` needs of the search (the candidate pairs, the positions
        they were built at, the move limit, the radius), or None before a first list for such positions."""
        built = self._built
        if built is None or built.shape != positions.shape:
            return None
        return self._cand_i, self._cand_j, built, self._limit, self.radius

    def pairs(self, positions: np.ndarray) -> Neighbours:
        """The unordered pairs within :attr:`radius` of ``positions`` (N, 2)."""
        positions = arg(positions, np.float64)
        built = self._built
        if built is not None and built.shape == positions.shape:
            within, i, j, distance = kradio.pairs_among_if_within(self._cand_i, self._cand_j, positions, built,
                                                                  self._limit, self.radius)
            if within:
                return Neighbours(i, j, distance)
        self.rebuild(positions)
        return Neighbours(*kradio.pairs_among(self._cand_i, self._cand_j, positions, self.radius))

    def rebuild(self, positions: np.ndarray) -> None:
        """New candidates: the pairs within :attr:`radius` plus the skin of ``positions`` (float64,
        C-contiguous), which :meth:`pairs` and :meth:`candidates` then serve until a robot moves too far."""
        self._cand_i, self._cand_j = kradio.pairs_only(positions, self.radius + self.skin)
        self._built = positions.copy()
        self.rebuilds += 1


@dataclass(slots=True)
class Exchange:
    """What happened on the radio in one timestep.

    ``sender``/``receiver`` list every ordered pair in range (first the pairs
    ``i -> j`` of the unordered list, then ``j -> i``); ``heartbeat[k]`` says
    whether the heartbeat of pair k arrived and ``ack[k]`` whether its
    acknowledgement (receiver -> sender) came back.
    """

    sender: np.ndarray
    receiver: np.ndarray
    heartbeat: np.ndarray
    ack: np.ndarray
    acks_received: np.ndarray  # (N,) int, distinct robots whose ack reached i
    heard: np.ndarray  # (N,) int, |acks U heartbeats| of robot i
    obs_c: np.ndarray  # (N,) float, NaN where no observation (only under ``skip``)
    delivered_sender: np.ndarray  # senders of the heartbeats that arrived, in pair order
    delivered_receiver: np.ndarray  # and their receivers
    acks_delivered: int

    @property
    def heartbeats_delivered(self) -> int:
        return len(self.delivered_sender)

    @property
    def messages_delivered(self) -> int:
        """Heartbeats plus acknowledgements that arrived."""
        return self.heartbeats_delivered + self.acks_delivered


def delivery_probabilities(
    q_sender: np.ndarray, q_receiver: np.ndarray, loss_model: str
) -> np.ndarray:
    """Probability that a message from a robot with q_sender reaches one with q_receiver
    (the loss model of :data:`swarmsim.loss_models.LOSS_MODELS`)."""
    model = LOSS_MODELS.get(loss_model)
    if model is None:
        raise ValueError(f"unknown loss model {loss_model!r}")
    return model.delivery(q_sender, q_receiver)


def exchange(
    pairs: Neighbours,
    quality: np.ndarray,
    loss_model: str,
    rng: np.random.Generator,
    empty_observation: str = "zero",
) -> Exchange:
    """Heartbeats and acknowledgements over the given pairs; ``quality`` is q_c at each robot.

    ``empty_observation`` is what a robot that heard nobody and got no ack records:
    ``zero`` (obs_c = 0) or ``skip`` (NaN, no observation). Draws exactly
    ``2 * 2 * len(pairs)`` uniforms from ``rng`` whatever the outcome, so the stream's
    position depends only on the pair count. The loss model gives the delivery
    probabilities (:func:`delivery_probabilities`); the kernel does the rest.
    """
    if empty_observation not in ("zero", "skip"):
        raise ValueError(f"unknown empty-observation rule {empty_observation!r}")
    pair_i, pair_j = arg(pairs.i, np.int64), arg(pairs.j, np.int64)
    draws = rng.random((2, 2 * len(pair_i)))
    q_sender, q_receiver = kradio.endpoint_quality(pair_i, pair_j, arg(quality, np.float64))
    p_heartbeat = delivery_probabilities(q_sender, q_receiver, loss_model)
    p_ack = delivery_probabilities(q_receiver, q_sender, loss_model)
    sender, receiver, heartbeat, ack, acks, heard, obs_c, got_s, got_r, n_acks = kradio.exchange(
        pair_i, pair_j, len(quality), draws, arg(p_heartbeat, np.float64), arg(p_ack, np.float64),
        empty_observation == "skip")
    return Exchange(sender=sender, receiver=receiver, heartbeat=heartbeat, ack=ack, acks_received=acks,
                    heard=heard, obs_c=obs_c, delivered_sender=got_s, delivered_receiver=got_r,
                    acks_delivered=int(n_acks))


class Radio:
    """One run's radio: the loss model and the empty-observation rule, resolved once, and each
    step's exchange as the step keeps it (:meth:`exchange`)."""

    def __init__(self, loss_model: str, empty_observation: str = "zero"):
        if empty_observation not in ("zero", "skip"):
            raise ValueError(f"unknown empty-observation rule {empty_observation!r}")
        model = LOSS_MODELS.get(loss_model)
        if model is None:
            raise ValueError(f"unknown loss model {loss_model!r}")
        self.loss_model = loss_model
        self.empty_observation = empty_observation
        self._rule = model.compiled_rule()
        self._skip = empty_observation == "skip"

    def exchange(self, pairs: Neighbours, quality: np.ndarray, rng: np.random.Generator,
                 words: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """obs_c, the senders and receivers of the heartbeats delivered and the messages delivered
        of :func:`exchange` over ``pairs`` (the same draws, the same outcome): in one compiled call
        where the loss model has a compiled rule (:meth:`LossModel.compiled_rule`), else over
        :func:`exchange` itself. ``words``, if given, are ``rng``'s state words
        (:func:`swarmsim.rng.state_words`): the compiled call then draws too."""
        if self._rule is None:
            ex = exchange(pairs, quality, self.loss_model, rng, self.empty_observation)
            return ex.obs_c, ex.delivered_sender, ex.delivered_receiver, ex.messages_delivered
        pair_i = arg(pairs.i, np.int64)
        if words is not None:
            obs_c, got_s, got_r, messages = kradio.delivered_drawn(pair_i, arg(pairs.j, np.int64),
                                                                   arg(quality, np.float64), words, self._rule,
                                                                   self._skip)
            return obs_c, got_s, got_r, int(messages)
        draws = rng.random((2, 2 * len(pair_i)))
        obs_c, got_s, got_r, messages = kradio.delivered(pair_i, arg(pairs.j, np.int64), arg(quality, np.float64),
                                                         draws, self._rule, self._skip)
        return obs_c, got_s, got_r, int(messages)

    @property
    def compiled(self) -> tuple[int, bool] | None:
        """The loss model's compiled rule and whether a robot without a heartbeat skips its
        observation (what the compiled senses take), or None: the loss model has no compiled rule."""
        return None if self._rule is None else (self._rule, self._skip)

    def sense(self, search: NeighbourSearch, positions: np.ndarray, counting: tuple, state: np.ndarray, in_d: int,
              words: np.ndarray, store, t: int, store_words: np.ndarray) -> tuple | None:
        """``search.pairs(positions)``, the maps sampled and the step counted
        (``Diagnostics.sample_and_observe``; ``counting`` is its :meth:`~swarmsim.diagnostics.Diagnostics.counting`)
        and :meth:`exchange_and_log` over those pairs, in one compiled call
        (:func:`swarmsim.kernels.sense.sense`): the pairs, q_c and the features under the robots, obs_c, the
        heartbeats delivered (senders, receivers) and the messages delivered. None, and nothing done,
        for a loss model without a compiled rule or where the search must rebuild its candidates."""
        positions = arg(positions, np.float64)
        held = search.candidates(positions)
        if self._rule is None or held is None:
            return None
        cand_i, cand_j, built, limit, radius = held
        packed, counts, sums = counting
        within, pi, pj, pd, q, f, obs_c, got_s, got_r, messages, offers = ksense.sense(
            cand_i, cand_j, positions, built, limit, radius, packed, arg(state, np.int8), in_d, counts, sums, words,
            self._rule, self._skip, int(t), store_words, *store.log_room())
        if not within:
            return None
        store.logged(int(offers))
        return Neighbours(pi, pj, pd), q, f, obs_c, got_s, got_r, int(messages)

    def exchange_and_log(self, pairs: Neighbours, quality: np.ndarray, words: np.ndarray, store, positions: np.ndarray,
                         t: int, store_words: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int] | None:
        """:meth:`exchange` (drawing from ``words``) and ``store.add`` of the robots that observed, at
        their ``positions``, on step ``t`` (drawing from ``store_words``: an
        :class:`~swarmsim.store.ObservationStore`'s stream) in one compiled call; None (nothing done)
        for a loss model without a compiled rule."""
        if self._rule is None:
            return None
        obs_c, got_s, got_r, messages, offers = ksense.exchange_and_log(
            arg(pairs.i, np.int64), arg(pairs.j, np.int64), arg(quality, np.float64), words, self._rule, self._skip,
            arg(positions, np.float64), int(t), store_words, *store.log_room())
        store.logged(int(offers))
        return obs_c, got_s, got_r, int(messages)
