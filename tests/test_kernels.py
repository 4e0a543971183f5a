"""The compiled kernels against plain numpy / scipy definitions of the same quantities.

The kernels that RB trajectories depend on (neighbours, radio, steering, physics) must
agree bit for bit with the definitions they replaced (written out here); the GP kernels
agree with LAPACK / scikit-learn to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from planning_definition import window_rewards
from scipy.spatial import cKDTree

from swarmsim import Simulation
from swarmsim.commsmap import BatchedGP, GPBackend, SklearnGP, matern
from swarmsim.config import GpConfig, PlannerConfig
from swarmsim.physics import Arena, steer
from swarmsim.planners.base import WindowGeometry
from swarmsim.radio import delivery_probabilities, exchange, neighbour_pairs
from swarmsim.store import ObservationStore

pytestmark = pytest.mark.usefixtures("one_blas_thread")


# -- exp and the Matern kernel ----------------------------------------------------------------


def test_exp_is_within_one_ulp_of_numpy():
    cfg = GpConfig(nu=0.5, length_scale=1.0, variance=1.0)  # Matern 1/2 is exp(-d)
    d = np.concatenate([np.linspace(0, 1, 20001), np.random.default_rng(0).uniform(0, 700, 200000)])
    got, want = matern(d, cfg), np.exp(-d)
    ulps = np.abs(got.view(np.int64) - want.view(np.int64))
    assert ulps.max() <= 1
    assert matern(np.array([709.0, 800.0, 1e6]), cfg).tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
def test_matern_matches_its_formula_for_every_nu(nu):
    cfg = GpConfig(nu=nu, length_scale=3.0, variance=2.0)
    d = np.random.default_rng(1).uniform(0, 30, 1000)
    s = math.sqrt(2 * nu) * d / 3.0
    poly = {0.5: 1.0, 1.5: 1.0 + s, 2.5: 1.0 + s + s * s / 3.0}[nu]
    assert np.allclose(matern(d, cfg), 2.0 * poly * np.exp(-s), rtol=1e-14, atol=0)


# -- neighbours, radio, steering, physics: bit for bit ----------------------------------------


def reference_pairs(positions, radius):
    n = len(positions)
    if n < 2:
        return np.empty((0, 2), dtype=np.intp)
    pairs = cKDTree(positions).query_pairs(radius, output_type="ndarray").astype(np.intp)
    return pairs[np.argsort(pairs[:, 0] * n + pairs[:, 1], kind="stable")] if len(pairs) else pairs


def test_neighbour_grid_gives_the_k_d_tree_pairs_exactly():
    gen = np.random.default_rng(2)
    for trial in range(400):
        n = int(gen.integers(0, 90))
        pos = gen.uniform(0, float(gen.choice([4, 16, 64, 300])), (n, 2))
        radius = float(gen.choice([0.7, 1.5, 5.0]))
        if trial % 3 == 0 and n >= 4:  # pairs at the radius, up to rounding
            k = n // 2
            angle = gen.uniform(0, 2 * np.pi, k)
            pos[k:2 * k] = pos[:k] + radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        if trial % 5 == 0:  # integer coordinates: exact distances, many ties
            pos = np.round(pos)
        want = reference_pairs(pos, radius)
        got = neighbour_pairs(pos, radius)
        assert np.array_equal(got.i, want[:, 0]) and np.array_equal(got.j, want[:, 1])
        assert np.array_equal(got.distance, np.hypot(*(pos[want[:, 0]] - pos[want[:, 1]]).T))


def reference_exchange(pairs, quality, loss_model, draws, empty):
    """The numpy definition of a step's exchange, given its uniforms."""
    n, m = len(quality), len(pairs)
    sender = np.concatenate([pairs.i, pairs.j])
    receiver = np.concatenate([pairs.j, pairs.i])
    heartbeat = draws[0] < delivery_probabilities(quality[sender], quality[receiver], loss_model)
    ack = heartbeat & (draws[1] < delivery_probabilities(quality[receiver], quality[sender], loss_model))
    fwd_hb, back_hb, fwd_ack, back_ack = heartbeat[:m], heartbeat[m:], ack[:m], ack[m:]
    acks = np.bincount(pairs.i, fwd_ack, minlength=n) + np.bincount(pairs.j, back_ack, minlength=n)
    heard = np.bincount(pairs.i, back_hb | fwd_ack, minlength=n) + np.bincount(pairs.j, fwd_hb | back_ack, minlength=n)
    obs_c = acks / np.maximum(heard, 1)
    if empty == "skip":
        obs_c[heard == 0] = np.nan
    return sender, receiver, heartbeat, ack, acks, heard, obs_c


@pytest.mark.parametrize("loss_model", ["sender", "both"])
@pytest.mark.parametrize("empty", ["zero", "skip"])
def test_exchange_is_the_numpy_definition(loss_model, empty):
    gen = np.random.default_rng(3)
    for _ in range(50):
        n = int(gen.integers(1, 60))
        pos = gen.uniform(0, 20, (n, 2))
        quality = np.where(gen.random(n) < 0.3, 0.0, gen.random(n))
        pairs = neighbour_pairs(pos, 5.0)
        seed = int(gen.integers(1 << 30))
        ex = exchange(pairs, quality, loss_model, np.random.default_rng(seed), empty)
        draws = np.random.default_rng(seed).random((2, 2 * len(pairs)))
        want = reference_exchange(pairs, quality, loss_model, draws, empty)
        got = (ex.sender, ex.receiver, ex.heartbeat, ex.ack, ex.acks_received, ex.heard, ex.obs_c)
        for a, b in zip(got, want, strict=True):
            assert np.array_equal(a, b, equal_nan=True)
        assert np.array_equal(ex.delivered_sender, want[0][want[2]])
        assert ex.messages_delivered == int(want[2].sum() + want[3].sum())


def reference_steer(positions, waypoints, pair_i, pair_j, pair_d, max_speed, avoid_distance):
    """The numpy definition of the steering controller."""
    delta = waypoints - positions
    dist = np.hypot(delta[:, 0], delta[:, 1])
    speed = np.minimum(dist, max_speed)
    with np.errstate(invalid="ignore", divide="ignore"):
        velocity = np.where(dist[:, None] > 1e-12, delta * (speed / dist)[:, None], 0.0)
    if avoid_distance > 0 and len(pair_d):
        near = (pair_d < avoid_distance) & (pair_d > 1e-12)
        i, j, d = pair_i[near], pair_j[near], pair_d[near]
        away = (positions[i] - positions[j]) / d[:, None]
        push = away * (max_speed * (avoid_distance - d) / avoid_distance)[:, None]
        np.add.at(velocity, i, push)
        np.add.at(velocity, j, -push)
    norm = np.hypot(velocity[:, 0], velocity[:, 1])
    scale = np.where(norm > max_speed, max_speed / np.maximum(norm, 1e-300), 1.0)
    return velocity * scale[:, None]


def test_steer_is_the_numpy_definition():
    gen = np.random.default_rng(4)
    for _ in range(100):
        n = int(gen.integers(1, 80))
        pos = gen.uniform(0, 12, (n, 2))
        way = pos + gen.normal(0, 2, (n, 2)) * (gen.random((n, 1)) < 0.9)  # some at their waypoint
        near = neighbour_pairs(pos, 1.5)
        args = (pos, way, near.i, near.j, near.distance, 0.5, 1.5)
        assert np.array_equal(steer(*args), reference_steer(*args))



def test_steer_and_count_is_steer_then_the_plan_counters_one_on():
    from swarmsim.kernels import motion as kmotion
    from swarmsim.kernels import world as kworld

    gen = np.random.default_rng(6)
    for _ in range(30):
        n = int(gen.integers(1, 60))
        pos = gen.uniform(0, 12, (n, 2))
        way = pos + gen.normal(0, 2, (n, 2))
        near = neighbour_pairs(pos, 1.5)
        since = gen.integers(0, 9, n)
        v, want_since = np.empty((n, 2)), since + 1
        kmotion.steer_and_count(pos, way, near.i, near.j, near.distance, 0.5, 1.5, v, since)
        assert np.array_equal(v, steer(pos, way, near.i, near.j, near.distance, 0.5, 1.5))
        assert np.array_equal(since, want_since)
    for values in ([], [1], [0, 0, 0], [1, 1, 0], [0, 1, 1]):
        a = np.array(values, dtype=np.int8)
        assert kworld.all_equal(a, a[0] if len(a) else 0) == (len(set(values)) <= 1)

def test_the_arena_steps_as_pymunk_space_step():
    start = np.random.default_rng(5).uniform(2, 30, (40, 2))
    a, b = Arena(32, start, 0.5, 20), Arena(32, start, 0.5, 20)
    gen = np.random.default_rng(6)
    for _ in range(50):
        v = gen.normal(0, 0.5, (40, 2))
        a.set_velocities(v)
        b.set_velocities(v)
        a.step()
        for _ in range(b.substeps):
            b.space.step(1.0 / b.substeps)
        assert np.array_equal(a.positions(), b.positions())


# -- the GP: factors kept by updates, reads, window rewards -----------------------------------


def walk_store(robots: int, capacity: int, steps: int, seed: int, spread: float = 1.0) -> ObservationStore:
    gen = np.random.default_rng(seed)
    store = ObservationStore(robots, capacity)
    pos = gen.uniform(10, 50, (robots, 2))
    rng = np.random.default_rng(seed + 1)
    for t in range(steps):
        pos = np.clip(pos + gen.normal(0, spread, pos.shape), 0, 64)
        store.add(np.arange(robots), pos.copy(), gen.random(robots), t, rng)
    return store


def test_updated_factors_equal_fresh_ones_after_many_replacements():
    cfg = GpConfig()
    gen = np.random.default_rng(7)
    store = ObservationStore(3, 60)
    gp = BatchedGP(cfg, 3, 60)
    pos = gen.uniform(10, 50, (3, 2))
    rng = np.random.default_rng(8)
    for t in range(3000):
        pos = np.clip(pos + gen.normal(0, 1.0, pos.shape), 0, 64)
        store.add(np.arange(3), pos.copy(), gen.random(3), t, rng)
        if t % 2:
            gp.sync(store, np.arange(3))
    gp.sync(store, np.arange(3))
    assert gp.fits > 500
    for i in range(3):
        n = int(gp.size[i])
        points = np.stack([gp.px[i, :n], gp.py[i, :n]], axis=1)
        dist = np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))
        fresh = np.linalg.cholesky(matern(dist, cfg) + cfg.noise * np.eye(n))
        assert np.abs(gp.L[i, :n, :n] - fresh).max() < 1e-12
        # the factor holds exactly the store's points
        order = np.lexsort(points.T[::-1])
        stored = store.pos[i, :n][np.lexsort(store.pos[i, :n].T[::-1])]
        assert np.array_equal(points[order], stored)


def test_a_read_leaves_the_gp_as_it_was_and_agrees_with_the_step():
    store = walk_store(4, 30, 200, seed=9)
    gp = BatchedGP(GpConfig(), 4, 30)
    points = np.random.default_rng(10).uniform(0, 64, (4, 50, 2))
    gp.sync(store, np.array([0, 1]))
    store_more = np.random.default_rng(11)
    store.add(np.arange(4), np.full((4, 2), 20.0) + store_more.random((4, 2)), np.full(4, 0.5), 200, store_more)
    before = {k: v.copy() for k, v in vars(gp).items() if isinstance(v, np.ndarray)}
    fits = gp.fits
    read = gp.predict(store, np.arange(4), points, update=False)
    assert gp.fits == fits and all(np.array_equal(v, getattr(gp, k)) for k, v in before.items())
    step = gp.predict(store, np.arange(4), points)
    assert np.array_equal(read[0], step[0]) and np.array_equal(read[1], step[1])
    oracle = SklearnGP(GpConfig(), 4, 30).predict(store, np.arange(4), points)
    assert np.abs(step[0] - oracle[0]).max() < 1e-8 and np.abs(step[1] - oracle[1]).max() < 1e-8


@pytest.mark.parametrize("explore_reward", ["certainty", "uncertainty"])
@pytest.mark.parametrize("include_centre", [False, True])
@pytest.mark.parametrize("backend", [BatchedGP, SklearnGP])
def test_window_rewards_equal_their_definition(explore_reward, include_centre, backend):
    """Both backends' rewards (the one compiled path, over each one's predictions) against the
    numpy definition over the oracle's predictions."""
    store = walk_store(6, 40, 150, seed=12, spread=1.5)
    gp = backend(GpConfig(), 6, 40)
    geometry = WindowGeometry.from_config(PlannerConfig())
    gen = np.random.default_rng(13)
    idx = np.array([0, 2, 3, 5])
    here = np.vstack([[0.5, 63.0], gen.uniform(0, 64, (3, 2))])  # one at a corner
    exploring = np.array([True, False, True, False])
    want = window_rewards(SklearnGP(GpConfig(), 6, 40), store, idx, here, exploring, geometry, 64,
                          include_centre, explore_reward)
    got = gp.window_rewards(store, idx, here, exploring, geometry, 64, include_centre, explore_reward)
    assert np.array_equal(got[1], want[1])
    assert np.abs(got[0] - want[0]).max() < 1e-8
    assert (got[0][~got[1]] == 0).all()


def test_a_short_ca_run_is_the_same_with_either_planning_path(make_scenario):
    """The batched backend's one compiled call and the robot-by-robot predictions over
    :meth:`predict` (the oracle's way) choose the same areas."""
    results = []
    for generic in (False, True):
        sim = Simulation(make_scenario({"arena.size": 32, "swarm.count": 12, "planner.movement": "cag",
                                        "run.max_steps": 200}), seed=3)
        if generic:
            sim.gp.window_rewards = lambda *a, gp=sim.gp: GPBackend.window_rewards(gp, *a)
        sim.run()
        results.append(sim.trajectory_hash)
    assert results[0] == results[1]


def test_a_forgotten_gp_fits_afresh_to_the_same_predictions():
    store = walk_store(2, 30, 120, seed=14)
    gp = BatchedGP(GpConfig(), 2, 30)
    points = np.random.default_rng(15).uniform(0, 64, (2, 20, 2))
    first = gp.predict(store, np.arange(2), points)
    gp.forget(np.array([1]))
    assert gp.size[1] == 0 and gp.fitted_version[1] == -1
    again = gp.predict(store, np.arange(2), points)
    assert np.array_equal(first[0][0], again[0][0])  # robot 0 untouched
    assert np.abs(first[0][1] - again[0][1]).max() < 1e-10 and np.abs(first[1][1] - again[1][1]).max() < 1e-10


@pytest.mark.parametrize("stored", [1, 2, 4, 5, 29])
def test_each_points_variance_is_its_own_and_the_solves(stored):
    """The variance solve runs over blocks of points and of rows (kernels/factor.solved_squares):
    a point's std is bit for bit the same whichever points are predicted with it, and agrees
    with a numpy triangular solve, for stores that fill no whole block of rows."""
    cfg = GpConfig()
    store = walk_store(1, 30, stored, seed=16)
    gp = BatchedGP(cfg, 1, 30)
    points = np.random.default_rng(17).uniform(0, 64, (1, 37, 2))
    mean, std = gp.predict(store, np.arange(1), points)
    for cut in (1, 15, 16, 17, 33):
        _, first = gp.predict(store, np.arange(1), np.ascontiguousarray(points[:, :cut]))
        _, rest = gp.predict(store, np.arange(1), np.ascontiguousarray(points[:, cut:]))
        assert np.array_equal(np.concatenate([first, rest], axis=1), std)
    # the mean alone is summed in another order (a dot product per point): the same to rounding
    assert np.abs(gp.predict_mean(store, np.arange(1), points) - mean).max() < 1e-12
    n = int(gp.size[0])
    xy = np.stack([gp.px[0, :n], gp.py[0, :n]], axis=1)
    ks = matern(np.hypot(*(points[0][:, None] - xy[None]).transpose(2, 0, 1)), cfg)
    solved = np.linalg.solve(gp.L[0, :n, :n], ks.T)
    want = np.sqrt(np.maximum(cfg.variance - (solved ** 2).sum(axis=0), 0.0))
    assert np.abs(std[0] - want).max() < 1e-10
    assert np.abs(mean[0] - ks @ gp.alpha[0, :n]).max() < 1e-10


@pytest.mark.parametrize("path", ["sync", "window_rewards"])
def test_a_kernel_matrix_that_is_not_positive_definite_names_its_robot(path):
    """Without noise a point stored twice makes robot 1's kernel matrix singular: both paths
    raise, naming it, count no fits, and leave robot 0 synced and robot 1 not."""
    cfg = GpConfig.model_construct(**{**GpConfig().model_dump(), "noise": 0.0})  # below the validated range
    store = ObservationStore(3, 10)
    for point in ([[1.0, 1.0], [5.0, 5.0], [9.0, 9.0]], [[2.0, 1.0], [5.0, 5.0], [9.0, 2.0]]):
        store.add(np.arange(3), np.array(point), np.array([0.2, 0.4, 0.6]), 0, np.random.default_rng(0))
    gp = BatchedGP(cfg, 3, 10)
    with pytest.raises(np.linalg.LinAlgError, match="robot 1 "):
        if path == "sync":
            gp.sync(store, np.arange(3))
        else:
            gp.window_rewards(store, np.arange(3), np.full((3, 2), 32.0), np.array([True, False, True]),
                              WindowGeometry.from_config(PlannerConfig()), 64, False, "certainty")
    assert gp.fits == 0
    assert gp.fitted_version.tolist() == [store.version[0], -1, -1]
