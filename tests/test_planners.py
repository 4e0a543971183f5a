"""Planning (docs/model.md): window geometry, candidates, rewards, and the RB / CA-G / CA-Co choice.

Candidates and rewards are checked by hand on their numpy definition (tests/planning_definition.py),
which tests/test_kernels.py holds the compiled path to.
"""

from __future__ import annotations

import numpy as np
import pytest
from planning_definition import area_rewards, candidates
from scipy.stats import chisquare

from swarmsim import Simulation
from swarmsim.config import PlannerConfig
from swarmsim.kernels import choice as kchoice
from swarmsim.kernels import motion as kmotion
from swarmsim.planners import PLANNERS
from swarmsim.planners.base import TIE_TOLERANCE, Planner, WindowGeometry, pick_among
from swarmsim.planners.caco import CoordinatedCommsAware
from swarmsim.planners.cag import GreedyCommsAware
from swarmsim.planners.rb import RandomBaseline
from swarmsim.rng import state_words

pytestmark = pytest.mark.usefixtures("one_blas_thread")

SIDE = 10 / 3
OFFSETS = [-SIDE, 0.0, SIDE]


def chi_square_ok(choices: np.ndarray, probabilities: dict[int, float], alpha: float = 1e-3) -> bool:
    """Pearson's chi-square of the choice counts against the expected shares."""
    n = len(choices)
    keys = sorted(probabilities)
    observed = np.array([(choices == k).sum() for k in keys])
    expected = np.array([probabilities[k] * n for k in keys])
    assert observed.sum() == n, "a choice fell outside the expected set"
    return chisquare(observed, expected).pvalue > alpha


def test_registry():
    assert set(PLANNERS) == {"rb", "cag", "caco"}
    for name, cls in PLANNERS.items():
        assert issubclass(cls, Planner) and cls.name == name
    assert RandomBaseline.needs_rewards is False
    assert GreedyCommsAware.needs_rewards and CoordinatedCommsAware.needs_rewards


# -- geometry ---------------------------------------------------------------------------------


def test_default_lattice_geometry():
    geometry = WindowGeometry.from_config(PlannerConfig())
    # 3 x 3 areas of side 10/3; centroids at -10/3, 0, 10/3 on each axis
    assert geometry.centroids.shape == (9, 2)
    expected = sorted((x, y) for x in OFFSETS for y in OFFSETS)
    assert sorted(map(tuple, geometry.centroids.round(12).tolist())) == sorted(
        tuple(round(v, 12) for v in c) for c in expected
    )
    assert geometry.centre == 4 and geometry.centroids[4].tolist() == [0.0, 0.0]
    # 16 points per area: the centres of a 4 x 4 subdivision, spacing 10/12 = 0.8333
    assert geometry.points.shape == (9, 16, 2)
    for area in range(9):
        rel = geometry.points[area] - geometry.centroids[area]
        ticks = np.unique(rel[:, 0].round(12))
        assert ticks == pytest.approx([-1.25, -5 / 12, 5 / 12, 1.25])  # (k + 0.5) * 5/6 - 5/3
        assert np.all(np.abs(rel) < SIDE / 2)
        assert rel.mean(axis=0) == pytest.approx([0.0, 0.0], abs=1e-12)
    # the whole window: 12 x 12 distinct points covering [-5, 5]^2
    flat = geometry.points.reshape(-1, 2)
    assert len(np.unique(flat.round(9), axis=0)) == 144
    assert flat.min() == pytest.approx(-5 + 5 / 12) and flat.max() == pytest.approx(5 - 5 / 12)


def test_other_lattices():
    geometry = WindowGeometry.from_config(PlannerConfig(window=8.0, areas=4, samples=2))
    # 2 x 2 areas of side 4: centroids at +-2; no area contains the robot's exact position,
    # the nearest (first at distance sqrt 8) counts as the centre
    assert geometry.points.shape == (4, 4, 2)
    assert sorted(map(tuple, geometry.centroids.tolist())) == [(-2.0, -2.0), (-2.0, 2.0), (2.0, -2.0), (2.0, 2.0)]
    geometry = WindowGeometry.from_config(PlannerConfig(areas=25, samples=1))
    assert geometry.points.shape == (25, 1, 2) and geometry.centroids[geometry.centre].tolist() == [0.0, 0.0]


def test_candidates_in_the_middle_exclude_only_the_centre():
    geometry = WindowGeometry.from_config(PlannerConfig())
    cand = candidates(np.array([[32.0, 32.0]]), geometry, 64, include_centre=False)
    assert cand.valid[0].tolist() == [True] * 4 + [False] + [True] * 4
    assert cand.point_valid.all()
    assert cand.centroids[0, 4].tolist() == [32.0, 32.0]
    with_centre = candidates(np.array([[32.0, 32.0]]), geometry, 64, include_centre=True)
    assert with_centre.valid.all()


def test_candidates_at_a_corner():
    # robot at (1, 1): centroid coordinates 1 - 10/3 < 0, 1, 1 + 10/3. Valid: both coordinates
    # in {1, 4.33}, i.e. 4 areas, minus the centre (1, 1): 3 candidates.
    geometry = WindowGeometry.from_config(PlannerConfig())
    cand = candidates(np.array([[1.0, 1.0]]), geometry, 64, include_centre=False)
    valid = {tuple(np.round(c - 1.0, 9)) for c in cand.centroids[0, cand.valid[0]]}
    assert valid == {(0.0, round(SIDE, 9)), (round(SIDE, 9), 0.0), (round(SIDE, 9), round(SIDE, 9))}
    # points outside the arena are dropped: of the window's 12 columns, those with
    # 1 + offset < 0, i.e. offsets -4.58, -3.75, -2.92, -2.08, -1.25 (5 of 12), fall outside
    inside_x = (cand.points[0, :, :, 0] >= 0).sum()
    assert inside_x == 7 * 12
    assert cand.point_valid[0].sum() == 7 * 7


def test_candidates_at_the_far_wall():
    geometry = WindowGeometry.from_config(PlannerConfig())
    cand = candidates(np.array([[64.0, 32.0]]), geometry, 64, include_centre=True)
    # centroids at x = 64 - 10/3, 64 (on the wall: inside), 64 + 10/3 (outside)
    assert cand.valid[0].sum() == 6


# -- rewards ----------------------------------------------------------------------------------


def test_area_rewards_certainty_uncertainty_and_d():
    # one robot, 2 areas of 3 points; variance 4, so sigma / sqrt(variance) = sigma / 2
    mean = np.array([[[0.2, 1.5, -0.3], [0.5, 0.5, 0.5]]])
    std = np.array([[[1.0, 2.0, 0.0], [0.4, 0.4, 0.4]]])
    point_valid = np.array([[[True, True, True], [True, True, False]]])
    # E, certainty: sum of 1 - sigma/2:   area 0: 0.5 + 0 + 1 = 1.5;   area 1: 0.8 + 0.8 = 1.6
    r = area_rewards(mean, std, point_valid, np.array([True]), "certainty", 4.0)
    assert r == pytest.approx(np.array([[1.5, 1.6]]))
    # E, uncertainty: sum of sigma/2:     area 0: 0.5 + 1 + 0 = 1.5;   area 1: 0.2 + 0.2 = 0.4
    r = area_rewards(mean, std, point_valid, np.array([True]), "uncertainty", 4.0)
    assert r == pytest.approx(np.array([[1.5, 0.4]]))
    # D: sum of q_hat clipped to [0, 1]:  area 0: 0.2 + 1 + 0 = 1.2;   area 1: 0.5 + 0.5 = 1.0
    r = area_rewards(mean, std, point_valid, np.array([False]), "certainty", 4.0)
    assert r == pytest.approx(np.array([[1.2, 1.0]]))


def test_area_rewards_per_robot_state():
    mean = np.full((2, 1, 2), 0.25)
    std = np.full((2, 1, 2), 0.5)
    valid = np.ones((2, 1, 2), dtype=bool)
    # robot 0 in E: 2 * (1 - 0.5) = 1.0; robot 1 in D: 2 * 0.25 = 0.5
    r = area_rewards(mean, std, valid, np.array([True, False]), "certainty", 1.0)
    assert r == pytest.approx(np.array([[1.0], [0.5]]))


# -- choices ----------------------------------------------------------------------------------


N = 20000


def test_pick_among():
    mask = np.array([[False, True, False, True, True]] * 4)
    u = np.array([0.0, 0.34, 0.67, 0.999999])
    # three True entries: floor(u * 3) = 0, 1, 2, 2
    assert pick_among(mask, u).tolist() == [1, 3, 4, 4]


def test_cag_picks_the_argmax():
    rewards = np.array([[1.0, 5.0, 2.0, 9.0], [3.0, 2.0, 1.0, 0.0]])
    valid = np.array([[True, True, True, False], [True, True, True, True]])
    # row 0: area 3 has the highest reward but is not a candidate -> area 1
    assert GreedyCommsAware(PlannerConfig()).choose(rewards, valid, np.random.default_rng(0)).tolist() == [1, 0]


def test_cag_breaks_ties_at_random():
    rewards = np.tile([1.0, 3.0, 3.0, 2.0, 3.0], (N, 1))
    valid = np.ones_like(rewards, dtype=bool)
    valid[:, 4] = False  # a tied but invalid area is never chosen
    choices = GreedyCommsAware(PlannerConfig()).choose(rewards, valid, np.random.default_rng(1))
    assert chi_square_ok(choices, {1: 0.5, 2: 0.5})


def test_cag_ties_within_rounding():
    # 16.000000000000004 and 16.0 differ only by rounding: both are the best
    rewards = np.tile([16.0, 16.000000000000004, 15.0], (N, 1))
    choices = GreedyCommsAware(PlannerConfig()).choose(rewards, np.ones_like(rewards, dtype=bool), np.random.default_rng(2))
    assert chi_square_ok(choices, {0: 0.5, 1: 0.5})


def test_caco_frequencies_match_reward_shares():
    # rewards 1, 2, 3, 4 -> shares 0.1, 0.2, 0.3, 0.4; a negative reward counts as 0;
    # an invalid area with a large reward is never chosen
    rewards = np.tile([1.0, 2.0, 3.0, 4.0, -5.0, 50.0], (N, 1))
    valid = np.ones_like(rewards, dtype=bool)
    valid[:, 5] = False
    choices = CoordinatedCommsAware(PlannerConfig()).choose(rewards, valid, np.random.default_rng(3))
    assert chi_square_ok(choices, {0: 0.1, 1: 0.2, 2: 0.3, 3: 0.4})


def test_caco_all_zero_is_uniform():
    rewards = np.tile([0.0, -1.0, 0.0, 0.0], (N, 1))
    valid = np.array([True, True, False, True])[None].repeat(N, 0)
    choices = CoordinatedCommsAware(PlannerConfig()).choose(rewards, valid, np.random.default_rng(4))
    assert chi_square_ok(choices, {0: 1 / 3, 1: 1 / 3, 3: 1 / 3})


def test_caco_a_single_positive_area():
    rewards = np.tile([0.0, 0.0, 0.7, 0.0], (500, 1))
    choices = CoordinatedCommsAware(PlannerConfig()).choose(rewards, np.ones_like(rewards, dtype=bool), np.random.default_rng(5))
    assert set(choices.tolist()) == {2}


def test_rb_is_uniform_over_candidates():
    valid = np.array([True, True, True, True, False, True, True, False, True])[None].repeat(N, 0)
    choices = RandomBaseline(PlannerConfig()).choose(None, valid, np.random.default_rng(6))
    assert chi_square_ok(choices, {k: 1 / 7 for k in (0, 1, 2, 3, 5, 6, 8)})


@pytest.mark.parametrize("planner", [RandomBaseline(PlannerConfig()), GreedyCommsAware(PlannerConfig()), CoordinatedCommsAware(PlannerConfig())])
def test_each_planner_draws_one_uniform_per_robot(planner):
    rewards = np.random.default_rng(0).random((7, 9))
    valid = np.ones((7, 9), dtype=bool)
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    planner.choose(rewards, valid, a)
    b.random(7)
    assert a.random() == b.random()


# -- planning inside a run --------------------------------------------------------------------


@pytest.mark.parametrize("movement", ["rb", "cag", "caco"])
@pytest.mark.parametrize("include_centre", [False, True])
def test_first_waypoints_are_area_centroids(make_scenario, movement, include_centre):
    # "certainty" rewards the known centre area most, so with include_centre every movement may pick it
    scenario = make_scenario({"planner.movement": movement, "planner.include_centre": include_centre,
                              "planner.explore_reward": "certainty", "swarm.count": 60})
    sim = Simulation(scenario, seed=4)
    start = sim.positions.copy()
    sim.step()  # every robot plans on its first step, from its start position
    offsets = sim.snapshot().waypoints - start
    allowed = [(x, y) for x in OFFSETS for y in OFFSETS if include_centre or (x, y) != (0.0, 0.0)]
    inner = np.all((start > 5) & (start < 59), axis=1)  # far from the walls: no clipping
    assert inner.sum() > 30
    for off in offsets[inner]:
        assert min(np.hypot(*(off - np.array(a))) for a in allowed) < 1e-9
    # with include_centre the centre area (offset 0, 0: stay put) is chosen by some robots
    chose_centre = np.hypot(offsets[inner, 0], offsets[inner, 1]) < 1e-9
    assert chose_centre.any() == include_centre
    r = scenario.robot.radius
    assert np.all((sim.waypoints >= r) & (sim.waypoints <= 64 - r))


def test_centre_is_never_chosen_over_a_run(make_scenario):
    # record every planning decision of a CA-G run: the centroid offset is never (0, 0)
    sim = Simulation(make_scenario({"planner.movement": "cag", "run.max_steps": 150}), seed=8)
    picks = []
    original = sim.planner.choose

    def spy(rewards, valid, rng):
        choice = original(rewards, valid, rng)
        picks.append((choice, valid.copy()))
        return choice

    sim.planner.choose = spy
    sim.run()
    centre = sim.window_geometry.centre
    assert len(picks) > 10
    for choice, valid in picks:
        assert np.all(valid[np.arange(len(choice)), choice] | ~valid.any(axis=1))
        assert not np.any(choice == centre)


@pytest.mark.parametrize(("areas", "centre"), [(1, 0), (4, -1), (9, 4), (16, -1), (25, 12)])
def test_centre_area_is_the_one_containing_the_robot(areas, centre):
    geometry = WindowGeometry.from_config(PlannerConfig(areas=areas))
    assert geometry.centre == centre
    if centre >= 0:  # its centroid is the robot's own position
        assert np.allclose(geometry.centroids[centre], 0.0)
    cand = candidates(np.array([[32.0, 32.0]]), geometry, 64.0, include_centre=False)
    assert cand.valid[0].sum() == areas - (centre >= 0)
    if areas > 1:  # away from the walls the candidates are symmetric: random moves do not drift
        assert np.allclose(cand.centroids[0][cand.valid[0]].mean(axis=0), [32.0, 32.0])


def test_caco_rounding_gap_falls_back_to_the_last_positive_area():
    # u * total can reach the last cumulative sum only through rounding; the choice must
    # still be a positive-weight valid area (here area 1), never area 0 with weight 0
    class AlmostOne:
        def random(self, n):
            return np.full(n, np.nextafter(1.0, 0.0))

    rewards = np.array([[0.0, 0.1 + 0.2, 0.0]])
    valid = np.array([[True, True, False]])
    choice = CoordinatedCommsAware(PlannerConfig()).choose(rewards, valid, AlmostOne())
    assert choice.tolist() == [1]


class FirstChoice(CoordinatedCommsAware):
    """A subclass that overrides a built-in's choice: the built-in's compiled rule must not apply."""

    def choose(self, rewards, valid, rng):
        rng.random(len(valid))
        return np.argmax(valid, axis=1)


class Remembering(GreedyCommsAware):
    """A subclass with its own plan (a plug-in's state): its plan must be called."""

    def plan(self, robots, here, rewards, valid, rng):
        return super().plan(robots, here, rewards, valid, rng)


def test_only_the_built_in_choices_are_compiled():
    cfg = PlannerConfig()
    rules = {name: cls(cfg).compiled_rule() for name, cls in PLANNERS.items()}
    assert rules == {"rb": kchoice.UNIFORM, "cag": kchoice.GREATEST, "caco": kchoice.PROPORTIONAL}
    assert FirstChoice(cfg).compiled_rule() is None and Remembering(cfg).compiled_rule() is None


@pytest.mark.parametrize("name", ["rb", "cag", "caco"])
def test_the_compiled_choice_is_the_planners_choice_and_draws(name):
    """kernels/motion.choose_waypoints (the draws made in the kernel) sets the waypoints that the
    planner's plan and set_waypoints set, and leaves the stream where the planner's draws do."""
    planner = PLANNERS[name](PlannerConfig())
    gen = np.random.default_rng(11)
    centroids = planner.window_geometry.centroids
    for _ in range(30):
        k, n = int(gen.integers(0, 6)), 8
        idx = np.sort(gen.choice(n, k, replace=False)).astype(np.int64)
        here = gen.uniform(0, 20, (k, 2))
        rewards = np.where(gen.random((k, 9)) < 0.3, 0.0, gen.uniform(-1, 5, (k, 9)))
        valid = gen.random((k, 9)) < 0.7
        seed = int(gen.integers(1 << 30))
        want = [np.zeros((n, 2)), np.zeros(n, bool), np.full(n, 4, np.int64)]
        rng = np.random.default_rng(seed)
        choice = planner.plan(idx, here, rewards if planner.needs_rewards else None, valid, rng)
        kmotion.set_waypoints(idx, here, centroids, np.asarray(choice, np.int64), valid, 0.5, 19.5, *want)
        got = [np.zeros((n, 2)), np.zeros(n, bool), np.full(n, 4, np.int64)]
        drawing = np.random.default_rng(seed)
        kmotion.choose_waypoints(idx, here, rewards, valid, state_words(drawing), planner.compiled_rule(),
                                 TIE_TOLERANCE, centroids, 0.5, 19.5, *got)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)
        assert drawing.bit_generator.state == rng.bit_generator.state
