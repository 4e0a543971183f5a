"""Every shipped scenario in scenarios/*.yaml loads and runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmsim import load_scenario, make_simulation

pytestmark = pytest.mark.usefixtures("one_blas_thread")

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.yaml"))


def test_there_are_scenarios():
    assert {p.name for p in SCENARIOS} >= {"continuous.yaml", "distributed.yaml", "uniform.yaml"}


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_scenario_loads_and_runs_300_steps(path):
    scenario = load_scenario(path)
    sim = make_simulation(scenario, seed=1)
    result = sim.run(max_steps=300)
    assert sim.t == 300 or sim.done
    assert result.steps_run == sim.t
    size = scenario.arena.size
    assert np.all(np.isfinite(sim.positions))
    assert np.all((sim.positions >= 0) & (sim.positions <= size))
    assert int(sim.store.count.sum()) > 0 or scenario.comms.denied_ratio == 1.0
    assert result.trajectory_hash == sim.trajectory_hash
