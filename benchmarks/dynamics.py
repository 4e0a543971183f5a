"""What dynamic maps and the map error cost: their share of a step, 36 robots.

    python benchmarks/dynamics.py [--steps 3000] [--seed 0]

Runs the paper's continuous and distributed worlds (DMMD, no early stop, one BLAS
thread) under each dynamics kind and times, inside whole steps, the map changes
(``Simulation._change_map``: the new mask and its falloff) and the map-error samples
(``Simulation._observe_map_error``: one GP mean per robot every ``run.map_error_every`` steps),
then prints steps per second, each share of the step, the mean cost of one change, and
steps per second with the map error switched off (``run.map_error_every=0``) (its net cost: a sample syncs GPs that
planning would otherwise sync later). All times are the process's CPU time.
"""

from __future__ import annotations

import argparse
import time

from swarmsim import Simulation, load_scenario
from swarmsim.process import one_blas_thread

WORLDS = {  # label: (base scenario, overrides)
    "static continuous": ("continuous", []),
    "drift (0.01, 0)": ("continuous", ["dynamics.kind=drift"]),
    "grow continuous, period 600": ("continuous", ["dynamics.kind=grow", "dynamics.period=600"]),
    "static distributed": ("distributed", []),
    "redraw every 1000": ("distributed", ["dynamics.kind=redraw"]),
    "grow distributed, period 600": ("distributed", ["dynamics.kind=grow", "dynamics.period=600"]),
}


def measure(base: str, overrides: list[str], movement: str, steps: int, seed: int, map_error: bool = True) -> dict:
    """Steps per second, the shares of the step, and the changes made."""
    scenario = load_scenario(f"scenarios/{base}.yaml", [*overrides, f"planner.movement={movement}",
                                                        "run.stop_at_consensus=false",
                                                        *([] if map_error else ["run.map_error_every=0"])])
    with one_blas_thread():
        sim = Simulation(scenario, seed=seed)
        spent = {"_change_map": 0.0, "_observe_map_error": 0.0}
        for name in spent:
            inner = getattr(sim, name)

            def timed(*args, inner=inner, name=name):
                start = time.process_time()
                out = inner(*args)
                spent[name] += time.process_time() - start
                return out

            setattr(sim, name, timed)
        start = time.process_time()
        for _ in range(steps):
            sim.step()
        total = time.process_time() - start
    changes = sim.map_version
    return {"rate": steps / total, "change": spent["_change_map"] / total,
            "error": spent["_observe_map_error"] / total, "changes": changes,
            "per_change": spent["_change_map"] / changes if changes else float("nan")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"map error sampled every {load_scenario('continuous').run.map_error_every} steps; "
          f"{args.steps} steps per run")
    print("| world | movement | steps/s | map changes | ms per change | changes' share | map error's share "
          "| steps/s without the map error |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for label, (base, overrides) in WORLDS.items():
        for movement in ("rb", "caco"):
            m = measure(base, overrides, movement, args.steps, args.seed)
            off = measure(base, overrides, movement, args.steps, args.seed, map_error=False)
            print(f"| {label} | {movement} | {m['rate']:.0f} | {m['changes']} | {1e3 * m['per_change']:.2f} "
                  f"| {m['change']:.1%} | {m['error']:.1%} | {off['rate']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
