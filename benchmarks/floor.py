"""Lower bounds: how fast could one step of the issue-7 run be, at best, on this machine?

The run of docs/performance.md (36 robots, 64 x 64, DMMD + CA-Co, continuous layout,
no stop at consensus) is replayed once to count, per step, the GP work that the model
itself demands: refits of changed stores (and how many slots changed) and the back
substitution of each refit's ``alpha = K^-1 y``, cross-kernel evaluations from positions
(the distances and Matern's formula of them), variance solves of the robots that plan in
E, mean products of those that plan in D. Then each of those kernels is timed alone, on this machine's OpenBLAS
and on one thread, in its fastest formulation found (upper or lower factor; a refit at
the cheaper of a fresh dpotrf and in-place updates per changed slot; the variance at
the cheaper of a triangular solve and an inverse plus a triangular multiply), with no
Python, no bookkeeping and no copies around it. Kernels are timed at the planning
robots' mean store size and mean lattice size, an approximation of the mean cost.
The physics floor is chipmunk's C step at the scenario's sub-steps, replaying the
velocities that the run set. The sum is what an exact implementation that keeps the
model (exact GP, same physics) cannot beat on this BLAS; radio, decisions, store
updates and planning are not in it.

A second column prices the same floating-point work at the machine's peak DGEMM rate
(1000 x 1000, one thread): the bound of a hand-written kernel that ran at peak.

All times are the process's CPU time (``time.process_time``): on a machine shared with
other work that is what an idle core would take, and side-by-side ratios hold.

    python benchmarks/floor.py --warmup 0 --steps 9000     # the issue-7 run, whole
    python benchmarks/floor.py --robots 1000 --no-oracle --warmup 500 --steps 100
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numba
import numpy as np
from common import paper_density_side
from scipy.linalg import blas, lapack
from scipy.spatial.distance import cdist

from swarmsim import Simulation, load_scenario
from swarmsim.commsmap import matern
from swarmsim.kernels import planning as kplanning
from swarmsim.kernels.matern import nu_code, row, scale_of
from swarmsim.physics import Arena
from swarmsim.process import one_blas_thread


@numba.njit  # not cached: the benchmark writes nothing
def cross_rows(qx, qy, px, py, n, scale, variance, code, out):
    """The cross-kernel from positions, one compiled Matern row (distances, then the formula) a point."""
    for a in range(len(qx)):
        row(qx[a], qy[a], px, py, n, scale, variance, code, out[a])


def lattice_counts(positions, geometry, size, include_centre) -> np.ndarray:
    """The lattice points each planning robot predicts at (the compiled planning path's own count)."""
    k, (areas, samples) = len(positions), geometry.points.shape[:2]
    points, counts = np.empty((k, areas * samples, 2)), np.empty(k, dtype=np.int64)
    kplanning.lattice(np.ascontiguousarray(positions, dtype=np.float64), geometry.centroids, geometry.points,
                      float(size), geometry.left_out(include_centre), points, counts,
                      np.empty(points.shape[:2], dtype=np.int64), np.empty((k, areas), dtype=bool))
    return counts


class CountingBackend:
    """Wraps a GP backend and records, per planning call, how many robots predict what and how
    many refit (and how many store slots each refit changed)."""

    def __init__(self, inner):
        self.inner = inner
        self.e_points: list[int] = []  # lattice points of each robot that predicts mean and std
        self.d_points: list[int] = []  # lattice points of each robot that predicts the mean only
        self.store_sizes: list[int] = []
        self.seconds = 0.0
        self.e_fits = 0  # refits made for robots that predict mean and std
        self.fits = 0  # refits made for planning (the map error's samples sync stores too, elsewhere)
        self.inverses = 0  # factor versions first used in E (each would need L^-1 once)
        self.changed_slots: list[int] = []  # per refit: store slots written since the last fit
        self._inverse_of: dict[int, int] = {}

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def window_rewards(self, store, idx, positions, exploring, geometry, size, include_centre, explore_reward):
        idx = np.asarray(idx)
        points = lattice_counts(positions, geometry, size, include_centre)
        self.store_sizes.extend(int(c) for c in store.count[idx])
        self.e_points.extend(int(p) for p in points[exploring])
        self.d_points.extend(int(p) for p in points[~exploring])
        stale = np.unique(idx[self.inner.fitted_version[idx] != store.version[idx]])
        if hasattr(self.inner, "seen"):  # the batched backend records the slot versions it holds
            used = np.arange(store.capacity)[None, :] < store.count[stale][:, None]
            self.changed_slots.extend(((store.slot_version[stale] != self.inner.seen[stale]) & used).sum(axis=1))
        e_stale = np.isin(idx[exploring], stale).sum()
        start, fits = time.process_time(), self.inner.fits
        out = self.inner.window_rewards(store, idx, positions, exploring, geometry, size, include_centre,
                                        explore_reward)
        self.seconds += time.process_time() - start
        self.fits += self.inner.fits - fits
        self.e_fits += int(e_stale)
        for i in idx[exploring]:
            version = int(self.inner.fitted_version[i])
            if self._inverse_of.get(int(i)) != version:
                self._inverse_of[int(i)] = version
                self.inverses += 1
        return out


def record_velocities(arena: Arena) -> list[np.ndarray]:
    """Make ``arena`` keep a copy of every velocity array it is given; return that list."""
    seen: list[np.ndarray] = []
    set_velocities = arena.set_velocities

    def recording(velocity: np.ndarray) -> None:
        seen.append(velocity.copy())
        set_velocities(velocity)

    arena.set_velocities = recording
    return seen


def best_time(fn, repeats: int = 300, rounds: int = 7) -> float:
    """Seconds per call, the best of ``rounds`` timings of ``repeats`` calls."""
    fn()
    best = math.inf
    for _ in range(rounds):
        start = time.process_time()
        for _ in range(repeats):
            fn()
        best = min(best, (time.process_time() - start) / repeats)
    return best


def scenario(backend: str, robots: int):
    size = paper_density_side(robots)
    return load_scenario("scenarios/continuous.yaml", [
        "decision.strategy=dmmd", "planner.movement=caco", "run.stop_at_consensus=false", f"gp.backend={backend}",
        f"swarm.count={robots}", f"arena.size={size}"])


def replay(robots: int, warmup: int, steps: int, seed: int, oracle: bool) -> dict:
    """Count the GP work per step; also the measured seconds per step of the backends."""
    out = {}
    for backend in ("batched", "sklearn") if oracle else ("batched",):
        sim = Simulation(scenario(backend, robots), seed=seed)
        for _ in range(warmup):
            sim.step()
        counter = CountingBackend(sim.gp)
        sim.gp = counter
        if backend == "batched":
            out["start"] = sim.positions.copy()
            out["velocities"] = record_velocities(sim.arena)
        start = time.process_time()
        for _ in range(steps):
            sim.step()
        out[f"{backend}_step"] = (time.process_time() - start) / steps
        out[f"{backend}_gp"] = counter.seconds / steps
        if backend == "batched":
            out.update(sim=sim, e=len(counter.e_points) / steps, d=len(counter.d_points) / steps,
                       fits=counter.fits / steps, e_fits=counter.e_fits / steps,
                       inverses=counter.inverses / steps, changed=np.array(counter.changed_slots),
                       points=int(np.mean(counter.e_points + counter.d_points)),
                       full=float(np.mean(np.array(counter.store_sizes) == sim.scenario.gp.capacity)),
                       size=int(np.mean(counter.store_sizes)))
    return out


def kernels(sim: Simulation, n: int, points: int, repeats: int) -> dict:
    """Seconds of each unavoidable kernel for one robot with ``n`` stored observations."""
    cfg = sim.scenario.gp
    i = int(np.argmax(sim.store.count))
    stored = sim.store.pos[i, :n]
    gen = np.random.default_rng(0)
    lattice = stored[-1] + gen.uniform(-5, 5, (points, 2))
    k = matern(cdist(stored, stored), cfg) + cfg.noise * np.eye(n)
    u = lapack.dpotrf(k, lower=0)[0]  # F-order upper factor
    ks = np.asfortranarray(matern(cdist(lattice, stored), cfg))  # (points, n)
    kst = np.asfortranarray(ks.T)
    lower = np.asfortranarray(u.T)
    inv = np.asfortranarray(lapack.dtrtri(lower, lower=1)[0])
    alpha = gen.random(n)
    buffer = np.empty((points, n))
    qx, qy = lattice[:, 0].copy(), lattice[:, 1].copy()
    px, py = stored[:, 0].copy(), stored[:, 1].copy()
    scale, code = scale_of(cfg.nu, cfg.length_scale), nu_code(cfg.nu)
    solves = {
        "dtrsm, right side": lambda: blas.dtrsm(1.0, u, ks, side=1, lower=0),
        "dtrsm, left side": lambda: blas.dtrsm(1.0, lower, kst, lower=1),
        "dtrmm with L^-1 given": lambda: blas.dtrmm(1.0, inv, kst, lower=1),
    }

    def timed(fn):
        return best_time(fn, repeats)

    solve_times = {name: timed(fn) for name, fn in solves.items()}
    kf = np.asfortranarray(k)
    vector = ks[0].copy()
    upper = np.asfortranarray(u)
    return {
        "dtrtri": min(timed(lambda: lapack.dtrtri(lower, lower=1)), timed(lambda: lapack.dtrtri(upper, lower=0))),
        "chol": min(timed(lambda: lapack.dpotrf(k, lower=0)), timed(lambda: lapack.dpotrf(kf, lower=1))),
        "dtrsv": timed(lambda: blas.dtrsv(lower, vector, lower=1)),
        # the cross-kernel from positions, the cheaper of scipy's distances and numpy's exp of them
        # (the formula's polynomial left out) and the compiled rows (distances, then Matern's formula)
        "cross": min(timed(lambda: np.exp(cdist(lattice, stored), out=buffer)),
                     timed(lambda: cross_rows(qx, qy, px, py, n, scale, cfg.variance, code, buffer))),
        "solve_variants": solve_times,
        "gemv": timed(lambda: ks @ alpha),
    }


def physics_replays(sim: Simulation, start: np.ndarray, velocities: list[np.ndarray], rounds: int) -> list[float]:
    """Seconds per timestep of pymunk alone, replaying the velocities the run set, ``rounds`` times
    (each on a fresh arena from ``start``).

    The sub-steps call chipmunk's C step directly, without pymunk's Python wrapper.
    """
    from pymunk._chipmunk import lib

    sc = sim.scenario
    substeps = sim.arena.substeps
    dt = 1.0 / substeps

    def replay_all():
        arena = Arena(sc.arena.size, start, sc.robot.radius, substeps)
        space = arena.space._space
        begin = time.process_time()
        for v in velocities:
            arena.set_velocities(v)
            for _ in range(substeps):
                lib.cpSpaceStep(space, dt)
        return (time.process_time() - begin) / len(velocities)

    return [replay_all() for _ in range(rounds)]


def physics(sim: Simulation, start: np.ndarray, velocities: list[np.ndarray]) -> float:
    """The best of three :func:`physics_replays`."""
    return min(physics_replays(sim, start, velocities, 3))


def peak_flops() -> float:
    a = np.random.default_rng(0).random((1000, 1000))
    return 2e9 / best_time(lambda: a @ a, repeats=3, rounds=3)


def floor_table(r: dict, kt: dict, phys: float, peak: float) -> tuple[list[tuple], float, float]:
    """The floor's terms, ``(label, per step, seconds each, seconds per step at peak DGEMM)``, and its
    totals in seconds per step (OpenBLAS, peak): the replay ``r``, kernel prices ``kt``, the physics."""
    n, m = r["size"], r["points"]
    variants = kt["solve_variants"]
    # The variance needs L^-1 K*: either a triangular solve per E robot, or L^-1 once per factor
    # used in E (dtrtri) and a triangular multiply per E robot. Take the cheaper per step.
    by_solve = r["e"] * min(variants["dtrsm, right side"], variants["dtrsm, left side"])
    by_inverse = r["inverses"] * kt["dtrtri"] + r["e"] * variants["dtrmm with L^-1 given"]
    solve, solve_peak = min(by_solve, by_inverse), r["e"] * n * n * m / peak
    # A refit is either a fresh dpotrf or, per changed slot, an update of the factor in place
    # (a row solve and a rank-1 update and downdate of the trailing block, priced as two
    # triangular solves of a vector). Each refit takes the cheaper; the mean of those minima.
    changed = r["changed"] if len(r["changed"]) else np.zeros(1)
    refit = float(np.mean(np.minimum(kt["chol"], changed * 2 * kt["dtrsv"])))
    refit_peak = float(np.mean(np.minimum(n ** 3 / 3, changed * 3 * n * n))) / peak
    how = "solve" if by_solve <= by_inverse else "L^-1 per factor + dtrmm"
    e = max(r["e"], 1e-9)
    rows = [  # label, per step, seconds each, seconds per step at peak
        (f"refit of a changed store ({np.mean(changed):.2f} slots changed): dpotrf or slot updates",
         r["fits"], refit, r["fits"] * refit_peak),
        ("alpha = K^-1 y after a refit: its back substitution (one dtrsv)", r["fits"], kt["dtrsv"],
         r["fits"] * n * n / peak),
        ("cross-kernel from positions: distances and Matern (E and D)", r["e"] + r["d"], kt["cross"],
         (r["e"] + r["d"]) * kt["cross"]),
        ("mean: one gemv (E and D)", r["e"] + r["d"], kt["gemv"], (r["e"] + r["d"]) * 2 * n * m / peak),
        (f"variance: L^-1 K* (E), cheapest: {how}", r["e"], solve / e, solve_peak),
        (f"pymunk C step x {r['sim'].arena.substeps} sub-steps, the run's velocities", 1, phys, phys),
    ]
    return rows, sum(count * each for _, count, each, _ in rows), sum(row[3] for row in rows)


def measure_floor(robots: int, warmup: int, steps: int, seed: int = 0, repeats: int = 300,
                  oracle: bool = False) -> dict:
    """Replay the run, price its kernels and its physics: the replay's figures with ``rows``,
    ``kernel_times``, ``peak``, ``floor_s`` and ``floor_peak_s`` (seconds per step)."""
    with one_blas_thread():
        r = replay(robots, warmup, steps, seed, oracle=oracle)
        # Kernels are timed at the mean sizes: an approximation of their mean cost (see the docstring).
        kt = kernels(r["sim"], r["size"], r["points"], repeats)
        phys = physics(r["sim"], r["start"], r["velocities"])
        peak = peak_flops()
    rows, total, total_peak = floor_table(r, kt, phys, peak)
    return {**r, "rows": rows, "kernel_times": kt, "peak": peak, "physics_s": phys, "floor_s": total,
            "floor_peak_s": total_peak}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, default=36)
    parser.add_argument("--warmup", type=int, default=300)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=300, help="calls per timing of each kernel")
    parser.add_argument("--no-oracle", action="store_true", help="skip the sklearn run (slow for large swarms)")
    args = parser.parse_args()
    r = measure_floor(args.robots, args.warmup, args.steps, args.seed, args.repeats, oracle=not args.no_oracle)
    kt, peak, n, m = r["kernel_times"], r["peak"], r["size"], r["points"]
    print(f"Floor of one step, {args.robots} robots, on {platform.machine()}, numpy {np.__version__}, 1 BLAS thread; "
          f"steps {args.warmup}-{args.warmup + args.steps}, seed {args.seed}\n")
    print(f"Per step: {r['e']:.2f} robots plan in E (mean + std), {r['d']:.2f} in D (mean), "
          f"{r['fits']:.2f} refits ({r['e_fits']:.2f} of them in E), {r['inverses']:.2f} factors first used in E; "
          f"{m} lattice points per robot on average; "
          f"planning robots' stores hold {n} observations on average ({100 * r['full']:.0f} % full); "
          f"kernels timed at that size.\n")
    print("| unavoidable work | per step | us each (OpenBLAS) | us per step (OpenBLAS) | us per step at peak DGEMM |")
    print("|---|---:|---:|---:|---:|")
    for label, count, each, at_peak in r["rows"]:
        print(f"| {label} | {count:.2f} | {each * 1e6:.1f} | {count * each * 1e6:.0f} | {at_peak * 1e6:.0f} |")
    total, total_peak, phys = r["floor_s"], r["floor_peak_s"], r["physics_s"]
    gp_floor, gp_peak = total - phys, total_peak - phys
    solve_peak = next(row[3] for row in r["rows"] if row[0].startswith("variance"))
    print(f"| **sum** | | | **{total * 1e6:.0f}** | **{total_peak * 1e6:.0f}** |\n")
    variants = kt["solve_variants"]
    print("| variance kernel, one robot | us |\n|---|---:|")
    for name, sec in {**variants, "dtrtri (L^-1)": kt["dtrtri"], "dpotrf (fresh factor)": kt["chol"],
                      "dtrsv (one vector)": kt["dtrsv"]}.items():
        print(f"| {name} | {sec * 1e6:.1f} |")
    print(f"\nPeak DGEMM (1000 x 1000, one thread): {peak / 1e9:.1f} GFLOP/s.")
    print(f"Measured: {1 / r['batched_step']:.0f} steps/s (batched), GP {r['batched_gp'] * 1e3:.3f} ms per step.")
    print(f"Floor: at most {1 / total:.0f} steps/s (OpenBLAS), {1 / total_peak:.0f} at peak DGEMM; "
          f"the GP alone at most {1 / gp_floor:.0f} steps/s; measured / floor = {r['batched_step'] / total:.1f}x.")
    if "sklearn_step" in r:
        print(f"sklearn: {1 / r['sklearn_step']:.0f} steps/s, GP {r['sklearn_gp'] * 1e3:.3f} ms per step; "
              f"GP ratio measured {r['sklearn_gp'] / r['batched_gp']:.1f}x, at most {r['sklearn_gp'] / gp_floor:.1f}x "
              f"(OpenBLAS floor), {r['sklearn_gp'] / gp_peak:.1f}x (peak); whole-step ratio measured "
              f"{r['sklearn_step'] / r['batched_step']:.1f}x, at most {r['sklearn_step'] / total:.1f}x (OpenBLAS floor), "
              f"{r['sklearn_step'] / total_peak:.1f}x (peak).")
        budget = r["sklearn_step"] / 50
        hard = phys + (r["e"] + r["d"]) * kt["cross"] + solve_peak
        print(f"50x would leave {budget * 1e6:.0f} us per step; pymunk's C step, the cross-kernel "
              f"and the variance's flops at peak DGEMM alone take {hard * 1e6:.0f} us.")


if __name__ == "__main__":
    main()
