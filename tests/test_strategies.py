"""Strategies (docs/model.md), hand-computed on small DecisionState arrays."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.stats import chisquare

from swarmsim.decision import DecisionLoop
from swarmsim.errors import ScenarioError
from swarmsim.kernels.decision import DISSEMINATION, EXPLORATION
from swarmsim.strategies import STRATEGIES
from swarmsim.strategies.base import Strategy, majority, pick_random_sender
from swarmsim.strategies.dc import DirectComparison
from swarmsim.strategies.dmmd import DirectModulationMajority
from swarmsim.strategies.dmvd import DirectModulationVoter
from swarmsim.strategies.mfdm import HeardMemory, MultiFeature

NONE = np.empty(0, dtype=np.intp)


def put_b(d, receiver: int, sender: int, belief: int, rho: float = 0.5) -> None:
    d.beliefs.put(receiver, sender, belief, rho)


def test_registry():
    assert {"dc", "dmmd", "mfdm", "dmvd"} <= set(STRATEGIES)
    for name, cls in STRATEGIES.items():
        assert issubclass(cls, Strategy) and cls.name == name
        # a strategy that overrides on_beliefs declares that it listens, or is never told
        assert cls.hears_beliefs == (cls.on_beliefs is not Strategy.on_beliefs), name


# -- DC ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("their_belief", "their_rho", "expected"),
    [
        (1, 0.8, 1),  # 0.8 > 0.7: adopt
        (1, 0.7, 0),  # equal is not strictly better: keep
        (1, 0.6, 0),  # worse: keep
        (0, 0.9, 0),  # better but the same belief: still 0
    ],
)
def test_dc_adopts_only_a_strictly_better_estimate(decision_state, make_scenario, fixed_draws, their_belief, their_rho, expected):
    # robot 0 believes 0 with a feature-1 estimate of 0.3, so its rho = 1 - 0.3 = 0.7
    d = decision_state([0, 1], estimate=[0.3, 0.5])
    put_b(d, 0, 1, their_belief, their_rho)
    DirectComparison(make_scenario()).end_dissemination(d, np.array([0]), fixed_draws([0.5]))
    assert d.belief[0] == expected


def test_dc_keeps_its_belief_when_b_is_empty(decision_state, make_scenario, fixed_draws):
    d = decision_state([1, 0, 0], estimate=[0.1, 0.9, 0.9])
    draws = fixed_draws([0.3, 0.7])
    DirectComparison(make_scenario()).end_dissemination(d, np.array([0, 1]), draws)
    assert d.belief.tolist() == [1, 0, 0]
    assert draws.used == 2  # one uniform per robot, B empty or not


def test_dc_picks_one_sender_of_b_by_the_uniform(decision_state, make_scenario, fixed_draws):
    # robot 0 (belief 0, rho 0.7) holds senders 1 (belief 1, rho 0.9) and 3 (belief 1, rho 0.2).
    # u * |B| = u * 2: u = 0.2 -> k = 0 -> sender 1 -> adopt; u = 0.6 -> k = 1 -> sender 3 -> keep
    for u, expected in [(0.2, 1), (0.6, 0)]:
        d = decision_state([0, 1, 0, 1], estimate=[0.3, 0.9, 0.5, 0.2])
        put_b(d, 0, 1, 1, 0.9)
        put_b(d, 0, 3, 1, 0.2)
        DirectComparison(make_scenario()).end_dissemination(d, np.array([0]), fixed_draws([u]))
        assert d.belief[0] == expected


def test_pick_random_sender_is_uniform_over_b(decision_state):
    d = decision_state([0] * 6)
    for s in (1, 3, 4):
        put_b(d, 0, s, 1)
    rows = np.zeros(6000, dtype=np.intp)  # robot 0, 6000 times
    chosen = pick_random_sender(d, rows, np.random.default_rng(8))
    assert set(np.unique(chosen)) == {1, 3, 4}
    counts = np.array([(chosen == s).sum() for s in (1, 3, 4)])
    assert chisquare(counts).pvalue > 1e-3  # uniform over the three senders
    assert pick_random_sender(d, np.array([2]), np.random.default_rng(0)).tolist() == [-1]


def test_dc_estimate_and_modulation(decision_state, make_scenario):
    # 15 feature-1 samples of 60: estimate 0.25; robot 0 believes 0 -> rho 0.75; g = 1
    d = decision_state([0, 1])
    d.samples_one[:] = [15, 15]
    d.samples_total[:] = [60, 60]
    g = DirectComparison(make_scenario()).end_exploration(d, np.array([0, 1]))
    assert g.tolist() == [1.0, 1.0]
    assert d.estimate.tolist() == [0.25, 0.25]
    assert d.rho.tolist() == [0.75, 0.25]


def test_estimate_without_samples_is_kept(decision_state, make_scenario):
    d = decision_state([0], estimate=[0.4])
    DirectComparison(make_scenario()).end_exploration(d, np.array([0]))
    assert d.estimate[0] == 0.4


# -- DMMD -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("own", "received", "keep", "one"),
    [
        (1, [0], 1, 1),  # 1 vs 1 (own counted): tie -> keep 1 / one 1
        (0, [1], 0, 1),  # tie: keep -> 0, one -> 1
        (1, [0, 0], 0, 0),  # 1 vs 2
        (0, [1, 1], 1, 1),  # 2 vs 1
        (1, [0, 0, 1], 1, 1),  # 2 vs 2: tie
        (0, [1, 1, 0], 0, 1),  # 2 vs 2: tie
        (0, [], 0, 0),  # B empty: own belief only, 0 vs 1 for zero
        (1, [], 1, 1),
    ],
)
def test_dmmd_majority_includes_own_belief_and_ties(decision_state, make_scenario, own, received, keep, one):
    for tie, expected in (("keep", keep), ("one", one)):
        d = decision_state([own] + [0] * len(received))
        for k, b in enumerate(received, start=1):
            put_b(d, 0, k, b)
        DirectModulationMajority(make_scenario({"dmmd.tie": tie})).end_dissemination(d, np.array([0]), None)
        assert d.belief[0] == expected, (tie, own, received)


def test_dmmd_counts_each_distinct_sender_once(make_scenario):
    # Robot 0 believes 0 and is in D for 20 steps. Robot 1 (belief 1) sends on each of the
    # 20 steps; robots 2 and 3 (belief 0) once each. Per sender: ones 1, zeros 2 + own 1 = 3
    # -> 0. Counting messages would give ones 20 -> 1.
    from swarmsim.decision import DecisionState

    d = DecisionState.initial(4, np.array([0, 1, 0, 0]), np.zeros(4, dtype=np.int64), 60)
    d.state[:] = DISSEMINATION
    d.phase_len[:] = [20, 10**6, 10**6, 10**6]
    loop = DecisionLoop(DirectModulationMajority(make_scenario()), 60, 120)
    rng = np.random.default_rng(0)
    for t in range(20):
        sender, receiver = [1], [0]
        if t == 5:
            sender, receiver = [1, 2], [0, 0]
        if t == 9:
            sender, receiver = [1, 3], [0, 0]
        loop.step(d, t, np.array(sender), np.array(receiver), np.zeros(4, dtype=np.int8), rng)
    assert d.state[0] == EXPLORATION  # its D ended on step 19
    assert d.belief[0] == 0


def test_dmmd_uses_the_latest_belief_of_a_sender(decision_state, make_scenario):
    from swarmsim.decision import record_beliefs

    d = decision_state([0, 1, 1], state=[1, 1, 1])
    record_beliefs(d, np.array([1, 2]), np.array([0, 0]))
    d.belief[1] = 0  # robot 1 changes its mind and sends again
    record_beliefs(d, np.array([1]), np.array([0]))
    # B of robot 0: {1: 0, 2: 1}; with its own 0: zeros 2, ones 1 -> 0
    DirectModulationMajority(make_scenario()).end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 0


def test_dmmd_modulation_is_rho(decision_state, make_scenario):
    # 15 / 60 feature-1 samples: estimate 0.25; belief 0 -> g = rho = 0.75, belief 1 -> 0.25
    d = decision_state([0, 1])
    d.samples_one[:] = 15
    d.samples_total[:] = 60
    g = DirectModulationMajority(make_scenario()).end_exploration(d, np.array([0, 1]))
    assert g.tolist() == [0.75, 0.25]


def test_dmmd_d_length_through_the_loop(decision_state, make_scenario):
    # estimate 0.25 and belief 0 -> g = 0.75 -> D lasts round(120 * 0.75) = 90 steps
    d = decision_state([0])
    loop = DecisionLoop(DirectModulationMajority(make_scenario()), 60, 120)
    rng = np.random.default_rng(0)
    for t in range(60):
        loop.step(d, t, NONE, NONE, np.array([int(t % 4 == 0)]), rng)  # 15 of 60 samples
    assert d.state[0] == DISSEMINATION and d.phase_len[0] == 90


def test_majority_helper_on_many_robots(decision_state):
    d = decision_state([1, 0, 1, 0])
    put_b(d, 0, 1, 0)
    put_b(d, 0, 3, 0)  # robot 0: own 1 vs 0, 0 -> 0
    put_b(d, 1, 2, 1)  # robot 1: own 0 vs 1 -> tie
    assert majority(d, np.array([0, 1, 2]), "keep").tolist() == [0, 0, 1]
    assert majority(d, np.array([0, 1, 2]), "one").tolist() == [0, 1, 1]


# -- DMVD (the extra strategy) ----------------------------------------------------------------


def test_dmvd_copies_a_random_sender(decision_state, make_scenario, fixed_draws):
    d = decision_state([0, 1, 0])
    put_b(d, 0, 1, 1, 0.1)  # a worse estimate still wins: the voter model ignores rho
    DirectModulationVoter(make_scenario()).end_dissemination(d, np.array([0, 2]), fixed_draws([0.5, 0.5]))
    assert d.belief.tolist() == [1, 1, 0]  # robot 2 had an empty B


# -- MFDM -------------------------------------------------------------------------------------


def mfdm(decision_state, make_scenario, beliefs, **cfg):
    strategy = MultiFeature(make_scenario({f"mfdm.{k}": v for k, v in cfg.items()}))
    d = decision_state(beliefs)
    strategy.setup(d)
    return strategy, d


def test_mfdm_estimate_is_cumulative_and_g_is_the_confidence(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [0, 1])
    # first E: 6 of 10 samples show feature 1 -> rho_1 = 0.6, g = max(0.6, 0.4) = 0.6
    d.samples_one[:], d.samples_total[:] = 6, 10
    assert strategy.end_exploration(d, np.array([0, 1])).tolist() == pytest.approx([0.6, 0.6])
    # second E: 2 of 10 -> cumulative 8 / 20 = 0.4, g = max(0.4, 0.6) = 0.6 whatever the belief
    d.samples_one[:], d.samples_total[:] = 2, 10
    assert strategy.end_exploration(d, np.array([0, 1])).tolist() == pytest.approx([0.6, 0.6])
    assert d.estimate.tolist() == pytest.approx([0.4, 0.4])


def hear(strategy, d, receivers, senders, votes, t):
    """Record the votes in B (as the loop does before the strategy sees them) and pass them on."""
    receivers, senders = np.asarray(receivers), np.asarray(senders)
    d.beliefs.put(receivers, senders, votes)
    strategy.on_beliefs(d, receivers, senders, t)


def test_mfdm_concentration_update(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [0, 1, 0])
    assert d.concentration.tolist() == [0.5, 0.5, 0.5]
    hear(strategy, d, [0], [1], [1], t=0)  # b = 1: 0.9 * 0.5 + 0.1 = 0.55
    assert d.concentration[0] == pytest.approx(0.55)
    hear(strategy, d, [0], [2], [0], t=1)  # b = 0: 0.9 * 0.55 = 0.495
    assert d.concentration[0] == pytest.approx(0.495)
    assert d.concentration[1:].tolist() == [0.5, 0.5]


def test_mfdm_concentration_follows_the_received_vote_not_the_senders_belief(decision_state, make_scenario):
    # sender 1 believes 1 but its recorded vote is 0: C = 0.9 * 0.5 + 0.1 * 0 = 0.45
    strategy, d = mfdm(decision_state, make_scenario, [0, 1])
    hear(strategy, d, [0], [1], [0], t=0)
    assert d.concentration[0] == pytest.approx(0.45)


def test_mfdm_only_senders_unheard_for_180_steps_count(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [0, 1])
    hear(strategy, d, [0], [1], [1], t=100)  # 0.55
    hear(strategy, d, [0], [1], [1], t=280)  # 180 steps later: heard within the last 180
    assert d.concentration[0] == pytest.approx(0.55)
    strategy, d = mfdm(decision_state, make_scenario, [0, 1])
    hear(strategy, d, [0], [1], [1], t=100)  # 0.55
    hear(strategy, d, [0], [1], [1], t=281)  # 181 later: 0.9 * 0.55 + 0.1 = 0.595
    assert d.concentration[0] == pytest.approx(0.595)


def test_mfdm_every_reception_refreshes_the_memory(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [0, 1])
    for t in (0, 150, 300, 450):  # gaps of 150: only the first reception is fresh
        hear(strategy, d, [0], [1], [1], t=t)
    assert d.concentration[0] == pytest.approx(0.55)


def dense_concentration(n, steps, memory, rate=0.1, start=0.5):
    """The concentration by the rule itself: a dense last-heard table, fresh senders of a step in
    ascending (receiver, sender) order."""
    last = {}
    c = [start] * n
    for t, receptions in steps:
        fresh = sorted({(r, s) for r, s, _ in receptions if t - last.get((r, s), -10**9) > memory})
        votes = {(r, s): v for r, s, v in receptions}  # B keeps a sender's latest vote
        for r, s, _ in receptions:
            last[(r, s)] = t
        for r, s in fresh:
            c[r] = (1 - rate) * c[r] + rate * votes[(r, s)]
    return c


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(memory=st.integers(0, 6), slots=st.integers(1, 3), steps=st.lists(
    st.lists(st.tuples(st.integers(0, 4), st.integers(0, 4), st.integers(0, 1)), max_size=8), max_size=25))
def test_mfdm_sparse_memory_is_the_dense_rule(decision_state, make_scenario, memory, slots, steps):
    # rows start narrow, so that they drop stale entries and widen; C must be the dense rule's
    strategy, d = mfdm(decision_state, make_scenario, [0] * 5, memory=memory)
    strategy.heard = HeardMemory(5, slots)
    timeline = []
    for t, receptions in enumerate(steps):
        receptions = [(r, s, v) for r, s, v in receptions if r != s]
        timeline.append((2 * t, receptions))
        if receptions:
            r, s, v = (np.array(x) for x in zip(*receptions, strict=True))
            hear(strategy, d, r, s, v, t=2 * t)
    assert d.concentration.tolist() == pytest.approx(dense_concentration(5, timeline, memory))


def test_mfdm_memory_holds_only_recent_senders(decision_state, make_scenario):
    # 50 robots, each hearing a new sender every step: within a memory of 5 steps a robot has
    # heard at most 6 senders, so its row stays narrow (a dense table would be 50 x 50)
    strategy, d = mfdm(decision_state, make_scenario, [0] * 50, memory=5)
    receivers = np.arange(50)
    for t in range(200):
        hear(strategy, d, receivers, (receivers + 1 + t % 49) % 50, np.ones(50, dtype=np.int8), t=t)
    assert strategy.heard.sender.shape[1] <= 8
    # every reception was fresh (each sender comes back after 49 steps > 5): C = 1 - 0.5 * 0.9^200
    assert d.concentration == pytest.approx(1 - 0.5 * 0.9 ** 200)


def test_mfdm_fresh_senders_of_one_step_apply_in_ascending_order(decision_state, make_scenario):
    # senders 2 (b = 1) and 1 (b = 0) in the same step, given in that order.
    # ascending: sender 1 first: 0.9 * 0.5 = 0.45, then sender 2: 0.9 * 0.45 + 0.1 = 0.505
    # (the other order would give 0.9 * 0.55 = 0.495)
    strategy, d = mfdm(decision_state, make_scenario, [0, 0, 1])
    hear(strategy, d, [0, 0], [2, 1], [1, 0], t=0)
    assert d.concentration[0] == pytest.approx(0.505)


def test_mfdm_locks_after_exactly_30_steps_beyond_the_threshold(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [1])
    d.concentration[0] = 0.05
    for step in range(1, 31):
        assert not d.locked[0], step
        strategy.after_step(d, step)
    assert d.locked[0]  # on the 30th consecutive step


def test_mfdm_threshold_is_inclusive_and_symmetric(decision_state, make_scenario):
    for value in (0.1, 0.9, 0.95, 0.0, 1.0):
        strategy, d = mfdm(decision_state, make_scenario, [0])
        d.concentration[0] = value
        for step in range(30):
            strategy.after_step(d, step)
        assert d.locked[0], value
    strategy, d = mfdm(decision_state, make_scenario, [0])
    d.concentration[0] = 0.11
    for step in range(100):
        strategy.after_step(d, step)
    assert not d.locked[0]


def test_mfdm_streak_restarts_when_interrupted(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [0])
    t = 0
    for value, steps in ((0.05, 29), (0.5, 1), (0.05, 29)):
        d.concentration[0] = value
        for _ in range(steps):
            strategy.after_step(d, t)
            t += 1
    assert not d.locked[0]
    strategy.after_step(d, t)  # the 30th consecutive step of the second run
    assert d.locked[0]


def test_mfdm_switching_sides_restarts_the_streak(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [0])
    for value, steps in ((0.05, 29), (0.95, 29)):
        d.concentration[0] = value
        for step in range(steps):
            strategy.after_step(d, step)
    assert not d.locked[0]


def test_mfdm_lock_through_fresh_senders(make_scenario):
    # Robot 0 (belief 1, in E) hears one new sender of belief 0 per step, senders 1..16 on
    # steps 0..15: C_k = 0.5 * 0.9^k. 0.9^15 = 0.2059 > 0.2 and 0.9^16 = 0.1853 <= 0.2, so
    # C first drops to <= 0.1 on step 15 (C = 0.0926) and stays there. The 30th step at or
    # below 0.1 is step 15 + 29 = 44: locked after step 44, not after step 43.
    from swarmsim.decision import DecisionState

    n = 17
    strategy = MultiFeature(make_scenario({"decision.strategy": "mfdm"}))
    d = DecisionState.initial(n, np.array([1] + [0] * 16), np.zeros(n, dtype=np.int64), 60)
    strategy.setup(d)
    d.state[1:] = DISSEMINATION
    d.phase_len[:] = 10**6  # nobody's period ends during the test
    loop = DecisionLoop(strategy, 60, 120)
    rng = np.random.default_rng(0)
    for t in range(45):
        sender, receiver = ([t + 1], [0]) if t < 16 else ([], [])
        loop.step(d, t, np.array(sender, dtype=np.intp), np.array(receiver, dtype=np.intp), np.zeros(n, dtype=np.int8), rng)
        if t == 14:
            assert d.concentration[0] == pytest.approx(0.5 * 0.9**15)
        if t == 43:
            assert not d.locked[0]
    assert d.concentration[0] == pytest.approx(0.5 * 0.9**16)
    assert d.locked[0]
    assert d.belief[0] == 1  # the lock keeps the robot's current belief, not C's side


def test_mfdm_locked_robot_never_changes_belief(decision_state, make_scenario):
    strategy, d = mfdm(decision_state, make_scenario, [1, 1, 0, 0, 0])
    for s in (2, 3, 4):  # B of robots 0 and 1: three zeros -> majority 0
        put_b(d, 0, s, 0)
        put_b(d, 1, s, 0)
    d.locked[0] = True
    strategy.end_dissemination(d, np.array([0, 1]), None)
    assert d.belief[:2].tolist() == [1, 0]  # robot 0 is locked; robot 1 follows the majority


def test_mfdm_locked_robot_keeps_cycling_and_broadcasting(make_scenario):
    # C starts at 0.95 and nobody talks for 30 steps: robot 0, which sees only feature 1
    # until then, locks belief 1. From then on only feature 0 lies under every robot.
    # Robots 1 and 2 tell robot 0 their vote (0) whenever they are in D, and robot 0 tells
    # robot 1 its locked decision (1), also once its own estimate favours 0.
    from swarmsim.decision import DecisionState

    strategy = MultiFeature(make_scenario({"mfdm.concentration_init": 0.95}))
    d = DecisionState.initial(3, np.array([1, 0, 0]), np.zeros(3, dtype=np.int64), 5)
    strategy.setup(d)
    loop = DecisionLoop(strategy, 5, 4)
    rng = np.random.default_rng(0)
    states, heard_from_0 = [], 0
    for t in range(300):
        states.append(int(d.state[0]))
        sender, receiver = (NONE, NONE) if t < 30 else (np.array([1, 2, 0]), np.array([0, 0, 1]))
        samples = np.array([1 if t < 30 else 0, 0, 0], dtype=np.int8)
        loop.step(d, t, sender, receiver, samples, rng)
        if t == 29:
            assert d.locked[0] and d.belief[0] == 1
        heard_from_0 += int(d.b_has[1, 0] and d.b_belief[1, 0] == 1 and d.estimate[0] < 0.5)
    assert d.locked[0] and d.belief[0] == 1
    assert d.concentration[0] < 0.9  # C moved on; the decision did not
    assert states.count(DISSEMINATION) > 50 and states.count(EXPLORATION) > 50
    assert heard_from_0 > 0


def test_mfdm_concentration_starts_locked_side_after_30_steps(make_scenario):
    # concentration_init 0.95 is beyond 0.9 from the start: the 30th loop step locks
    from swarmsim.decision import DecisionState

    strategy = MultiFeature(make_scenario({"mfdm.concentration_init": 0.95}))
    d = DecisionState.initial(1, np.array([0]), np.zeros(1, dtype=np.int64), 60)
    strategy.setup(d)
    loop = DecisionLoop(strategy, 60, 120)
    rng = np.random.default_rng(0)
    for t in range(30):
        assert not d.locked[0]
        loop.step(d, t, NONE, NONE, np.zeros(1, dtype=np.int8), rng)
    assert d.locked[0]


@pytest.mark.parametrize(
    ("vote", "estimate", "expected"),
    [
        ("belief", 0.7, 0),  # the own vote is the belief (0); B empty -> keeps 0
        ("estimate", 0.7, 1),  # the estimate favours feature 1 -> votes 1 -> adopts 1
        ("estimate", 0.3, 0),
        ("estimate", 0.5, 0),  # an undecided estimate votes the belief
    ],
)
def test_mfdm_own_vote(decision_state, make_scenario, vote, estimate, expected):
    strategy, d = mfdm(decision_state, make_scenario, [0], vote=vote)
    d.estimate[0] = estimate
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == expected


def test_mfdm_own_estimate_vote_against_neighbours(decision_state, make_scenario):
    # own vote 1 (estimate 0.8, belief 0) against one received 0: tie 1-1 -> keep the belief (0)
    strategy, d = mfdm(decision_state, make_scenario, [0, 0])
    d.estimate[0] = 0.8
    put_b(d, 0, 1, 0)
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 0
    # with dmmd.tie: one the same tie goes to 1
    strategy = MultiFeature(make_scenario({"dmmd.tie": "one"}))
    d = decision_state([0, 0])
    strategy.setup(d)
    d.estimate[0] = 0.8
    put_b(d, 0, 1, 0)
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 1
    # own vote 1 and one received 1 against one received 0: 2-1 -> 1
    strategy, d = mfdm(decision_state, make_scenario, [0, 0, 0])
    d.estimate[0] = 0.8
    put_b(d, 0, 1, 1)
    put_b(d, 0, 2, 0)
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 1


def _mfdm_hand_made_set(make_scenario, vote: str):
    """Robot 0 in E hears senders 1, 2, 3, all in D, through the loop (one step):

    sender   belief   cumulative estimate   estimate vote
      1        0            0.7                  1
      2        1            0.3                  0
      3        1            0.5                  1 (exactly 0.5: its belief)
    """
    from swarmsim.decision import DecisionState

    strategy = MultiFeature(make_scenario({"mfdm.vote": vote}))
    d = DecisionState.initial(4, np.array([1, 0, 1, 1]), np.zeros(4, dtype=np.int64), 60)
    strategy.setup(d)
    d.estimate[:] = [0.2, 0.7, 0.3, 0.5]
    d.state[1:] = DISSEMINATION
    d.phase_len[:] = 10**6  # nobody's period ends during the test
    loop = DecisionLoop(strategy, 60, 120)
    loop.step(d, 0, np.array([1, 2, 3]), np.array([0, 0, 0]), np.zeros(4, dtype=np.int8), np.random.default_rng(0))
    return strategy, d


def test_mfdm_heartbeats_carry_estimate_votes(make_scenario):
    strategy, d = _mfdm_hand_made_set(make_scenario, "estimate")
    assert d.b_has[0, 1:].all()
    assert d.b_belief[0, 1:].tolist() == [1, 0, 1]
    # C in ascending sender order: 0.5 -> 0.55 (1) -> 0.495 (0) -> 0.5455 (1)
    assert d.concentration[0] == pytest.approx(0.5455)
    # end of D: votes 1, 0, 1 plus the own estimate vote 0 (estimate 0.2): 2-2, a tie -> keeps belief 1
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 1
    # the same received set with an own estimate of 0.8 (vote 1): 3-1 -> 1; with 0.5 and
    # belief 0 the own vote is the belief (0): 2-2 -> keeps 0
    d.estimate[0], d.belief[0] = 0.8, 0
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 1
    d.estimate[0], d.belief[0] = 0.5, 0
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 0


def test_mfdm_vote_belief_carries_beliefs(make_scenario):
    strategy, d = _mfdm_hand_made_set(make_scenario, "belief")
    assert d.b_belief[0, 1:].tolist() == [0, 1, 1]
    # C: 0.5 -> 0.45 (0) -> 0.505 (1) -> 0.5545 (1)
    assert d.concentration[0] == pytest.approx(0.5545)
    # end of D: beliefs 0, 1, 1 plus the own belief 1 -> 1 (its estimate 0.2 plays no part)
    strategy.end_dissemination(d, np.array([0]), None)
    assert d.belief[0] == 1


def test_mfdm_locked_robot_votes_its_decision(make_scenario, decision_state):
    strategy, d = mfdm(decision_state, make_scenario, [1, 0])
    d.estimate[:] = [0.2, 0.2]  # both estimates favour 0
    d.locked[0] = True
    assert strategy.vote(d).tolist() == [1, 0]


def test_mfdm_own_vote_is_a_retired_key(make_scenario):
    with pytest.raises(ScenarioError, match=r"mfdm.own_vote: unknown key \(replaced by 'mfdm.vote'\)"):
        make_scenario({"mfdm.own_vote": "estimate"})


class _HooksInPython(DirectModulationMajority):
    """DMMD with a hook of its own (the same update): the loop calls the hooks, not the compiled rule."""

    def end_dissemination(self, d, idx, rng):
        super().end_dissemination(d, idx, rng)


def test_dmmd_compiled_rule_and_who_loses_it(make_scenario):
    from swarmsim.kernels.decision import MAJORITY_KEEP, MAJORITY_ONE

    assert DirectModulationMajority(make_scenario()).compiled_rule() == MAJORITY_KEEP
    assert DirectModulationMajority(make_scenario({"dmmd.tie": "one"})).compiled_rule() == MAJORITY_ONE
    assert _HooksInPython(make_scenario()).compiled_rule() is None
    assert all(cls(make_scenario()).compiled_rule() is None for name, cls in STRATEGIES.items() if name != "dmmd")

    class Listening(DirectModulationMajority):
        hears_beliefs = True

    assert Listening(make_scenario()).compiled_rule() is None


@pytest.mark.parametrize("tie", ["keep", "one"])
@pytest.mark.parametrize("slots", [8, 1])
def test_dmmd_compiled_rule_is_the_hooks(monkeypatch, make_scenario, tie, slots):
    """The compiled decision step (kernels/decision.decide) is DMMD's hooks: the same run as a subclass
    that takes the Python path, as one where the hooks are replaced on the instance, and with B
    starting at one slot (a full B hands the step back to the hooks midway)."""
    from swarmsim import Simulation, decision

    monkeypatch.setattr(decision.BeliefSet.__init__, "__defaults__", (slots,))
    scenario = make_scenario({"decision.strategy": "dmmd", "dmmd.tie": tie, "planner.movement": "rb",
                              "run.stop_at_consensus": False, "swarm.initial_phase": "zero",
                              "decision.explore_steps": 5, "decision.disseminate_steps": 8})
    compiled = Simulation(scenario, seed=3)
    assert compiled.loop._rule is not None
    python = Simulation(scenario, seed=3)
    python.strategy.__class__ = _HooksInPython
    python.loop = DecisionLoop(python.strategy, 5, 8)
    assert python.loop._rule is None
    patched = Simulation(scenario, seed=3)
    patched.strategy.end_exploration = patched.strategy.end_exploration  # on the instance: the hooks' way
    for sim in (compiled, python, patched):
        sim.run(max_steps=80)
    assert compiled.trajectory_hash == python.trajectory_hash == patched.trajectory_hash
    assert np.array_equal(compiled.decisions.estimate, python.decisions.estimate)
    assert np.array_equal(compiled.decisions.g, python.decisions.g)
