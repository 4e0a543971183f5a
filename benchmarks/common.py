"""What the benchmark scripts share (run them from the repository root as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import argparse
import math


def paper_density_side(robots: int) -> int:
    """Arena side that keeps the paper's density (36 robots in 64 x 64) for ``robots`` robots."""
    return int(round(64 * math.sqrt(robots / 36)))


def paper_run(robots: int, movement: str, extra=()) -> list[str]:
    """The overrides of scenarios/continuous.yaml for a benchmark run: ``robots`` robots at the paper's
    density, DMMD with ``movement``, no stop at consensus, then ``extra``."""
    return [f"swarm.count={robots}", f"arena.size={paper_density_side(robots)}", f"planner.movement={movement}",
            "decision.strategy=dmmd", "run.stop_at_consensus=false", *extra]


def add_run_arguments(parser: argparse.ArgumentParser, robots: int, movement: str, warmup: int, steps: int) -> None:
    """``--robots``, ``--movement``, ``--warmup`` and ``--steps`` with these defaults (a :func:`paper_run`)."""
    parser.add_argument("--robots", type=int, default=robots)
    parser.add_argument("--movement", default=movement)
    parser.add_argument("--warmup", type=int, default=warmup)
    parser.add_argument("--steps", type=int, default=steps)
