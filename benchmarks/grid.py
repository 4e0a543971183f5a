"""Wall time of the paper's whole experiment grid through ``swarmsim sweep`` (issue 7).

Runs the sweeps of the paper's experiments (docs/reproduction.md) one after another with the given worker count and
prints a Markdown table of wall time, runs and steps simulated per sweep. Figure 3 is
not run separately: its cells are exactly figure 2's DC cells (same seed, same keys).
Sweeps resume, so an interrupted measurement continues where it stopped (its wall time
then covers only the remaining runs).

    python benchmarks/grid.py --out results --workers 2
"""

from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import time
from pathlib import Path

from swarmsim.results import read_results_csv

SWEEPS = ("fig2", "fig4a", "fig4b")


def run_sweep(name: str, out: Path, workers: int, replicates: int | None) -> float:
    cmd = [sys.executable, "-m", "swarmsim", "sweep", f"scenarios/paper/{name}.yaml",
           "--out", str(out / name), "--workers", str(workers)]
    if replicates is not None:
        cmd += ["--replicates", str(replicates)]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdin=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--replicates", type=int, default=None, help="override the sweep files' 20")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}, "
          f"{args.workers} workers")
    print("\n| sweep | runs | steps simulated | runs reaching t_max | wall s |\n|---|---:|---:|---:|---:|")
    total_wall = total_runs = total_steps = 0
    for name in SWEEPS:
        wall = run_sweep(name, args.out, args.workers, args.replicates)
        rows = read_results_csv(args.out / name / "results.csv")
        steps = sum(int(r["steps_run"]) for r in rows if r.get("steps_run"))
        capped = sum(1 for r in rows if r.get("outcome") == "none")
        print(f"| {name} | {len(rows)} | {steps} | {capped} | {wall:.0f} |", flush=True)
        total_wall += wall
        total_runs += len(rows)
        total_steps += steps
    print(f"| **all** | {total_runs} | {total_steps} | | **{total_wall:.0f}** ({total_wall / 60:.1f} min) |")


if __name__ == "__main__":
    main()
