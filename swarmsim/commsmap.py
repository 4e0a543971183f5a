"""Each robot's communication map: the observation store (Algorithm 4) and the GP backends.

The store keeps at most ``gp.capacity`` observations (position, obs_c, time) per
robot. Below capacity a new observation is appended. At capacity, if the new
point's distance to its nearest stored point is greater than the smallest
nearest-neighbour distance inside the store, one of the two points of that
closest pair (chosen at random) is replaced by it.

The GP has zero prior mean and the kernel ``variance * Matern(length_scale, nu)``
of scikit-learn, with ``gp.noise`` added to the diagonal. Two backends give the
same mean and standard deviation:

- :class:`SklearnGP`, one ``GaussianProcessRegressor(optimizer=None)`` per robot
  (the correctness oracle);
- :class:`BatchedGP` (default), the same mathematics for many robots at once
  (stacked Cholesky factors and batched triangular solves), refitting a robot
  only when its store changed since its last fit.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import blas, lapack
from scipy.spatial.distance import cdist

from swarmsim.forgetting import expired
from swarmsim.scenario import GpConfig


class ObservationStore:
    """Stores of all robots as arrays: ``pos (N, cap, 2)``, ``value``, ``time``, ``count``."""

    def __init__(self, count: int, capacity: int):
        self.capacity = int(capacity)
        self.pos = np.zeros((count, capacity, 2))
        self.value = np.zeros((count, capacity))
        self.time = np.zeros((count, capacity), dtype=np.int64)
        self.count = np.zeros(count, dtype=np.int64)
        self.now = 0  # the step the maps are read at (set by the simulation; forgetting uses it)
        self.version = np.zeros(count, dtype=np.int64)  # bumped on every change
        self.slot_version = np.zeros((count, capacity), dtype=np.int64)  # bumped when a slot is written
        self._pair = np.full((count, capacity, capacity), np.inf)  # pairwise distances, inf unused
        self.nn_dist = np.full((count, capacity), np.inf)  # nearest-neighbour distance in store

    def add(self, idx: np.ndarray, points: np.ndarray, values: np.ndarray, t: int, rng: np.random.Generator) -> None:
        """Offer one observation to each robot in ``idx`` (Algorithm 4).

        Draws one uniform per robot that is at capacity, whether or not it replaces.
        """
        if len(idx) == 0:
            return
        full = self.count[idx] >= self.capacity
        self._append(idx[~full], points[~full], values[~full], t)
        if full.any():
            self._replace(idx[full], points[full], values[full], t, rng.random(int(full.sum())))

    def _distances(self, idx: np.ndarray, points: np.ndarray) -> np.ndarray:
        delta = self.pos[idx] - points[:, None, :]
        dist = np.hypot(delta[..., 0], delta[..., 1])
        dist[np.arange(self.capacity)[None, :] >= self.count[idx][:, None]] = np.inf
        return dist

    def _write(self, idx: np.ndarray, slot: np.ndarray, points, values, t, dist: np.ndarray) -> None:
        dist[np.arange(len(idx)), slot] = np.inf
        self.pos[idx, slot] = points
        self.value[idx, slot] = values
        self.time[idx, slot] = t
        self._pair[idx, slot, :] = dist
        self._pair[idx, :, slot] = dist
        self.version[idx] += 1
        self.slot_version[idx, slot] += 1

    def _append(self, idx: np.ndarray, points: np.ndarray, values: np.ndarray, t: int) -> None:
        if len(idx) == 0:
            return
        slot = self.count[idx].copy()
        dist = self._distances(idx, points)
        self._write(idx, slot, points, values, t, dist)
        self.count[idx] += 1
        self.nn_dist[idx] = np.minimum(self.nn_dist[idx], dist)
        self.nn_dist[idx, slot] = dist.min(axis=1)

    def _replace(self, idx: np.ndarray, points, values, t: int, u: np.ndarray) -> None:
        dist = self._distances(idx, points)
        nearest_new = dist.min(axis=1)
        closest_a = np.argmin(self.nn_dist[idx], axis=1)
        closest = self.nn_dist[idx, closest_a]
        go = nearest_new > closest
        if not go.any():
            return
        idx, dist, a, u = idx[go], dist[go], closest_a[go], u[go]
        b = np.argmin(self._pair[idx, a, :], axis=1)
        slot = np.where(u < 0.5, a, b)
        rows = np.arange(len(idx))
        # Nearest-neighbour distances, updated exactly: a slot whose nearest was the replaced
        # point is recomputed from its row, every other slot can only get closer to the new one.
        old = self._pair[idx, :, slot]
        lost = old == self.nn_dist[idx]
        lost[rows, slot] = False
        self._write(idx, slot, points[go], values[go], t, dist)
        nn = np.minimum(self.nn_dist[idx], dist)
        nn[rows, slot] = dist.min(axis=1)
        r, j = np.nonzero(lost)
        nn[r, j] = self._pair[idx[r], j, :].min(axis=1)
        self.nn_dist[idx] = nn

    def pair_distances(self, robots: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """Distances from slot ``slots[m]`` of robot ``robots[m]`` to all its slots, inf where unused."""
        return self._pair[robots, slots, :]

    def observations(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of robot i's stored positions, values and times."""
        n = int(self.count[i])
        return self.pos[i, :n].copy(), self.value[i, :n].copy(), self.time[i, :n].copy()


_MATERN_SCALE = {0.5: 1.0, 1.5: np.sqrt(3.0), 2.5: np.sqrt(5.0)}  # sqrt(2 nu)


def matern(dist: np.ndarray, cfg: GpConfig, out: np.ndarray | None = None) -> np.ndarray:
    """``variance * Matern(nu)`` of distance, as scikit-learn computes it.

    With ``out`` (which may be ``dist`` itself) the result is written in place.
    """
    # m = -s with s = sqrt(2 nu) d / l; negating the scale is exact, and saves a pass.
    m = dist * -(_MATERN_SCALE[cfg.nu] / cfg.length_scale)
    k = np.exp(m, out=out)
    if cfg.nu == 1.5:
        np.subtract(1.0, m, out=m)
        k *= m  # (1 + s) exp(-s)
    elif cfg.nu == 2.5:
        poly = m * m
        poly /= 3.0
        poly -= m
        poly += 1.0
        k *= poly  # (1 + s + s^2 / 3) exp(-s)
    if cfg.variance != 1.0:
        k *= cfg.variance
    return k


# Robots per block of batched GP work: large enough to amortise numpy's per-call cost,
# small enough that a block's cross-kernel (CHUNK x points x capacity) stays in cache.
CHUNK = 8


class GPBackend:
    """The interface shared by the GP backends: predict mean and std for some robots."""

    def __init__(self, cfg: GpConfig, count: int):
        self.cfg = cfg
        self.count = count
        self.fitted_version = np.full(count, -1, dtype=np.int64)
        self.fits = 0  # number of robot refits, for benchmarks and tests

    def predict(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std of robots ``idx`` at ``points`` of shape ``(len(idx), P, 2)``."""
        return self._predict(store, idx, points, with_std=True)

    def predict_mean(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray) -> np.ndarray:
        """The mean alone (what a robot in D plans with), without solving for the variance."""
        return self._predict(store, idx, points, with_std=False)[0]

    def _predict(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray,
                 with_std: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Mean, and std if ``with_std`` (else None): what each backend implements."""
        raise NotImplementedError


class BatchedGP(GPBackend):
    """Stacked Cholesky factors for all robots, refitted only when a store changed."""

    def __init__(self, cfg: GpConfig, count: int, capacity: int):
        super().__init__(cfg, count)
        self.chol = np.tile(np.eye(capacity), (count, 1, 1))
        self.alpha = np.zeros((count, capacity))
        # Kernel matrices of the stores, updated row by row for the slots written since the last fit.
        self.kmat = np.zeros((count, capacity, capacity))
        self.k_slot_version = np.zeros((count, capacity), dtype=np.int64)

    def _update_kernel(self, store: ObservationStore, idx: np.ndarray) -> None:
        rows, slots = np.nonzero(store.slot_version[idx] != self.k_slot_version[idx])
        if len(rows) == 0:
            return
        robots = idx[rows]
        dist = store.pair_distances(robots, slots)
        used = np.isfinite(dist)
        krow = matern(np.where(used, dist, 0.0), self.cfg)
        krow[~used] = 0.0
        self.kmat[robots, slots, :] = krow
        self.kmat[robots, :, slots] = krow
        self.k_slot_version[robots, slots] = store.slot_version[robots, slots]

    def _refit(self, store: ObservationStore, idx: np.ndarray) -> None:
        for start in range(0, len(idx), CHUNK):
            self._update_kernel(store, idx[start:start + CHUNK])
        cfg = self.cfg
        cap = store.capacity
        diag = np.arange(cap)
        # LAPACK directly, one robot at a time: numpy's and scipy's batched wrappers cost more
        # than the factorisations. A C-order L is the F-order upper factor U = L^T, so
        # dpotrf/dpotrs work on the rows in place without copies.
        for i in idx:
            n = int(store.count[i])
            k = self.kmat[i].copy()
            k[diag, diag] = 1.0
            k[diag[:n], diag[:n]] = cfg.variance + cfg.noise
            u, info = lapack.dpotrf(k.T, lower=0, clean=1, overwrite_a=1)
            if info != 0:
                raise np.linalg.LinAlgError(f"GP kernel matrix of robot {i} is not positive definite")
            self.chol[i] = u.T
            y = np.zeros(cap)
            y[:n] = store.value[i, :n]
            self.alpha[i] = lapack.dpotrs(u, y, lower=0)[0]
        self.fitted_version[idx] = store.version[idx]
        self.fits += len(idx)

    def _refit_stale(self, store: ObservationStore, idx: np.ndarray) -> None:
        stale = idx[self.fitted_version[idx] != store.version[idx]]
        if len(stale):
            self._refit(store, np.unique(stale))

    def _cross(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Kernel between each robot's points and its stored observations, 0 for unused slots."""
        ks = np.zeros((len(idx), points.shape[1], store.capacity))
        counts = store.count[idx]
        for row, i in enumerate(idx):
            ks[row, :, :counts[row]] = cdist(points[row], store.pos[i, :counts[row]])
        matern(ks, self.cfg, out=ks)
        for row in np.flatnonzero(counts < store.capacity):
            ks[row, :, counts[row]:] = 0.0  # unused slots
        return ks

    def _predict(self, store, idx, points, with_std: bool):
        idx = np.asarray(idx, dtype=np.intp)
        self._refit_stale(store, idx)
        mean = np.empty(points.shape[:2])
        var = np.empty(points.shape[:2]) if with_std else None
        for start in range(0, len(idx), CHUNK):
            part = slice(start, start + CHUNK)
            ks = self._cross(store, idx[part], points[part])
            mean[part] = np.einsum("rpc,rc->rp", ks, self.alpha[idx[part]])
            if not with_std:
                continue
            for row, i in enumerate(idx[part], start):
                # V = K*^T solved from the right, V U = K* with U = L^T: the right-side solve is
                # about 1.4x faster than dtrtrs on the transposed system in OpenBLAS.
                v = blas.dtrsm(1.0, self.chol[i].T, ks[row - start], side=1, lower=0)
                var[row] = self.cfg.variance - np.einsum("pc,pc->p", v, v)
        return mean, None if var is None else np.sqrt(np.maximum(var, 0.0))


class SklearnGP(GPBackend):
    """One scikit-learn ``GaussianProcessRegressor(optimizer=None)`` per robot, with the kernel
    of :func:`swarmsim.sklearn_kernel.oracle_kernel`; forgetting (:mod:`swarmsim.forgetting`)
    by leaving expired observations out of the fit and, with a time scale, the time as a
    third input column, predicted at ``store.now``."""

    def __init__(self, cfg: GpConfig, count: int, capacity: int):
        super().__init__(cfg, count)
        from sklearn.gaussian_process import GaussianProcessRegressor

        from swarmsim.sklearn_kernel import oracle_kernel

        kernel = oracle_kernel(cfg)
        self._models = [
            GaussianProcessRegressor(kernel=kernel, alpha=cfg.noise, optimizer=None, normalize_y=False)
            for _ in range(count)
        ]
        self._fitted = [None] * count  # (store version, observations kept) of each robot's fit

    def _inputs(self, pos: np.ndarray, times) -> np.ndarray:
        if self.cfg.time_scale is None:
            return pos
        return np.column_stack([pos, np.broadcast_to(np.asarray(times, dtype=np.float64), len(pos))])

    def _predict(self, store, idx, points, with_std: bool):
        cfg = self.cfg
        mean = np.zeros(points.shape[:2])
        std = np.full(points.shape[:2], np.sqrt(cfg.variance)) if with_std else None
        for row, i in enumerate(np.asarray(idx)):
            n = int(store.count[i])
            keep = ~expired(store.time[i, :n], store.now, cfg.max_age)
            if not keep.any():
                continue  # the prior
            model = self._models[i]
            # Between two writes of a store its expired set only grows, so its size names it.
            key = (int(store.version[i]), int(keep.sum()))
            if self._fitted[i] != key:
                model.fit(self._inputs(store.pos[i, :n][keep], store.time[i, :n][keep]), store.value[i, :n][keep])
                self._fitted[i] = key
                self.fitted_version[i] = store.version[i]
                self.fits += 1
            query = self._inputs(points[row], store.now)
            if with_std:
                mean[row], std[row] = model.predict(query, return_std=True)
            else:
                mean[row] = model.predict(query)
        return mean, std


BACKENDS = {"batched": BatchedGP, "sklearn": SklearnGP}


def make_backend(cfg: GpConfig, count: int) -> GPBackend:
    """The backend named by ``gp.backend``."""
    return BACKENDS[cfg.backend](cfg, count, cfg.capacity)
