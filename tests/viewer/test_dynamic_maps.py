"""The viewer on a dynamic map: the true-quality layer follows the map, the plot marks its changes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from swarmsim import load_scenario, make_simulation
from swarmsim.viewer import textures
from swarmsim.viewer.runspec import Run, SeedChoice
from swarmsim.viewer.texturework import TextureWork

DRIFT = Path(__file__).resolve().parents[2] / "scenarios" / "dynamic" / "drift.yaml"
def drifting(velocity: float = 0.2):
    """The shipped drift scenario, fast (one cell every 5 steps) on a small arena."""
    scenario = load_scenario(DRIFT, ["arena.size=24", "swarm.count=8", "planner.movement=rb"])
    dynamics = scenario.dynamics.model_copy(update={"velocity": (velocity, 0.0)})
    return scenario.model_copy(update={"dynamics": dynamics})


def test_quality_layer_is_redrawn_when_the_map_changes():
    sim = make_simulation(drifting(), seed=1)
    work = TextureWork(sim.scenario.arena.size)
    work.restart(sim.count)
    first = work.layer_image(sim, "quality", 0, now=0.0)
    np.testing.assert_array_equal(first, textures.quality_image(sim.quality_map, upscale=256 // 24))
    assert work.layer_image(sim, "quality", 0, now=0.0) is None  # unchanged map: nothing new
    while sim.map_version == 0:
        sim.step()
        if sim.map_version == 0:
            assert not work.due(sim, "quality", gallery=False, now=0.0)
    assert work.due(sim, "quality", gallery=False, now=0.0)
    second = work.layer_image(sim, "quality", 0, now=0.0)
    np.testing.assert_array_equal(second, textures.quality_image(sim.quality_map, upscale=256 // 24))
    assert not np.array_equal(first, second)  # the drawn layer moved with the map
    assert work.layer_image(sim, "quality", 0, now=0.0) is None


def test_plot_series_mark_every_map_change():
    run = Run(drifting(), SeedChoice(1), generation=0)
    sim = run.sim
    changes = []
    for _ in range(60):
        before = sim.map_version
        sim.step()
        if sim.map_version != before:
            changes.append(sim.t)
        run.record(sim.snapshot())
    t, one, d, denied, change = (np.asarray(a) for a in run.history)
    assert len(changes) >= 10  # 0.2 cells per step: a change every 5 steps
    assert t[np.isfinite(change)].tolist() == changes
    assert np.allclose(denied, 0.5, atol=1 / 24**2)  # drift keeps the denied count
    # thinned to a few points, every change is still there
    thinned = run.history_arrays(5)
    assert set(changes) <= set(thinned[0][np.isfinite(thinned[4])].tolist())
    assert all(len(a) == len(thinned[0]) for a in thinned)


def test_static_runs_mark_no_change():
    run = Run(load_scenario(None, ["arena.size=24", "swarm.count=8"]), SeedChoice(1), generation=0)
    for _ in range(20):
        run.sim.step()
        run.record(run.sim.snapshot())
    assert all(math.isnan(x) for x in run.history[4])
