"""How the physics is used, against its floor: the spatial index, and reading and writing bodies.

    python benchmarks/physics.py                       # 36 and 1000 robots, RB, paper density
    python benchmarks/physics.py --robots 1000 --steps 200

A real run (DMMD + RB, map error off, after ``--warmup`` steps) records the velocities it sets;
they are replayed, in the same process, on fresh arenas from the same start (a fresh arena has
no cached contacts, so in a crowd its positions drift from the run's; the replays are compared
with each other):

- the floor: chipmunk's C step x ``substeps`` on the default bounding-box tree, called from
  Python as the engine does (``floor.py``'s physics floor);
- the same on chipmunk's spatial hash at several cell sizes (``Space.use_spatial_hash``),
  with whether the replayed positions are bit for bit the tree's (collisions are solved in
  the order the index reports the pairs, so they need not be);
- reading positions and writing velocities through pymunk's batch API (what ``Arena`` does),
  per timestep, beside the floor;
- with ``--substeps``: the same replay at other sub-step counts (a model change: measured,
  not a setting to take), and the worst overlap of tests/test_physics.py's crowd (50 robots
  driven into each other for 2000 steps) at each count, against the slop that
  ``robot.substeps: auto`` guarantees.

All times are the process's CPU time, best of ``--rounds`` replays.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import time
from pathlib import Path

import numpy as np
from common import paper_run
from pymunk._chipmunk import lib

from swarmsim import Simulation, load_scenario
from swarmsim.physics import COLLISION_SLOP, Arena
from swarmsim.process import one_blas_thread


def record(robots: int, warmup: int, steps: int) -> tuple[Simulation, np.ndarray, list[np.ndarray]]:
    scenario = load_scenario("scenarios/continuous.yaml", paper_run(robots, "rb", ["run.map_error_every=0"]))
    sim = Simulation(scenario, seed=1)
    for _ in range(warmup):
        sim.step()
    start, seen = sim.positions.copy(), []
    set_velocities = sim.arena.set_velocities

    def recording(velocity):
        seen.append(velocity.copy())
        set_velocities(velocity)

    sim.arena.set_velocities = recording
    for _ in range(steps):
        sim.step()
    del sim.arena.set_velocities  # the method again: body_io replays the list it filled
    return sim, start, seen


def crowd_overlap(substeps: int) -> tuple[float, float]:
    """The worst robot-robot and robot-wall overlap of tests/test_physics.py's crowd run."""
    path = Path(__file__).resolve().parents[1] / "tests" / "test_physics.py"
    spec = importlib.util.spec_from_file_location("physics_tests", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.crowd_run(substeps=substeps)


def replay(sim: Simulation, start: np.ndarray, velocities: list[np.ndarray], hash_dim: float | None,
           rounds: int, substeps: int | None = None) -> tuple[float, np.ndarray]:
    """CPU seconds per timestep of the C steps alone (best of ``rounds``), and the final positions."""
    sc, substeps = sim.scenario, substeps or sim.arena.substeps
    dt, best = 1.0 / substeps, float("inf")
    for _ in range(rounds):
        arena = Arena(sc.arena.size, start, sc.robot.radius, substeps)
        if hash_dim is not None:
            arena.space.use_spatial_hash(hash_dim, 10 * len(start))
        space, spent = arena.space._space, 0.0
        for v in velocities:
            arena.set_velocities(v)
            begin = time.process_time()
            for _ in range(substeps):
                lib.cpSpaceStep(space, dt)
            spent += time.process_time() - begin
        best = min(best, spent / len(velocities))
    return best, arena.positions()


def body_io(sim: Simulation, velocities: list[np.ndarray], rounds: int) -> tuple[float, float]:
    """CPU seconds per timestep of ``Arena.set_velocities`` and of ``Arena.positions``."""
    arena = sim.arena
    writes = reads = float("inf")
    for _ in range(rounds):
        begin = time.process_time()
        for v in velocities:
            arena.set_velocities(v)
        writes = min(writes, (time.process_time() - begin) / len(velocities))
        begin = time.process_time()
        for _ in velocities:
            arena.positions()
        reads = min(reads, (time.process_time() - begin) / len(velocities))
    return writes, reads


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, action="append", help="swarm sizes (default 36 and 1000)")
    parser.add_argument("--warmup", type=int, default=300)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--dims", type=float, nargs="+", default=[1.0, 1.5, 2.0, 3.0],
                        help="spatial-hash cell sizes (the robots' diameter is 1)")
    parser.add_argument("--substeps", type=int, nargs="*", default=[],
                        help="other sub-step counts to price, with the crowd's worst overlap")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}; RB, paper density, steps {args.warmup}-"
          f"{args.warmup + args.steps} replayed; CPU time per timestep, best of {args.rounds}\n")
    print("| robots | what | us per timestep | / floor | positions equal the tree's |\n|---:|---|---:|---:|---|")
    with one_blas_thread():
        for robots in args.robots or [36, 1000]:
            sim, start, velocities = record(robots, args.warmup, args.steps)
            floor, reference = replay(sim, start, velocities, None, args.rounds)
            print(f"| {robots} | floor: C step x {sim.arena.substeps}, bounding-box tree (default) | "
                  f"{floor * 1e6:.0f} | 1.00 | (the reference) |", flush=True)
            for dim in args.dims:
                spent, final = replay(sim, start, velocities, dim, args.rounds)
                print(f"| {robots} | spatial hash, cell {dim:g} | {spent * 1e6:.0f} | {spent / floor:.2f} | "
                      f"{'yes' if np.array_equal(final, reference) else 'no'} |", flush=True)
            writes, reads = body_io(sim, velocities, args.rounds)
            print(f"| {robots} | write velocities (batch API) | {writes * 1e6:.1f} | {writes / floor:.3f} | |")
            print(f"| {robots} | read positions (batch API) | {reads * 1e6:.1f} | {reads / floor:.3f} | |",
                  flush=True)
            for substeps in args.substeps:
                spent, _ = replay(sim, start, velocities, None, args.rounds, substeps)
                print(f"| {robots} | tree, {substeps} sub-steps (a model change) | {spent * 1e6:.0f} | "
                      f"{spent / floor:.2f} | no |", flush=True)
    if args.substeps:
        print(f"\n| sub-steps | crowd's worst overlap, robots / wall (slop {COLLISION_SLOP}) |\n|---:|---|")
        for substeps in [sim.arena.substeps, *args.substeps]:
            robots_overlap, wall = crowd_overlap(substeps)
            print(f"| {substeps} | {robots_overlap:.4f} / {wall:.4f} |", flush=True)


if __name__ == "__main__":
    main()
