"""What the mechanism diagnostics cost: their share of a step, RB and CA-Co, 36 robots.

    python benchmarks/diagnostics.py [--steps 3000] [--seed 0]

Times ``Diagnostics.observe`` and ``Diagnostics.visit`` inside whole steps of the paper's
continuous run (DMMD, no early stop, one BLAS thread) and prints their share of the step.
"""

from __future__ import annotations

import argparse
import time

from swarmsim import Simulation, load_scenario
from swarmsim.process import one_blas_thread


def share(movement: str, steps: int, seed: int) -> tuple[float, float]:
    """(steps per second, fraction of the step spent in the diagnostics)."""
    scenario = load_scenario("scenarios/continuous.yaml",
                             [f"planner.movement={movement}", "run.stop_at_consensus=false"])
    with one_blas_thread():
        sim = Simulation(scenario, seed=seed)
        spent = [0.0]
        diag = sim.diagnostics
        for name in ("observe", "visit"):
            inner = getattr(diag, name)

            def timed(*args, inner=inner):
                start = time.perf_counter()
                out = inner(*args)
                spent[0] += time.perf_counter() - start
                return out

            setattr(diag, name, timed)
        start = time.perf_counter()
        for _ in range(steps):
            sim.step()
        total = time.perf_counter() - start
    return steps / total, spent[0] / total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print("| movement | steps/s | diagnostics share of a step |")
    print("|---|---:|---:|")
    for movement in ("rb", "caco"):
        rate, fraction = share(movement, args.steps, args.seed)
        print(f"| {movement} | {rate:.0f} | {fraction:.1%} |")


if __name__ == "__main__":
    main()
