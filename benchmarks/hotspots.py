"""cProfile of a run's hot loop: the top entries by own time, as in docs/performance.md.

    python benchmarks/hotspots.py                         # 36 robots, DMMD + CA-Co, steps 300-1300
    python benchmarks/hotspots.py --movement rb --robots 1000 --steps 100

Profiling inflates the cost of small calls; read shares, not absolute times, and take
speeds from benchmarks/speed.py.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats

from common import add_run_arguments, paper_run

from swarmsim import Simulation, load_scenario
from swarmsim.process import one_blas_thread


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(parser, robots=36, movement="caco", warmup=300, steps=1000)
    parser.add_argument("--top", type=int, default=15)
    args = parser.parse_args()
    sim = Simulation(load_scenario("scenarios/continuous.yaml", paper_run(args.robots, args.movement)), seed=1)
    with one_blas_thread():
        for _ in range(args.warmup):
            sim.step()
        profiler = cProfile.Profile()
        profiler.enable()
        for _ in range(args.steps):
            sim.step()
        profiler.disable()
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    rows = sorted(stats.stats.items(), key=lambda kv: kv[1][2], reverse=True)[: args.top]
    print(f"{args.robots} robots, DMMD + {args.movement}, steps {args.warmup}-{args.warmup + args.steps}, "
          f"{1e3 * total / args.steps:.2f} ms per step under the profiler\n")
    print("| function | calls per step | share of own time |\n|---|---:|---:|")
    for (path, line, name), (_, calls, own, _, _) in rows:
        where = f"{path.split('site-packages/')[-1].split('/main/')[-1]}:{line}({name})" if line else name
        print(f"| `{where}` | {calls / args.steps:.1f} | {100 * own / total:.1f} % |")


if __name__ == "__main__":
    main()
