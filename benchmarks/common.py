"""What the benchmark scripts share (run them from the repository root as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess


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


def check_checkout(parser: argparse.ArgumentParser, tree: str | None) -> None:
    """``--against TREE``: a parser error unless ``tree`` (if given) holds an engine to measure."""
    if tree and not os.path.isfile(os.path.join(tree, "swarmsim", "simulation.py")):
        parser.error(f"--against {tree}: no swarmsim/simulation.py there (give a checkout of swarmsim)")


def run_child(command: list[str], tree: str | None = None) -> dict:
    """Run ``command`` in a fresh process and return the last line it prints, read as JSON; with
    ``tree`` (another checkout), in that folder with its package first on the path."""
    cwd = env = None
    if tree is not None:
        cwd = os.path.abspath(tree)
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (cwd, os.environ.get("PYTHONPATH", "")) if p)}
    done = subprocess.run(command, cwd=cwd, env=env, stdout=subprocess.PIPE, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])
