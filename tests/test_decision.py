"""The agent loop (docs/model.md): initial state, E/D durations, recording beliefs, clearing B."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binomtest, chisquare

from swarmsim.decision import (
    DecisionLoop,
    DecisionState,
    initial_beliefs,
    initial_phases,
    record_beliefs,
)
from swarmsim.kernels.decision import DISSEMINATION, EXPLORATION
from swarmsim.strategies.base import Strategy

NONE = np.empty(0, dtype=np.intp)


class FixedG(Strategy):
    """The base strategy (estimate of the last E period, no belief change) with a chosen g."""

    def __init__(self, g: float):
        super().__init__(scenario=None)
        self.g = g
        self.ended_d: list[np.ndarray] = []

    def end_exploration(self, d, idx):
        super().end_exploration(d, idx)
        return np.full(len(idx), self.g)

    def end_dissemination(self, d, idx, rng):
        # what B held when D ended (before the loop clears it)
        self.ended_d.append(d.b_has[idx].copy())


def run_lengths(states: list[int]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for s in states:
        if out and out[-1][0] == s:
            out[-1] = (s, out[-1][1] + 1)
        else:
            out.append((s, 1))
    return out


def drive(d: DecisionState, loop: DecisionLoop, steps: int, features=None, messages=None):
    """Step the loop with no (or given) messages; return each robot's state *during* each step."""
    rng = np.random.default_rng(0)
    n = len(d.belief)
    seen = []
    for t in range(steps):
        seen.append(d.state.copy())
        sender, receiver = messages(t) if messages else (NONE, NONE)
        samples = features(t) if features else np.zeros(n, dtype=np.int8)
        loop.step(d, t, np.asarray(sender, dtype=np.intp), np.asarray(receiver, dtype=np.intp), samples, rng)
    return np.array(seen)


# -- initial state ----------------------------------------------------------------------------


def test_initial_state_is_exploration():
    d = DecisionState.initial(3, np.array([1, 0, 1]), np.array([0, 5, 59]), 60)
    assert d.state.tolist() == [EXPLORATION] * 3
    assert d.phase_t.tolist() == [0, 5, 59]
    assert d.phase_len.tolist() == [60, 60, 60]
    assert d.belief.tolist() == [1, 0, 1]
    assert not d.b_has.any() and not d.locked.any()
    assert np.isnan(d.concentration).all()


def test_rho_is_the_estimate_of_the_current_belief(decision_state):
    d = decision_state([1, 0], estimate=[0.7, 0.7])
    # belief 1: rho = estimate of feature 1 = 0.7; belief 0: rho = 1 - 0.7 = 0.3
    assert d.rho == pytest.approx([0.7, 0.3])


def test_balanced_beliefs_are_exactly_half():
    rng = np.random.default_rng(1)
    beliefs = initial_beliefs(36, "balanced", rng)
    assert int(beliefs.sum()) == 18
    odd = [int(initial_beliefs(37, "balanced", rng).sum()) for _ in range(50)]
    assert set(odd) == {18, 19}  # the odd robot is 50/50


def test_random_beliefs_are_fair_and_independent():
    beliefs = initial_beliefs(20000, "random", np.random.default_rng(2))
    assert binomtest(int(beliefs.sum()), 20000, 0.5).pvalue > 1e-3
    assert set(np.unique(beliefs)) == {0, 1}


def test_initial_phases():
    phases = initial_phases(5000, "random", 60, np.random.default_rng(3))
    assert phases.min() == 0 and phases.max() == 59
    assert chisquare(np.bincount(phases, minlength=60)).pvalue > 1e-3  # uniform over the 60 values
    assert initial_phases(4, "zero", 60, np.random.default_rng(3)).tolist() == [0, 0, 0, 0]


# -- E and D durations ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("g", "d_steps"),
    [
        (1.0, 120),  # DC: round(120 * 1) = 120
        (0.3, 36),  # round(36.0)
        (0.65, 78),  # round(78.0)
        (0.7123, 85),  # round(85.476)
        (0.004, 1),  # round(0.48) = 0 -> at least 1
        (0.0, 1),
    ],
)
def test_e_and_d_durations_are_exact(g, d_steps):
    d = DecisionState.initial(1, np.array([0]), np.array([0]), 60)
    seen = drive(d, DecisionLoop(FixedG(g), 60, 120), 3 * (60 + d_steps) + 5)[:, 0]
    lengths = run_lengths(seen.tolist())
    assert lengths[:6] == [(EXPLORATION, 60), (DISSEMINATION, d_steps)] * 3


def test_other_period_lengths():
    d = DecisionState.initial(1, np.array([0]), np.array([0]), 7)
    seen = drive(d, DecisionLoop(FixedG(0.5), 7, 11), 40)[:, 0]
    # E = 7 steps, D = round(11 * 0.5) = round(5.5) = 6 (numpy rounds half to even)
    assert run_lengths(seen.tolist())[:4] == [(EXPLORATION, 7), (DISSEMINATION, 6)] * 2


def test_initial_phase_shortens_only_the_first_exploration():
    # E counters at 0, 30, 59: the first E lasts 60, 30 and 1 steps, later ones 60
    d = DecisionState.initial(3, np.zeros(3), np.array([0, 30, 59]), 60)
    seen = drive(d, DecisionLoop(FixedG(1.0), 60, 120), 400)
    for robot, first in enumerate([60, 30, 1]):
        lengths = run_lengths(seen[:, robot].tolist())
        assert lengths[:3] == [(EXPLORATION, first), (DISSEMINATION, 120), (EXPLORATION, 60)]


def test_samples_are_taken_only_in_exploration():
    # feature 1 under the robot on every step; E = 4 steps, D = 3 steps (g = 0.5 of 6)
    d = DecisionState.initial(1, np.array([0]), np.array([0]), 4)
    loop = DecisionLoop(FixedG(0.5), 4, 6)
    drive(d, loop, 4, features=lambda t: np.array([1]))
    assert d.state[0] == DISSEMINATION
    assert d.estimate[0] == 1.0  # 4 of 4 samples
    assert (d.samples_one[0], d.samples_total[0]) == (4, 4)
    drive(d, loop, 2, features=lambda t: np.array([1]))  # in D: not sampled
    assert (d.samples_one[0], d.samples_total[0]) == (4, 4)
    drive(d, loop, 1, features=lambda t: np.array([1]))  # D ends: counters reset for the new E
    assert d.state[0] == EXPLORATION and (d.samples_one[0], d.samples_total[0]) == (0, 0)


def test_estimate_is_the_fraction_of_the_last_exploration():
    # E = 10 steps; feature 1 on steps 0, 3, 6, 9 -> estimate 4 / 10
    d = DecisionState.initial(1, np.array([0]), np.array([0]), 10)
    drive(d, DecisionLoop(FixedG(1.0), 10, 5), 10, features=lambda t: np.array([int(t % 3 == 0)]))
    assert d.estimate[0] == pytest.approx(0.4)
    assert d.g[0] == 1.0
    assert d.phase_len[0] == 5


# -- recording beliefs ------------------------------------------------------------------------


def test_record_only_from_senders_in_d_in_both_receiver_states(decision_state):
    # robots 0 (E), 1 (D), 2 (E), 3 (D); messages 1->0, 2->0, 3->1, 2->1, 3->2
    d = decision_state([0, 1, 0, 1], estimate=[0.2, 0.9, 0.4, 0.6], state=[0, 1, 0, 1])
    sender = np.array([1, 2, 3, 2, 3])
    receiver = np.array([0, 0, 1, 1, 2])
    taken = record_beliefs(d, sender, receiver)
    assert taken.tolist() == [True, False, True, False, True]
    expected = np.zeros((4, 4), dtype=bool)
    expected[0, 1] = expected[1, 3] = expected[2, 3] = True
    assert np.array_equal(d.b_has, expected)
    assert d.b_belief[0, 1] == 1 and d.b_belief[1, 3] == 1
    # the sender's rho: robot 1 believes 1 with estimate 0.9 -> 0.9; robot 3: 0.6
    assert d.b_rho[0, 1] == pytest.approx(0.9)
    assert d.b_rho[1, 3] == pytest.approx(0.6)


def test_latest_message_of_a_sender_replaces_the_earlier(decision_state):
    d = decision_state([0, 1], estimate=[0.5, 0.8], state=[0, 1])
    record_beliefs(d, np.array([1]), np.array([0]))
    d.belief[1] = 0
    record_beliefs(d, np.array([1]), np.array([0]))
    assert d.b_belief[0, 1] == 0
    assert d.b_rho[0, 1] == pytest.approx(0.2)  # belief 0 with estimate 0.8: rho = 0.2
    assert int(d.b_has.sum()) == 1


def test_b_is_cleared_at_the_end_of_d_and_holds_beliefs_from_both_states():
    # Robot 0 starts in E with 2 steps left; E = 3, D = 2 (g = 1). Robot 1 is always in D
    # (its phase is held long). Robot 1 sends to robot 0 on step 0 (0 in E) and step 2 (0 in D).
    d = DecisionState.initial(2, np.array([0, 1]), np.array([1, 0]), 3)
    d.state[1] = DISSEMINATION
    d.phase_len[1] = 10**6
    strategy = FixedG(1.0)
    loop = DecisionLoop(strategy, 3, 2)
    sends = {0: ([1], [0]), 2: ([1], [0])}
    seen = drive(d, loop, 4, messages=lambda t: sends.get(t, (NONE, NONE)))
    assert seen[:, 0].tolist() == [EXPLORATION, EXPLORATION, DISSEMINATION, DISSEMINATION]
    # robot 0's D ended on step 3: B then held robot 1 (recorded in E, and again in D)
    assert len(strategy.ended_d) == 1 and strategy.ended_d[0].tolist() == [[False, True]]
    assert not d.b_has[0].any()  # cleared afterwards
    assert d.state[0] == EXPLORATION


def test_a_message_on_the_last_d_step_counts():
    d = DecisionState.initial(2, np.array([0, 1]), np.array([0, 0]), 1)
    d.state[:] = DISSEMINATION
    d.phase_len[:] = [1, 10**6]
    strategy = FixedG(1.0)
    drive(d, DecisionLoop(strategy, 1, 1), 1, messages=lambda t: ([1], [0]))
    assert strategy.ended_d[0].tolist() == [[False, True]]


class Listening(FixedG):
    """Records what the loop tells it of the opinions taken, when it declares it listens."""

    def __init__(self, hears: bool):
        super().__init__(1.0)
        self.hears_beliefs = hears
        self.heard = []

    def on_beliefs(self, d, receivers, senders, t):
        self.heard.append((t, receivers.tolist(), senders.tolist()))


@pytest.mark.parametrize("hears", [False, True])
def test_only_a_strategy_that_declares_it_hears_the_opinions_taken(hears):
    d = DecisionState.initial(2, np.array([0, 1]), np.array([0, 0]), 5)
    d.state[1] = DISSEMINATION
    d.phase_len[1] = 10**6
    strategy = Listening(hears)
    drive(d, DecisionLoop(strategy, 5, 2), 2, messages=lambda t: ([1], [0]))
    assert strategy.heard == ([(0, [0], [1]), (1, [0], [1])] if hears else [])


def test_b_grows_past_its_slots_and_reads_as_the_dense_set():
    # 30 senders in D heard by robot 0 (B starts with 8 slots a robot), some twice: B holds the
    # latest opinion and rho of each, and its views and picks are those of a dense N x N B.
    from swarmsim.kernels.choice import nth_true
    from swarmsim.strategies.base import pick_random_sender

    n = 40
    gen = np.random.default_rng(3)
    d = DecisionState.initial(n, gen.integers(0, 2, n), np.zeros(n, dtype=np.int64), 10)
    d.state[1:31] = DISSEMINATION
    d.estimate[:] = gen.random(n)
    senders = gen.permutation(np.concatenate([np.arange(1, 35), np.arange(5, 15)]))
    has, opinion = np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int8)
    for s in senders:
        d.belief[s] = gen.integers(0, 2)
        record_beliefs(d, np.array([s]), np.array([0]))
        if s <= 30:
            has[s], opinion[s] = True, d.belief[s]
    assert d.beliefs.sender.shape[1] >= 30 and d.beliefs.size[0] == 30
    assert np.array_equal(d.b_has[0], has) and np.array_equal(d.b_belief[0], opinion)
    assert np.array_equal(d.b_has[[0, 2]], np.stack([has, np.zeros(n, dtype=bool)]))
    assert d.b_belief[np.array([0, 0]), np.array([3, 33])].tolist() == [opinion[3], 0]
    assert np.asarray(d.b_has).sum() == 30 and d.b_has.shape == (n, n)
    u = np.random.default_rng(4).random(50)
    picked = pick_random_sender(d, np.zeros(50, dtype=np.int64), np.random.default_rng(4))
    assert picked.tolist() == [nth_true(has, x, -1) for x in u]
    with pytest.raises(TypeError):
        d.b_has[0, 1] = False
