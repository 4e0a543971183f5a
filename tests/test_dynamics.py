"""Dynamic communication maps (docs/model.md, "Dynamic maps"): exact counts, hand-computed
drift and grow cases, the region staying whole, determinism, and how a run sees the map."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from swarmsim import Simulation
from swarmsim.dynamics import DYNAMICS, make_dynamics
from swarmsim.dynamics.base import MapDynamics
from swarmsim.dynamics.drift import Drift, reflect_position, whole_cells
from swarmsim.dynamics.grow import Grow, grow_ratio
from swarmsim.layouts.continuous import _REMOVABLE, continuous_mask, grow_region, shrink_region
from swarmsim.layouts.distributed import add_patches, remove_patches
from swarmsim.world import quality_from_mask

pytestmark = pytest.mark.usefixtures("one_blas_thread")

FOUR = ndimage.generate_binary_structure(2, 1)


def _components(mask: np.ndarray) -> int:
    return int(ndimage.label(mask, structure=FOUR)[1])


def _changes(dyn, steps: int, rng) -> list[tuple[int, np.ndarray, np.ndarray]]:
    out = []
    for t in range(1, steps + 1):
        new = dyn.change(t, rng)
        if new is not None:
            out.append((t, *new))
    return out


def test_registry():
    # the kinds of dynamics.kind, in the order its error message lists them
    assert list(DYNAMICS) == ["static", "drift", "grow", "redraw", "schedule"]
    for name, cls in DYNAMICS.items():
        assert issubclass(cls, MapDynamics) and cls.name == name


# -- hand-computed cases ----------------------------------------------------------------------


@pytest.mark.parametrize(("offset", "whole"), [(0.0, 0), (0.99, 0), (1.0, 1), (0.07 * 100, 7), (0.29 * 100, 29),
                                               (-0.5, 0), (-1.0, -1), (-2.7, -2)])
def test_whole_cells_rounds_toward_zero_absorbing_float_error(offset, whole):
    assert whole_cells(offset) == whole


def test_reflect_position_bounces_between_the_ends():
    assert [reflect_position(k, 3) for k in range(10)] == [0, 1, 2, 3, 2, 1, 0, 1, 2, 3]
    assert [reflect_position(k, 3) for k in (-1, -2, -4)] == [1, 2, 2]
    assert reflect_position(5, 0) == 0


def _drift(make_scenario, mask, velocity, edges):
    sc = make_scenario({"arena.size": mask.shape[0], "swarm.count": 1, "dynamics.kind": "drift",
                        "dynamics.velocity": list(velocity), "dynamics.edges": edges})
    return Drift(sc, mask)


def test_drift_wraps_a_tiny_mask_by_whole_cells(make_scenario):
    mask = np.zeros((4, 4), dtype=bool)
    mask[0, 0] = mask[0, 1] = True  # a 1 x 2 bar at x = 0
    dyn = _drift(make_scenario, mask, (0.5, -0.25), "wrap")
    assert dyn.change(1, None) is None  # 0.5 cells: not yet a whole cell
    t, denied, _ = _changes(dyn, 2, None)[0]
    assert t == 2 and set(map(tuple, np.argwhere(denied))) == {(1, 0), (1, 1)}
    # t = 8: x offset 4 (wraps to 0), y offset -2 -> y in {2, 3}
    denied = _drift(make_scenario, mask, (0.5, -0.25), "wrap").change(8, None)[0]
    assert set(map(tuple, np.argwhere(denied))) == {(0, 2), (0, 3)}


def test_drift_reflects_a_tiny_mask_as_a_rigid_body(make_scenario):
    mask = np.zeros((4, 4), dtype=bool)
    mask[1, 2] = mask[2, 2] = True  # a 2 x 1 bar: x may range over 0..2, y over 0..3
    dyn = _drift(make_scenario, mask, (1.0, 1.0), "reflect")
    seen = {t: set(map(tuple, np.argwhere(d))) for t, d, _ in _changes(dyn, 4, None)}
    # x: 1 -> 2 -> 1 -> 0 -> 1 (bounce at 2 and 0); y: 2 -> 3 -> 2 -> 1 -> 0
    assert seen == {1: {(2, 3), (3, 3)}, 2: {(1, 2), (2, 2)}, 3: {(0, 1), (1, 1)}, 4: {(1, 0), (2, 0)}}


def test_drift_reflect_keeps_a_mask_spanning_an_axis_still_along_it(make_scenario):
    mask = np.zeros((4, 4), dtype=bool)
    mask[:, 1] = True  # spans x
    dyn = _drift(make_scenario, mask, (1.0, 1.0), "reflect")
    t, denied, _ = _changes(dyn, 1, None)[0]
    assert np.array_equal(denied, np.roll(mask, 1, axis=1))


def test_drift_changes_only_when_the_whole_shift_changes_and_on_update_steps(make_scenario):
    mask = continuous_mask(16, 40, np.random.default_rng(3))
    sc = make_scenario({"arena.size": 16, "swarm.count": 1, "dynamics.kind": "drift",
                        "dynamics.velocity": [0.3, 0.0], "dynamics.update_every": 5})
    steps = [t for t, _, _ in _changes(Drift(sc, mask), 40, None)]
    assert steps == [5, 10, 15, 20, 25, 30, 35, 40]  # shifts 1, 3, 4, 6, 7, 9, 10, 12: all different
    sc = sc.model_copy(update={"dynamics": sc.dynamics.model_copy(update={"update_every": 1})})
    steps = [t for t, _, _ in _changes(Drift(sc, mask), 10, None)]
    assert steps == [4, 7, 10]  # 0.3 t crosses 1, 2, 3


def test_grow_ratio_is_a_triangle_wave_starting_at_the_denied_ratio():
    wave = [grow_ratio(t, 0.5, 0.25, 0.75, 100) for t in (0, 25, 50, 75, 100, 125)]
    assert wave == pytest.approx([0.5, 0.75, 0.5, 0.25, 0.5, 0.75])
    assert grow_ratio(0, 0.75, 0.25, 0.75, 100) == pytest.approx(0.75)
    assert grow_ratio(10, 0.75, 0.25, 0.75, 100) < 0.75  # at the top it can only fall
    assert grow_ratio(30, 0.25, 0.25, 0.25, 100) == 0.25


def test_removable_pattern_table():
    n, ne, e, se, s, sw, w, nw = (1 << k for k in range(8))
    assert not _REMOVABLE[n | s]  # the middle of a vertical bar
    assert not _REMOVABLE[e | w]
    assert _REMOVABLE[n | ne | e]  # a corner whose two neighbours touch through NE
    assert not _REMOVABLE[n | e]  # ... and without NE they would part
    assert _REMOVABLE[n]  # an end of a bar
    assert _REMOVABLE[0] and _REMOVABLE[255]
    assert _REMOVABLE[w | nw | n | ne | e]  # the top edge of a blob
    assert not _REMOVABLE[n | ne | e | s]


# -- exact counts, every kind ----------------------------------------------------------------

KINDS = [
    ("continuous", {"dynamics.kind": "drift", "dynamics.velocity": [0.3, -0.2]}),
    ("distributed", {"dynamics.kind": "drift", "dynamics.velocity": [0.3, -0.2]}),
    ("continuous", {"dynamics.kind": "drift", "dynamics.velocity": [0.7, 0.45], "dynamics.edges": "reflect",
                    "comms.denied_ratio": 0.1}),
    ("continuous", {"dynamics.kind": "grow", "dynamics.period": 40}),
    ("distributed", {"dynamics.kind": "grow", "dynamics.period": 40, "dynamics.update_every": 3}),
    ("continuous", {"dynamics.kind": "redraw", "dynamics.every": 7}),
    ("distributed", {"dynamics.kind": "redraw", "dynamics.every": 7}),
]


@pytest.mark.parametrize(("layout", "keys"), KINDS, ids=[f"{k['dynamics.kind']}-{lay}" for lay, k in KINDS])
def test_exact_denied_counts_after_every_change(make_scenario, layout, keys):
    sc = make_scenario({"arena.size": 24, "swarm.count": 4, "comms.layout": layout, **keys})
    sim = Simulation(sc, seed=5)
    cells = 24 * 24
    fixed = int(round(sc.comms.denied_ratio * cells))
    initial = sim.maps.denied.copy()
    assert int(initial.sum()) == fixed
    changes = 0
    for _ in range(80):
        version = sim.map_version
        sim.step()
        if sim.map_version == version:
            continue
        changes += 1
        denied = sim.maps.denied
        expected = sim.dynamics.target(sim.t) if sc.dynamics.kind == "grow" else fixed
        assert int(denied.sum()) == expected
        assert sim.denied_ratio == expected / cells
        assert np.array_equal(sim.quality_map, quality_from_mask(denied, sc.comms.edge_quality, sc.comms.falloff))
        if sc.dynamics.kind == "drift":  # the initial mask, displaced (a wrapped region is whole on the torus)
            assert np.array_equal(np.roll(denied, [-k for k in sim.dynamics.shift], axis=(0, 1)), initial)
        elif layout == "continuous":
            assert _components(denied) == 1
    assert changes >= 5


def test_grow_follows_its_schedule_through_min_and_max(make_scenario):
    sc = make_scenario({"arena.size": 20, "swarm.count": 1, "dynamics.kind": "grow", "dynamics.period": 60,
                        "dynamics.ratio_min": 0.1, "dynamics.ratio_max": 0.6, "comms.denied_ratio": 0.3})
    rng = np.random.default_rng(1)
    mask = continuous_mask(20, 120, rng)
    dyn = Grow(sc, mask)
    counts = [int(d.sum()) for _, d, _ in _changes(dyn, 120, rng)]
    assert max(counts) == 240 and min(counts) == 40  # 0.6 and 0.1 of 400 cells
    assert counts[-1] == 120  # two whole periods: back where it started


def test_region_grows_and_shrinks_at_its_frontier_and_stays_whole(rng):
    mask = continuous_mask(20, 100, rng)
    before = mask.copy()
    grow_region(mask, 50, rng)
    assert int(mask.sum()) == 150 and np.all(mask[before]) and _components(mask) == 1
    grown = mask.copy()
    shrink_region(mask, 120, rng)
    assert int(mask.sum()) == 30 and np.all(grown[mask]) and _components(mask) == 1
    shrink_region(mask, 30, rng)
    assert not mask.any()
    grow_region(mask, 10, rng)  # from nothing: a fresh seed cell
    assert int(mask.sum()) == 10 and _components(mask) == 1


def test_patches_appear_and_vanish_with_exact_counts(rng):
    mask = np.zeros((20, 20), dtype=bool)
    add_patches(mask, 150, 4, "square", rng)
    assert int(mask.sum()) == 150
    before = mask.copy()
    remove_patches(mask, 37, 4, "square", rng)
    assert int(mask.sum()) == 113 and np.all(before[mask])
    remove_patches(mask, 500, 4, "disc", rng)
    assert not mask.any()


def test_static_has_no_dynamics_and_no_map_changes(make_scenario):
    sim = Simulation(make_scenario({"arena.size": 16, "swarm.count": 4}), seed=1, record_trace=True)
    assert sim.dynamics is None and sim.map_history is None
    for _ in range(30):
        sim.step()
    assert sim.map_version == 0 and sim.snapshot().map_changed_at == 0


# -- how a run sees the map ------------------------------------------------------------------


def test_map_changes_draw_only_from_the_maps_stream(make_scenario):
    # Under RB the motion never depends on the map, so every other stream sees the same run.
    base = {"arena.size": 24, "swarm.count": 6, "planner.movement": "rb", "run.stop_at_consensus": False}
    static = Simulation(make_scenario(base), seed=2)
    grow = Simulation(make_scenario({**base, "dynamics.kind": "grow", "dynamics.period": 30}), seed=2)
    for _ in range(60):
        static.step()
        grow.step()
        assert np.array_equal(static.positions, grow.positions)
    assert grow.map_version > 0
    for name in ("placement", "beliefs", "radio", "planner"):
        a = getattr(static.streams, name).bit_generator.state
        b = getattr(grow.streams, name).bit_generator.state
        assert a == b, name
    assert static.streams.maps.bit_generator.state != grow.streams.maps.bit_generator.state


def test_the_radio_uses_the_current_map(make_scenario):
    sc = make_scenario({"arena.size": 16, "swarm.count": 30, "comms.layout": "uniform", "dynamics.kind": "schedule",
                        "dynamics.schedule": [[10, "dark.npy"]], "run.stop_at_consensus": False})
    sim = Simulation(sc, seed=4, schedule_maps=[np.zeros((16, 16))])
    before = 0
    for _ in range(10):
        sim.step()
        before += sim.messages_delivered
    assert before > 0 and sim.denied_ratio == 1.0 and sim.map_changed_at == 10
    for _ in range(10):
        sim.step()
        assert sim.messages_delivered == 0


def test_schedule_needs_its_maps_of_the_right_shape(make_scenario):
    sc = make_scenario({"arena.size": 16, "swarm.count": 2, "dynamics.kind": "schedule",
                        "dynamics.schedule": [[10, "a.npy"], [20, "b.npy"]]})
    with pytest.raises(ValueError, match="load_schedule_maps"):
        Simulation(sc, seed=1)
    with pytest.raises(ValueError, match="2 maps"):
        make_dynamics(sc, np.zeros((16, 16), bool), [np.ones((16, 16))])
    with pytest.raises(ValueError, match="shape"):
        make_dynamics(sc, np.zeros((16, 16), bool), [np.ones((16, 16)), np.ones((8, 8))])


def test_quality_map_and_snapshot_follow_the_changes(make_scenario):
    sc = make_scenario({"arena.size": 16, "swarm.count": 3, "dynamics.kind": "redraw", "dynamics.every": 5,
                        "comms.layout": "distributed", "run.stop_at_consensus": False})
    sim = Simulation(sc, seed=8, record_trace=True)
    first = sim.quality_map
    assert not first.flags.writeable
    for _ in range(12):
        sim.step()
    snap = sim.snapshot()
    assert (snap.map_version, snap.map_changed_at) == (2, 10)
    assert snap.denied_ratio == pytest.approx(0.5, abs=0.5 / 256)
    assert not np.array_equal(first, sim.quality_map) and not sim.quality_map.flags.writeable
    history = sim.map_history.arrays()
    assert list(history["step"]) == [0, 5, 10]
    assert np.array_equal(history["denied"][-1], sim.maps.denied) and "quality" not in history
    assert list(sim.trace.columns["denied_ratio"]) == [snap.denied_ratio] * 12


def test_same_seed_same_maps_and_hash(make_scenario):
    sc = make_scenario({"arena.size": 24, "swarm.count": 6, "dynamics.kind": "grow", "dynamics.period": 50,
                        "comms.layout": "distributed", "planner.movement": "caco", "run.stop_at_consensus": False})
    runs = []
    for _ in range(2):
        sim = Simulation(sc, seed=11, record_trace=True)
        sim.run(max_steps=60)
        runs.append(sim)
    a, b = (r.map_history.arrays() for r in runs)
    assert np.array_equal(a["step"], b["step"]) and np.array_equal(a["denied"], b["denied"])
    assert runs[0].trajectory_hash == runs[1].trajectory_hash
