"""Each robot's communication map: the GP backends, fitted to the observation store
(:mod:`swarmsim.store`, Algorithm 4).

The GP has zero prior mean and the kernel ``variance * Matern(length_scale, nu)``
of scikit-learn, with ``gp.noise`` added to the diagonal. Two backends give the
same mean and standard deviation:

- :class:`SklearnGP`, one ``GaussianProcessRegressor(optimizer=None)`` per robot
  (the correctness oracle);
- :class:`BatchedGP` (default), the same mathematics in compiled kernels
  (:mod:`swarmsim.kernels.gp`): each robot's Cholesky factor is updated in place
  for the slots written since its last fit, never refactorised.
"""

from __future__ import annotations

import numpy as np

from swarmsim import jit
from swarmsim.config import GpConfig
from swarmsim.forgetting import expired
from swarmsim.jit import arg
from swarmsim.kernels import gp as kgp
from swarmsim.kernels import matern as kmatern
from swarmsim.kernels import planning as kplanning
from swarmsim.kernels.matern import nu_code, scale_of
from swarmsim.process import OneThread
from swarmsim.store import ObservationStore


def matern(dist: np.ndarray, cfg: GpConfig) -> np.ndarray:
    """``variance * Matern(nu)`` of distances, as scikit-learn defines it (the compiled formula)."""
    dist = arg(dist, np.float64)
    out = np.empty_like(dist)
    kmatern.of_distances(dist.reshape(-1), scale_of(cfg.nu, cfg.length_scale), cfg.variance, nu_code(cfg.nu),
                         out.reshape(-1))
    return out


class GPBackend:
    """The interface shared by the GP backends: predict mean and std for some robots.

    ``update=False`` asks for a read that leaves the backend's state as it was (what a
    viewer does between steps): the step's own predictions are the only ones that may
    bring a robot's GP in step with its store for good.
    """

    def __init__(self, cfg: GpConfig, count: int):
        self.cfg = cfg
        self.count = count
        self.fitted_version = np.full(count, -1, dtype=np.int64)
        self.fits = 0  # number of robot refits, for benchmarks and tests

    def predict(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray,
                update: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std of robots ``idx`` at ``points`` of shape ``(len(idx), P, 2)``."""
        return self._predict(store, idx, points, with_std=True, update=update)

    def predict_mean(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray,
                     update: bool = True) -> np.ndarray:
        """The mean alone (what a robot in D plans with), without solving for the variance."""
        return self._predict(store, idx, points, with_std=False, update=update)[0]

    def _predict(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray,
                 with_std: bool, update: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Mean, and std if ``with_std`` (else None): what each backend implements."""
        raise NotImplementedError

    def forget(self, idx: np.ndarray) -> None:
        """Drop what the backend holds for robots ``idx``: their next prediction fits afresh."""
        self.fitted_version[idx] = -1

    def window_rewards(self, store: ObservationStore, idx: np.ndarray, positions: np.ndarray,
                       exploring: np.ndarray, geometry, size: float, include_centre: bool,
                       explore_reward: str) -> tuple[np.ndarray, np.ndarray]:
        """The planning step's area rewards ``(k, A)`` and candidate flags of robots ``idx`` at
        ``positions`` (docs/model.md, "Planning"), for either backend.

        ``geometry`` is the planner's :class:`~swarmsim.planners.base.WindowGeometry`. The
        compiled :mod:`swarmsim.kernels.planning` gives the lattice points that count and sums
        the rewards; the backend only predicts there (:meth:`predict_lattice`).
        """
        idx, exploring = arg(idx, np.int64), arg(exploring, bool)
        k, areas = len(idx), len(geometry.centroids)
        points = np.empty((k, geometry.points.shape[0] * geometry.points.shape[1], 2))
        counts, area_of = np.empty(k, dtype=np.int64), np.empty(points.shape[:2], dtype=np.int64)
        valid = np.empty((k, areas), dtype=bool)
        kplanning.lattice(arg(positions, np.float64), geometry.centroids, geometry.points, float(size),
                          geometry.left_out(include_centre), points, counts, area_of, valid)
        mean, std = self.predict_lattice(store, idx, points, counts, exploring)
        rewards = np.empty((k, areas))
        explore = kplanning.CERTAINTY if explore_reward == "certainty" else kplanning.UNCERTAINTY
        kplanning.area_sums(mean, std, counts, area_of, exploring, explore, float(self.cfg.variance), rewards)
        return rewards, valid

    def predict_lattice(self, store: ObservationStore, idx: np.ndarray, points: np.ndarray, counts: np.ndarray,
                        exploring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The step's predictions for planning: row r at ``points[r, :counts[r]]``, the std where
        ``exploring[r]`` (E plans with it), else the mean (D); arrays shaped like ``points[..., 0]``,
        only the first ``counts[r]`` entries of a row meaningful. Robot by robot over :meth:`predict`
        (the batched backend plans in one compiled call instead: :meth:`BatchedGP.window_rewards`)."""
        mean, std = np.zeros(points.shape[:2]), np.zeros(points.shape[:2])
        for r in range(len(idx)):
            n = int(counts[r])
            if n == 0:
                continue
            at = np.ascontiguousarray(points[r:r + 1, :n])
            if exploring[r]:
                std[r, :n] = self.predict(store, idx[r:r + 1], at)[1][0]
            else:
                mean[r, :n] = self.predict_mean(store, idx[r:r + 1], at)[0]
        return mean, std


class BatchedGP(GPBackend):
    """Compiled GP for all robots: each robot's Cholesky factor is updated in place for the
    store slots written since its last fit (never refactorised); see :mod:`swarmsim.kernels.gp`."""

    def __init__(self, cfg: GpConfig, count: int, capacity: int):
        super().__init__(cfg, count)
        jit.load()
        self.L = np.zeros((count, capacity, capacity))
        self.px = np.zeros((count, capacity))
        self.py = np.zeros((count, capacity))
        self.pt = np.zeros((count, capacity))  # observation times, in factor order
        self.y = np.zeros((count, capacity))
        self.alpha = np.zeros((count, capacity))
        self.z = np.zeros((count, capacity))  # L^-1 y, kept with the factor (alpha = L^-T z)
        self.slot_of = np.zeros((count, capacity), dtype=np.int64)
        self.position = np.full((count, capacity), -1, dtype=np.int64)
        self.seen = np.zeros((count, capacity), dtype=np.int64)  # slot versions in the factor
        self.size = np.zeros(count, dtype=np.int64)
        self._params = (scale_of(cfg.nu, cfg.length_scale), float(cfg.variance), float(cfg.noise), nu_code(cfg.nu))
        self._max_age = -1 if cfg.max_age is None else int(cfg.max_age)
        self._rate = 0.0 if cfg.time_scale is None else 1.0 / cfg.time_scale  # of the temporal factor
        self._bind()

    _FACTOR = ("fitted_version", "seen", "px", "py", "pt", "y", "L", "alpha", "z", "slot_of", "position", "size")

    def _bind(self) -> None:
        """The kernels' arguments after the store's: the factor arrays (never replaced), the kernel's parameters."""
        self._tail = (*(getattr(self, name) for name in self._FACTOR), *self._params)

    def _state(self, store: ObservationStore, idx: np.ndarray) -> tuple:
        """The GP kernels' arguments for robots ``idx`` (only their stores are brought up to date)."""
        return (*store.gp_arrays(idx), *self._tail, int(store.now), self._max_age, self._rate)

    def _stale(self, store: ObservationStore, idx: np.ndarray) -> np.ndarray:
        """Which robots' factors are behind their stores (a write, or an observation expired since)."""
        stale = self.fitted_version[idx] != store.version[idx]
        if self._max_age >= 0:
            held = np.arange(store.capacity) < self.size[idx][:, None]
            stale |= (held & (store.now - self.pt[idx] > self._max_age)).any(axis=1)
        return stale

    def _predict_kernel(self, gp, rows, points, counts, want_mean, want_std, now, mean, std) -> None:
        kgp.predict(rows, points, counts, want_mean, want_std, gp.px, gp.py, gp.pt, gp.L, gp.alpha, gp.size,
                    self._params[0], self._params[1], self._params[3], float(now), self._rate, mean, std)

    @staticmethod
    def _check(result: int) -> int:
        """The kernels return a count, or ``-1 - i`` when robot i's kernel matrix is not positive definite."""
        if result < 0:
            raise np.linalg.LinAlgError(f"GP kernel matrix of robot {-1 - result} is not positive definite")
        return result

    def forget(self, idx: np.ndarray) -> None:
        super().forget(idx)
        self.size[idx] = 0
        self.position[idx] = -1
        self.seen[idx] = 0
        self.L[idx] = 0.0

    def sync(self, store: ObservationStore, idx: np.ndarray) -> None:
        """Bring the GPs of robots ``idx`` in step with their stores, for good."""
        idx = arg(idx, np.int64)
        self.fits += self._check(kgp.sync(idx, *self._state(store, idx)))

    def window_rewards(self, store, idx, positions, exploring, geometry, size, include_centre, explore_reward):
        """As :meth:`GPBackend.window_rewards`, in one compiled call robot by robot (lattice, sync for
        good, prediction while the robot's factor is in cache, area sums: :func:`swarmsim.kernels.planning.rewards`)."""
        k, areas = len(idx), len(geometry.centroids)
        rewards, valid = np.empty((k, areas)), np.empty((k, areas), dtype=bool)
        self._rewards_kernel(store, arg(idx, np.int64), arg(positions, np.float64), arg(exploring, bool), geometry,
                             float(size), geometry.left_out(include_centre),
                             kplanning.CERTAINTY if explore_reward == "certainty" else kplanning.UNCERTAINTY,
                             rewards, valid)
        return rewards, valid

    def _rewards_kernel(self, store, idx, positions, exploring, geometry, size, centre, explore, rewards, valid):
        self.fits += self._check(kplanning.rewards(positions, geometry.centroids, geometry.points, size, centre, idx,
                                                   exploring, explore, *self._state(store, idx), rewards, valid))

    def _predict(self, store, idx, points, with_std: bool, update: bool):
        idx = arg(idx, np.int64)
        points = arg(points, np.float64)
        gp, rows = self, idx
        if update:
            self.sync(store, idx)
        elif self._stale(store, idx).any():
            gp, rows = self._synced_copy(store, idx), np.arange(len(idx), dtype=np.int64)
        k, count = points.shape[:2]
        mean = np.empty((k, count))
        std = np.empty((k, count)) if with_std else _NO_STD
        flags = np.ones(k, dtype=bool)
        self._predict_kernel(gp, rows, points, np.full(k, count, dtype=np.int64), flags,
                             flags if with_std else ~flags, store.now, mean, std)
        return mean, std if with_std else None

    def _synced_copy(self, store: ObservationStore, idx: np.ndarray) -> BatchedGP:
        """The GPs of robots ``idx`` (row r: robot idx[r]), copied and synced: a read of a
        map never changes the GP state (a sync's last bits depend on when it happens)."""
        copy = object.__new__(BatchedGP)
        copy.cfg, copy.count, copy.fits, copy._params = self.cfg, len(idx), 0, self._params
        copy._max_age, copy._rate = self._max_age, self._rate
        for name in self._FACTOR:
            setattr(copy, name, getattr(self, name)[idx])
        copy._bind()
        copy.sync(store.view(idx), np.arange(len(idx), dtype=np.int64))
        return copy


_NO_STD = np.empty((0, 0))


class SklearnGP(GPBackend):
    """One scikit-learn ``GaussianProcessRegressor(optimizer=None)`` per robot, with the kernel
    of :func:`swarmsim.sklearn_covariance.oracle_covariance`; forgetting (:mod:`swarmsim.forgetting`)
    by leaving expired observations out of the fit and, with a time scale, the time as a
    third input column, predicted at ``store.now``."""

    def __init__(self, cfg: GpConfig, count: int, capacity: int):
        super().__init__(cfg, count)
        # scikit-learn takes seconds to import: only the oracle backend loads it
        from sklearn.gaussian_process import GaussianProcessRegressor

        from swarmsim.sklearn_covariance import oracle_covariance

        kernel = oracle_covariance(cfg)
        self._models = [
            GaussianProcessRegressor(kernel=kernel, alpha=cfg.noise, optimizer=None, normalize_y=False)
            for _ in range(count)
        ]
        self._fitted = [None] * count  # (store version, observations kept) of each robot's fit
        self._one_thread = OneThread()  # fits and predictions on one BLAS thread, whatever the caller's

    def forget(self, idx: np.ndarray) -> None:
        super().forget(idx)
        for i in np.atleast_1d(idx):
            self._fitted[int(i)] = None

    def _inputs(self, pos: np.ndarray, times) -> np.ndarray:
        if self.cfg.time_scale is None:
            return pos
        return np.column_stack([pos, np.broadcast_to(np.asarray(times, dtype=np.float64), len(pos))])

    def _predict(self, store, idx, points, with_std: bool, update: bool):
        with self._one_thread:
            return self._fit_and_predict(store, idx, points, with_std)

    def _fit_and_predict(self, store, idx, points, with_std: bool):
        # A refit is a fresh fit of the current store, whatever came before: ``update`` changes nothing.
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
