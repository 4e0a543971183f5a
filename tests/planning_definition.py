"""The planning rewards of docs/model.md ("Planning") written out in numpy: the definition the
compiled path (:meth:`swarmsim.commsmap.GPBackend.window_rewards`) is tested against.

Not part of the package: the simulation has one implementation, the compiled one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmsim.planners.base import WindowGeometry


@dataclass(frozen=True)
class Candidates:
    """The areas around each planning robot: centroids, which may be chosen, and lattice points."""

    centroids: np.ndarray  # (k, A, 2) absolute
    valid: np.ndarray  # (k, A) bool
    points: np.ndarray  # (k, A, S*S, 2) absolute
    point_valid: np.ndarray  # (k, A, S*S) bool


def candidates(positions: np.ndarray, geometry: WindowGeometry, size: float, include_centre: bool) -> Candidates:
    """The candidate areas of robots at ``positions`` in a ``size x size`` arena."""
    centroids = positions[:, None, :] + geometry.centroids[None]
    inside = np.all((centroids >= 0) & (centroids <= size), axis=2)
    if not include_centre and geometry.centre >= 0:
        inside[:, geometry.centre] = False
    points = positions[:, None, None, :] + geometry.points[None]
    point_valid = np.all((points >= 0) & (points <= size), axis=3)
    return Candidates(centroids=centroids, valid=inside, points=points, point_valid=point_valid)


def area_rewards(
    mean: np.ndarray, std: np.ndarray, point_valid: np.ndarray, exploring: np.ndarray, explore_reward: str, variance: float
) -> np.ndarray:
    """Per-area rewards from GP predictions at the lattice points, shape ``(k, A)``."""
    sd = std / math.sqrt(variance)
    e_term = 1.0 - sd if explore_reward == "certainty" else sd
    d_term = np.clip(mean, 0.0, 1.0)
    per_point = np.where(exploring[:, None, None], e_term, d_term)
    return np.where(point_valid, per_point, 0.0).sum(axis=2)


def window_rewards(backend, store, idx, positions, exploring, geometry, size, include_centre, explore_reward):
    """The area rewards ``(k, A)`` and candidate flags, over :func:`candidates`, the backend's
    :meth:`~swarmsim.commsmap.GPBackend.predict` and :func:`area_rewards`."""
    cand = candidates(positions, geometry, size, include_centre)
    k, a, s, _ = cand.points.shape
    points = cand.points.reshape(k, a * s, 2)
    mean, std = np.zeros((k, a * s)), np.zeros((k, a * s))
    if exploring.any():
        mean[exploring], std[exploring] = backend.predict(store, idx[exploring], points[exploring])
    if not exploring.all():
        mean[~exploring] = backend.predict_mean(store, idx[~exploring], points[~exploring])
    rewards = area_rewards(mean.reshape(k, a, s), std.reshape(k, a, s), cand.point_valid, exploring,
                           explore_reward, backend.cfg.variance)
    return np.where(cand.valid, rewards, 0.0), cand.valid
