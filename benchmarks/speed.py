"""Whole-simulation speed: the paper's run, batched vs sklearn GP, and scaling with swarm size.

Every measurement runs in a fresh subprocess (so peak memory is that run's own)
on one BLAS thread, and prints a Markdown table row. Speeds are given by wall time and
by the process's CPU time: on a machine shared with other work the CPU time is what
the run would take on an idle core (the wall time then also counts the waiting), so
the tables say both and the load average at the start.

    python benchmarks/speed.py paper      # 36 robots, DMMD + CA-Co, continuous, 9000 steps, no early stop
    python benchmarks/speed.py oracle     # the same run, batched vs sklearn GP, side by side
    python benchmarks/speed.py scale      # 36, 100, 300, 1000, 3000 robots at the paper's density
    python benchmarks/speed.py all
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time

from common import paper_density_side

SCENARIO = "scenarios/continuous.yaml"


def _one(args: argparse.Namespace) -> None:
    from swarmsim import Simulation, load_scenario
    from swarmsim.process import one_blas_thread

    size = paper_density_side(args.robots)
    overrides = [
        f"swarm.count={args.robots}", f"arena.size={size}", f"planner.movement={args.movement}",
        "decision.strategy=dmmd", "run.stop_at_consensus=false", f"gp.backend={args.backend}",
    ]
    with one_blas_thread():
        sim = Simulation(load_scenario(SCENARIO, overrides), seed=args.seed)
        for _ in range(args.warmup):
            sim.step()
        start, cpu = time.perf_counter(), time.process_time()
        for _ in range(args.steps):
            sim.step()
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"steps_per_s": args.steps / wall, "cpu_steps_per_s": args.steps / cpu, "wall_s": wall,
                      "cpu_s": cpu, "peak_mb": peak_mb, "hash": sim.trajectory_hash}))


def measure(robots: int, steps: int, warmup: int = 0, movement: str = "caco", backend: str = "batched",
            best_of: int = 1) -> dict:
    """The run's figures; with ``best_of`` > 1 the fastest (by CPU time) of that many runs."""
    cmd = [sys.executable, __file__, "_one", "--robots", str(robots), "--steps", str(steps), "--warmup", str(warmup),
           "--movement", movement, "--backend", backend]
    runs = [json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1])
            for _ in range(best_of)]
    return max(runs, key=lambda r: r["cpu_steps_per_s"])


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.1f}"


def paper(best_of: int = 1) -> None:
    print(f"\n({_load()}; best of {best_of})\n| run | steps/s (CPU time) | steps/s (wall) | wall s | peak MB |")
    print("|---|---:|---:|---:|---:|")
    r = measure(36, 9000, best_of=best_of)
    print(f"| 36 robots, DMMD + CA-Co, continuous, 9000 steps | {r['cpu_steps_per_s']:.0f} | {r['steps_per_s']:.0f} | "
          f"{r['wall_s']:.1f} | {r['peak_mb']:.0f} |", flush=True)


def oracle(steps: int = 1000, warmup: int = 300, best_of: int = 1) -> None:
    print(f"\n({_load()}; best of {best_of})")
    print(f"| GP backend (36 robots, DMMD + CA-Co, steps {warmup}-{warmup + steps}) | steps/s (CPU time) | "
          "same trajectory |\n|---|---:|---|")
    b = measure(36, steps, warmup, backend="batched", best_of=best_of)
    s = measure(36, steps, warmup, backend="sklearn", best_of=best_of)
    same = b["hash"] == s["hash"]
    print(f"| batched | {b['cpu_steps_per_s']:.0f} | {same} |\n| sklearn | {s['cpu_steps_per_s']:.0f} | {same} |")
    print(f"| **ratio** | **{b['cpu_steps_per_s'] / s['cpu_steps_per_s']:.1f}x** | |", flush=True)


def scale(counts=(36, 100, 300, 1000, 3000), best_of: int = 1) -> None:
    print(f"\n({_load()}; best of {best_of}; steps/s by CPU time, wall in brackets)")
    print("| robots | arena | CA-Co steps/s | RB steps/s | CA-Co peak MB | cost per robot-step, CA-Co (us) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n in counts:
        steps = 300 if n <= 300 else (100 if n <= 1000 else 40)
        warmup = 150
        c = measure(n, steps, warmup, "caco", best_of=best_of)
        r = measure(n, steps, warmup, "rb", best_of=best_of)
        size = paper_density_side(n)
        print(f"| {n} | {size} | {c['cpu_steps_per_s']:.1f} ({c['steps_per_s']:.1f}) | "
              f"{r['cpu_steps_per_s']:.1f} ({r['steps_per_s']:.1f}) | {c['peak_mb']:.0f} | "
              f"{1e6 / (c['cpu_steps_per_s'] * n):.1f} |", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=("paper", "oracle", "scale", "all", "_one"))
    parser.add_argument("--robots", type=int, default=36)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--warmup", type=int, default=0)
    parser.add_argument("--movement", default="caco")
    parser.add_argument("--backend", default="batched")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--best-of", type=int, default=1, help="repeat each measurement, keep the fastest")
    args = parser.parse_args()
    if args.what == "_one":
        _one(args)
        return
    print(f"machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}, "
          f"1 BLAS thread, one process per row")
    if args.what in ("paper", "all"):
        paper(args.best_of)
    if args.what in ("oracle", "all"):
        oracle(best_of=args.best_of)
    if args.what in ("scale", "all"):
        scale(best_of=args.best_of)


if __name__ == "__main__":
    main()
