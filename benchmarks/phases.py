"""Where a step goes, by CPU time: every phase of ``Simulation.step`` timed on its own thread clock.

    python benchmarks/phases.py                                   # 36 robots, DMMD + CA-Co, steps 300-2300
    python benchmarks/phases.py --movement rb --robots 1000 --warmup 300 --steps 200

Each call the step makes (neighbours, radio, store, decisions, planning and the GP, steering,
pymunk, reading bodies, diagnostics, hash) is wrapped by a timer of the thread's CPU time
(``time.thread_time_ns``), nested calls apart: a row's time is its own, less the rows under it
(``map error > gp.sync`` is the map error's own GP work). The timers' own cost, calibrated in
the same process, is taken out of every row; "Python between the calls" is the rest of the
step. Unlike cProfile the small calls are not inflated, so the times add up to the step's.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict

from common import add_run_arguments, paper_run

from swarmsim import Simulation, load_scenario
from swarmsim import simulation as simmodule
from swarmsim.kernels import motion as kmotion
from swarmsim.process import one_blas_thread

_clock = time.thread_time_ns


class Timers:
    """Own CPU time per call path; ``stack`` holds the open calls' names and children's time."""

    def __init__(self):
        self.own: dict[tuple[str, ...], int] = defaultdict(int)
        self.calls: dict[tuple[str, ...], int] = defaultdict(int)
        self.stack: list[list] = []  # [name, children's inclusive ns]

    def wrap(self, name: str, fn):
        def timed(*args, **kwargs):
            self.stack.append([name, 0])
            start = _clock()
            try:
                return fn(*args, **kwargs)
            finally:
                spent = _clock() - start
                path = tuple(entry[0] for entry in self.stack)
                _, children = self.stack.pop()
                self.own[path] += spent - children
                self.calls[path] += 1
                if self.stack:
                    self.stack[-1][1] += spent

        return timed


def overhead_ns() -> float:
    """CPU ns that one timed call adds, measured on an empty function."""
    timers = Timers()
    empty = timers.wrap("x", lambda: None)
    rounds = 20000
    start = _clock()
    for _ in range(rounds):
        empty()
    wrapped = (_clock() - start) / rounds
    start = _clock()
    for _ in range(rounds):
        (lambda: None)()
    return wrapped - (_clock() - start) / rounds


def instrument(sim: Simulation, timers: Timers) -> None:
    """Wrap every call of the step (module functions in the simulation's namespace, the components' methods)."""
    for name in ("sample_maps_at",):
        if hasattr(simmodule, name):  # (an engine before Diagnostics.sample_and_observe)
            setattr(simmodule, name, timers.wrap(name, getattr(simmodule, name)))
    for name in ("planning", "candidate_flags", "set_waypoints", "choose_waypoints", "steer", "steer_and_count"):
        setattr(kmotion, name, timers.wrap(name, getattr(kmotion, name)))
    if hasattr(simmodule, "kact"):  # (an engine before Simulation._act)
        simmodule.kact.act = timers.wrap("act kernel", simmodule.kact.act)
    targets = {
        sim: ("_act", "_observe_map_error", "_sense_apart", "_plan", "_check_consensus", "_change_map"),
        sim.diagnostics: ("observe_states", "sample_and_observe", "visit_at", "visit_and_record"), sim.store: ("add", "flush"), sim.loop: ("step",),
        sim.radio: ("exchange", "exchange_and_log", "sense"),
        # (a wrapped plan() would take the step off a built-in planner's compiled choice, choose_waypoints)
        sim.planner: ("plan", "on_links") if getattr(sim, "_choice_rule", None) is None else ("on_links",),
        sim.gp: ("window_rewards", "sync", "_predict_kernel", "_rewards_kernel"),
        sim.arena: ("set_velocities", "step", "positions"), sim._hash: ("update",),
        sim._near: ("pairs", "rebuild"),
    }
    labels = {sim.radio: "radio.", sim.diagnostics: "diagnostics.", sim.store: "store.", sim.loop: "decisions.", sim.planner: "planner.",
              sim.gp: "gp.", sim.arena: "arena.", sim._hash: "hash.", sim._near: "neighbours.", sim: ""}
    for obj, names in targets.items():
        for name in names:
            if hasattr(obj, name):
                setattr(obj, name, timers.wrap(labels[obj] + name.lstrip("_"), getattr(obj, name)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_run_arguments(parser, robots=36, movement="caco", warmup=300, steps=2000)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="more scenario overrides")
    args = parser.parse_args()
    overrides = paper_run(args.robots, args.movement, args.set)
    with one_blas_thread():
        sim = Simulation(load_scenario("scenarios/continuous.yaml", overrides), seed=1)
        for _ in range(args.warmup):
            sim.step()
        timers = Timers()
        instrument(sim, timers)
        step = timers.wrap("step", sim.step)
        cost = overhead_ns()
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(args.steps):
            step()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    inner = [path for path in timers.own if path != ("step",)]
    total = sum(timers.own.values()) - cost * sum(timers.calls[path] for path in inner)  # the step, untimed
    corrected = {path: timers.own[path] - cost * timers.calls[path] for path in inner}
    corrected[("step",)] = total - sum(corrected.values())  # the rest
    print(f"{args.robots} robots, DMMD + {args.movement}, steps {args.warmup}-{args.warmup + args.steps}; "
          f"{1e6 * cpu / args.steps:.0f} us of CPU per step ({args.steps / cpu:.0f} steps/s by CPU time, "
          f"{args.steps / wall:.0f} by wall), timers included; load average {os.getloadavg()[0]:.1f}; "
          f"timer cost {cost:.0f} ns per call, taken out\n")
    print("| phase | calls per step | us per step | share |\n|---|---:|---:|---:|")
    for path, ns in sorted(corrected.items(), key=lambda kv: -kv[1]):
        name = "Python between the calls" if path == ("step",) else " > ".join(path[1:])
        print(f"| {name} | {timers.calls[path] / args.steps:.2f} | {ns / 1e3 / args.steps:.1f} | "
              f"{100 * ns / total:.1f} % |")


if __name__ == "__main__":
    main()
