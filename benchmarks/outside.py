"""The rest of a step: its CPU time less pymunk's, this checkout's engine against another's, pair by pair.

    python benchmarks/outside.py                                  # 1000 RB, steps 150-550, 10 runs
    python benchmarks/outside.py --against ../old --pairs 10      # and an older checkout's, alternated
    python benchmarks/outside.py --set run.map_error_robots=18 --set run.map_error_robots=36

Each run is a fresh process (DMMD, seed 1, the paper's density, no stop at consensus, one BLAS
thread) that steps to ``--warmup``, then times ``--steps`` steps by its CPU time and pymunk's
``Arena.step`` within them by the thread's CPU time. What a step does besides pymunk's step is
what an engine change moves; pymunk's own step swings as much as the change on this VM, so the
rest is the figure to compare. Runs alternate (this engine, then the other, or each ``--set``
in turn), so that a drift of the machine's speed falls on both alike; a row gives the median of
its runs (range beside it), and with ``--against`` the median of the pairs' differences.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

from common import add_run_arguments, check_checkout, paper_run, run_child


def _one(robots: int, movement: str, warmup: int, steps: int, extra: list[str]) -> dict:
    from swarmsim import Simulation, load_scenario
    from swarmsim.process import one_blas_thread

    scenario = load_scenario("scenarios/continuous.yaml", paper_run(robots, movement, extra))
    with one_blas_thread():
        sim = Simulation(scenario, seed=1)
        for _ in range(warmup):
            sim.step()
        step, physics = sim.arena.step, [0.0]

        def timed() -> None:
            begin = time.thread_time()
            step()
            physics[0] += time.thread_time() - begin

        sim.arena.step = timed
        cpu = time.process_time()
        for _ in range(steps):
            sim.step()
        cpu = time.process_time() - cpu
    return {"step_us": 1e6 * cpu / steps, "pymunk_us": 1e6 * physics[0] / steps,
            "rest_us": 1e6 * (cpu - physics[0]) / steps, "hash": sim.trajectory_hash[:12]}


def _child(args, extra: list[str], tree: str | None) -> dict:
    """One run in a fresh process: this checkout's engine, or that of the checkout ``tree`` (this
    script, run in that tree with its package first on the path: any older checkout will do)."""
    command = [sys.executable, os.path.abspath(__file__), "--one", "--robots", str(args.robots), "--movement",
               args.movement, "--warmup", str(args.warmup), "--steps", str(args.steps)]
    command += [item for key in extra for item in ("--set", key)]
    return run_child(command, tree)


def _summary(values: list[float]) -> str:
    return f"{statistics.median(values):.0f} ({min(values):.0f}-{max(values):.0f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(parser, robots=1000, movement="rb", warmup=150, steps=400)
    parser.add_argument("--pairs", type=int, default=10, help="runs of each variant (default 10)")
    parser.add_argument("--against", metavar="CHECKOUT", help="another checkout's engine (a git worktree), alternated")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario override; given more than once (without --against), one variant each")
    parser.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # a run in this process
    args = parser.parse_args()
    if args.one:
        print(json.dumps(_one(args.robots, args.movement, args.warmup, args.steps, args.set)))
        return
    if args.pairs < 1:
        parser.error("--pairs must be at least 1")
    check_checkout(parser, args.against)
    if args.against:
        variants = [("this engine", args.set, None), (args.against, args.set, args.against)]
    else:
        variants = [(key, [key], None) for key in args.set] or [("this engine", [], None)]
    runs: dict[str, list[dict]] = {name: [] for name, _, _ in variants}
    for _ in range(args.pairs):
        for name, extra, tree in variants:
            runs[name].append(_child(args, extra, tree))
    print(f"{args.robots} robots, DMMD + {args.movement}, steps {args.warmup}-{args.warmup + args.steps}, "
          f"{args.pairs} runs each, by CPU time; load average {os.getloadavg()[0]:.1f}\n")
    print("| variant | the rest of a step (less pymunk's), us: median (range) | whole step | pymunk's step | hash |")
    print("|---|---:|---:|---:|---|")
    for name, rows in runs.items():
        hashes = sorted({r["hash"] for r in rows})
        print(f"| {name} | {_summary([r['rest_us'] for r in rows])} | {_summary([r['step_us'] for r in rows])} | "
              f"{_summary([r['pymunk_us'] for r in rows])} | {', '.join(hashes)} |")
    if args.against:
        mine, theirs = runs["this engine"], runs[args.against]
        diffs = [a["rest_us"] - b["rest_us"] for a, b in zip(mine, theirs, strict=True)]
        lower = sum(d < 0 for d in diffs)
        print(f"| this engine's rest minus {args.against}'s, pair by pair | {statistics.median(diffs):+.0f} "
              f"({min(diffs):+.0f} to {max(diffs):+.0f}); lower in {lower} of {len(diffs)} | | | |")


if __name__ == "__main__":
    main()
