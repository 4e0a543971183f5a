"""MFDM, the multi-feature decision making of Ebert et al. (2018) as the paper describes it.

- Estimate: rho_1 is the cumulative fraction of feature-1 samples over all E
  periods, rho_0 = 1 - rho_1; the modulation is g = max(rho_1, rho_0).
- Votes (``mfdm.vote``). The paper: agents "share their estimates ... and take the
  most frequent estimate that they have received in that period as their belief".
  Under ``estimate`` (default) a robot's *estimate vote* is the feature its
  cumulative estimate favours: 1 if rho_1 > 0.5, 0 if rho_1 < 0.5, its current
  belief at exactly 0.5. Its heartbeats carry that vote (a locked robot's carry its
  locked decision), and at the end of D its belief becomes the majority of the
  received votes, the latest of each distinct sender, plus its own estimate vote;
  ties follow ``dmmd.tie`` (``keep``: the belief stays). Under ``belief``
  heartbeats carry beliefs and the own vote is the belief, as in DMMD; nothing
  then links the samples to the beliefs and the swarm's choice is a fair coin
  (see docs/model.md), kept for study only.
- Concentration C starts at ``mfdm.concentration_init`` (0.5). Whenever a robot
  receives a vote b from a sender it has not heard from in the last
  ``mfdm.memory`` (180) timesteps, C = (1 - rate) C + rate b with rate 0.1.
  "Heard from" means a vote was taken from that sender (it was in D); every
  such reception refreshes the memory. Several fresh senders in one step are
  applied in ascending sender order.
- Lock-in: when C has stayed <= ``lock_threshold`` (0.1) or >= 1 - threshold
  for ``lock_steps`` (30) consecutive timesteps on the same side, the robot
  locks its decision (its current belief) and never changes belief again; it
  keeps cycling E and D, broadcasting it.
"""

from __future__ import annotations

import numpy as np

from swarmsim.decision import DecisionState, widened
from swarmsim.jit import arg, inner, kernel
from swarmsim.kernels.decision import find
from swarmsim.strategies.base import Strategy, majority


class HeardMemory:
    """Per robot, the senders it took a vote from and the last step it did (``mfdm.memory``),
    sparse: robot i's entries are ``sender[i, :size[i]]`` and ``at[i, :size[i]]``.

    An entry older than the memory acts as no entry (the sender is fresh either way), so a
    full row first drops those; a row that is still too small doubles every row's slots. The
    memory is N x (the most senders a robot heard within ``mfdm.memory`` steps), never N x N.
    """

    def __init__(self, count: int, slots: int = 8):
        slots = max(1, min(int(slots), int(count)))
        self.sender = np.zeros((count, slots), dtype=np.int64)
        self.at = np.zeros((count, slots), dtype=np.int64)
        self.size = np.zeros(count, dtype=np.int64)
        self._need = np.zeros(count, dtype=np.int64)  # scratch of the room check, zero between calls

    def grow(self, slots: int) -> None:
        """Widen every row to at least ``slots`` (by doubling), keeping every entry."""
        new = self.sender.shape[1]
        while new < slots:
            new *= 2
        self.sender, self.at = widened(self.sender, new), widened(self.at, new)


class MultiFeature(Strategy):
    """MFDM: cumulative estimate, confidence modulation, concentration and lock-in."""

    name = "mfdm"
    label = "MFDM"
    hears_beliefs = True  # the concentration follows every vote taken
    reads_sections = ("dmmd", "mfdm")

    def setup(self, d: DecisionState) -> None:
        n = len(d.belief)
        cfg = self.scenario.mfdm
        d.concentration[:] = cfg.concentration_init
        self.cum_one = np.zeros(n, dtype=np.int64)
        self.cum_total = np.zeros(n, dtype=np.int64)
        self.heard = HeardMemory(n)
        self.side = np.full(n, -1, dtype=np.int8)
        self.streak = np.zeros(n, dtype=np.int64)

    def end_exploration(self, d: DecisionState, idx: np.ndarray) -> np.ndarray:
        self.cum_one[idx] += d.samples_one[idx]
        self.cum_total[idx] += d.samples_total[idx]
        total = self.cum_total[idx]
        has = total > 0
        d.estimate[idx[has]] = self.cum_one[idx[has]] / total[has]
        return np.maximum(d.estimate[idx], 1.0 - d.estimate[idx])

    @staticmethod
    def estimate_vote(d: DecisionState, idx: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The feature each robot's cumulative estimate favours (its belief at exactly 0.5)."""
        est = d.estimate[idx]
        return np.where(est > 0.5, 1, np.where(est < 0.5, 0, d.belief[idx])).astype(np.int8)

    def vote(self, d: DecisionState) -> np.ndarray:
        """Estimate votes (a locked robot votes its decision), or beliefs under ``mfdm.vote: belief``."""
        if self.scenario.mfdm.vote == "belief":
            return d.belief
        return _votes(d.estimate, d.belief, d.locked)

    def end_dissemination(self, d: DecisionState, idx: np.ndarray, rng: np.random.Generator) -> None:
        free = idx[~d.locked[idx]]
        own = self.estimate_vote(d, free) if self.scenario.mfdm.vote == "estimate" else None
        d.belief[free] = majority(d, free, self.scenario.dmmd.tie, own)

    def on_beliefs(self, d: DecisionState, receivers: np.ndarray, senders: np.ndarray, t: int) -> None:
        cfg = self.scenario.mfdm
        receivers, senders, heard = arg(receivers, np.int64), arg(senders, np.int64), self.heard
        while True:
            need = _concentrate(receivers, senders, int(t), int(cfg.memory), float(cfg.concentration_rate),
                                heard.sender, heard.at, heard.size, heard._need, d.beliefs.sender,
                                d.beliefs.opinion, d.beliefs.size, d.concentration)
            if need == 0:
                return
            heard.grow(need)

    def after_step(self, d: DecisionState, t: int) -> None:
        cfg = self.scenario.mfdm
        _lock_in(d.concentration, float(cfg.lock_threshold), int(cfg.lock_steps), self.side, self.streak, d.locked)


# -- the array work, compiled -----------------------------------------------------------------


@kernel("i1[::1](f8[::1], i1[::1], b1[::1])")
def _votes(estimate, belief, locked):
    """Each robot's estimate vote; a locked robot votes its locked belief."""
    out = np.empty(len(belief), np.int8)
    for i in range(len(belief)):
        e = estimate[i]
        out[i] = belief[i] if locked[i] else (1 if e > 0.5 else (0 if e < 0.5 else belief[i]))
    return out


@inner
def _drop_stale(sender, at, size, r, t, memory):
    """Remove robot r's entries older than ``memory`` at step t (they act as none)."""
    kept = 0
    for k in range(size[r]):
        if t - at[r, k] <= memory:
            sender[r, kept], at[r, kept] = sender[r, k], at[r, k]
            kept += 1
    size[r] = kept


@kernel("i8(i8[::1], i8[::1], i8, i8, f8, i8[:, ::1], i8[:, ::1], i8[::1], i8[::1], i8[:, ::1], i1[:, ::1], "
        "i8[::1], f8[::1])")
def _concentrate(receivers, senders, t, memory, rate, heard_sender, heard_at, heard_size, need, b_sender,
                 b_opinion, b_size, concentration):
    """Refresh the memory of every reception; fold the votes from senders not heard within
    ``memory`` steps into C, in ascending (receiver, sender) order.

    Returns 0, or, changing nothing but dropping stale entries, the slots a row needs first
    (the caller widens the rows and calls again). ``need`` is zero scratch of N entries."""
    n, slots = concentration.shape[0], heard_sender.shape[1]
    for k in range(len(receivers)):  # at most this many senders join each row
        need[receivers[k]] += 1
    for k in range(len(receivers)):  # a row that may overflow drops its stale entries
        r = receivers[k]
        if heard_size[r] + need[r] > slots:
            _drop_stale(heard_sender, heard_at, heard_size, r, t, memory)
    for k in range(len(receivers)):
        need[receivers[k]] = 0
    for k in range(len(receivers)):  # the senders not in their row (a repeated one counts twice)
        r = receivers[k]
        if find(heard_sender[r], heard_size[r], senders[k]) < 0:
            need[r] += 1
    most = 0
    for k in range(len(receivers)):
        r = receivers[k]
        most = max(most, heard_size[r] + need[r])
    for k in range(len(receivers)):
        need[receivers[k]] = 0
    if most > slots:
        return most
    keys = np.empty(len(receivers), np.int64)
    fresh = 0
    for k in range(len(receivers)):
        r, s = receivers[k], senders[k]
        slot = find(heard_sender[r], heard_size[r], s)
        if slot < 0:
            slot = heard_size[r]
            heard_sender[r, slot] = s
            heard_size[r] += 1
        elif t - heard_at[r, slot] <= memory:
            heard_at[r, slot] = t
            continue
        heard_at[r, slot] = t
        key, at = r * n + s, fresh  # insertion: keys[:fresh] stays sorted (few per step)
        while at > 0 and keys[at - 1] > key:
            keys[at] = keys[at - 1]
            at -= 1
        keys[at] = key
        fresh += 1
    for k in range(fresh):
        r, s = keys[k] // n, keys[k] % n
        vote = b_opinion[r, find(b_sender[r], b_size[r], s)]  # just recorded: in B
        concentration[r] = (1.0 - rate) * concentration[r] + rate * vote
    return 0


@kernel("void(f8[::1], f8, i8, i1[::1], i8[::1], b1[::1])")
def _lock_in(concentration, threshold, lock_steps, side, streak, locked):
    """Count the steps C has stayed on one side of the thresholds; lock at ``lock_steps``."""
    high = 1.0 - threshold
    for i in range(len(concentration)):
        c = concentration[i]
        now = 0 if c <= threshold else (1 if c >= high else -1)
        if now >= 0 and now == side[i]:
            streak[i] += 1
        else:
            streak[i] = 1 if now >= 0 else 0
        side[i] = now
        locked[i] = locked[i] or streak[i] >= lock_steps
