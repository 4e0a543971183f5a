"""Mechanism diagnostics (docs/model.md): hand-computed cases and brute force over real runs.

That they draw no random number is proven by tests/test_reference_hashes.py: its hashes were
pinned before the diagnostics existed, and every step now computes them.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from swarmsim import Scenario, Simulation
from swarmsim.diagnostics import DIAGNOSTIC_FIELDS, Diagnostics, MapError, largest_component
from swarmsim.kernels.decision import DISSEMINATION
from swarmsim.outcomes import TRACE_COLUMNS
from swarmsim.overrides import get_dotted
from swarmsim.runcache import run_key
from swarmsim.world import cells_of, make_world, sample_maps_at


def edges(pairs):
    i = np.array([a for a, _ in pairs], dtype=np.intp)
    j = np.array([b for _, b in pairs], dtype=np.intp)
    return i, j


@pytest.mark.parametrize(
    ("count", "pairs", "largest"),
    [
        (0, [], 0),
        (1, [], 1),
        (5, [], 1),  # nobody in range of anybody: five components of one
        (5, [(0, 1), (1, 2), (2, 3), (3, 4)], 5),  # a chain
        (6, [(0, 1), (1, 2), (3, 4)], 3),  # {0, 1, 2}, {3, 4}, {5}
        (6, [(0, 5), (1, 4), (2, 3), (3, 4)], 4),  # {1, 2, 3, 4} joined through 3-4
        (4, [(0, 1), (0, 1), (1, 0)], 2),  # repeated edges change nothing
    ],
)
def test_largest_component_hand_cases(count, pairs, largest):
    assert largest_component(count, *edges(pairs)) == largest


def test_observe_hand_computed_step():
    # 4 robots in a 4x4 arena. Pairs in range: (0, 1), (1, 2): 4 ordered neighbours over
    # 4 robots = 1.0 per robot; components {0, 1, 2}, {3}: largest 3/4.
    # Robots 0 and 3 on denied cells; robots 2 and 3 in D:
    #   denied 2/4; in E (0, 1): 1 of 2 denied = 0.5; in D (2, 3): 1 of 2 = 0.5
    diag = Diagnostics(4, 4, np.array([0, 1, 2, 3]), np.array([0, 0, 0, 0]))
    step = diag.observe(*edges([(0, 1), (1, 2)]), np.array([True, False, False, True]),
                        np.array([False, False, True, True]))
    # robot 2 (in D) has one neighbour, robot 3 (in D) none: 1/2 in D; robots 0, 1 (E): 3/2
    assert step == {"mean_neighbours": 1.0, "mean_neighbours_e": 1.5, "mean_neighbours_d": 0.5,
                    "denied_fraction": 0.5, "denied_fraction_e": 0.5, "denied_fraction_d": 0.5,
                    "largest_cluster": 0.75}
    # a second step: nobody in range, nobody denied, all in E
    step = diag.observe(*edges([]), np.zeros(4, dtype=bool), np.zeros(4, dtype=bool))
    assert step["mean_neighbours"] == 0.0 and step["largest_cluster"] == 0.25
    assert math.isnan(step["denied_fraction_d"]) and math.isnan(step["mean_neighbours_d"])  # nobody in D
    diag.visit(np.array([0, 1, 3, 3]), np.array([1, 1, 3, 3]))
    # the run: 4 neighbours over 8 robot-steps, 3 over the 6 in E, 1 over the 2 in D; 2 denied
    # of 8; E: 1 denied of 6, D: 1 of 2; largest (3 + 1) / 8 robot-steps; cells visited: 4 at
    # the start + 3 new = 7 of 16
    assert diag.summary() == {"mean_neighbours": 0.5, "mean_neighbours_e": 0.5, "mean_neighbours_d": 0.5,
                              "denied_fraction": 0.25, "denied_fraction_e": 1 / 6, "denied_fraction_d": 0.5,
                              "largest_cluster": 0.5, "coverage": 7 / 16}



def test_observe_states_is_observe_of_the_robots_in_the_state(rng):
    by_flags, by_states = (Diagnostics(12, 8, np.zeros(12, dtype=np.int64), np.zeros(12, dtype=np.int64))
                           for _ in range(2))
    for _ in range(20):
        state = rng.integers(0, 2, 12).astype(np.int8)
        on_denied = rng.random(12) < 0.4
        pairs = [(a, b) for a in range(12) for b in range(a + 1, 12) if rng.random() < 0.15]
        want = by_flags.observe(*edges(pairs), on_denied, state == 1)
        got = by_states.observe_states(*edges(pairs), on_denied, state, 1)
        assert got.keys() == want.keys() and all(same(got[k], want[k]) for k in want)
    got, want = by_states.summary(), by_flags.summary()
    assert all(same(got[k], want[k]) for k in want) and by_states.steps == 20


def test_sample_and_observe_is_sample_maps_at_then_observe_states(rng):
    """One compiled call for the maps' samples and the step's counts: the two calls' arrays and values."""
    maps = make_world(Scenario(), np.random.default_rng(3))
    one, two = (Diagnostics(12, maps.quality.shape[0], np.zeros(12, dtype=np.int64), np.zeros(12, dtype=np.int64))
                for _ in range(2))
    for _ in range(20):
        positions = rng.uniform(0, maps.quality.shape[0], (12, 2))
        state = rng.integers(0, 2, 12).astype(np.int8)
        pairs = [(a, b) for a in range(12) for b in range(a + 1, 12) if rng.random() < 0.15]
        quality, features, on_denied = sample_maps_at(maps, positions)
        want = two.observe_states(*edges(pairs), on_denied, state, 1)
        got = one.sample_and_observe(maps, positions, *edges(pairs), state, 1)
        for a, b in zip(got[:3], (quality, features, on_denied), strict=True):
            np.testing.assert_array_equal(a, b)
        assert got[3].keys() == want.keys() and all(same(got[3][k], want[k]) for k in want)
        assert one.sample_and_observe(maps, positions, *edges(pairs), state, 1, False)[3] is None
        two.observe_states(*edges(pairs), on_denied, state, 1)
    got, want = one.summary(), two.summary()
    assert all(same(got[k], want[k]) for k in want)


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))

def test_summary_of_no_steps():
    diag = Diagnostics(3, 8, np.array([0, 1, 2]), np.array([0, 0, 0]))
    summary = diag.summary()
    assert summary["coverage"] == 3 / 64
    assert all(math.isnan(summary[k]) for k in DIAGNOSTIC_FIELDS if k != "coverage")


def test_fields_are_in_results_and_traces():
    assert set(DIAGNOSTIC_FIELDS) <= set(TRACE_COLUMNS)


def brute_force(sim: Simulation, steps: int) -> tuple[dict, list[dict]]:
    """Step ``sim`` and recompute every diagnostic from its snapshots with plain Python."""
    sc = sim.scenario
    n, size, radius = sc.swarm.count, sc.arena.size, sc.radio.range
    denied = sim.maps.denied
    visited = {tuple(c) for c in np.column_stack(cells_of(sim.positions, size)).tolist()}
    per_step, totals = [], {"pairs": 0, "robot_steps": 0, "denied": 0, "e": 0, "d": 0, "denied_e": 0,
                            "denied_d": 0, "largest": 0, "degree_d": 0}
    for _ in range(steps):
        snap = sim.snapshot()
        pos = snap.positions
        adjacency = {a: set() for a in range(n)}
        for a, b in itertools.combinations(range(n), 2):
            if math.dist(pos[a], pos[b]) <= radius:
                adjacency[a].add(b)
                adjacency[b].add(a)
        seen, largest = set(), 0
        for start in range(n):  # breadth-first components
            if start in seen:
                continue
            todo, size_c = [start], 0
            seen.add(start)
            while todo:
                a = todo.pop()
                size_c += 1
                for b in adjacency[a] - seen:
                    seen.add(b)
                    todo.append(b)
            largest = max(largest, size_c)
        on_denied = [bool(denied[min(int(p[0]), size - 1), min(int(p[1]), size - 1)]) for p in pos]
        in_d = [int(s) == DISSEMINATION for s in snap.state]
        e_count = in_d.count(False)
        den_e = sum(o and not d for o, d in zip(on_denied, in_d, strict=True))
        den_d = sum(o and d for o, d in zip(on_denied, in_d, strict=True))
        degree = sum(len(v) for v in adjacency.values())
        degree_d = sum(len(adjacency[a]) for a in range(n) if in_d[a])
        sim.step()
        visited |= {tuple(c) for c in np.column_stack(cells_of(sim.positions, size)).tolist()}
        per_step.append({
            "mean_neighbours": degree / n, "denied_fraction": sum(on_denied) / n,
            "mean_neighbours_e": (degree - degree_d) / e_count if e_count else math.nan,
            "mean_neighbours_d": degree_d / (n - e_count) if n - e_count else math.nan,
            "denied_fraction_e": den_e / e_count if e_count else math.nan,
            "denied_fraction_d": den_d / (n - e_count) if n - e_count else math.nan,
            "largest_cluster": largest / n, "coverage": len(visited) / size**2,
        })
        totals["pairs"] += degree
        totals["degree_d"] += degree_d
        totals["robot_steps"] += n
        totals["e"] += e_count
        totals["d"] += n - e_count
        totals["denied_e"] += den_e
        totals["denied_d"] += den_d
        totals["denied"] += sum(on_denied)
        totals["largest"] += largest
    run = {
        "mean_neighbours": totals["pairs"] / totals["robot_steps"],
        "mean_neighbours_e": (totals["pairs"] - totals["degree_d"]) / totals["e"],
        "mean_neighbours_d": totals["degree_d"] / totals["d"] if totals["d"] else math.nan,
        "denied_fraction": totals["denied"] / totals["robot_steps"],
        "denied_fraction_e": totals["denied_e"] / totals["e"],
        "denied_fraction_d": totals["denied_d"] / totals["d"] if totals["d"] else math.nan,
        "largest_cluster": totals["largest"] / totals["robot_steps"],
        "coverage": len(visited) / size**2,
    }
    return run, per_step


@pytest.mark.parametrize("layout", ["continuous", "distributed"])
def test_run_diagnostics_match_brute_force(make_scenario, layout):
    # a crowded 16x16 arena so that robots meet, clusters form and some stand on denied cells
    scenario = make_scenario({
        "arena.size": 16, "swarm.count": 14, "comms.layout": layout, "comms.patch_size": 3,
        "decision.explore_steps": 10, "decision.disseminate_steps": 20, "decision.strategy": "dmmd",
        "run.stop_at_consensus": False,
    })
    sim = Simulation(scenario, seed=3, record_trace=True)
    run, per_step = brute_force(sim, 120)
    result = sim.result()
    for key, value in run.items():
        assert getattr(result, key) == pytest.approx(value, nan_ok=True), key
    trace = sim.trace.as_arrays()
    for key in DIAGNOSTIC_FIELDS:
        np.testing.assert_allclose(trace[key], [row[key] for row in per_step], err_msg=key)
    # the case is not degenerate: robots met, clustered, and stood on denied cells in both states
    assert 0 < result.denied_fraction_e < 1 and 0 < result.denied_fraction_d < 1
    assert max(trace["largest_cluster"]) > 3 / 14 and min(trace["mean_neighbours"]) < max(trace["mean_neighbours"])


@pytest.mark.parametrize("every, most", [(0, 36), (1, 36), (7, 36), (7, 3)])
def test_map_error_is_sampled_every_k_steps_and_never_at_zero(make_scenario, every, most):
    flat = {"arena.size": 16, "swarm.count": 8, "run.stop_at_consensus": False, "run.max_steps": 30}
    default = Simulation(make_scenario(flat), seed=2, record_trace=True)
    sim = Simulation(make_scenario({**flat, "run.map_error_every": every, "run.map_error_robots": most}), seed=2,
                     record_trace=True)
    for run in (default, sim):
        run.run()
    sampled = np.flatnonzero(~np.isnan(sim.trace.as_arrays()["map_error"]))  # row r: the step after t = r
    assert list(sampled) == ([] if every == 0 else list(range(0, 30, every)))
    assert math.isnan(sim.result().map_error) == (every == 0)
    # RB never reads the map: the trajectory is the same whatever the sampling
    assert sim.trajectory_hash == default.trajectory_hash


@pytest.mark.parametrize("key, default_value, value", [("map_error_every", 10, 0), ("map_error_robots", 36, 5)])
def test_map_error_keys_are_listed_only_when_set(make_scenario, key, default_value, value):
    # the keys came after stored scenarios (results, run caches) that lack them: their defaults leave them valid
    default, other = make_scenario({}), make_scenario({f"run.{key}": value})
    assert key not in default.to_dict()["run"] and other.to_dict()["run"][key] == value
    assert get_dotted(default.to_dict(), f"run.{key}") == default_value
    assert make_scenario({f"run.{key}": default_value}) == default
    assert run_key(default.to_dict(), 0, 0) != run_key(other.to_dict(), 0, 0)


@pytest.mark.parametrize("count, most, robots", [(8, 3, [0, 4, 7]), (8, 8, list(range(8))), (5, 36, list(range(5))),
                                                 (10, 4, [0, 3, 6, 9]), (7, 1, [0])])
def test_map_error_samples_at_most_most_robots_evenly_spread(count, most, robots):
    assert MapError(10, count, most).robots.tolist() == robots


def test_map_error_of_a_subset_is_the_mean_over_those_robots_alone(make_scenario):
    # 8 robots, 3 sampled (ids 0, 4 and 7): each sample is the mean of their own |clip(mean) - q_c|
    flat = {"arena.size": 16, "swarm.count": 8, "run.stop_at_consensus": False, "run.map_error_every": 1,
            "run.map_error_robots": 3, "decision.strategy": "dmmd"}
    sim = Simulation(make_scenario(flat), seed=4, record_trace=True)
    expected = []
    for _ in range(25):
        pos = sim.positions
        ix, iy = cells_of(pos, 16)
        q = sim.quality_map[ix, iy]
        mean = np.array([sim.predict_mean_map([r], pos[r][None])[0, 0] for r in (0, 4, 7)])
        expected.append(np.abs(np.clip(mean, 0, 1) - q[[0, 4, 7]]).mean())
        sim.step()
    np.testing.assert_allclose(sim.trace.as_arrays()["map_error"], expected, rtol=0, atol=1e-12)
    assert sim.result().map_error == pytest.approx(np.mean(expected), abs=1e-12)
    assert len(set(np.round(expected, 9))) > 5  # the maps learn: not a constant


def test_visiting_positions_marks_their_cells(rng):
    size = 16
    positions = rng.uniform(-1, size + 1, (100, 2))
    a, b = Diagnostics(3, size, *cells_of(positions[:3], size)), Diagnostics(3, size, *cells_of(positions[:3], size))
    a.visit(*cells_of(positions, size))
    b.visit_at(positions)
    np.testing.assert_array_equal(a.visited, b.visited)


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 36, 128, 129, 1000])
def test_map_error_samples_are_numpys_figures(rng, n):
    """observe's error is |clip(mean, 0, 1) - truth| and its mean numpy's, bit for bit (NaN and -0 included)."""
    mean = rng.normal(0.5, 0.6, n)
    mean[rng.random(n) < 0.05] = -0.0
    mean[rng.random(n) < 0.02] = np.nan
    truth = np.where(rng.random(n) < 0.2, 0.0, rng.random(n))
    err = np.abs(np.clip(mean, 0.0, 1.0) - truth)
    error = MapError(1, max(n, 1), max(n, 1))
    got = error.observe(mean, truth)
    want = float(err.mean()) if n else float("nan")
    assert got == want or (math.isnan(got) and math.isnan(want))
    assert error._sum == float(err.sum()) or (math.isnan(error._sum) and math.isnan(float(err.sum())))


def test_packed_maps_sample_as_the_maps(rng):
    """kernels/diagnostics.sample_packed_and_count (the maps packed once) gives the values and counts of
    the maps sampled (world.sample_maps_at) and then counted (count_step), features of either sign and
    denied cells included; a new maps object is packed anew."""
    from swarmsim.kernels import diagnostics as kdiag
    from swarmsim.world import WorldMaps, sample_maps_at

    size, n = 20, 50
    quality = rng.random((size, size))
    quality[rng.random((size, size)) < 0.2] = 0.0
    features = rng.integers(-128, 128, (size, size)).astype(np.int8)
    maps = WorldMaps(features=features, quality=quality, denied=quality == 0.0)
    positions = rng.uniform(-1.0, size + 1.0, (n, 2))  # off the grid too: clipped
    i, j = np.array([0, 1, 2, 7], dtype=np.int64), np.array([1, 5, 9, 8], dtype=np.int64)
    state = rng.integers(0, 2, n).astype(np.int8)
    counts, sums = np.zeros(5, np.int64), np.zeros(7, np.int64)
    want = sample_maps_at(maps, positions)
    kdiag.count_step(i, j, want[2], state, 1, counts, sums)
    packed_counts, packed_sums = np.zeros(5, np.int64), np.zeros(7, np.int64)
    got = kdiag.sample_packed_and_count(positions, kdiag.pack_maps(quality, features, maps.denied), i, j, state, 1,
                                        packed_counts, packed_sums)
    for a, b in zip(want, got, strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert np.array_equal(counts, packed_counts) and np.array_equal(sums, packed_sums)
    diag = Diagnostics(n, size, *cells_of(positions, size))
    assert np.array_equal(diag.sample_and_observe(maps, positions, i, j, state, 1)[0], want[0])
    other = WorldMaps(features=features, quality=1.0 - quality, denied=maps.denied)
    assert np.array_equal(diag.sample_and_observe(other, positions, i, j, state, 1)[0], 1.0 - want[0])


@pytest.mark.parametrize("count", [1, 3, 4, 36])
def test_a_steps_bytes_at_any_offset(rng, count):
    """kernels/diagnostics.write_step lays out positions, states and beliefs at aligned and unaligned offsets."""
    from swarmsim.kernels import diagnostics as kdiag

    positions = rng.random((count, 2))
    state, belief = rng.integers(0, 2, count).astype(np.int8), rng.integers(0, 2, count).astype(np.int8)
    want = positions.tobytes() + state.tobytes() + belief.tobytes()
    for at in (0, 1, 8, 13, 64):
        for size in (at + len(want), at + len(want) + 3, 1 << 12):
            buffer = np.zeros(size, np.uint8)
            kdiag.write_step(positions, state, belief, buffer, at)
            assert buffer[at:at + len(want)].tobytes() == want and not buffer[:at].any()
