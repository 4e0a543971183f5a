"""The Cholesky factor kept in place (swarmsim/kernels/factor.py): appends, removals and the
solve for alpha against numpy's factor and solves, and the solve's reuse of ``z = L^-1 y``."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmsim.commsmap import BatchedGP, matern
from swarmsim.config import GpConfig
from swarmsim.kernels import factor
from swarmsim.store import ObservationStore

CAP = 12


def grown(K: np.ndarray) -> np.ndarray:
    """The factor of ``K`` made by appending its points one by one."""
    n = len(K)
    L = np.zeros((CAP, CAP))
    for j in range(n):
        assert factor.append(L, j, np.ascontiguousarray(K[j]), float(K[j, j]))
    return L


def test_a_small_factor_by_hand():
    # K = A A^T with A lower triangular, known: the factor is A itself
    A = np.array([[2.0, 0.0, 0.0], [1.0, 3.0, 0.0], [-1.0, 0.5, 1.5]])
    K = A @ A.T
    L = grown(K)
    assert np.allclose(L[:3, :3], A, rtol=0, atol=1e-15) and not L[3:].any() and not L[:, 3:].any()
    # the middle point leaves: the factor of the first and last points' K
    factor.remove(L, 3, 1, np.empty(CAP))
    keep = [0, 2]
    assert np.allclose(L[:2, :2], np.linalg.cholesky(K[np.ix_(keep, keep)]), rtol=0, atol=1e-15)
    assert not L[2:].any() and not L[:, 2:].any()
    # K^-1 y, forward from the start and then from a row kept
    y, z, alpha = np.array([1.0, -2.0]), np.zeros(CAP), np.zeros(CAP)
    factor.solve(L, 2, y, z, 0, alpha)
    assert np.allclose(alpha[:2], np.linalg.solve(K[np.ix_(keep, keep)], y), rtol=0, atol=1e-15)
    assert np.allclose(z[:2], np.linalg.solve(L[:2, :2], y), rtol=0, atol=1e-15)


def test_a_matrix_that_is_not_positive_definite_does_not_grow():
    K = np.array([[1.0, 1.0], [1.0, 1.0]])  # singular: the second point's pivot is 0
    L = np.zeros((CAP, CAP))
    assert factor.append(L, 0, K[0].copy(), 1.0)
    assert not factor.append(L, 1, K[1].copy(), 1.0)


def _kernel(points: np.ndarray, cfg: GpConfig) -> np.ndarray:
    dist = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
    return matern(dist, cfg) + cfg.noise * np.eye(len(points))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.lists(st.lists(st.integers(0, CAP - 1), max_size=CAP), min_size=1, max_size=12))
def test_updated_factors_equal_fresh_ones(seed, changes):
    """Points leave from any positions (the highest first, as a sync removes them) and new ones
    join at the end: the factor and alpha equal numpy's, fresh, to rounding."""
    cfg = GpConfig()
    gen = np.random.default_rng(seed)
    points = gen.uniform(0, 20, (CAP, 2))
    y = gen.random(CAP)
    L, x = grown(_kernel(points, cfg)), np.empty(CAP)
    z, alpha = np.zeros(CAP), np.zeros(CAP)
    factor.solve(L, CAP, y, z, 0, alpha)
    for leaving in changes:
        n = CAP
        for p in sorted(set(leaving), reverse=True):
            factor.remove(L, n, p, x)
            points, y = np.delete(points, p, axis=0), np.delete(y, p)
            n -= 1
        first = min(leaving, default=n)
        while n < CAP:
            new = gen.uniform(0, 20, 2)
            kv = _kernel(np.vstack([points, new]), cfg)[-1]
            assert factor.append(L, n, kv, float(kv[-1]))
            points, y = np.vstack([points, new]), np.append(y, gen.random())
            n += 1
        factor.solve(L, n, y, z, first, alpha)
        K = _kernel(points, cfg)
        assert np.abs(L - np.linalg.cholesky(K)).max() < 1e-12
        assert np.abs(alpha - np.linalg.solve(K, y)).max() < 1e-9 * max(1.0, np.abs(alpha).max())


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 40))
def test_the_reused_forward_substitution_is_the_fresh_one_bit_for_bit(seed, steps):
    """A sync redoes ``z = L^-1 y`` only from the first position that changed: z and alpha are
    those of a forward substitution from the start, bit for bit."""
    gen = np.random.default_rng(seed)
    store, gp = ObservationStore(2, 20), BatchedGP(GpConfig(), 2, 20)
    rng = np.random.default_rng(seed + 1)
    pos = gen.uniform(10, 30, (2, 2))
    for t in range(steps):
        pos = np.clip(pos + gen.normal(0, 1.5, pos.shape), 0, 40)
        store.add(np.arange(2), pos.copy(), (gen.random(2) < 0.5).astype(float), t, rng)
        if gen.random() < 0.4:
            gp.sync(store, np.arange(2))
    gp.sync(store, np.arange(2))
    for i in range(2):
        n = int(gp.size[i])
        z, alpha = np.zeros(20), np.zeros(20)
        factor.solve(gp.L[i], n, gp.y[i], z, 0, alpha)
        assert np.array_equal(z[:n], gp.z[i, :n]) and np.array_equal(alpha[:n], gp.alpha[i, :n])
