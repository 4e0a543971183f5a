"""Start-up of ``swarmsim run``: the first run on a fresh install (cold compile cache) and later runs.

    python benchmarks/startup.py                 # 300 steps of scenarios/continuous.yaml, warm best of 5
    python benchmarks/startup.py --warm 9 --steps 300

Each run is a fresh ``python -m swarmsim run`` process; its wall time (process start to
exit) and CPU time are measured here. The cold run gets an empty temporary cache
directory (``SWARMSIM_CACHE_DIR``), so it compiles every kernel; the warm runs load
them from the cache it wrote. Also checked: "compiling kernels, once" on stderr exactly
once when compiling and never when warm, and no cache file beside the sources.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NOTICE = "compiling kernels, once"


def run(steps: int, cache: Path, movement: str) -> tuple[float, float, str]:
    """Wall s, CPU s (the child's user + system) and stderr of one ``swarmsim run``."""
    cmd = [sys.executable, "-m", "swarmsim", "run", str(REPO / "scenarios" / "continuous.yaml"),
           "--set", f"run.max_steps={steps}", "--set", "run.stop_at_consensus=false",
           "--set", f"planner.movement={movement}", "--no-progress"]
    env = {**os.environ, "SWARMSIM_CACHE_DIR": str(cache)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stderr


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--warm", type=int, default=5, help="warm runs (the best is reported)")
    parser.add_argument("--movement", default="caco")
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}; "
          f"load average {os.getloadavg()[0]:.1f}; {args.steps} steps of scenarios/continuous.yaml, {args.movement}")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        wall, cpu, err = run(args.steps, cache, args.movement)
        said = err.count(NOTICE)
        warm = [run(args.steps, cache, args.movement) for _ in range(args.warm)]
        quiet = all(NOTICE not in e for _, _, e in warm)
        files = sum(1 for p in cache.rglob("*") if p.is_file())
    beside = [p for p in (REPO / "swarmsim").rglob("*") if p.suffix in (".nbi", ".nbc")]
    best_wall = min(w for w, _, _ in warm)
    best_cpu = min(c for _, c, _ in warm)
    print("\n| run | wall s | CPU s |\n|---|---:|---:|")
    print(f"| first run, empty cache (compiles; notice shown {said}x) | {wall:.1f} | {cpu:.1f} |")
    print(f"| later runs, best of {args.warm} (notice shown: {not quiet}) | {best_wall:.2f} | {best_cpu:.2f} |")
    print(f"\n{files} files in the cache; cache files beside the sources: {len(beside)}")


if __name__ == "__main__":
    main()
