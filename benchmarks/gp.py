"""Time the GP work of planning, batched vs scikit-learn backend, inside real simulations.

Two measurements, both on 1 BLAS thread:

1. **planning step**: the same simulation (DMMD, CA-Co, continuous layout, the
   paper's density, same seed) runs once with ``gp.backend: batched`` and once
   with ``sklearn``; after a warm-up, the time spent in GP calls (refits and
   predictions of the robots that plan) per simulation step is reported for
   each, with the ratio. Both runs make the same choices (same trajectory hash).
2. **full round**: every robot's store has changed and every robot predicts mean
   and std on its whole planning lattice (the worst case of one step).
3. **one robot**: a single full store (100 observations) and the 128 lattice points of
   the 8 candidate areas: refit + mean and std (a robot planning in E), refit + mean
   (in D), and the same without the refit. This is the unit of work that bounds the
   ratio between the backends.

    python benchmarks/gp.py                      # 36 and 1000 robots
    python benchmarks/gp.py --robots 36 --steps 400
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from common import paper_density_side

from swarmsim import Simulation, load_scenario
from swarmsim.commsmap import BatchedGP, SklearnGP
from swarmsim.process import one_blas_thread
from swarmsim.store import ObservationStore


class TimedBackend:
    """Wraps a GP backend and adds up the wall time of its calls."""

    def __init__(self, inner):
        self.inner = inner
        self.seconds = 0.0
        self.calls = 0

    def _timed(self, name, *args, **kwargs):
        start = time.process_time()
        out = getattr(self.inner, name)(*args, **kwargs)
        self.seconds += time.process_time() - start
        self.calls += 1
        return out

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def predict(self, *args, **kwargs):
        return self._timed("predict", *args, **kwargs)

    def predict_mean(self, *args, **kwargs):
        return self._timed("predict_mean", *args, **kwargs)

    def window_rewards(self, *args):
        return self._timed("window_rewards", *args)


def scenario_for(count: int):
    size = paper_density_side(count)
    return load_scenario(
        "scenarios/continuous.yaml",
        [f"swarm.count={count}", f"arena.size={size}", "planner.movement=caco", "run.stop_at_consensus=false"],
    )


def planning_step(count: int, warmup: int, steps: int, seed: int = 0) -> dict:
    out = {}
    hashes = {}
    for name in ("batched", "sklearn"):
        sc = scenario_for(count)
        sc = sc.model_copy(update={"gp": sc.gp.model_copy(update={"backend": name})})
        sim = Simulation(sc, seed=seed)
        for _ in range(warmup):
            sim.step()
        sim.gp = TimedBackend(sim.gp)
        start = time.process_time()
        for _ in range(steps):
            sim.step()
        out[f"{name}_step"] = (time.process_time() - start) / steps
        out[name] = sim.gp.seconds / steps
        hashes[name] = sim.trajectory_hash
    out["ratio"] = out["sklearn"] / out["batched"]
    out["step_ratio"] = out["sklearn_step"] / out["batched_step"]
    out["same_run"] = hashes["batched"] == hashes["sklearn"]
    return out


def full_round(count: int, warmup: int, rounds: int, seed: int = 0) -> dict:
    sim = Simulation(scenario_for(count), seed=seed)
    for _ in range(warmup):
        sim.step()
    everyone = np.arange(count)
    lattice = sim.positions[:, None, None, :] + sim.window_geometry.points[None]  # the whole window
    k, a, s, _ = lattice.shape
    points = np.ascontiguousarray(lattice.reshape(k, a * s, 2))
    out = {}
    preds = {}
    for name, cls in (("batched", BatchedGP), ("sklearn", SklearnGP)):
        backend = cls(sim.scenario.gp, count, sim.scenario.gp.capacity)
        start = time.process_time()
        for _ in range(rounds):
            backend.forget(everyone)  # every robot fits afresh
            preds[name] = backend.predict(sim.store, everyone, points)
        out[name] = (time.process_time() - start) / rounds
    out["ratio"] = out["sklearn"] / out["batched"]
    out["max_diff"] = max(float(np.abs(preds["batched"][i] - preds["sklearn"][i]).max()) for i in (0, 1))
    return out


def one_robot(repeats: int = 200, seed: int = 0) -> dict:
    sc = scenario_for(36)
    gen = np.random.default_rng(seed)
    store = ObservationStore(1, sc.gp.capacity)
    track = np.clip(np.cumsum(gen.normal(0, 1.5, (400, 2)), axis=0) + 32, 0, 64)
    for t, p in enumerate(track):
        store.add(np.array([0]), p[None], gen.random(1), t, gen)
    points = (track[-1] + gen.uniform(-5, 5, (128, 2)))[None]
    robot = np.array([0])
    out = {}
    for name, cls in (("batched", BatchedGP), ("sklearn", SklearnGP)):
        for case, refit, call in (("E, refit", True, "predict"), ("D, refit", True, "predict_mean"),
                                  ("E", False, "predict"), ("D", False, "predict_mean")):
            backend = cls(sc.gp, 1, sc.gp.capacity)
            getattr(backend, call)(store, robot, points)
            start = time.process_time()
            for _ in range(repeats):
                if refit:
                    backend.forget(robot)  # a fresh fit
                getattr(backend, call)(store, robot, points)
            out[(case, name)] = (time.process_time() - start) / repeats
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, nargs="*", default=[36, 1000])
    parser.add_argument("--warmup", type=int, default=300)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    print(f"GP benchmark on {platform.machine()} ({platform.processor() or 'cpu'}), numpy {np.__version__}, 1 BLAS thread")
    with one_blas_thread():
        print("\n| robots | batched GP ms/step | sklearn GP ms/step | GP ratio | whole step ratio | same run |")
        print("|---:|---:|---:|---:|---:|---|")
        for count in args.robots:
            steps = args.steps if count <= 100 else max(10, args.steps // 10)
            r = planning_step(count, args.warmup, steps)
            print(f"| {count} | {r['batched'] * 1e3:.3f} | {r['sklearn'] * 1e3:.2f} | {r['ratio']:.1f}x | "
                  f"{r['step_ratio']:.1f}x | {r['same_run']} |", flush=True)
        print("\n| robots | batched ms/full round | sklearn ms/full round | ratio | max diff |")
        print("|---:|---:|---:|---:|---:|")
        for count in args.robots:
            r = full_round(count, args.warmup, 5 if count <= 100 else 1)
            print(f"| {count} | {r['batched'] * 1e3:.2f} | {r['sklearn'] * 1e3:.1f} | {r['ratio']:.1f}x | {r['max_diff']:.1e} |", flush=True)
        r = one_robot()
        print("\n| one robot, 100 stored points, 128 lattice points | batched us | sklearn us | ratio |")
        print("|---|---:|---:|---:|")
        for case in ("E, refit", "D, refit", "E", "D"):
            b, k = r[(case, "batched")], r[(case, "sklearn")]
            print(f"| {case} | {b * 1e6:.0f} | {k * 1e6:.0f} | {k / b:.1f}x |", flush=True)


if __name__ == "__main__":
    main()
