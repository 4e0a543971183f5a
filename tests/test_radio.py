"""Radio (docs/model.md): neighbours, heartbeats, acknowledgements, loss and obs_c (eq. 1)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.stats import binomtest

from swarmsim.loss_models import LOSS_MODELS, LossModel
from swarmsim.loss_models.sender import SenderLoss
from swarmsim.radio import (
    Neighbours,
    NeighbourSearch,
    Radio,
    delivery_probabilities,
    exchange,
    neighbour_pairs,
)
from swarmsim.rng import state_words
from swarmsim.store import ObservationStore


def brute_pairs(positions: np.ndarray, radius: float) -> set[tuple[int, int]]:
    out = set()
    for a, b in itertools.combinations(range(len(positions)), 2):
        if np.hypot(*(positions[a] - positions[b])) <= radius:
            out.add((a, b))
    return out


def disjoint_pairs(m: int) -> Neighbours:
    """m separate pairs (2k, 2k+1); the exchange itself never looks at positions."""
    i = np.arange(0, 2 * m, 2)
    return Neighbours(i, i + 1, np.ones(m))


def binomial_ok(successes: int, n: int, p: float, alpha: float = 1e-3) -> bool:
    """``successes`` of ``n`` is consistent with probability ``p`` (two-sided binomial test at ``alpha``)."""
    return binomtest(int(successes), int(n), p).pvalue > alpha


def brute_obs(ex, n: int, empty: float = 0.0) -> np.ndarray:
    """Eq. 1 from the delivery flags, with explicit Python sets of robot ids; ``empty`` where
    the union is empty (0 under ``radio.empty_observation: zero``, NaN under ``skip``)."""
    acks = [set() for _ in range(n)]
    heard = [set() for _ in range(n)]
    for s, r, hb, ack in zip(ex.sender, ex.receiver, ex.heartbeat, ex.ack, strict=True):
        if hb:
            heard[r].add(int(s))
        if ack:
            acks[s].add(int(r))
    return np.array([len(acks[i]) / len(acks[i] | heard[i]) if acks[i] | heard[i] else empty for i in range(n)])


# -- neighbour sets ---------------------------------------------------------------------------


def test_neighbours_boundary_distance_is_in_range():
    # (0,0)-(3,4) is exactly 5.0 = CR: in range; (0,0)-(5.0001,0) is not;
    # (3,4)-(5.0001,0): sqrt(2.0001^2 + 16) = 4.472 < 5: in range
    pos = np.array([[0.0, 0.0], [3.0, 4.0], [5.0001, 0.0]])
    pairs = neighbour_pairs(pos, 5.0)
    assert list(zip(pairs.i.tolist(), pairs.j.tolist(), strict=True)) == [(0, 1), (1, 2)]
    assert pairs.distance.tolist() == pytest.approx([5.0, np.hypot(2.0001, 4.0)])


def test_neighbours_hand_built_set():
    #  0 (0,0)  1 (4,0)  2 (8,0)  3 (4,3)  4 (20,20)
    #  0-1: 4   0-2: 8   0-3: 5   1-2: 4   1-3: 3   2-3: 5   4: alone
    pos = np.array([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0], [4.0, 3.0], [20.0, 20.0]])
    pairs = neighbour_pairs(pos, 5.0)
    assert set(zip(pairs.i.tolist(), pairs.j.tolist(), strict=True)) == {(0, 1), (0, 3), (1, 2), (1, 3), (2, 3)}
    closer = neighbour_pairs(pos, 4.0)  # 4.0 exactly is still in range
    assert set(zip(closer.i.tolist(), closer.j.tolist(), strict=True)) == {(0, 1), (1, 2), (1, 3)}


def test_neighbours_match_brute_force(rng):
    for _ in range(5):
        pos = rng.uniform(0, 20, (60, 2))
        pairs = neighbour_pairs(pos, 5.0)
        got = list(zip(pairs.i.tolist(), pairs.j.tolist(), strict=True))
        assert got == sorted(got)  # deterministic (i, j) order, i < j
        assert set(got) == brute_pairs(pos, 5.0)
        assert pairs.distance == pytest.approx(np.hypot(*(pos[pairs.i] - pos[pairs.j]).T))


def test_neighbours_within_subsets():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [4.0, 0.0]])
    near = neighbour_pairs(pos, 5.0).within(1.0)
    assert (near.i.tolist(), near.j.tolist()) == ([0], [1])


@pytest.mark.parametrize("n", [0, 1])
def test_neighbours_of_fewer_than_two_robots(n):
    assert len(neighbour_pairs(np.zeros((n, 2)), 5.0)) == 0


# -- delivery ---------------------------------------------------------------------------------


@pytest.mark.parametrize(("rule", "alone"), [("zero", 0.0), ("skip", None)])
def test_q_one_delivers_everything(rng, rule, alone):
    pairs = neighbour_pairs(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [30.0, 30.0]]), 5.0)
    ex = exchange(pairs, np.ones(4), "sender", rng, rule)
    assert ex.heartbeat.all() and ex.ack.all()
    # robots 0, 1, 2 hear each other and get every ack: obs_c = 2 / 2 = 1; robot 3 is alone:
    # it records 0 under 'zero' (its broadcast went unanswered), nothing (NaN) under 'skip'
    assert ex.obs_c[:3].tolist() == [1.0, 1.0, 1.0]
    assert ex.obs_c[3] == alone if alone is not None else np.isnan(ex.obs_c[3])
    assert ex.heartbeats_delivered == 6 and ex.acks_delivered == 6 and ex.messages_delivered == 12


@pytest.mark.parametrize("rule", ["zero", "skip"])
def test_q_zero_sender_is_never_heard_and_never_acks(rng, rule):
    # robot 0 at q = 0 (a denied cell), robot 1 at q = 1 (loss model 'sender'):
    #   0 -> 1 heartbeat: p = q(0) = 0, never; so 1 never acks it.
    #   1 -> 0 heartbeat: p = q(1) = 1, always; 0's ack to 1 has p = q(0) = 0, never.
    # robot 0: acks {} , heartbeats {1}: obs = 0 / 1 = 0 under both rules (it heard a neighbour)
    # robot 1: acks {} , heartbeats {} : empty union: 0 under 'zero', no observation under 'skip'
    pairs = Neighbours(np.array([0]), np.array([1]), np.array([1.0]))
    for _ in range(50):
        ex = exchange(pairs, np.array([0.0, 1.0]), "sender", rng, rule)
        assert ex.heartbeat.tolist() == [False, True]  # pair order: 0->1, then 1->0
        assert ex.ack.tolist() == [False, False]
        assert ex.heard.tolist() == [1, 0]
        assert ex.obs_c[0] == 0.0
        assert ex.obs_c[1] == 0.0 if rule == "zero" else np.isnan(ex.obs_c[1])


@pytest.mark.parametrize("rule", ["zero", "skip"])
def test_both_zero_gives_an_empty_union(rng, rule):
    ex = exchange(disjoint_pairs(10), np.zeros(20), "sender", rng, rule)
    assert not ex.heartbeat.any() and not ex.ack.any()
    assert ex.heard.tolist() == [0] * 20
    assert (ex.obs_c == 0.0).all() if rule == "zero" else np.isnan(ex.obs_c).all()


def test_unknown_empty_observation_rule_is_refused(rng):
    with pytest.raises(ValueError, match="empty-observation"):
        exchange(disjoint_pairs(1), np.ones(2), "sender", rng, "nan")


def test_q_half_heartbeats_and_acks_statistically():
    # 5000 pairs, q = 0.5 everywhere, loss 'sender': 10000 heartbeats with p = 0.5, and each
    # delivered heartbeat acknowledged with p = 0.5 (so P(ack) = 0.25 overall).
    m = 5000
    ex = exchange(disjoint_pairs(m), np.full(2 * m, 0.5), "sender", np.random.default_rng(1))
    hb, ack = int(ex.heartbeat.sum()), int(ex.ack.sum())
    assert binomial_ok(hb, 2 * m, 0.5)
    assert binomial_ok(ack, hb, 0.5)
    assert not (ex.ack & ~ex.heartbeat).any()


def test_loss_model_both_multiplies_qualities():
    # q = 0.5 at every robot, loss 'both': heartbeat p = 0.5 * 0.5 = 0.25 and ack p = 0.25
    m = 5000
    ex = exchange(disjoint_pairs(m), np.full(2 * m, 0.5), "both", np.random.default_rng(2))
    hb, ack = int(ex.heartbeat.sum()), int(ex.ack.sum())
    assert binomial_ok(hb, 2 * m, 0.25)
    assert binomial_ok(ack, hb, 0.25)


def test_loss_model_both_with_a_dead_receiver():
    # 'both': a sender at q = 1 cannot reach a receiver at q = 0 (p = 1 * 0), unlike 'sender'
    pairs = Neighbours(np.array([0]), np.array([1]), np.array([1.0]))
    rng = np.random.default_rng(0)
    q = np.array([1.0, 0.0])
    assert not exchange(pairs, q, "both", rng).heartbeat.any()
    assert exchange(pairs, q, "sender", rng).heartbeat.tolist() == [True, False]


def test_ack_uses_the_receivers_quality():
    # pairs (sender s = 2k at q_s, receiver r = 2k+1 at q_r); look only at the s -> r direction
    m = 4000
    pairs = disjoint_pairs(m)
    rng = np.random.default_rng(3)
    # q_s = 1, q_r = 0.4: every s -> r heartbeat arrives; its ack (r -> s) arrives w.p. 0.4
    q = np.tile([1.0, 0.4], m)
    ex = exchange(pairs, q, "sender", rng)
    fwd_hb, fwd_ack = ex.heartbeat[:m], ex.ack[:m]
    assert fwd_hb.all()
    assert binomial_ok(int(fwd_ack.sum()), m, 0.4)
    # q_s = 0.4, q_r = 1: a heartbeat arrives w.p. 0.4, and then its ack always does
    q = np.tile([0.4, 1.0], m)
    ex = exchange(pairs, q, "sender", rng)
    fwd_hb, fwd_ack = ex.heartbeat[:m], ex.ack[:m]
    assert binomial_ok(int(fwd_hb.sum()), m, 0.4)
    assert np.array_equal(fwd_ack, fwd_hb)


class HalfLoss(LossModel):
    """A plug-in's model without a compiled rule: half of q_c at the sender."""

    def delivery(self, q_from, q_to):
        return 0.5 * q_from


class LouderSender(SenderLoss):
    """A subclass of a built-in that changes its probabilities: the built-in's rule must not apply."""

    def delivery(self, q_from, q_to):
        return np.minimum(1.0, 2.0 * q_from)


@pytest.mark.parametrize("model", ["sender", "both", "half", "louder"])
@pytest.mark.parametrize("rule", ["zero", "skip"])
def test_the_steps_exchange_is_the_full_exchange(monkeypatch, model, rule):
    """Radio.exchange (one compiled call for a built-in model, exchange() for any other) gives
    exchange()'s obs_c, delivered heartbeats and message count from the same draws."""
    monkeypatch.setitem(LOSS_MODELS, "half", HalfLoss())
    monkeypatch.setitem(LOSS_MODELS, "louder", LouderSender())
    assert Radio(model, rule)._rule == {"sender": 0, "both": 1}.get(model)
    gen = np.random.default_rng(7)
    radio = Radio(model, rule)
    for _ in range(20):
        positions = gen.uniform(0, 12, (30, 2))
        pairs, quality = neighbour_pairs(positions, 3.0), gen.choice([0.0, 0.3, 0.8, 1.0], 30)
        seed = int(gen.integers(1 << 30))
        ex = exchange(pairs, quality, model, np.random.default_rng(seed), rule)
        obs_c, senders, receivers, messages = radio.exchange(pairs, quality, np.random.default_rng(seed))
        np.testing.assert_array_equal(obs_c, ex.obs_c)
        np.testing.assert_array_equal(senders, ex.delivered_sender)
        np.testing.assert_array_equal(receivers, ex.delivered_receiver)
        assert messages == ex.messages_delivered and type(messages) is int
        drawing = np.random.default_rng(seed)  # and with the draws made in the compiled call
        got = radio.exchange(pairs, quality, drawing, state_words(drawing))
        for a, b in zip(got, (obs_c, senders, receivers, messages), strict=True):
            np.testing.assert_array_equal(a, b)
        twin = np.random.default_rng(seed)
        twin.random((2, 2 * len(pairs)))
        assert drawing.bit_generator.state == twin.bit_generator.state


@pytest.mark.parametrize("model", ["sender", "both", "half"])
@pytest.mark.parametrize("rule", ["zero", "skip"])
def test_the_exchange_and_its_logged_offers_in_one_call_are_the_two_calls(monkeypatch, model, rule):
    """Radio.exchange_and_log (kernels/sense) gives exchange()'s outcome and leaves the store and both
    streams as exchange() and ObservationStore.add of the robots that observed do; None for a plug-in."""
    monkeypatch.setitem(LOSS_MODELS, "half", HalfLoss())
    gen = np.random.default_rng(5)
    radio = Radio(model, rule)
    one, two = ObservationStore(30, 4), ObservationStore(30, 4)
    streams = [np.random.default_rng(s) for s in (1, 2, 1, 2)]
    for t in range(25):
        positions = gen.uniform(0, 12, (30, 2))
        pairs, quality = neighbour_pairs(positions, 3.0), gen.choice([0.0, 0.3, 0.8, 1.0], 30)
        got = radio.exchange_and_log(pairs, quality, state_words(streams[0]), one, positions, t,
                                     state_words(streams[1]))
        if model == "half":
            assert got is None
            return
        want = radio.exchange(pairs, quality, streams[2])
        observing = np.flatnonzero(~np.isnan(want[0]))
        two.add(observing, positions[observing], want[0][observing], t, streams[3])
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)
    for name in ObservationStore._ARRAYS:
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    assert [s.bit_generator.state for s in streams[:2]] == [s.bit_generator.state for s in streams[2:]]


def test_the_radio_refuses_unknown_names():
    with pytest.raises(ValueError, match="loss model"):
        Radio("receiver")
    with pytest.raises(ValueError, match="empty-observation"):
        Radio("sender", "nan")


def test_delivery_probabilities():
    qs, qr = np.array([0.2, 1.0]), np.array([0.5, 0.0])
    assert delivery_probabilities(qs, qr, "sender").tolist() == [0.2, 1.0]
    assert delivery_probabilities(qs, qr, "both").tolist() == [0.1, 0.0]
    with pytest.raises(ValueError, match="loss model"):
        delivery_probabilities(qs, qr, "receiver")


# -- obs_c, eq. 1 -----------------------------------------------------------------------------


def test_obs_c_hand_computed_three_robots(fixed_draws):
    # Robots 0, 1, 2 all in range, q = 0.5 each, loss 'sender'. Pairs (0,1), (0,2), (1,2);
    # ordered pairs in Exchange order: 0->1, 0->2, 1->2, 1->0, 2->0, 2->1.
    # Heartbeat draws (arrives iff < 0.5):  .1  .1  .9  .1  .1  .1  -> only 1->2 is lost
    # Ack draws (arrives iff hb and < 0.5): .1  .9  .1  .1  .1  .1
    #   0->1 acked by 1 (yes)   0->2 acked by 2 (no, .9)   1->2 (no heartbeat: no ack even at .1)
    #   1->0 acked by 0 (yes)   2->0 acked by 0 (yes)       2->1 acked by 1 (yes)
    # robot 0: heartbeats from {1, 2}, acks from {1}      -> |{1}| / |{1, 2}|   = 1/2
    # robot 1: heartbeats from {0, 2}, acks from {0}      -> |{0}| / |{0, 2}|   = 1/2
    # robot 2: heartbeats from {0},    acks from {0, 1}   -> |{0,1}| / |{0, 1}| = 1
    pairs = neighbour_pairs(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]), 5.0)
    draws = fixed_draws([[0.1, 0.1, 0.9, 0.1, 0.1, 0.1], [0.1, 0.9, 0.1, 0.1, 0.1, 0.1]])
    ex = exchange(pairs, np.full(3, 0.5), "sender", draws)
    assert ex.sender.tolist() == [0, 0, 1, 1, 2, 2]
    assert ex.receiver.tolist() == [1, 2, 2, 0, 0, 1]
    assert ex.heartbeat.tolist() == [True, True, False, True, True, True]
    assert ex.ack.tolist() == [True, False, False, True, True, True]
    assert ex.acks_received.tolist() == [1, 1, 2]
    assert ex.heard.tolist() == [2, 2, 2]
    assert ex.obs_c.tolist() == [0.5, 0.5, 1.0]
    assert draws.used == 12  # 2 * 2 * 3 uniforms


def test_obs_c_counts_each_robot_once():
    # robot 0 both hears robot 1 and gets its ack: the union {1} has one element, obs = 1 / 1
    pairs = Neighbours(np.array([0]), np.array([1]), np.array([1.0]))
    ex = exchange(pairs, np.ones(2), "sender", np.random.default_rng(0))
    assert ex.heard.tolist() == [1, 1]
    assert ex.obs_c.tolist() == [1.0, 1.0]


@pytest.mark.parametrize(("rule", "empty"), [("zero", 0.0), ("skip", np.nan)])
def test_obs_c_matches_sets_on_random_swarms(rule, empty):
    rng = np.random.default_rng(5)
    for _ in range(20):
        n = int(rng.integers(2, 40))
        pos = rng.uniform(0, 15, (n, 2))
        q = rng.choice([0.0, 0.3, 0.7, 1.0], size=n)
        ex = exchange(neighbour_pairs(pos, 5.0), q, str(rng.choice(["sender", "both"])), rng, rule)
        expected = brute_obs(ex, n, empty)
        assert np.array_equal(np.isnan(ex.obs_c), np.isnan(expected))
        ok = ~np.isnan(expected)
        assert ex.obs_c[ok] == pytest.approx(expected[ok])
        assert np.all((ex.obs_c[ok] >= 0) & (ex.obs_c[ok] <= 1))


def test_counts_are_consistent():
    # an ack from j to i exists only for a heartbeat of i that j received
    rng = np.random.default_rng(6)
    pos = rng.uniform(0, 10, (40, 2))
    q = rng.uniform(0, 1, 40)
    for model in ("sender", "both"):
        ex = exchange(neighbour_pairs(pos, 5.0), q, model, rng)
        assert not (ex.ack & ~ex.heartbeat).any()
        for i in range(40):
            sent_and_received = int((ex.heartbeat & (ex.sender == i)).sum())
            assert ex.acks_received[i] <= sent_and_received
            assert ex.acks_received[i] <= ex.heard[i]
            assert ex.acks_received[i] == int((ex.ack & (ex.sender == i)).sum())
        assert ex.messages_delivered == int(ex.heartbeat.sum() + ex.ack.sum())


def test_exchange_draws_a_fixed_number_of_uniforms():
    # 4 uniforms per unordered pair whatever the outcome, so the radio stream's position
    # depends only on the pair count
    pairs = disjoint_pairs(7)
    for q in (np.zeros(14), np.ones(14), np.full(14, 0.5)):
        a, b = np.random.default_rng(9), np.random.default_rng(9)
        exchange(pairs, q, "sender", a)
        b.random((2, 14))
        assert a.random() == b.random()


@pytest.mark.parametrize("rule", ["zero", "skip"])
def test_no_pairs_means_nobody_heard(rng, rule):
    ex = exchange(neighbour_pairs(np.array([[0.0, 0.0], [50.0, 50.0]]), 5.0), np.ones(2), "sender", rng, rule)
    assert ex.messages_delivered == 0
    assert (ex.obs_c == 0.0).all() if rule == "zero" else np.isnan(ex.obs_c).all()


def test_every_registered_loss_model_gives_probabilities():
    from swarmsim.loss_models import LOSS_MODELS

    assert list(LOSS_MODELS) == ["sender", "both"]
    q_from, q_to = np.array([0.0, 0.5, 1.0, 0.3]), np.array([1.0, 0.5, 0.2, 0.0])
    for name, model in LOSS_MODELS.items():
        p = delivery_probabilities(q_from, q_to, name)
        assert model.name == name and model.label
        assert np.all((p >= 0) & (p <= 1)) and np.all(p <= q_from)
    with pytest.raises(ValueError, match="unknown loss model 'air'"):
        delivery_probabilities(q_from, q_to, "air")


def test_neighbour_search_gives_the_pairs_of_neighbour_pairs_as_robots_move():
    """The candidate list (rebuilt once a robot moved half its skin) never misses a pair:
    the same pairs, order and distances as a fresh search, step after step."""
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 40, (120, 2))
    search = NeighbourSearch(5.0, skin=2.0)
    for step in range(200):
        got, want = search.pairs(pos), neighbour_pairs(pos, 5.0)
        assert np.array_equal(got.i, want.i) and np.array_equal(got.j, want.j)
        assert np.array_equal(got.distance, want.distance)
        speed = 2.5 if step % 50 == 0 else 0.3  # now and then a jump past the skin
        pos = pos + rng.uniform(-speed, speed, pos.shape)
    assert 1 < search.rebuilds < 200
    assert len(search.pairs(pos[:1])) == 0  # another swarm size: rebuilt


def _glibc() -> tuple[int, ...]:
    import platform

    name, version = platform.libc_ver()
    return tuple(int(part) for part in version.split(".")[:2]) if name == "glibc" and version else ()


@pytest.mark.skipif(_glibc() < (2, 35), reason="the algorithm is glibc's since 2.35 (another libm may round otherwise)")
def test_the_inlined_hypot_is_the_library_call():
    """kernels/radio.hypot (glibc's algorithm, inlined) gives math.hypot's bits: random operands of
    every scale and sign, equal and near-equal ones, and the special values (the library call's path)."""
    import math

    from swarmsim.kernels import radio as kradio

    gen = np.random.default_rng(11)
    n = 200_000
    scale = gen.choice([1e-300, 1e-9, 1e-3, 1.0, 1e3, 1e300], n)
    a = (gen.random(n) - 0.5) * scale
    b = np.concatenate([(gen.random(n // 2) - 0.5) * gen.choice([1e-310, 1e-2, 1.0, 1e200], n // 2),
                        a[n // 2:] * gen.choice([1.0, -1.0, 2.0, 0.5, 1e-17, 0.0, 1.0 + 2e-16], n - n // 2)])
    near = np.round(gen.random((2, n)) * 337, 3)  # position differences in an arena
    for x, y in ((a, b), (near[0] - near[1], gen.random(n) - 0.5), (gen.standard_normal(n), gen.standard_normal(n))):
        assert np.array_equal(kradio.hypots(x, y).view(np.int64), np.hypot(x, y).view(np.int64))
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1.7e308, 2.0 ** 511, 2.0 ** -511, 3.0])
    x, y = np.repeat(special, len(special)), np.tile(special, len(special))
    want = np.array([math.hypot(p, q) for p, q in zip(x, y, strict=True)])
    assert np.array_equal(kradio.hypots(x, y), want, equal_nan=True)
