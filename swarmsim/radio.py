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

Neighbour search uses a k-d tree, so its cost grows as N log N, never N^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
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
    """All unordered pairs of robots at distance <= radius (k-d tree, deterministic order)."""
    n = len(positions)
    if n < 2:
        empty = np.empty(0, dtype=np.intp)
        return Neighbours(empty, empty, np.empty(0))
    pairs = cKDTree(positions).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        empty = np.empty(0, dtype=np.intp)
        return Neighbours(empty, empty, np.empty(0))
    pairs = pairs.astype(np.intp, copy=False)
    order = np.argsort(pairs[:, 0] * n + pairs[:, 1], kind="stable")
    i, j = pairs[order, 0], pairs[order, 1]
    delta = positions[i] - positions[j]
    return Neighbours(i, j, np.hypot(delta[:, 0], delta[:, 1]))


@dataclass(frozen=True)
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

    @property
    def heartbeats_delivered(self) -> int:
        return int(self.heartbeat.sum())

    @property
    def acks_delivered(self) -> int:
        return int(self.ack.sum())

    @property
    def messages_delivered(self) -> int:
        """Heartbeats plus acknowledgements that arrived."""
        return self.heartbeats_delivered + self.acks_delivered


def delivery_probabilities(
    q_sender: np.ndarray, q_receiver: np.ndarray, loss_model: str
) -> np.ndarray:
    """Probability that a message from a robot with q_sender reaches one with q_receiver."""
    if loss_model == "sender":
        return q_sender
    if loss_model == "both":
        return q_sender * q_receiver
    raise ValueError(f"unknown loss model {loss_model!r}")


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
    position depends only on the pair count.
    """
    if empty_observation not in ("zero", "skip"):
        raise ValueError(f"unknown empty-observation rule {empty_observation!r}")
    n = len(quality)
    m = len(pairs)
    sender = np.concatenate([pairs.i, pairs.j])
    receiver = np.concatenate([pairs.j, pairs.i])
    draws = rng.random((2, 2 * m))
    heartbeat = draws[0] < delivery_probabilities(quality[sender], quality[receiver], loss_model)
    ack = heartbeat & (draws[1] < delivery_probabilities(quality[receiver], quality[sender], loss_model))
    # For robot a of pair k=(a, b): it hears b's heartbeat at index m+k and gets b's ack of
    # its own heartbeat at index k; for robot b the two halves swap.
    fwd_hb, back_hb = heartbeat[:m], heartbeat[m:]
    fwd_ack, back_ack = ack[:m], ack[m:]
    acks_received = np.bincount(pairs.i, fwd_ack, minlength=n) + np.bincount(pairs.j, back_ack, minlength=n)
    heard = np.bincount(pairs.i, back_hb | fwd_ack, minlength=n) + np.bincount(pairs.j, fwd_hb | back_ack, minlength=n)
    obs_c = acks_received / np.maximum(heard, 1)  # 0 where the union is empty
    if empty_observation == "skip":
        obs_c[heard == 0] = np.nan
    return Exchange(
        sender=sender,
        receiver=receiver,
        heartbeat=heartbeat,
        ack=ack,
        acks_received=acks_received.astype(np.int64),
        heard=heard.astype(np.int64),
        obs_c=obs_c,
    )
