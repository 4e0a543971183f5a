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

from swarmsim.commsmap import SklearnGP
from swarmsim.forgetting import expired, oldest_expired, time_factor
from swarmsim.sklearn_covariance import OnColumns, oracle_covariance
from swarmsim.store import ObservationStore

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


def test_oracle_covariance_without_a_time_scale_is_the_paper_kernel(make_scenario, rng):
    cfg = _gp(make_scenario)
    paper = ConstantKernel(cfg.variance, constant_value_bounds="fixed") * Matern(
        length_scale=cfg.length_scale, length_scale_bounds="fixed", nu=cfg.nu)
    assert oracle_covariance(cfg) == paper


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
        fresh = GaussianProcessRegressor(oracle_covariance(cfg), alpha=cfg.noise, optimizer=None)
        fresh.fit(pos[keep], values[keep])
        want_mean, want_std = fresh.predict(queries[0], return_std=True)
        assert np.array_equal(mean[0], want_mean) and np.array_equal(std[0], want_std)
    assert gp.fits == 2  # once per distinct set of kept observations


# -- the store: eviction order -----------------------------------------------------------------


def test_a_full_store_replaces_its_oldest_expired_observation_first(rng):
    store = ObservationStore(1, 4, max_age=4)
    corners = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    for t, p in enumerate(corners):
        store.add(np.array([0]), p[None], np.array([float(t)]), t, rng)
    # At t = 4 nothing is older than 4 steps and the new point sits on slot 3's: Algorithm 4 keeps the store.
    store.add(np.array([0]), np.array([[10.0, 10.01]]), np.array([9.0]), 4, rng)
    assert list(store.time[0]) == [0, 1, 2, 3]
    # From t = 5 on the oldest expired observation goes first, however close the new point is.
    replaced = []
    for t in (5, 6, 7):
        before = store.time[0].copy()
        store.add(np.array([0]), np.array([[10.0, 10.01]]), np.array([9.0]), t, rng)
        replaced.append(int(np.flatnonzero(store.time[0] != before)[0]))
    assert replaced == [0, 1, 2] and list(store.time[0]) == [5, 6, 7, 3]
    # The nearest-neighbour bookkeeping stays exact.
    pos = store.pos[0]
    brute = np.sqrt(((pos[:, None] - pos[None]) ** 2).sum(-1)) + np.diag(np.full(4, np.inf))
    assert np.array_equal(store.nn_dist[0], brute.min(axis=1))


def test_eviction_still_draws_one_uniform_per_full_robot(rng):
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    store = ObservationStore(1, 2, max_age=0)
    store.add(np.array([0]), np.array([[0.0, 0.0]]), np.array([1.0]), 0, a)
    store.add(np.array([0]), np.array([[5.0, 0.0]]), np.array([1.0]), 1, a)
    store.add(np.array([0]), np.array([[9.0, 0.0]]), np.array([1.0]), 2, a)  # full: evicts t = 0
    b.random(1)
    assert a.bit_generator.state == b.bit_generator.state and list(store.time[0]) == [2, 1]


def test_without_expired_observations_the_store_is_algorithm_4(rng):
    walk = np.cumsum(rng.normal(0, 0.7, (300, 5, 2)), axis=0)
    stores = [ObservationStore(5, 20, max_age=age) for age in (None, 10**6)]
    for store, seed in zip(stores, (7, 7), strict=True):
        gen = np.random.default_rng(seed)
        for t in range(300):
            store.add(np.arange(5), walk[t], np.full(5, 0.5), t, gen)
    for name in ("pos", "time", "nn_dist"):
        assert np.array_equal(getattr(stores[0], name), getattr(stores[1], name))


# -- the batched backend against the oracle ----------------------------------------------------


@pytest.mark.parametrize("keys", [{"max_age": 25}, {"time_scale": 30.0}, {"max_age": 25, "time_scale": 30.0},
                                  {"max_age": 25, "time_scale": 30.0, "nu": 2.5}])
def test_batched_forgetting_agrees_with_the_oracle(make_scenario, rng, keys):
    from swarmsim.commsmap import BatchedGP

    cfg = _gp(make_scenario, capacity=30, **keys)
    robots = 4
    store = ObservationStore(robots, 30, max_age=cfg.max_age)
    batched, oracle = BatchedGP(cfg, robots, 30), SklearnGP(cfg, robots, 30)
    walk = np.cumsum(rng.normal(0, 0.8, (120, robots, 2)), axis=0) + 20
    queries = rng.random((robots, 40, 2)) * 40
    idx = np.arange(robots)
    for t in range(120):
        store.now = t
        store.add(idx, walk[t], rng.random(robots), t, rng)
        if t % 15 == 14:
            for update in (False, True):
                m, s = batched.predict(store, idx, queries, update=update)
                want_m, want_s = oracle.predict(store, idx, queries)
                assert np.allclose(m, want_m, rtol=0, atol=1e-8) and np.allclose(s, want_s, rtol=0, atol=1e-8)
    for later in (130, 150, 400):  # time alone: observations expire and decay with no new write
        store.now = later
        m, s = batched.predict(store, idx, queries)
        want_m, want_s = oracle.predict(store, idx, queries)
        assert np.allclose(m, want_m, rtol=0, atol=1e-8) and np.allclose(s, want_s, rtol=0, atol=1e-8)
    if cfg.max_age is not None:
        assert np.all(m == 0.0) and np.allclose(s, np.sqrt(cfg.variance))  # t = 400: everything expired


@pytest.mark.parametrize("keys", [{"gp.max_age": 60}, {"gp.time_scale": 40.0}])
def test_backends_give_the_same_run_with_forgetting(make_scenario, keys):
    from swarmsim import Simulation

    runs = {}
    for backend in ("batched", "sklearn"):
        sc = make_scenario({"arena.size": 32, "swarm.count": 12, "planner.movement": "caco", "gp.capacity": 40,
                            "gp.backend": backend, "run.max_steps": 250, "dynamics.kind": "drift",
                            "dynamics.velocity": [0.2, 0.1], **keys})
        sim = Simulation(sc, seed=3)
        sim.run()
        runs[backend] = sim
    assert runs["batched"].trajectory_hash == runs["sklearn"].trajectory_hash
    assert runs["batched"].result().map_error == pytest.approx(runs["sklearn"].result().map_error, abs=1e-9)


def test_forgetting_off_is_the_paper_model(make_scenario):
    from swarmsim import Simulation

    base = {"arena.size": 24, "swarm.count": 8, "planner.movement": "cag", "run.stop_at_consensus": False}
    a = Simulation(make_scenario(base), seed=4)
    b = Simulation(make_scenario({**base, "gp.max_age": 10**8}), seed=4)  # never expires in this run
    a.run(max_steps=200)
    b.run(max_steps=200)
    assert a.trajectory_hash == b.trajectory_hash
