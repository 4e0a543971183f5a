"""Physics (docs/model.md): start positions, steering, the pymunk arena under crowding."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from swarmsim.physics import COLLISION_SLOP, Arena, place_robots, steer, substeps_for
from swarmsim.radio import neighbour_pairs

NO_PAIRS = (np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp), np.empty(0))


# -- start positions --------------------------------------------------------------------------


@pytest.mark.parametrize(("count", "size"), [(36, 64), (100, 16), (1, 4)])
def test_place_robots_inside_and_not_overlapping(count, size):
    # (100, 16): 100 * pi * 0.25 / 15^2 = 35 %, the largest coverage a scenario allows
    radius = 0.5
    start = place_robots(count, size, radius, np.random.default_rng(7))
    assert start.shape == (count, 2)
    assert np.all(start >= radius) and np.all(start <= size - radius)
    if count > 1:
        assert pdist(start).min() >= 2 * radius


def test_place_robots_is_seeded_and_uniform():
    a = place_robots(200, 64, 0.5, np.random.default_rng(1))
    assert np.array_equal(a, place_robots(200, 64, 0.5, np.random.default_rng(1)))
    # every quadrant of the arena gets robots: 200 robots, P(a quadrant empty) ~ 4 * 0.75^200
    quadrant = (a[:, 0] > 32).astype(int) * 2 + (a[:, 1] > 32)
    assert np.bincount(quadrant, minlength=4).min() > 20


def test_place_robots_that_cannot_fit():
    # 4x4 arena, radius 0.5: at most 16 non-overlapping robots can exist at all
    with pytest.raises(ValueError, match="could not place"):
        place_robots(40, 4, 0.5, np.random.default_rng(0))


# -- steering ---------------------------------------------------------------------------------


def test_steer_toward_a_far_waypoint_at_max_speed():
    # waypoint (3, 4) away: unit direction (0.6, 0.8), capped at 0.5 -> (0.3, 0.4)
    v = steer(np.array([[1.0, 1.0]]), np.array([[4.0, 5.0]]), *NO_PAIRS, 0.5, 1.5)
    assert v == pytest.approx(np.array([[0.3, 0.4]]))


def test_steer_near_waypoint_arrives_without_overshoot():
    # waypoint 0.2 away, slower than max_speed 0.5: the velocity is exactly the gap
    v = steer(np.array([[1.0, 1.0]]), np.array([[1.2, 1.0]]), *NO_PAIRS, 0.5, 1.5)
    assert v == pytest.approx(np.array([[0.2, 0.0]]))
    v = steer(np.array([[1.0, 1.0]]), np.array([[1.0, 1.0]]), *NO_PAIRS, 0.5, 1.5)
    assert np.array_equal(v, np.zeros((1, 2)))


def test_steer_repels_close_robots():
    # two robots 1.0 apart with their waypoints at their own positions; avoid distance 1.5:
    # push = max_speed * (1.5 - 1.0) / 1.5 = 0.5 / 3 = 1/6, directed away from each other
    pos = np.array([[10.0, 10.0], [11.0, 10.0]])
    v = steer(pos, pos.copy(), np.array([0]), np.array([1]), np.array([1.0]), 0.5, 1.5)
    assert v == pytest.approx(np.array([[-1 / 6, 0.0], [1 / 6, 0.0]]))


def test_steer_ignores_pairs_beyond_avoid_distance():
    pos = np.array([[10.0, 10.0], [11.6, 10.0]])
    v = steer(pos, pos.copy(), np.array([0]), np.array([1]), np.array([1.6]), 0.5, 1.5)
    assert np.array_equal(v, np.zeros((2, 2)))
    # avoid_distance 0 switches avoidance off
    v = steer(pos, pos.copy(), np.array([0]), np.array([1]), np.array([0.5]), 0.5, 0.0)
    assert np.array_equal(v, np.zeros((2, 2)))


def test_steer_caps_the_sum_at_max_speed():
    # robot 0 heads right at 0.5 straight into robot 1 at 0.2: push = 0.5 * 1.3 / 1.5 = 0.433
    # to the left, so 0.5 - 0.433 = 0.067 remains; robot 1 is pushed right 0.433 on top of
    # its own 0.5 toward (20, 10): 0.933 is capped to 0.5.
    pos = np.array([[10.0, 10.0], [10.2, 10.0]])
    way = np.array([[15.0, 10.0], [20.0, 10.0]])
    v = steer(pos, way, np.array([0]), np.array([1]), np.array([0.2]), 0.5, 1.5)
    assert v[0] == pytest.approx([0.5 - 0.5 * 1.3 / 1.5, 0.0])
    assert v[1] == pytest.approx([0.5, 0.0])


def test_steer_never_exceeds_max_speed_in_a_crowd(rng):
    pos = rng.uniform(0, 5, (60, 2))
    way = rng.uniform(-50, 50, (60, 2))
    near = neighbour_pairs(pos, 1.5)
    v = steer(pos, way, near.i, near.j, near.distance, 0.5, 1.5)
    assert np.hypot(v[:, 0], v[:, 1]).max() <= 0.5 + 1e-12


# -- the arena --------------------------------------------------------------------------------


def test_arena_positions_follow_the_start_order():
    start = place_robots(30, 32, 0.5, np.random.default_rng(4))
    arena = Arena(32, start, 0.5)
    assert np.array_equal(arena.positions(), start)


def test_one_timestep_moves_velocity_units():
    # velocity in units per timestep; 4 robots far apart, none touching anything
    start = np.array([[5.0, 5.0], [15.0, 5.0], [5.0, 15.0], [15.0, 15.0]])
    arena = Arena(20, start, 0.5, substeps=2)
    v = np.array([[0.5, 0.0], [0.0, -0.3], [-0.2, 0.2], [0.0, 0.0]])
    arena.set_velocities(v)
    arena.step()
    assert arena.positions() == pytest.approx(start + v)
    arena.set_velocities(v)
    arena.step()
    assert arena.positions() == pytest.approx(start + 2 * v)


def test_a_wall_stops_a_robot():
    # 20 sub-steps (the default), see SLOP_TOLERANCE below
    arena = Arena(10, np.array([[1.0, 5.0]]), 0.5, substeps=20)
    for _ in range(20):
        arena.set_velocities(np.array([[-0.5, 0.0]]))
        arena.step()
    x = arena.positions()[0, 0]
    assert 0.5 - COLLISION_SLOP - 0.1 * COLLISION_SLOP <= x <= 0.5


def crowd_run(substeps: int, steps: int = 2000, count: int = 50, size: float = 16.0, seed: int = 3):
    """Drive a crowd with the simulation's controller; return the worst overlap and wall excess.

    Waypoints alternate every 200 steps between random ones (redrawn every 50 steps), all
    robots to the centre, and all robots into one corner. 50 robots of radius 0.5 in a
    16 x 16 arena cover 50 * pi * 0.25 / 15^2 = 17 % of it.
    """
    rng = np.random.default_rng(seed)
    radius = 0.5
    arena = Arena(size, place_robots(count, size, radius, rng), radius, substeps)
    assert arena.space.collision_slop == COLLISION_SLOP
    worst_overlap = worst_wall = 0.0
    way = rng.uniform(radius, size - radius, (count, 2))
    for t in range(steps):
        pos = arena.positions()
        mode = (t // 200) % 3
        if mode == 0 and t % 50 == 0:
            way = rng.uniform(radius, size - radius, (count, 2))
        elif mode == 1:
            way = np.full((count, 2), size / 2)
        elif mode == 2:
            way = np.full((count, 2), radius)
        near = neighbour_pairs(pos, 1.5)
        arena.set_velocities(steer(pos, way, near.i, near.j, near.distance, 0.5, 1.5))
        arena.step()
        after = arena.positions()
        touching = neighbour_pairs(after, 2 * radius)
        if len(touching):
            worst_overlap = max(worst_overlap, 2 * radius - float(touching.distance.min()))
        worst_wall = max(worst_wall, radius - float(after.min()), float(after.max()) - (size - radius))
    return worst_overlap, worst_wall


# A contact is found only after the bodies overlap, so one sub-step can push a pair up to
# 2 * max_speed / substeps into each other. With 20 sub-steps that is 0.05 = the slop.
SLOP_TOLERANCE = 0.1 * COLLISION_SLOP  # numerical excess of pymunk's solver at rest


def test_crowd_stays_inside_and_never_overlaps_beyond_slop():
    overlap, wall = crowd_run(substeps=20)
    assert overlap <= COLLISION_SLOP + SLOP_TOLERANCE
    assert wall <= COLLISION_SLOP + SLOP_TOLERANCE


def test_crowd_with_default_substeps_never_overlaps_beyond_slop(make_scenario):
    robot = make_scenario().robot
    assert robot.substeps == "auto" and substeps_for(robot.max_speed, robot.substeps) == 20
    overlap, wall = crowd_run(substeps=substeps_for(robot.max_speed, robot.substeps))
    assert overlap <= COLLISION_SLOP + SLOP_TOLERANCE
    assert wall <= COLLISION_SLOP + SLOP_TOLERANCE


@pytest.mark.parametrize(("speed", "expected"), [(0.5, 20), (0.25, 10), (1.0, 40), (0.01, 1), (0.51, 21)])
def test_auto_substeps_keep_the_approach_per_substep_within_the_slop(speed, expected):
    # 2 * speed / substeps <= slop = 0.05: 2 * 0.5 / 20 = 0.05, 2 * 0.51 / 21 = 0.0486
    assert substeps_for(speed) == expected
    assert 2 * speed / expected <= COLLISION_SLOP + 1e-12
    assert substeps_for(speed, 3) == 3


def test_direct_body_fields_are_the_batch_api(rng):
    """Positions read and velocities written in chipmunk's body records are those of pymunk's batch
    API: a crowd driven both ways runs the same bodies bit for bit."""
    start = place_robots(60, 16, 0.5, np.random.default_rng(8))
    direct, batch = Arena(16, start, 0.5), Arena(16, start, 0.5)
    assert direct._direct is not None
    batch._direct = None
    way = start
    for t in range(60):
        pos = direct.positions()
        assert np.array_equal(pos, batch.positions()) and np.array_equal(pos, direct._batch_positions())
        if t % 20 == 0:
            way = rng.uniform(0.5, 15.5, (60, 2))
        near = neighbour_pairs(pos, 1.5)
        v = steer(pos, way, near.i, near.j, near.distance, 0.5, 1.5)
        direct.set_velocities(v)
        batch.set_velocities(v)
        assert all(tuple(body.velocity) == tuple(row) for body, row in zip(direct.bodies, v, strict=True))
        direct.step()
        batch.step()
    assert np.array_equal(direct.positions(), batch.positions())


def test_another_body_layout_keeps_the_batch_api(monkeypatch):
    monkeypatch.setattr("swarmsim.physics.BODY_P", 72)  # not where chipmunk keeps p
    start = place_robots(10, 16, 0.5, np.random.default_rng(2))
    arena = Arena(16, start, 0.5)
    assert arena._direct is None
    assert np.array_equal(arena.positions(), start)
    arena.set_velocities(np.full((10, 2), 0.25))
    assert all(tuple(body.velocity) == (0.25, 0.25) for body in arena.bodies)
