"""Property tests (hypothesis) over random valid scenarios and step counts.

Each example builds a small random scenario (arena, counts, layout, strategy,
movement, loss model, GP and planner settings), runs it for a random number of
steps and checks the invariants of the state after every step: robots inside the
arena, overlapping each other or a wall by at most ``COLLISION_SLOP`` (for motion
within the physics contract of docs/model.md: ``2 * max_speed / substeps <= slop``),
every probability, q_c, obs_c, estimate
and planning reward in range, GP standard deviations in ``[0, sqrt(variance)]``,
stores within capacity, no NaN or infinity except the documented ones (obs_c
NaN = no observation; concentration NaN unless MFDM). The radio's bookkeeping is
checked against a set-based reading of the paper's eq. 1 with
:func:`swarmsim.radio.exchange` called directly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from planning_definition import area_rewards, candidates

from swarmsim.config import RobotConfig
from swarmsim.errors import ScenarioError
from swarmsim.kernels.decision import DISSEMINATION, EXPLORATION
from swarmsim.physics import COLLISION_SLOP
from swarmsim.radio import Neighbours, delivery_probabilities, exchange, neighbour_pairs
from swarmsim.scenario import scenario_from_dict
from swarmsim.simulation import Simulation

TOL = 1e-6  # floating-point slack
GEOM_TOL = 0.1 * COLLISION_SLOP  # pymunk's numerical excess over the slop at rest

DEFAULT_SUBSTEPS = RobotConfig.model_fields["substeps"].default  # "auto"
SIM_SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def scenarios(draw):
    """A random valid scenario dict, small enough to run a few dozen steps fast."""
    size = draw(st.integers(6, 20))
    radius = draw(st.sampled_from([0.3, 0.5, 0.8]))
    max_count = max(1, int(0.3 * ((size - 2 * radius) ** 2) / (math.pi * radius * radius)))
    count = draw(st.integers(1, min(14, max_count)))
    layout = draw(st.sampled_from(["continuous", "distributed", "uniform"]))
    comms = {"layout": layout, "edge_quality": draw(st.floats(0, 1)), "falloff": draw(st.floats(0.5, 10)),
             "patch_size": draw(st.integers(1, 5)), "patch_shape": draw(st.sampled_from(["square", "disc"]))}
    if layout != "uniform":
        comms["denied_ratio"] = draw(st.floats(0, 0.9))
    side = draw(st.integers(1, 3))
    # The physics contract (docs/model.md): a closing pair moves at most the slop per sub-step;
    # "auto" (the default) meets it for any speed, a fixed count only for slow enough robots.
    substeps = draw(st.sampled_from([DEFAULT_SUBSTEPS, 10, 40]))
    top = 2.0 if substeps == "auto" else min(1.0, COLLISION_SLOP * substeps / 2)
    max_speed = draw(st.floats(0.05, top))
    return {
        "arena": {"size": size},
        "swarm": {"count": count, "initial_belief": draw(st.sampled_from(["random", "balanced"])),
                  "initial_phase": draw(st.sampled_from(["random", "zero"]))},
        "robot": {"radius": radius, "max_speed": max_speed, "substeps": substeps,
                  "avoid_distance": draw(st.floats(0, 2.5)), "arrive_tolerance": draw(st.floats(0.1, 1.0))},
        "radio": {"range": draw(st.floats(0.5, 8)), "loss_model": draw(st.sampled_from(["sender", "both"]))},
        "features": {"fill_ratio": draw(st.floats(0, 1))},
        "comms": comms,
        "decision": {"strategy": draw(st.sampled_from(["dc", "dmmd", "mfdm", "dmvd"])),
                     "explore_steps": draw(st.integers(1, 8)), "disseminate_steps": draw(st.integers(1, 8))},
        "dmmd": {"tie": draw(st.sampled_from(["keep", "one"]))},
        "mfdm": {"memory": draw(st.integers(0, 20)), "lock_steps": draw(st.integers(1, 6)),
                 "lock_threshold": draw(st.floats(0.05, 0.45)), "concentration_rate": draw(st.floats(0.05, 1))},
        "gp": {"capacity": draw(st.integers(1, 15)), "nu": draw(st.sampled_from([0.5, 1.5, 2.5])),
               "length_scale": draw(st.floats(0.5, 10)), "variance": draw(st.floats(0.1, 4)),
               "noise": draw(st.floats(1e-4, 0.1))},
        "planner": {"movement": draw(st.sampled_from(["rb", "cag", "caco"])),
                    "window": draw(st.floats(2, 12)), "areas": side * side, "samples": draw(st.integers(1, 4)),
                    "include_centre": draw(st.booleans()),
                    "explore_reward": draw(st.sampled_from(["certainty", "uncertainty"])),
                    "replan_after": draw(st.integers(1, 40))},
        "run": {"max_steps": 1000, "stop_at_consensus": False},
    }


def _build(data):
    try:
        return scenario_from_dict(data)
    except ScenarioError:
        assume(False)  # a rare combination the schema rejects (e.g. too crowded): not a test case


def max_overlap(sim: Simulation) -> float:
    """The deepest overlap of two robot bodies (0 when none touch)."""
    r = sim.scenario.robot.radius
    if sim.count < 2:
        return 0.0
    close = neighbour_pairs(sim.positions, 2 * r)
    return float((2 * r - close.distance).max()) if len(close) else 0.0


def max_wall_excess(sim: Simulation) -> float:
    """How far any robot's body reaches past a wall (negative when none touches one)."""
    r, size, pos = sim.scenario.robot.radius, sim.scenario.arena.size, sim.positions
    return float(max((r - pos).max(), (pos - (size - r)).max()))


def check_state(sim: Simulation, last_belief: np.ndarray, last_locked: np.ndarray) -> None:
    """Assert every invariant of the current state of ``sim``."""
    sc = sim.scenario
    size, r, n = sc.arena.size, sc.robot.radius, sim.count
    snap = sim.snapshot()
    d = sim.decisions

    # Geometry: inside the arena, bodies not sinking into walls or each other.
    pos = snap.positions
    assert pos.shape == (n, 2) and np.all(np.isfinite(pos))
    assert np.all(pos >= 0) and np.all(pos <= size), "a robot's centre left the arena"
    assert max_wall_excess(sim) <= COLLISION_SLOP + GEOM_TOL, "a robot sank into a wall beyond the slop"
    assert max_overlap(sim) <= COLLISION_SLOP + GEOM_TOL, "two robots overlap beyond the slop"
    wp = snap.waypoints
    assert np.all(np.isfinite(wp)) and np.all(wp >= r - TOL) and np.all(wp <= size - r + TOL)

    # Decision state.
    assert set(np.unique(snap.state)) <= {EXPLORATION, DISSEMINATION}
    assert set(np.unique(snap.belief)) <= {0, 1}
    assert np.all((d.phase_t >= 0) & (d.phase_t <= d.phase_len)) and np.all(d.phase_len >= 1)
    assert np.all(d.samples_one >= 0) and np.all(d.samples_one <= d.samples_total)
    for name, a in (("estimate", snap.estimate), ("g", d.g), ("rho", d.rho), ("b_rho", d.b_rho)):
        assert np.all(np.isfinite(a)), f"{name} not finite"
        assert np.all((a >= 0) & (a <= 1)), f"{name} outside [0, 1]"
    assert 0 <= snap.fraction_one <= 1 and 0 <= snap.fraction_d <= 1
    obs = snap.obs_c
    assert not np.any(np.isinf(obs))
    seen = obs[~np.isnan(obs)]
    assert np.all((seen >= 0) & (seen <= 1)), "obs_c outside [0, 1]"
    if sc.decision.strategy == "mfdm":
        c = snap.concentration
        assert np.all(np.isfinite(c)) and np.all((c >= 0) & (c <= 1))
        # A locked robot never changes its belief again.
        assert np.all(snap.belief[last_locked] == last_belief[last_locked])
        assert np.all(snap.locked >= last_locked)
    else:
        assert np.all(np.isnan(snap.concentration)) and not snap.locked.any()

    # Radio bookkeeping of this step.
    assert snap.messages_delivered >= len(snap.links)
    assert snap.messages_delivered <= 2 * len(snap.links)
    if len(snap.links):
        assert np.all(snap.links[:, 0] != snap.links[:, 1])
    # Quality map.
    q = sim.maps.quality
    assert np.all(np.isfinite(q)) and np.all((q >= 0) & (q <= 1))

    # Observation stores.
    store = sim.store
    assert np.all((store.count >= 0) & (store.count <= sc.gp.capacity)), "store over capacity"
    used = np.arange(store.capacity)[None, :] < store.count[:, None]
    assert np.all((store.value[used] >= 0) & (store.value[used] <= 1))
    assert np.all(np.isfinite(store.pos[used])) and np.all((store.pos[used] >= 0) & (store.pos[used] <= size))
    assert np.all((store.time[used] >= 0) & (store.time[used] < max(sim.t, 1)))


def check_gp_and_rewards(sim: Simulation) -> None:
    """GP predictions finite, sigma in [0, sqrt(variance)], planning rewards per point in [0, 1]."""
    sc = sim.scenario
    robots = np.arange(sim.count)
    cand = candidates(sim.positions, sim.window_geometry, sc.arena.size, sc.planner.include_centre)
    k, a, s, _ = cand.points.shape
    mean, std = sim.gp.predict(sim.store, robots, cand.points.reshape(k, a * s, 2))
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(std)), "GP prediction not finite"
    sd_max = math.sqrt(sc.gp.variance)
    assert np.all(std >= 0) and np.all(std <= sd_max * (1 + 1e-9) + 1e-12), "GP std outside [0, sqrt(variance)]"
    mean, std = mean.reshape(k, a, s), std.reshape(k, a, s)
    valid_points = cand.point_valid.sum(axis=2)
    for exploring in (np.zeros(k, bool), np.ones(k, bool)):
        for reward in ("certainty", "uncertainty"):
            rewards = area_rewards(mean, std, cand.point_valid, exploring, reward, sc.gp.variance)
            assert np.all(np.isfinite(rewards))
            assert np.all(rewards >= -TOL) and np.all(rewards <= valid_points + TOL)
    # The D term alone: the clipped mean, one point at a time.
    one_point = np.ones((k, a, 1), bool)
    for p in range(s):
        d_term = area_rewards(mean[:, :, p:p + 1], std[:, :, p:p + 1], one_point, np.zeros(k, bool),
                              "certainty", sc.gp.variance)
        assert np.all((d_term >= 0) & (d_term <= 1))


@SIM_SETTINGS
@given(data=scenarios(), steps=st.integers(1, 40), seed=st.integers(0, 2**32 - 1))
def test_invariants_hold_at_every_step(data, steps, seed):
    sc = _build(data)
    sim = Simulation(sc, seed=seed)
    belief, locked = sim.decisions.belief.copy(), sim.decisions.locked.copy()
    check_state(sim, belief, locked)
    for _ in range(steps):
        sim.step()
        check_state(sim, belief, locked)
        belief, locked = sim.decisions.belief.copy(), sim.decisions.locked.copy()
    check_gp_and_rewards(sim)
    result = sim.result()
    assert result.steps_run == steps
    assert result.outcome in ("correct", "incorrect", "none")
    assert math.isfinite(result.estimate_error) and result.estimate_error >= 0
    assert 0 <= result.true_fill_ratio <= 1 and 0 <= result.locked_fraction <= 1


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=scenarios(), steps=st.integers(1, 25), seed=st.integers(0, 2**32 - 1))
def test_same_seed_same_run(data, steps, seed):
    """Two runs of one scenario and seed are identical, and reading the GP map does not change a run."""
    sc = _build(data)
    a, b = Simulation(sc, seed=seed), Simulation(sc, seed=seed)
    for _ in range(steps):
        a.step()
        b.predict_map([0], np.array([[1.0, 1.0]]))
        b.step()
    assert a.trajectory_hash == b.trajectory_hash
    np.testing.assert_array_equal(a.positions, b.positions)


# -- the radio directly -----------------------------------------------------------------------


@st.composite
def radio_cases(draw):
    n = draw(st.integers(0, 14))
    coords = st.floats(0, 10, allow_nan=False)
    pos = np.array(draw(st.lists(st.tuples(coords, coords), min_size=n, max_size=n)), dtype=float).reshape(n, 2)
    quality = np.array(draw(st.lists(st.sampled_from([0.0, 1.0]) | st.floats(0, 1), min_size=n, max_size=n)))
    return (pos, quality, draw(st.floats(0.1, 12)), draw(st.sampled_from(["sender", "both"])),
            draw(st.integers(0, 2**32)), draw(st.sampled_from(["zero", "skip"])))


@settings(max_examples=300, deadline=None)
@given(case=radio_cases())
def test_radio_exchange_bookkeeping(case):
    pos, quality, radius, loss, seed, rule = case
    n = len(pos)
    pairs = neighbour_pairs(pos, radius)
    rng = np.random.default_rng(seed)
    ex = exchange(pairs, quality, loss, rng, rule)
    m = len(pairs)

    # Exactly 4 m uniforms drawn, whatever happened.
    twin = np.random.default_rng(seed)
    twin.random((2, 2 * m))
    assert rng.bit_generator.state == twin.bit_generator.state

    # Ordered pairs are exactly the pairs in range, both ways, no self-pairs.
    within = {(i, j) for i in range(n) for j in range(n) if i != j and np.hypot(*(pos[i] - pos[j])) <= radius}
    ordered = list(zip(ex.sender.tolist(), ex.receiver.tolist(), strict=True))
    assert len(ordered) == len(set(ordered)) == 2 * m
    # k-d tree and the brute-force distance may disagree on exact-boundary ties only.
    assert set(ordered) <= within | {(j, i) for i, j in within} or all(
        abs(np.hypot(*(pos[i] - pos[j])) - radius) < 1e-9 for i, j in set(ordered) - within)

    # An ack only follows a delivered heartbeat; message totals add up.
    assert not np.any(ex.ack & ~ex.heartbeat)
    assert ex.messages_delivered == ex.heartbeats_delivered + ex.acks_delivered
    # Probabilities are probabilities; q = 0 and q = 1 are certain.
    p = delivery_probabilities(quality[ex.sender], quality[ex.receiver], loss)
    assert np.all((p >= 0) & (p <= 1))
    assert np.all(ex.heartbeat[p == 1.0]) and not np.any(ex.heartbeat[p == 0.0])

    # Set-based eq. 1 for every robot.
    for i in range(n):
        heartbeats_from = {s for s, r, hb in zip(ex.sender, ex.receiver, ex.heartbeat, strict=True) if r == i and hb}
        acks_from = {r for s, r, ack in zip(ex.sender, ex.receiver, ex.ack, strict=True) if s == i and ack}
        heard_mine = {r for s, r, hb in zip(ex.sender, ex.receiver, ex.heartbeat, strict=True) if s == i and hb}
        union = acks_from | heartbeats_from
        assert ex.acks_received[i] == len(acks_from)
        assert ex.heard[i] == len(union)
        # Acks received never exceed the heartbeats the other side received from i.
        assert ex.acks_received[i] <= len(heard_mine)
        assert acks_from <= heard_mine
        if union:
            assert ex.obs_c[i] == pytest.approx(len(acks_from) / len(union))
            assert 0 <= ex.obs_c[i] <= 1
        elif rule == "zero":
            assert ex.obs_c[i] == 0.0
        else:
            assert np.isnan(ex.obs_c[i])


@settings(max_examples=100, deadline=None)
@given(n=st.integers(2, 10), q=st.sampled_from([0.0, 1.0]), loss=st.sampled_from(["sender", "both"]),
       seed=st.integers(0, 2**32), rule=st.sampled_from(["zero", "skip"]))
def test_radio_extremes(n, q, loss, seed, rule):
    """q = 1 everywhere: every message arrives and obs_c = 1; q = 0: nothing arrives, and
    every robot records 0 (``zero``) or nothing (``skip``)."""
    pos = np.column_stack([np.arange(n) * 0.5, np.zeros(n)])
    ex = exchange(neighbour_pairs(pos, 100.0), np.full(n, q), loss, np.random.default_rng(seed), rule)
    if q == 1.0:
        assert ex.heartbeat.all() and ex.ack.all()
        np.testing.assert_array_equal(ex.obs_c, np.ones(n))
    else:
        assert not ex.heartbeat.any() and ex.messages_delivered == 0
        assert np.all(ex.obs_c == 0.0) if rule == "zero" else np.all(np.isnan(ex.obs_c))


@pytest.mark.parametrize("rule", ["zero", "skip"])
def test_radio_no_pairs(rule):
    empty = np.empty(0, dtype=np.intp)
    ex = exchange(Neighbours(empty, empty, np.empty(0)), np.ones(3), "sender", np.random.default_rng(0), rule)
    assert ex.messages_delivered == 0
    assert np.all(ex.obs_c == 0.0) if rule == "zero" else np.all(np.isnan(ex.obs_c))
