"""Every shipped scenario in scenarios/*.yaml and scenarios/dynamic/*.yaml loads and runs;
every other file under scenarios/ is a valid sweep whose first and last cells run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmsim import load_scenario, make_simulation
from swarmsim.scenario import read_yaml
from swarmsim.sweep import load_sweep, sweep_plan

pytestmark = pytest.mark.usefixtures("one_blas_thread")

ROOT = Path(__file__).resolve().parents[1] / "scenarios"
DYNAMIC = sorted((ROOT / "dynamic").glob("*.yaml"))
DYNAMIC_SWEEPS = [p for p in DYNAMIC if "scenario" in read_yaml(p)]  # a sweep file names its base scenario
SCENARIOS = sorted(ROOT.glob("*.yaml")) + [p for p in DYNAMIC if p not in DYNAMIC_SWEEPS]


def test_there_are_scenarios():
    assert {p.name for p in SCENARIOS} >= {"continuous.yaml", "distributed.yaml", "uniform.yaml", "drift.yaml",
                                           "redraw.yaml", "grow.yaml", "schedule.yaml"}
    assert {p.name for p in DYNAMIC_SWEEPS} == {"study-continuous.yaml", "study-distributed.yaml"}


@pytest.mark.parametrize("path", DYNAMIC_SWEEPS, ids=[p.stem for p in DYNAMIC_SWEEPS])
def test_dynamic_study_sweeps_cross_static_with_one_dynamic_world(path):
    plan = sweep_plan(load_sweep(path))
    kinds = {cell.scenario["dynamics"]["kind"] for cell in plan.cells}
    assert len(plan.cells) == 36 and plan.replicates == 20 and "static" in kinds and len(kinds) == 2


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.relative_to(ROOT).with_suffix("").as_posix() for p in SCENARIOS])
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


STUDIES = sorted(p for p in ROOT.rglob("*.yaml") if p not in SCENARIOS and "search" in read_yaml(p))
SWEEPS = sorted(p for p in ROOT.rglob("*.yaml") if p not in SCENARIOS and p not in STUDIES)


def test_every_other_file_is_a_sweep():
    from swarmsim.sweep import load_sweep

    assert SWEEPS, "scenarios/ ships its sweep files in subfolders"
    for path in SWEEPS:
        load_sweep(path)  # raises on a file that is neither a scenario nor a valid sweep


@pytest.mark.parametrize("path", SWEEPS, ids=[f"{p.parent.name}/{p.stem}" for p in SWEEPS])
def test_sweep_cells_load_and_the_first_and_last_run_200_steps(path):
    from swarmsim.rng import replicate_seed
    from swarmsim.scenario import scenario_from_dict
    from swarmsim.sweep import load_sweep, sweep_plan

    plan = sweep_plan(load_sweep(path))  # validates every cell's scenario
    for cell in {plan.cells[0].index: plan.cells[0], plan.cells[-1].index: plan.cells[-1]}.values():
        sim = make_simulation(scenario_from_dict(cell.scenario), seed=replicate_seed(plan.root_seed, 0))
        sim.run(max_steps=200)
        assert sim.t == 200 or sim.done


@pytest.mark.parametrize("path", STUDIES, ids=[f"{p.parent.name}/{p.stem}" for p in STUDIES])
def test_study_files_validate_and_their_extreme_cells_run_200_steps(path):
    from swarmsim.rng import replicate_seed
    from swarmsim.study import load_study
    from swarmsim.sweep import override_text

    study = load_study(path)  # validates every cell, every bound and every choice
    for end in (0, -1):
        params = {k: (p.choices[end] if p.kind == "categorical" else (p.low, p.high)[end])
                  for k, p in study.search.items()}
        cell = study.grid()[end]
        over = [override_text(k, v) for k, v in {**study.fixed, **params, **cell}.items()]
        sim = make_simulation(load_scenario(study.scenario, over), seed=replicate_seed(study.seed, 0))
        sim.run(max_steps=200)
        assert sim.t == 200 or sim.done
