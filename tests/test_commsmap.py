"""The communication map (docs/model.md): observation store (Algorithm 4) and the GP backends."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.stats import binomtest

from swarmsim import Simulation
from swarmsim.commsmap import BatchedGP, SklearnGP, make_backend, matern
from swarmsim.config import GpConfig
from swarmsim.store import ObservationStore

pytestmark = pytest.mark.usefixtures("one_blas_thread")


def offer(store: ObservationStore, robot: int, point, value: float, t: int, rng) -> None:
    store.add(np.array([robot]), np.array([point], dtype=float), np.array([value]), t, rng)


def filled(points, capacity: int) -> ObservationStore:
    store = ObservationStore(1, capacity)
    for t, p in enumerate(points):
        offer(store, 0, p, 0.1 * (t + 1), t, np.random.default_rng(0))
    return store


# -- the store --------------------------------------------------------------------------------


def test_append_below_capacity_keeps_positions_values_and_times(rng):
    store = ObservationStore(2, 3)
    offer(store, 1, (1.0, 2.0), 0.5, 7, rng)
    offer(store, 1, (3.0, 4.0), 0.25, 9, rng)
    pos, value, time = store.observations(1)
    assert pos.tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert value.tolist() == [0.5, 0.25]
    assert time.tolist() == [7, 9]
    assert store.count.tolist() == [0, 2]
    assert store.version.tolist() == [0, 2]
    pos[0] = 99.0  # observations() returns copies
    assert store.observations(1)[0][0].tolist() == [1.0, 2.0]


def test_append_draws_no_randomness():
    store = ObservationStore(1, 5)
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    for t in range(5):
        offer(store, 0, (t, 0), 1.0, t, a)
    assert a.random() == b.random()


# Three stored points (0,0), (1,0), (5,0): NN distances 1, 1, 4. The closest pair is
# slots 0 and 1 at distance 1.


@pytest.mark.parametrize(
    ("u", "slot"),
    [(0.2, 0), (0.7, 1)],  # the uniform chooses which member of the closest pair goes
)
def test_at_capacity_replace_a_member_of_the_closest_pair(fixed_draws, u, slot):
    store = filled([(0, 0), (1, 0), (5, 0)], 3)
    # new point (10, 0): nearest stored point (5, 0) at 5 > 1: replace
    offer(store, 0, (10, 0), 0.9, 42, fixed_draws([u]))
    pos, value, time = store.observations(0)
    expected = [[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]]
    expected[slot] = [10.0, 0.0]
    assert pos.tolist() == expected
    assert value[slot] == 0.9 and time[slot] == 42
    other = 1 - slot
    assert time[other] == other and time[2] == 2  # the others keep their data
    assert store.count[0] == 3


@pytest.mark.parametrize(
    "point",
    [
        (6.0, 0.0),  # nearest (5, 0) at exactly 1 = the smallest NN distance: not greater
        (0.5, 0.0),  # nearest at 0.5 < 1
        (2.0, 0.0),  # nearest (1, 0) at 1: not greater
    ],
)
def test_at_capacity_no_replacement_unless_strictly_farther(fixed_draws, point):
    store = filled([(0, 0), (1, 0), (5, 0)], 3)
    before = store.observations(0)
    version = store.version[0]
    draws = fixed_draws([0.1])
    offer(store, 0, point, 0.9, 42, draws)
    after = store.observations(0)
    for x, y in zip(before, after, strict=True):
        assert np.array_equal(x, y)
    assert store.version[0] == version  # unchanged: no GP refit needed
    assert draws.used == 1  # a uniform is drawn for every robot at capacity


def test_replacement_chooses_both_members_at_random():
    counts = np.zeros(3, dtype=int)
    rng = np.random.default_rng(4)
    for _ in range(2000):
        store = filled([(0, 0), (1, 0), (5, 0)], 3)
        offer(store, 0, (10, 0), 0.9, 42, rng)
        counts[int(np.flatnonzero(store.time[0] == 42)[0])] += 1
    assert counts[2] == 0
    assert binomtest(int(counts[0]), 2000, 0.5).pvalue > 1e-3


def euclid(delta: np.ndarray) -> np.ndarray:
    return np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])


def reference_algorithm_4(points, values, capacity, rng):
    """Algorithm 4 written out with Python lists and brute-force distances (the store's
    ``sqrt(dx^2 + dy^2)``)."""
    pos, val, tim = [], [], []
    for t, (p, v) in enumerate(zip(points, values, strict=True)):
        if len(pos) < capacity:
            pos.append(p), val.append(v), tim.append(t)
            continue
        u = rng.random(1)[0]
        arr = np.array(pos)
        dist = euclid(arr[:, None, :] - arr[None, :, :])
        np.fill_diagonal(dist, np.inf)
        a, b = np.unravel_index(np.argmin(dist), dist.shape)  # a < b: the first closest pair
        new_nn = euclid(arr - p).min()
        if new_nn > dist[a, b]:
            slot = min(a, b) if u < 0.5 else max(a, b)
            pos[slot], val[slot], tim[slot] = p, v, t
    return np.array(pos), np.array(val), np.array(tim)


@pytest.mark.parametrize("walk", [False, True])
def test_store_matches_the_reference_on_many_offers(walk):
    # random points, or a random walk (a robot's real track: many near-duplicates)
    gen = np.random.default_rng(10)
    steps = gen.normal(0, 0.5, (600, 2))
    points = np.cumsum(steps, axis=0) if walk else gen.uniform(0, 64, (600, 2))
    values = gen.random(600)
    store = ObservationStore(1, 25)
    rng = np.random.default_rng(11)
    for t in range(600):
        offer(store, 0, points[t], values[t], t, rng)
    pos, val, tim = reference_algorithm_4(points, values, 25, np.random.default_rng(11))
    got = store.observations(0)
    assert np.array_equal(got[0], pos)
    assert np.array_equal(got[1], val)
    assert np.array_equal(got[2], tim)
    # the cached nearest-neighbour distances are the brute-force ones
    dist = euclid(pos[:, None, :] - pos[None, :, :])
    np.fill_diagonal(dist, np.inf)
    assert np.array_equal(store.nn_dist[0], dist.min(axis=1))


def test_stores_of_different_robots_are_independent():
    store = ObservationStore(3, 2)
    rng = np.random.default_rng(0)
    store.add(np.array([0, 2]), np.array([[1.0, 1.0], [2.0, 2.0]]), np.array([0.1, 0.2]), 0, rng)
    store.add(np.array([2]), np.array([[3.0, 3.0]]), np.array([0.3]), 1, rng)
    assert store.count.tolist() == [1, 0, 2]
    assert store.observations(2)[0].tolist() == [[2.0, 2.0], [3.0, 3.0]]
    assert store.observations(0)[1].tolist() == [0.1]


# -- the GP -----------------------------------------------------------------------------------


def matern15(r: float, length: float = 4.0, variance: float = 1.0) -> float:
    """k(r) = variance * (1 + sqrt(3) r / l) exp(-sqrt(3) r / l)."""
    s = math.sqrt(3.0) * r / length
    return variance * (1.0 + s) * math.exp(-s)


def two_point_gp(y1: float, y2: float, d: float, k1: float, k2: float, variance: float, noise: float):
    """Closed-form GP posterior from two observations d apart; k1, k2 = k(x*, x1), k(x*, x2).

    K = [[a, c], [c, a]] with a = variance + noise, c = k(d); K^-1 = [[a, -c], [-c, a]] / (a^2 - c^2)
    mean = k*^T K^-1 y;  var = variance - k*^T K^-1 k*
    """
    a, c = variance + noise, matern15(d, variance=variance)
    det = a * a - c * c
    mean = (k1 * (a * y1 - c * y2) + k2 * (a * y2 - c * y1)) / det
    var = variance - (a * k1 * k1 - 2 * c * k1 * k2 + a * k2 * k2) / det
    return mean, math.sqrt(var)


def test_matern_matches_the_formula():
    cfg = GpConfig()
    # k(0) = 1; k(4) = (1 + sqrt 3) e^(-sqrt 3) = 2.7321 * 0.17692 = 0.48336
    assert matern(np.array([0.0, 4.0, 2.0]), cfg) == pytest.approx([1.0, 0.4833577, 0.7848877], abs=1e-7)
    from sklearn.gaussian_process.kernels import Matern

    x = np.array([[0.0, 0.0], [3.0, 1.0], [10.0, -2.0]])
    expected = Matern(length_scale=4.0, nu=1.5)(x)
    dist = np.hypot(*(x[:, None, :] - x[None, :, :]).transpose(2, 0, 1))
    assert matern(dist, cfg) == pytest.approx(expected, abs=1e-14)


@pytest.mark.parametrize("backend", ["batched", "sklearn"])
def test_gp_two_point_closed_form(backend):
    # observations 1.0 at (0, 0) and 0.5 at (4, 0); Matern 1.5, l = 4, variance 1, noise 1e-4.
    # Midpoint (2, 0): k* = k(2) = (1 + sqrt3/2) e^(-sqrt3/2) = 0.78489 to both, k(4) = 0.48336,
    #   mean = k* (y1 + y2) / (a + c) = 0.78489 * 1.5 / (1.0001 + 0.48336) = 0.79364
    #   var  = 1 - 2 k*^2 / (a + c) = 1 - 2 * 0.61605 / 1.48346 = 0.16944, std 0.41163
    cfg = GpConfig(backend=backend, capacity=10)
    store = ObservationStore(1, 10)
    rng = np.random.default_rng(0)
    offer(store, 0, (0.0, 0.0), 1.0, 0, rng)
    offer(store, 0, (4.0, 0.0), 0.5, 1, rng)
    gp = make_backend(cfg, 1)
    points = np.array([[[2.0, 0.0], [0.0, 0.0], [1.0, 3.0], [40.0, 40.0]]])
    mean, std = gp.predict(store, np.array([0]), points)
    assert mean[0, 0] == pytest.approx(0.7936400622784202, abs=1e-10)
    assert std[0, 0] == pytest.approx(0.4116336776498343, abs=1e-10)
    for col, (x, y) in enumerate(points[0]):
        k1, k2 = matern15(math.hypot(x, y)), matern15(math.hypot(x - 4, y))
        m, s = two_point_gp(1.0, 0.5, 4.0, k1, k2, 1.0, 1e-4)
        assert mean[0, col] == pytest.approx(m, abs=1e-10)
        assert std[0, col] == pytest.approx(s, abs=1e-10)
    # far from both observations (56.6 units): back to the prior, mean 0 and std sqrt(variance)
    assert abs(mean[0, 3]) < 1e-8 and std[0, 3] == pytest.approx(1.0, abs=1e-10)


@pytest.mark.parametrize("backend", ["batched", "sklearn"])
def test_gp_variance_scales_the_prior(backend):
    # variance 4: one observation y = 1 at the origin; at the origin with a = 4 + 1e-4,
    # mean = 4 / a * 1, var = 4 - 16 / a
    cfg = GpConfig(backend=backend, variance=4.0, capacity=4)
    store = ObservationStore(1, 4)
    offer(store, 0, (0.0, 0.0), 1.0, 0, np.random.default_rng(0))
    mean, std = make_backend(cfg, 1).predict(store, np.array([0]), np.array([[[0.0, 0.0], [100.0, 0.0]]]))
    a = 4.0 + 1e-4
    assert mean[0, 0] == pytest.approx(4.0 / a, abs=1e-10)
    assert std[0, 0] == pytest.approx(math.sqrt(4.0 - 16.0 / a), abs=1e-8)
    assert std[0, 1] == pytest.approx(2.0)  # sqrt(variance) far away
    assert np.all(std <= 2.0 + 1e-12)


@pytest.mark.parametrize("backend", ["batched", "sklearn"])
def test_empty_store_is_the_prior(backend):
    store = ObservationStore(2, 5)
    mean, std = make_backend(GpConfig(backend=backend, capacity=5), 2).predict(store, np.array([0, 1]), np.zeros((2, 3, 2)))
    assert np.array_equal(mean, np.zeros((2, 3)))
    assert std == pytest.approx(np.ones((2, 3)))


def random_store(gen: np.random.Generator, robots: int, capacity: int, spread: float) -> ObservationStore:
    store = ObservationStore(robots, capacity)
    rng = np.random.default_rng(int(gen.integers(1 << 30)))
    for t in range(int(gen.integers(0, 2 * capacity + 1))):
        idx = np.flatnonzero(gen.random(robots) < 0.7)
        store.add(idx, gen.uniform(0, spread, (len(idx), 2)), gen.random(len(idx)), t, rng)
    return store


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    robots=st.integers(1, 4),
    capacity=st.integers(1, 30),
    spread=st.sampled_from([3.0, 20.0, 64.0]),
    nu=st.sampled_from([0.5, 1.5, 2.5]),
    length=st.sampled_from([1.0, 4.0, 10.0]),
)
def test_backends_agree_on_random_stores(seed, robots, capacity, spread, nu, length):
    gen = np.random.default_rng(seed)
    store = random_store(gen, robots, capacity, spread)
    cfg = GpConfig(nu=nu, length_scale=length)
    points = gen.uniform(-5, spread + 5, (robots, 12, 2))
    idx = np.arange(robots)
    batched = BatchedGP(cfg, robots, capacity)
    m1, s1 = batched.predict(store, idx, points)
    m2, s2 = SklearnGP(cfg, robots, capacity).predict(store, idx, points)
    assert np.abs(m1 - m2).max() <= 1e-8
    assert np.abs(s1 - s2).max() <= 1e-8
    # the mean-only path (robots in D) is the same mean
    assert np.abs(BatchedGP(cfg, robots, capacity).predict_mean(store, idx, points) - m2).max() <= 1e-8
    assert np.abs(batched.predict_mean(store, idx, points) - m2).max() <= 1e-8
    assert np.array_equal(SklearnGP(cfg, robots, capacity).predict_mean(store, idx, points), m2)


def test_backends_agree_on_full_stores_of_a_real_track():
    # capacity 100, a random walk of 0.5-unit steps: the ill-conditioned case of a real run
    gen = np.random.default_rng(12)
    robots, capacity = 3, 100
    store = ObservationStore(robots, capacity)
    rng = np.random.default_rng(13)
    track = np.cumsum(gen.normal(0, 0.35, (400, robots, 2)), axis=0) + 32
    for t in range(400):
        store.add(np.arange(robots), track[t], gen.random(robots), t, rng)
    assert store.count.tolist() == [100, 100, 100]
    points = track[-1][:, None, :] + gen.uniform(-5, 5, (robots, 144, 2))
    cfg = GpConfig()
    idx = np.arange(robots)
    m1, s1 = BatchedGP(cfg, robots, capacity).predict(store, idx, points)
    m2, s2 = SklearnGP(cfg, robots, capacity).predict(store, idx, points)
    assert np.abs(m1 - m2).max() <= 1e-8
    assert np.abs(s1 - s2).max() <= 1e-8


def test_batched_refits_only_changed_stores():
    store = ObservationStore(3, 5)
    rng = np.random.default_rng(0)
    store.add(np.arange(3), np.ones((3, 2)), np.full(3, 0.5), 0, rng)
    gp = BatchedGP(GpConfig(), 3, 5)
    pts = np.zeros((3, 2, 2))
    gp.predict(store, np.arange(3), pts)
    assert gp.fits == 3
    gp.predict(store, np.arange(3), pts)
    assert gp.fits == 3  # nothing changed
    store.add(np.array([1]), np.array([[2.0, 2.0]]), np.array([0.1]), 1, rng)
    gp.predict(store, np.arange(3), pts)
    assert gp.fits == 4  # only robot 1


def test_predict_for_a_subset_of_robots():
    gen = np.random.default_rng(3)
    store = random_store(gen, 5, 10, 20.0)
    cfg = GpConfig()
    points = gen.uniform(0, 20, (2, 6, 2))
    idx = np.array([4, 1])
    m1, s1 = BatchedGP(cfg, 5, 10).predict(store, idx, points)
    m2, s2 = SklearnGP(cfg, 5, 10).predict(store, idx, points)
    assert np.abs(m1 - m2).max() <= 1e-8 and np.abs(s1 - s2).max() <= 1e-8


# -- whole runs with either backend -----------------------------------------------------------


@pytest.mark.parametrize("movement", ["cag", "caco"])
def test_backends_give_the_same_run(make_scenario, movement):
    results = {}
    for backend in ("batched", "sklearn"):
        # 16 robots in a 32 x 32 arena, 300 steps: the stores fill to capacity (replacements happen)
        scenario = make_scenario({
            "arena.size": 32, "swarm.count": 16, "planner.movement": movement,
            "gp.backend": backend, "run.max_steps": 300,
        })
        sim = Simulation(scenario, seed=21)
        sim.run()
        results[backend] = sim.result()
        assert sim.gp.fits > 0  # the GP was really consulted
        assert sim.store.count.max() == scenario.gp.capacity
    batched, oracle = (results[k].as_dict() for k in ("batched", "sklearn"))
    # map_error is a mean of GP means, which the backends agree on to rounding, not bit for bit
    assert batched.pop("map_error") == pytest.approx(oracle.pop("map_error"), rel=0, abs=1e-9)
    assert batched == oracle
    assert results["batched"].trajectory_hash == results["sklearn"].trajectory_hash


def brute_nearest(store: ObservationStore) -> np.ndarray:
    """Each slot's distance to its nearest other stored point, from the positions (inf if none)."""
    delta = store.pos[:, :, None, :] - store.pos[:, None, :, :]
    dist = np.sqrt(delta[..., 0] * delta[..., 0] + delta[..., 1] * delta[..., 1])
    used = np.arange(store.capacity)[None, :] < store.count[:, None]
    dist[~(used[:, :, None] & used[:, None, :])] = np.inf
    dist[:, np.arange(store.capacity), np.arange(store.capacity)] = np.inf
    return np.where(used, dist.min(axis=2), np.inf)


def test_cached_nearest_neighbours_stay_exact_under_replacement():
    # The store updates nn_dist incrementally; it must equal the brute-force minimum over the
    # stored positions exactly, after every step, for every robot (walks make ties).
    gen = np.random.default_rng(5)
    robots, cap = 6, 12
    store = ObservationStore(robots, cap)
    tracks = np.cumsum(gen.normal(0, 0.7, (400, robots, 2)), axis=0)
    rng = np.random.default_rng(6)
    for t in range(400):
        idx = np.flatnonzero(gen.random(robots) < 0.8)
        store.add(idx, tracks[t, idx], gen.random(len(idx)), t, rng)
        assert np.array_equal(store.nn_dist, brute_nearest(store))
        has = store.count > 0  # the closest pair's first slot is kept with them
        assert np.array_equal(store.closest[has], np.argmin(store.nn_dist[has], axis=1))
    assert (store.count == cap).all()


def offer_alike(eager, late, steps, gen, each):
    """Offer the same random walks' points to both stores, step by step, the eager store's log
    applied at once; ``each(t)`` after every step. Returns the two stores' generators."""
    robots = len(eager.count)
    tracks = np.cumsum(gen.normal(0, 0.6, (steps, robots, 2)), axis=0)
    rng_eager, rng_late = np.random.default_rng(8), np.random.default_rng(8)
    for t in range(steps):
        idx = np.flatnonzero(gen.random(robots) < 0.7)
        values = gen.random(len(idx))
        eager.add(idx, tracks[t, idx], values, t, rng_eager)
        late.add(idx, tracks[t, idx], values, t, rng_late)
        eager.flush()
        each(t)
    return rng_eager, rng_late


@pytest.mark.parametrize("max_age", [None, 30])
def test_offers_applied_late_leave_the_arrays_of_offers_applied_at_once(max_age):
    # A store read after every step (its log applied each time) and one read at a few random
    # steps only (its log applied robot by robot, up to LOG_STEPS steps at a time) end alike.
    gen = np.random.default_rng(7)
    eager, late = ObservationStore(9, 10, max_age), ObservationStore(9, 10, max_age)
    late.LOG_STEPS = 7

    def sometimes_read(t):
        if gen.random() < 0.05:
            assert np.array_equal(late.count, eager.count)

    rng_eager, rng_late = offer_alike(eager, late, 300, gen, sometimes_read)
    for name in ObservationStore._ARRAYS:
        assert np.array_equal(getattr(late, name), getattr(eager, name)), name
    assert rng_eager.random() == rng_late.random()  # the same draws, in the same order


def test_the_gp_kernels_bring_only_the_robots_they_read_up_to_date():
    # gp_arrays(robots) applies the logged offers of those robots only: their rows are then the
    # eager store's, and the others' offers, applied later, leave the same arrays in the end
    gen = np.random.default_rng(11)
    robots = 9
    eager, late = ObservationStore(robots, 6), ObservationStore(robots, 6)
    partial = []

    def read_some(t):
        some = np.flatnonzero(gen.random(robots) < 0.3)
        arrays = late.gp_arrays(some)
        partial.append(late._logged > 0)  # offers of the others still logged
        theirs = (eager._pos, eager._value, eager._time, eager._count, eager._version, eager._slot_version)
        for mine, eager_one in zip(arrays, theirs, strict=True):
            assert np.array_equal(mine[some], eager_one[some])

    offer_alike(eager, late, 200, gen, read_some)
    assert sum(partial) > 100
    for name in ObservationStore._ARRAYS:
        assert np.array_equal(getattr(late, name), getattr(eager, name)), name
