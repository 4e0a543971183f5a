"""Issue 25's targets: each row's measured speed, its floor, and their ratio, by CPU time.

    python benchmarks/targets.py                 # every row but the grid
    python benchmarks/targets.py paper rb1000    # some rows
    python benchmarks/targets.py grid            # the 900-run grid: needs an idle machine (long)
    python benchmarks/targets.py --against ../old paper   # and an older checkout's engine, pair by pair

Each row (and its map-error-off variant) runs in a fresh process on one BLAS thread; the run and
its floor are measured in that same process, one after the other (peak memory: the run's own).
That process is one *pair*: this VM's speed drifts by up to 40 % within minutes, so only a run and
a floor measured side by side make a ratio. ``--pairs N`` (default 5) takes N pairs of each
variant, the variants in turn (A B A B ...), and a row gives the median of the pairs' ratios
(their range beside it); its speeds are the medians of the pairs' speeds.

Within a pair each side is the best of its timings: the floor's are best-of (``floor.py`` takes the
least of its kernels' rounds and of three physics replays), so the run is timed ``--runs K``
times too (default 3: fresh simulations on the same seed, which must run the same trajectory) and
the least taken. A single run against a best-of floor read low by the timings' spread: over 1000
RB's 100 steps the least of three replays lay 1-3 % below their median (docs/performance.md). For
RB each run is followed by one replay of its own velocities, so that a drift reaches both alike;
``--runs 1`` is one run against one replay. The rows:

- ``paper``: 36 robots, DMMD + CA-Co, continuous, the whole 9000-step run, against
  ``floor.py``'s floor of the same run (the exact GP's kernels on OpenBLAS + pymunk's C step);
- ``rb1000``, ``rb10000``, ``rb10000-late``: RB at the paper's density (1000 robots: steps
  150-250; 10,000 robots: steps 0-100, the issue's row, and 300-400, once every store is full and
  B's pages are touched), against the physics floor (chipmunk's C step x sub-steps replaying the
  run's velocities), with the map error at its default and off (``run.map_error_every=0``);
- ``rb1000-long``: the 1000-robot row over steps 150-550, for information (the issue's row is
  ``rb1000``: steps 150-250 are the run's dearest, its stores just filled);
- ``caco1000``: 1000 robots CA-Co, steps 500-600, against ``floor.py``'s floor of those steps,
  also with the map error off (under CA that may change the trajectory: the row says);
- ``grid``: the paper's grid (``benchmarks/grid.py --workers 2``); its target is a wall time.

The ratio is floor time / measured time (1.0 = at the floor); the target is judged on the median
ratio. Prints the load average (the largest seen over the row's pairs) with every row.

``--against CHECKOUT`` measures another checkout's engine too (``git worktree add --detach DIR
COMMIT``; this script's measurement, that checkout's package first on the path, run in that
folder), each of its pairs right after this engine's, and prints its rows and, per row, the median
(and range) of the pairs' ratio differences: the one number that says whether a change moved a row
on a VM whose speed drifts more than the change.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

from common import check_checkout, paper_run, run_child

TARGETS = {"paper": 0.75, "rb1000": 0.80, "rb1000-long": 0.80, "caco1000": 0.80, "rb10000": 0.70, "rb10000-late": 0.70}
PEAK_MB = 4096  # rb10000's memory target
#: The rows' runs: robots, warm-up steps, timed steps (CA-Co against floor.py's floor; RB against the physics).
CA_ROWS = {"paper": (36, 0, 9000), "caco1000": (1000, 500, 100)}
RB_ROWS = {"rb1000": (1000, 150, 100), "rb1000-long": (1000, 150, 400), "rb10000": (10000, 0, 100),
           "rb10000-late": (10000, 300, 100)}


def _scenario(robots: int, movement: str, extra=()):
    from swarmsim import load_scenario

    return load_scenario("scenarios/continuous.yaml", paper_run(robots, movement, extra))


def _timed_run(scenario, warmup: int, steps: int, record: bool = False):
    """(CPU s per step, the simulation, its positions before the timed steps, the velocities the
    timed steps set if ``record``)."""
    from floor import record_velocities

    from swarmsim import Simulation

    sim = Simulation(scenario, seed=1)
    for _ in range(warmup):
        sim.step()
    start = sim.positions.copy()
    velocities = record_velocities(sim.arena) if record else []
    cpu = time.process_time()
    for _ in range(steps):
        sim.step()
    cpu = (time.process_time() - cpu) / steps
    return cpu, sim, start, velocities


def _one(name: str, runs: int) -> dict:
    """One pair, in this process (``NAME:off``: with ``run.map_error_every=0``): the run ``runs``
    times (fresh simulations on the same seed, which must run the same trajectory) against its
    floor, each side the best of its timings (``runs_s``, ``replays_s``: all of them, for RB)."""
    from floor import measure_floor, physics_replays

    from swarmsim.process import one_blas_thread

    name, _, off = name.partition(":")
    extra = ("run.map_error_every=0",) if off else ()
    out: dict = {"load": os.getloadavg()[0], "runs_s": [], "replays_s": []}

    def timed(robots, movement, warmup, steps, record=False):
        with one_blas_thread():
            cpu, sim, start, velocities = _timed_run(_scenario(robots, movement, extra), warmup, steps, record)
        if "hash" not in out:
            out["hash"] = sim.trajectory_hash
            out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # the run's own
        elif sim.trajectory_hash != out["hash"]:
            raise RuntimeError(f"{name}: the same seed ran two trajectories")
        out["runs_s"].append(cpu)
        return sim, start, velocities

    if name in CA_ROWS:
        robots, warmup, steps = CA_ROWS[name]
        for _ in range(runs):
            timed(robots, "caco", warmup, steps)
        floor = measure_floor(robots, warmup, steps, seed=1, repeats=300 if robots <= 100 else 30)
        out.update(floor_s=floor["floor_s"], physics_s=floor["physics_s"])
    else:
        robots, warmup, steps = RB_ROWS[name]
        for _ in range(runs):  # each run then a replay of its physics, so that a drift reaches both alike
            sim, start, velocities = timed(robots, "rb", warmup, steps, record=True)
            with one_blas_thread():
                out["replays_s"] += physics_replays(sim, start, velocities, 1)
            del sim, start, velocities
        out["floor_s"] = out["physics_s"] = min(out["replays_s"])
    out["measured_s"] = min(out["runs_s"])
    return out


def _median(rows: list[dict], key) -> float:
    return statistics.median(key(r) for r in rows)


def _row(name: str, pairs: list[dict], off: list[dict] | None, engine: str = "") -> str:
    """The row's lines: the default scenario, and with the map error off where measured; each
    cell the median over the pairs (the ratio's range beside it); ``engine`` names another checkout's."""
    target = TARGETS[name]
    what = {"paper": "36 robots, DMMD + CA-Co, 9000 steps", "caco1000": "1000 robots, CA-Co, steps 500-600",
            "rb1000": "1000 robots, RB, steps 150-250", "rb1000-long": "1000 robots, RB, steps 150-550",
            "rb10000": "10,000 robots, RB, steps 0-100",
            "rb10000-late": "10,000 robots, RB, steps 300-400"}[name]
    if engine:
        what = f"[{engine}] {what}"
    lines = []
    for label, rows in (("", pairs), (", map error off", off)):
        if not rows:
            continue
        ratios = [r["floor_s"] / r["measured_s"] for r in rows]
        ratio = statistics.median(ratios)
        hashes = {r["hash"] for r in rows}
        if len(hashes) != 1:
            raise RuntimeError(f"{name}{label}: the pairs ran different trajectories {sorted(hashes)}")
        same = "" if rows is pairs else f" (hash {'as' if hashes == {pairs[0]['hash']} else 'unlike'} the default's)"
        spread = f" ({min(ratios):.2f}-{max(ratios):.2f})" if len(rows) > 1 else ""
        lines.append(f"| {what}{label}{same} | {_median(rows, lambda r: 1 / r['measured_s']):.1f} | "
                     f"{_median(rows, lambda r: 1 / r['floor_s']):.1f} | {ratio:.2f}{spread} | {len(rows)} | "
                     f">= {target:.2f}: {'met' if ratio >= target else 'not met'} | "
                     f"{max(r['peak_mb'] for r in rows):.0f} | {max(r['load'] for r in rows):.1f} |")
    if name.startswith("rb10000"):
        peak = max(r["peak_mb"] for r in pairs)
        lines.append(f"| {what}, peak memory | {peak:.0f} MB | | | | <= {PEAK_MB} MB: "
                     f"{'met' if peak <= PEAK_MB else 'not met'} | | |")
    return "\n".join(lines)


def _child(name: str, runs: int, tree: str | None = None) -> dict:
    """One pair in a fresh process: this checkout's engine, or that of the checkout ``tree`` (run in
    it with its package first on the path), measured by this script either way."""
    return run_child([sys.executable, os.path.abspath(__file__), "--one", name, "--runs", str(runs)], tree)


def paired_difference(mine: list[dict], theirs: list[dict]) -> tuple[float, float, float]:
    """The median (and range) over pairs of this engine's ratio minus the other's, pair k against
    pair k (measured next to each other)."""
    diffs = [a["floor_s"] / a["measured_s"] - b["floor_s"] / b["measured_s"] for a, b in zip(mine, theirs, strict=True)]
    return statistics.median(diffs), min(diffs), max(diffs)


def _against_line(name: str, label: str, tree: str, mine: list[dict], theirs: list[dict]) -> str:
    mid, low, high = paired_difference(mine, theirs)
    same = "same hash" if {r["hash"] for r in mine} == {r["hash"] for r in theirs} else "other hash"
    return (f"| {name}{label}: this engine's ratio minus {tree}'s, pair by pair ({same}) | | | "
            f"{mid:+.2f} ({low:+.2f} to {high:+.2f}) | {len(mine)} | | | |")


def grid(out: str) -> None:
    start = time.perf_counter()
    subprocess.run([sys.executable, "benchmarks/grid.py", "--out", out, "--workers", "2"], check=True)
    minutes = (time.perf_counter() - start) / 60
    print(f"| the paper's grid, 900 runs, 2 workers | {minutes:.1f} min | | | 1 | <= 8 min: "
          f"{'met' if minutes <= 8 else 'not met'} | | {os.getloadavg()[0]:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("rows", nargs="*", metavar="ROW", help=f"of {', '.join([*TARGETS, 'grid'])} (default: all but grid)")
    parser.add_argument("--out", default="results/targets-grid", help="the grid's results folder (it resumes)")
    parser.add_argument("--pairs", type=int, default=5, help="run-and-floor pairs per variant (default 5)")
    parser.add_argument("--against", metavar="CHECKOUT",
                        help="also measure another checkout's engine (a git worktree of an older commit), pair by "
                             "pair next to this one, and print the median of the pairs' ratio differences")
    parser.add_argument("--runs", type=int, default=3,
                        help="timed runs per pair; the pair's run is the best of them, as its floor is the best of "
                             "its timings (default 3; 1: one run against one replay of its physics, for RB)")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # a row in this process (the parent's child)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(_one(args.one, args.runs)))
        return
    if args.pairs < 1 or args.runs < 1:
        parser.error("--pairs and --runs must be at least 1")
    check_checkout(parser, args.against)  # its engine is measured by this script
    print("| run | steps/s (CPU time) | floor steps/s | floor / measured, median (range) | pairs | target | "
          "peak MB | load |")
    print("|---|---:|---:|---:|---:|---|---:|---:|")
    for name in args.rows or TARGETS:
        if name not in [*TARGETS, "grid"]:
            parser.error(f"unknown row {name!r}")
        if name == "grid":
            grid(args.out)
            continue
        variants = [name] if name == "paper" else [name, f"{name}:off"]
        pairs: dict[str, list[dict]] = {v: [] for v in variants}
        other: dict[str, list[dict]] = {v: [] for v in variants}
        for _ in range(args.pairs):  # the variants (and engines) in turn, so that a drift of the machine reaches all
            for v in variants:
                pairs[v].append(_child(v, args.runs))
                if args.against:
                    other[v].append(_child(v, args.runs, args.against))
        print(_row(name, pairs[name], pairs.get(f"{name}:off")), flush=True)
        if args.against:
            print(_row(name, other[name], other.get(f"{name}:off"), engine=args.against), flush=True)
            for v in variants:
                print(_against_line(name, ", map error off" if v.endswith(":off") else "", args.against, pairs[v],
                                    other[v]), flush=True)


if __name__ == "__main__":
    main()
