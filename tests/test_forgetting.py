"""Maps that forget (docs/model.md): gp.max_age and gp.time_scale in the store and both GP
backends, checked against the formulas written out here and against scikit-learn."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import cho_factor, cho_solve
from scipy.spatial.distance import cdist
from sklearn.base import clone
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern

from swarmsim.commsmap import ObservationStore, SklearnGP
from swarmsim.forgetting import expired, oldest_expired, time_factor
from swarmsim.sklearn_kernel import OnColumns, oracle_kernel

pytestmark = pytest.mark.usefixtures("one_blas_thread")


def _gp(make_scenario, **keys):
    return make_scenario({f"gp.{k}": v for k, v in keys.items()}).gp


def _store(rng, n=30, robots=2, t0=0):
    """Robots that each observed once per step from ``t0``: ``n`` points in a 12-unit square."""
    store = ObservationStore(robots, 100)
    for k in range(n):
        store.add(np.arange(robots), rng.random((robots, 2)) * 12, rng.random(robots), t0 + k, rng)
    return store


def _by_formula(cfg, pos, values, times, queries, now):
    """Mean and std of the spatio-temporal GP, written out (the model's formula, not a library's)."""
    s = np.sqrt({0.5: 1.0, 1.5: 3.0, 2.5: 5.0}[cfg.nu])

    def matern(d):
        a = s * d / cfg.length_scale
        poly = {0.5: 1.0, 1.5: 1.0 + a, 2.5: 1.0 + a + a * a / 3.0}[cfg.nu]
        return cfg.variance * poly * np.exp(-a)

    k = matern(cdist(pos, pos)) * time_factor(times[:, None] - times[None, :], cfg.time_scale)
    ks = matern(cdist(queries, pos)) * time_factor(now - times[None, :], cfg.time_scale)
    factor = cho_factor(k + cfg.noise * np.eye(len(pos)), lower=True)
    mean = ks @ cho_solve(factor, values)
    var = cfg.variance - np.einsum("pc,cp->p", ks, cho_solve(factor, ks.T))
    return mean, np.sqrt(np.maximum(var, 0.0))


# -- the definitions -------------------------------------------------------------------------


def test_expiry_and_time_factor_by_hand():
    times = np.array([0, 10, 50, 90])
    assert list(expired(times, 100, 50)) == [True, True, False, False]  # older than 50: age 100, 90
    assert list(expired(times, 100, None)) == [False] * 4
    assert time_factor(np.array([-20.0, 0.0, 20.0]), 10.0) == pytest.approx(np.exp([-2.0, 0.0, -2.0]))
    assert np.all(time_factor(np.array([5.0, 1e9]), None) == 1.0)


def test_oldest_expired_slot():
    times = np.array([40, 7, 7, 90, 3])
    assert oldest_expired(times, 5, 100, 50) == 4  # the oldest (t = 3)
    assert oldest_expired(times, 4, 100, 50) == 1  # among slots 0-3: t = 7 twice, the lower slot
    assert oldest_expired(times, 5, 100, 97) == -1  # nothing older than 97 steps
    assert oldest_expired(times, 5, 100, None) == -1 and oldest_expired(times, 0, 100, 1) == -1


# -- the oracle's kernel ---------------------------------------------------------------------


def test_on_columns_applies_its_kernel_to_its_columns_only(rng):
    x = rng.random((7, 3)) * 10
    y = rng.random((4, 3)) * 10
    base = Matern(length_scale=2.0, nu=1.5)
    on = OnColumns(base, (0, 2))
    assert np.array_equal(on(x, y), base(x[:, [0, 2]], y[:, [0, 2]]))
    assert np.array_equal(on.diag(x), base.diag(x[:, [0, 2]]))
    copy = clone(on)
    assert copy == on and copy is not on and np.array_equal(copy(x), on(x))
    assert [h.name for h in on.hyperparameters] == ["kernel__length_scale"]
    assert np.array_equal(on.theta, base.theta)


def test_oracle_kernel_without_a_time_scale_is_the_paper_kernel(make_scenario, rng):
    cfg = _gp(make_scenario)
    paper = ConstantKernel(cfg.variance, constant_value_bounds="fixed") * Matern(
        length_scale=cfg.length_scale, length_scale_bounds="fixed", nu=cfg.nu)
    assert oracle_kernel(cfg) == paper


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
def test_spatio_temporal_oracle_matches_the_formula(make_scenario, rng, nu):
    cfg = _gp(make_scenario, nu=nu, time_scale=15.0, variance=0.8)
    store = _store(rng, n=40)
    store.now = 55
    gp = SklearnGP(cfg, 2, 100)
    queries = rng.random((2, 25, 2)) * 12
    mean, std = gp.predict(store, np.arange(2), queries)
    for i in range(2):
        pos, values, times = store.observations(i)
        want_mean, want_std = _by_formula(cfg, pos, values, times.astype(float), queries[i], 55)
        assert np.allclose(mean[i], want_mean, rtol=0, atol=1e-10)
        assert np.allclose(std[i], want_std, rtol=0, atol=1e-10)


def test_a_time_scale_makes_old_observations_count_less(make_scenario, rng):
    cfg = _gp(make_scenario, time_scale=10.0)
    store = ObservationStore(1, 100)
    store.add(np.array([0]), np.array([[5.0, 5.0]]), np.array([1.0]), 0, rng)
    gp = SklearnGP(cfg, 1, 100)
    here = np.array([[[5.0, 5.0]]])
    seen = []
    for now in (0, 10, 40):
        store.now = now
        seen.append(gp.predict(store, np.array([0]), here))
    means = [float(m[0, 0]) for m, _ in seen]
    stds = [float(s[0, 0]) for _, s in seen]
    assert means[0] == pytest.approx(1.0 / (1.0 + 1e-4))
    assert means == pytest.approx([means[0], means[0] * np.exp(-1.0), means[0] * np.exp(-4.0)])
    assert stds[0] < stds[1] < stds[2] < 1.0
    assert gp.fits == 1  # the fit does not depend on the time it is read at


def test_expired_observations_are_left_out_of_the_oracle_fit(make_scenario, rng):
    cfg = _gp(make_scenario, max_age=20)
    store = _store(rng, n=40, robots=1)  # times 0..39
    queries = rng.random((1, 30, 2)) * 12
    gp = SklearnGP(cfg, 1, 100)
    for now in (45, 50, 70):
        store.now = now
        mean, std = gp.predict(store, np.array([0]), queries)
        pos, values, times = store.observations(0)
        keep = now - times <= 20
        assert 0 < keep.sum() < 40 or now == 70
        if not keep.any():
            assert np.all(mean == 0.0) and np.all(std == np.sqrt(cfg.variance))  # all forgotten: the prior
            continue
        fresh = GaussianProcessRegressor(oracle_kernel(cfg), alpha=cfg.noise, optimizer=None)
        fresh.fit(pos[keep], values[keep])
        want_mean, want_std = fresh.predict(queries[0], return_std=True)
        assert np.array_equal(mean[0], want_mean) and np.array_equal(std[0], want_std)
    assert gp.fits == 2  # once per distinct set of kept observations
