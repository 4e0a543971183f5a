"""Simulation: determinism, snapshots, predict_map, stopping, and end-to-end runs (issue 3)."""

from __future__ import annotations

import hashlib
import re

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from swarmsim import Simulation
from swarmsim.decision import BeliefSet
from swarmsim.kernels import diagnostics as kdiag
from swarmsim.outcomes import TRACE_COLUMNS, TrajectoryHash
from swarmsim.rng import STREAMS, Streams, replicate_seed

pytestmark = pytest.mark.usefixtures("one_blas_thread")


def hash_after(scenario, seed, steps: int, each=None) -> str:
    sim = Simulation(scenario, seed=seed)
    for _ in range(steps):
        sim.step()
        if each is not None:
            each(sim)
    return sim.trajectory_hash


# -- determinism ------------------------------------------------------------------------------


@pytest.mark.parametrize("movement", ["rb", "caco"])
def test_same_seed_same_run(make_scenario, movement):
    scenario = make_scenario({"planner.movement": movement})
    a, b = Simulation(scenario, seed=5), Simulation(scenario, seed=5)
    for _ in range(60):
        a.step()
        b.step()
    assert a.trajectory_hash == b.trajectory_hash
    sa, sb = a.snapshot(), b.snapshot()
    assert np.array_equal(sa.positions, sb.positions)
    assert np.array_equal(sa.belief, sb.belief)
    assert np.array_equal(sa.estimate, sb.estimate)
    assert a.result() == b.result()


def test_different_seeds_differ(make_scenario):
    scenario = make_scenario()
    hashes = {hash_after(scenario, seed, 30) for seed in range(4)}
    assert len(hashes) == 4
    assert not np.array_equal(Simulation(scenario, seed=1).maps.features, Simulation(scenario, seed=2).maps.features)


def test_hash_covers_every_step(make_scenario):
    scenario = make_scenario()
    sim = Simulation(scenario, seed=3)
    seen = {sim.trajectory_hash}
    for _ in range(10):
        sim.step()
        seen.add(sim.trajectory_hash)
    assert len(seen) == 11
    assert all(re.fullmatch("[0-9a-f]{64}", h) for h in seen)  # sha256, hex


def test_hash_is_its_sha256_chain_however_its_steps_are_written(make_scenario):
    """The digest is sha256(previous || positions || states || beliefs) per step, whether a step
    is added by update() or written by Diagnostics.visit_and_record, across buffer refills."""
    scenario = make_scenario({"swarm.count": 300, "arena.size": 64})
    sim = Simulation(scenario, seed=3)
    want = bytes(32)
    want = hashlib.sha256(want + sim.positions.tobytes() + sim.decisions.state.tobytes()
                          + sim.decisions.belief.tobytes()).digest()
    by_update = TrajectoryHash()
    by_update.update(sim.positions, sim.decisions.state, sim.decisions.belief)
    for t in range(30):  # 5.4 kB a step: the 64 kB buffer chains along the way
        sim.step()
        d = sim.decisions
        want = hashlib.sha256(want + sim.positions.tobytes() + d.state.tobytes() + d.belief.tobytes()).digest()
        by_update.update(sim.positions, d.state, d.belief)
        if t % 7 == 0:
            assert sim.trajectory_hash == want.hex() == by_update.hexdigest()
    assert sim.trajectory_hash == want.hex() == by_update.hexdigest()
    visited = sim.diagnostics.visited.copy()
    kdiag.mark_at(sim.positions, visited)
    assert np.array_equal(visited, sim.diagnostics.visited)  # the last positions' cells are marked


def test_seed_none_takes_the_scenario_seed(make_scenario):
    scenario = make_scenario({"run.seed": 17})
    assert hash_after(scenario, None, 20) == hash_after(scenario, 17, 20)
    assert Simulation(scenario).seed == 17


def test_seed_sequence_seeds(make_scenario):
    scenario = make_scenario()
    a = hash_after(scenario, replicate_seed(9, 2), 20)
    assert a == hash_after(scenario, replicate_seed(9, 2), 20)
    assert a != hash_after(scenario, replicate_seed(9, 3), 20)
    assert a == hash_after(scenario, np.random.SeedSequence(9).spawn(4)[2], 20)


def test_named_streams_keep_the_world_when_the_planner_changes(make_scenario):
    # the maps, start positions and beliefs come from their own streams
    rb = Simulation(make_scenario({"planner.movement": "rb"}), seed=6)
    caco = Simulation(make_scenario({"planner.movement": "caco", "decision.strategy": "mfdm"}), seed=6)
    assert np.array_equal(rb.maps.quality, caco.maps.quality)
    assert np.array_equal(rb.maps.features, caco.maps.features)
    assert np.array_equal(rb.positions, caco.positions)
    assert np.array_equal(rb.decisions.belief, caco.decisions.belief)
    assert np.array_equal(rb.decisions.phase_t, caco.decisions.phase_t)


@pytest.mark.parametrize("backend", ["batched", "sklearn"])
def test_a_simulation_leaves_the_thread_limits_as_it_found_them(make_scenario, backend):
    scenario = make_scenario({"planner.movement": "caco", "gp.backend": backend})
    Simulation(scenario, seed=1)  # every library loaded (scikit-learn brings OpenMP)
    with threadpool_limits(limits=2):  # not the one thread of the command line (and of this module)
        before = threadpool_info()
        sim = Simulation(scenario, seed=2)
        sim.run(max_steps=5)
        sim.predict_map([0, 1], np.array([[1.0, 1.0], [3.0, 2.0]]))
        assert threadpool_info() == before


def test_streams_refuse_an_unknown_name():
    streams = Streams(3)
    assert all(isinstance(getattr(streams, name), np.random.Generator) for name in STREAMS)
    with pytest.raises(AttributeError, match="no random stream named 'planer'; the streams are maps, "):
        _ = streams.planer


@pytest.mark.parametrize(("movement", "strategy", "empty"), [("caco", "dmmd", "zero"), ("cag", "dc", "skip"),
                                                           ("rb", "mfdm", "zero")])
def test_kernels_drawing_or_python_drawing_is_the_same_run(monkeypatch, make_scenario, movement, strategy, empty):
    """Where a stream cannot be aliased (rng.state_words gives None) every draw is made in Python:
    the same run, and every stream ends in the same state."""
    scenario = make_scenario({"planner.movement": movement, "decision.strategy": strategy,
                              "radio.empty_observation": empty, "run.stop_at_consensus": False})
    drawing = Simulation(scenario, seed=4)
    assert all(words is not None for words in drawing._words) and drawing._choice_rule is not None
    monkeypatch.setattr("swarmsim.rng.state_words", lambda generator: None)
    python = Simulation(scenario, seed=4)
    assert python._words == (None, None, None)
    drawing.run(max_steps=120)
    python.run(max_steps=120)
    assert drawing.trajectory_hash == python.trajectory_hash
    for name in STREAMS:
        assert getattr(drawing.streams, name).bit_generator.state == getattr(python.streams, name).bit_generator.state


# -- reading the run --------------------------------------------------------------------------


def test_snapshot_arrays_are_read_only_copies(make_scenario):
    sim = Simulation(make_scenario({"decision.strategy": "mfdm"}), seed=2)
    for _ in range(5):
        sim.step()
    snap = sim.snapshot()
    arrays = ["positions", "waypoints", "state", "belief", "locked", "concentration", "estimate", "obs_c", "store_count", "links"]
    for name in arrays:
        array = getattr(snap, name)
        assert isinstance(array, np.ndarray)
        assert not array.flags.writeable, name
        with pytest.raises(ValueError):
            array[...] = 0
    before = snap.positions.copy()
    for _ in range(5):
        sim.step()
    assert np.array_equal(snap.positions, before)  # a copy: the run moved on, the snapshot did not
    assert not np.array_equal(sim.positions, before)
    assert snap.t == 5 and sim.snapshot().t == 10
    sim.positions[0] = -1.0  # the simulation's own arrays are not the snapshot's
    assert snap.positions[0, 0] != -1.0


def test_snapshot_while_running(make_scenario):
    sim = Simulation(make_scenario(), seed=2)
    sim.step()
    snap = sim.snapshot()
    assert snap.outcome is None and not snap.done
    assert 0.0 <= snap.fraction_one <= 1.0 and 0.0 <= snap.fraction_d <= 1.0
    assert snap.links.shape[1] == 2
    assert snap.fraction_one == pytest.approx(snap.belief.mean())


@pytest.mark.parametrize("backend", ["batched", "sklearn"])
def test_predict_map_does_not_change_the_run(make_scenario, backend):
    scenario = make_scenario({"planner.movement": "cag", "gp.backend": backend, "arena.size": 24, "swarm.count": 10})
    points = np.random.default_rng(0).uniform(0, 24, (50, 2))
    calls = []

    def look(sim):
        if sim.t % 7 == 0:
            mean, std = sim.predict_map(np.arange(sim.count), points)
            calls.append(mean.shape)
            assert mean.shape == std.shape == (sim.count, 50)
            assert np.all(std >= 0) and np.all(std <= np.sqrt(scenario.gp.variance) + 1e-9)
            assert np.allclose(sim.predict_mean_map(np.arange(sim.count), points), mean, rtol=0, atol=1e-12)

    assert hash_after(scenario, 4, 100, each=look) == hash_after(scenario, 4, 100)
    assert len(calls) == 14  # t = 7, 14, ..., 98


def test_predict_map_single_robot_and_observations(make_scenario):
    sim = Simulation(make_scenario({"planner.movement": "rb"}), seed=1)
    for _ in range(40):
        sim.step()
    mean, std = sim.predict_map(3, np.array([[10.0, 10.0], [20.0, 20.0]]))
    assert mean.shape == (1, 2)
    pos, value, time = sim.observations(3)
    assert len(pos) == sim.store.count[3] == len(value) == len(time)
    assert np.all((value >= 0) & (value <= 1))
    assert np.all(np.diff(time) >= 0)


# -- stopping ---------------------------------------------------------------------------------


def test_stop_at_consensus_false_runs_to_max_steps(make_scenario):
    # r_c = 0, DC, seed 10 reaches consensus well within 3000 steps (DC at r_c = 0 converged
    # in 337-1070 steps on seeds 0-29); with stop false the same run goes on to max_steps.
    go_on = make_scenario({"comms.layout": "uniform", "run.max_steps": 3000, "run.stop_at_consensus": False})
    sim = Simulation(go_on, seed=10)
    result = sim.run()
    assert result.steps_run == 3000
    assert result.consensus_step is not None and result.consensus_step < 3000
    assert result.consensus_belief == 1 and result.outcome == "correct"
    assert sim.done and sim.snapshot().done
    stop = Simulation(make_scenario({"comms.layout": "uniform", "run.max_steps": 3000}), seed=10).run()
    assert stop.steps_run == stop.consensus_step == result.consensus_step


def test_consensus_at_the_start(make_scenario):
    # one robot agrees with itself at t = 0
    sim = Simulation(make_scenario({"swarm.count": 1, "arena.size": 8}), seed=0)
    assert sim.done and sim.consensus_step == 0
    assert sim.run().steps_run == 0
    sim = Simulation(make_scenario({"swarm.count": 1, "arena.size": 8, "run.stop_at_consensus": False, "run.max_steps": 25}), seed=0)
    assert sim.run().steps_run == 25


def test_no_consensus_by_max_steps(make_scenario):
    sim = Simulation(make_scenario({"run.max_steps": 40}), seed=0)
    result = sim.run()
    assert result.steps_run == 40
    assert result.outcome == "none" and result.consensus_step is None and result.consensus_belief is None
    assert not result.correct


def test_run_max_steps_argument_and_stepping_past_done(make_scenario):
    sim = Simulation(make_scenario({"run.max_steps": 30}), seed=0)
    sim.run(max_steps=10)
    assert sim.t == 10 and not sim.done
    sim.run()
    assert sim.t == 30 and sim.done
    sim.step()  # allowed: the caller decides when to stop
    assert sim.t == 31


def test_result_fields(make_scenario):
    sim = Simulation(make_scenario({"run.max_steps": 200}), seed=3)
    result = sim.run()
    truth = sim.maps.true_fill_ratio
    assert result.true_fill_ratio == truth == 2662 / 4096
    # estimate_error = median over robots of |estimate - r_f| / r_f
    assert result.estimate_error == pytest.approx(np.median(np.abs(sim.decisions.estimate - truth) / truth))
    assert result.mean_estimate == pytest.approx(sim.decisions.estimate.mean())
    assert result.seed == 3
    assert result.messages_delivered > 0


def test_trace(make_scenario):
    sim = Simulation(make_scenario({"run.max_steps": 50}), seed=1, record_trace=True)
    sim.run()
    columns = sim.trace.as_arrays()
    assert tuple(columns) == TRACE_COLUMNS
    assert len(sim.trace) == 50
    assert columns["t"].tolist() == list(range(1, 51))
    assert np.all((columns["fraction_one"] >= 0) & (columns["fraction_one"] <= 1))
    assert np.all(columns["messages_delivered"] >= 0)
    assert Simulation(make_scenario(), seed=1).trace is None


def test_positions_stay_in_the_arena_during_a_run(make_scenario):
    sim = Simulation(make_scenario({"planner.movement": "rb", "run.max_steps": 300}), seed=2)
    low = high = 32.0
    while not sim.done:
        sim.step()
        low, high = min(low, sim.positions.min()), max(high, sim.positions.max())
    assert low >= 0.0 and high <= 64.0


# -- end to end: r_c = 0, r_f = 0.65 (issue 3) -----------------------------------------------
#
# Measured by hand before writing these tests (comms.layout uniform, r_f 0.65, 36 robots,
# movement rb, t_max 9000):
#   DC    seeds 0-29: 30/30 correct, consensus at steps 337-1070
#   DMMD  seeds 0-39: 34/40 correct, 6 incorrect (seeds 0, 9, 19, 30, 37, 39), all reach consensus
#   MFDM  seeds 0-39: 40/40 correct, consensus at steps 140-579 (mfdm.vote: estimate, the default)
#   MFDM  seeds 0-39 with mfdm.vote: belief: 23 correct, 15 incorrect, 2 no consensus
# Under mfdm.vote: belief MFDM is a fair coin: its belief changes only by the majority of
# neighbours' beliefs, and its modulation g = max(rho_1, rho_0) does not depend on the belief,
# so nothing links the feature samples to the beliefs (docs/model.md). The tests assert what
# the model does, over seeds 0-5.

SEEDS = range(6)
_RUNS: dict[tuple, list] = {}


def outcomes(make_scenario, strategy: str, **extra):
    key = (strategy, *sorted(extra.items()))
    if key not in _RUNS:
        scenario = make_scenario({
            "comms.layout": "uniform", "features.fill_ratio": 0.65, "decision.strategy": strategy,
            "planner.movement": "rb", **extra,
        })
        assert scenario.comms.denied_ratio == 0.0 and scenario.run.max_steps == 9000
        runs = []
        for seed in SEEDS:
            sim = Simulation(scenario, seed=seed)
            assert np.all(sim.maps.quality == 1.0) and sim.maps.dominant_feature == 1
            runs.append(sim.run())
        _RUNS[key] = runs
    return _RUNS[key]


def test_dc_reaches_correct_consensus_without_denied_areas(make_scenario):
    runs = outcomes(make_scenario, "dc")
    assert all(r.consensus_step is not None and r.consensus_step <= 9000 for r in runs)
    assert sum(r.outcome == "correct" and r.consensus_belief == 1 for r in runs) >= 5


@pytest.mark.slow
def test_dmmd_mostly_reaches_correct_consensus_without_denied_areas(make_scenario):
    # measured rate 85 %: P(at least 4 of 6 | 0.85) = 0.95
    runs = outcomes(make_scenario, "dmmd")
    assert all(r.consensus_step is not None for r in runs)
    assert sum(r.outcome == "correct" for r in runs) >= 4


def test_mfdm_reaches_correct_consensus_without_denied_areas(make_scenario):
    # measured 40/40 correct over seeds 0-39 (mfdm.vote: estimate)
    runs = outcomes(make_scenario, "mfdm")
    assert all(r.outcome == "correct" for r in runs)


@pytest.mark.slow
def test_mfdm_voting_with_beliefs_reaches_a_consensus_without_denied_areas(make_scenario):
    # measured: 38 of 40 runs reach a consensus (on either feature) within t_max
    runs = outcomes(make_scenario, "mfdm", **{"mfdm.vote": "belief"})
    assert sum(r.consensus_step is not None for r in runs) >= 4


@pytest.mark.xfail(
    strict=True,
    reason="under mfdm.vote: belief nothing links samples to beliefs: correct in 23 of 40 seeds",
)
def test_mfdm_voting_with_beliefs_is_not_reliably_correct(make_scenario):
    runs = outcomes(make_scenario, "mfdm", **{"mfdm.vote": "belief"})
    assert sum(r.outcome == "correct" for r in runs) >= 5

# -- radio.empty_observation in a run ---------------------------------------------------------


@pytest.mark.parametrize(("rule", "stored"), [("zero", 10), ("skip", 0)])
def test_a_lone_robot_records_zero_or_nothing(make_scenario, rule, stored):
    # one robot, nobody to hear or answer it: under 'zero' it stores obs_c = 0 at its position
    # every step (10 steps: 10 observations, all 0); under 'skip' it stores nothing
    sim = Simulation(make_scenario({"swarm.count": 1, "radio.empty_observation": rule}), seed=0)
    for _ in range(10):
        sim.step()
    positions, values, times = sim.observations(0)
    assert len(values) == stored == sim.snapshot().store_count[0]
    assert (values == 0.0).all() and times.tolist() == list(range(stored))
    assert (sim.snapshot().obs_c == 0.0).all() if rule == "zero" else np.isnan(sim.snapshot().obs_c).all()


@pytest.mark.parametrize(("movement", "every"), [("rb", 10), ("caco", 3), ("rb", 0)])
def test_one_call_senses_at_once_or_call_by_call_are_the_same_run(make_scenario, movement, every):
    """Simulation._act (senses, decisions, plans and steering in one call: RB's planner and DMMD's
    rule), Radio.sense (neighbours, maps, counts, exchange and the store's log in one call, where the
    candidates hold) and the calls one by one, the map error sampled before them on its steps: the
    same run, trace and streams. B starts with one slot, so that a full B hands the one call's decisions back to the hooks."""
    scenario = make_scenario({"planner.movement": movement, "decision.strategy": "dmmd", "run.stop_at_consensus": False,
                              "run.map_error_every": every})
    sims = {way: Simulation(scenario, seed=6, record_trace=True) for way in ("act", "sense", "apart")}
    assert all(sim._acts and sim._at_once for sim in sims.values())
    sims["sense"]._acts = False
    sims["apart"]._acts = sims["apart"]._at_once = False
    calls = {"act": [], "sense": []}

    def counting(way, call):
        def counted(*args):
            out = call(*args)
            calls[way].append(out is not None)
            return out
        return counted

    sims["act"]._act = counting("act", sims["act"]._act)
    sims["sense"].radio.sense = counting("sense", sims["sense"].radio.sense)
    full = []
    resume = sims["act"].loop.resume
    sims["act"].loop.resume = lambda *args: full.append(args[5]) or resume(*args)
    for sim in sims.values():
        sim.decisions.beliefs = BeliefSet(sim.count, slots=1)
        sim.run(max_steps=60)
    if movement == "rb":  # every step in one call (the map error's too), and some of them handed back at a full B
        assert calls["act"] == [True] * 60 and full
    else:  # CA-Co plans with the GP's rewards: never in one call
        assert calls["act"] == [False] * 60
    assert sum(calls["sense"]) > 10 and not all(calls["sense"])  # mostly at once; the rebuilds apart
    for way in ("act", "sense"):
        sim, apart = sims[way], sims["apart"]
        assert sim.trajectory_hash == apart.trajectory_hash
        assert repr(sim.result()) == repr(apart.result())  # (NaN fields compare equal by their text)
        ours, others = sim.trace.as_arrays(), apart.trace.as_arrays()
        assert ours.keys() == others.keys()
        assert all(np.array_equal(ours[k], others[k], equal_nan=ours[k].dtype.kind == "f") for k in ours)
        for name in STREAMS:
            assert getattr(sim.streams, name).bit_generator.state == getattr(apart.streams, name).bit_generator.state


def test_the_hooks_see_the_steps_own_radio_outcome(make_scenario):
    """A strategy's hooks run after the exchange: sim.messages_delivered, sim.links and sim.obs_c
    are this step's by then (as the step's trace row records them), not the step before's."""
    sim = Simulation(make_scenario({"decision.strategy": "dmmd", "planner.movement": "rb"}), seed=3, record_trace=True)
    seen = []
    after_step = sim.strategy.after_step
    sim.strategy.after_step = lambda d, t: seen.append((sim.messages_delivered, len(sim.links))) or after_step(d, t)
    sim.run(max_steps=20)
    trace = sim.trace.as_arrays()
    assert [m for m, _ in seen] == list(trace["messages_delivered"]) and any(m for m, _ in seen)
    assert all(links <= messages for messages, links in seen)  # heartbeats delivered are messages too
