"""benchmarks/floor.py counts the model's GP work right (its timings are never asserted)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from swarmsim import Simulation
from swarmsim.kernels.decision import DISSEMINATION

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.usefixtures("one_blas_thread")


def _benchmark(monkeypatch, name: str):
    """benchmarks/NAME.py as a module, imported as when run as ``python benchmarks/NAME.py`` from the root."""
    monkeypatch.chdir(REPO)
    monkeypatch.syspath_prepend(str(REPO / "benchmarks"))
    spec = importlib.util.spec_from_file_location(f"{name}_benchmark", REPO / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def floor(monkeypatch):
    return _benchmark(monkeypatch, "floor")


def test_replay_counts_each_planning_robot_by_state(floor):
    warmup, steps = 40, 120
    r = floor.replay(36, warmup, steps, seed=5, oracle=False)
    # An independent count on the same seed: a robot planned in a step iff its counter restarted.
    sim = Simulation(floor.scenario("batched", 36), seed=5)
    for _ in range(warmup):
        sim.step()
    explore = disseminate = 0
    for _ in range(steps):
        sim.step()
        planned = sim.since_plan == 1
        explore += int((planned & (sim.decisions.state != DISSEMINATION)).sum())
        disseminate += int((planned & (sim.decisions.state == DISSEMINATION)).sum())
    assert explore > 0 and disseminate > 0
    assert round(r["e"] * steps) == explore
    assert round(r["d"] * steps) == disseminate
    assert 0 < r["fits"] <= r["e"] + r["d"] and r["e_fits"] <= r["fits"]
    assert 0 < r["inverses"] <= r["e"]
    assert len(r["changed"]) == round(r["fits"] * steps) and (r["changed"] >= 1).all()
    assert len(r["velocities"]) == steps
    assert r["sim"].trajectory_hash == sim.trajectory_hash  # counting did not change the run


def test_kernels_physics_and_peak_are_timed_for_every_variant(floor):
    sim = Simulation(floor.scenario("batched", 36), seed=1)
    start = sim.positions.copy()
    velocities = floor.record_velocities(sim.arena)
    for _ in range(150):
        sim.step()
    kt = floor.kernels(sim, int(sim.store.count.max()), 128, repeats=2)
    assert set(kt["solve_variants"]) == {"dtrsm, right side", "dtrsm, left side", "dtrmm with L^-1 given"}
    assert all(t > 0 for t in [kt["chol"], kt["cross"], kt["gemv"], kt["dtrtri"], *kt["solve_variants"].values()])
    assert floor.physics(sim, start, velocities[:20]) > 0


def test_the_floors_cross_kernel_rows_are_the_kernel_from_positions(floor):
    from scipy.spatial.distance import cdist

    from swarmsim.commsmap import matern
    from swarmsim.kernels.matern import nu_code, scale_of

    cfg = floor.scenario("batched", 36).gp
    gen = np.random.default_rng(3)
    stored, lattice = gen.uniform(0, 64, (50, 2)), gen.uniform(0, 64, (30, 2))
    out = np.empty((30, 50))
    floor.cross_rows(lattice[:, 0].copy(), lattice[:, 1].copy(), stored[:, 0].copy(), stored[:, 1].copy(), 50,
                     scale_of(cfg.nu, cfg.length_scale), cfg.variance, nu_code(cfg.nu), out)
    np.testing.assert_allclose(out, matern(cdist(lattice, stored), cfg), rtol=1e-12, atol=1e-15)
    assert np.isfinite(floor.peak_flops())


@pytest.fixture
def targets(monkeypatch):
    return _benchmark(monkeypatch, "targets")


def _pairs(ratios, digest="h"):
    return [{"floor_s": r, "measured_s": 1.0, "hash": digest, "peak_mb": 1.0, "load": 0.5} for r in ratios]


def test_against_compares_the_engines_pair_by_pair(targets):
    mine, theirs = _pairs([0.8, 0.7, 0.9]), _pairs([0.6, 0.75, 0.7], digest="other")
    # per pair +0.20, -0.05, +0.20: median +0.20, not the difference of the medians (0.8 - 0.7)
    assert targets.paired_difference(mine, theirs) == pytest.approx((0.2, -0.05, 0.2))
    line = targets._against_line("paper", "", "../old", mine, theirs)
    assert "+0.20 (-0.05 to +0.20)" in line and "other hash" in line
    assert targets._row("paper", theirs, None, engine="../old").startswith("| [../old] 36 robots")
    with pytest.raises(ValueError):
        targets.paired_difference(mine, theirs[:2])


def test_a_pair_is_the_best_of_its_runs_against_the_best_of_their_replays(targets, monkeypatch):
    monkeypatch.setitem(targets.RB_ROWS, "rb1000", (36, 5, 10))
    out = targets._one("rb1000", 2)
    assert len(out["runs_s"]) == len(out["replays_s"]) == 2
    assert out["measured_s"] == min(out["runs_s"]) and out["floor_s"] == out["physics_s"] == min(out["replays_s"])
    sim = Simulation(targets._scenario(36, "rb"), seed=1)
    for _ in range(15):
        sim.step()
    assert out["hash"] == sim.trajectory_hash  # both runs ran it (a second trajectory raises)


@pytest.fixture
def outside(monkeypatch):
    return _benchmark(monkeypatch, "outside")


def test_the_rest_of_a_step_is_the_step_less_pymunks_and_runs_the_same_run(outside):
    from swarmsim import load_scenario

    out = outside._one(36, "rb", 3, 20, ["run.map_error_every=0"])
    assert out["pymunk_us"] > 0 and out["rest_us"] > 0
    assert out["step_us"] == pytest.approx(out["pymunk_us"] + out["rest_us"])
    scenario = load_scenario("scenarios/continuous.yaml", [
        "swarm.count=36", "arena.size=64", "planner.movement=rb", "decision.strategy=dmmd",
        "run.stop_at_consensus=false", "run.map_error_every=0"])
    sim = Simulation(scenario, seed=1)
    for _ in range(23):
        sim.step()
    assert out["hash"] == sim.trajectory_hash[:12]  # timing pymunk's step changes nothing
