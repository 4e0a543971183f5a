"""Reference trajectory hashes: a change of any of these means the model's behaviour changed.

An optimisation must keep them; a deliberate model change (or a change of random-number
order) updates them once, saying why in its commit. Only RB runs are pinned: they use no
GP, so no transcendental function whose last bit could differ between CPUs (numpy's exp
takes different SIMD paths on AVX2 and AVX-512 machines).
"""

from pathlib import Path

import pytest

from swarmsim import Simulation, load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

REFERENCE = {
    "continuous.yaml": "6e030d537722c61a9226292f393a60eb43cbd1c4b8253f43f4d09bc1766fbd50",
    "distributed.yaml": "0fd3069fcb35e8a3c56f681cc393025d253c0b55b29f31d4fc134f653d966e56",
}


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_reference_hash_after_500_steps(name):
    scenario = load_scenario(SCENARIOS / name, ["planner.movement=rb", "run.stop_at_consensus=false"])
    sim = Simulation(scenario, seed=1)
    for _ in range(500):
        sim.step()
    assert sim.trajectory_hash == REFERENCE[name]
