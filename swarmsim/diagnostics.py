"""Mechanism diagnostics: where the robots were and whom they could hear (docs/model.md).

They explain *why* a strategy or planner is fast or slow, and none of them draws
a random number, so recording them never changes a run. Every timestep
:meth:`Diagnostics.observe` takes the robots as they are at the start of the step
(positions, states, the within-range pairs the radio uses); the run's figures are
means over those robot-steps or steps:

- ``mean_neighbours``: robots within radio range of a robot, mean over robot-steps,
  and ``mean_neighbours_e`` / ``mean_neighbours_d``, the same among the robot-steps
  in E and in D (a robot in D is the one whose neighbours hear its opinion);
- ``denied_fraction``: fraction of robot-steps on a denied cell (q_c = 0), and
  ``denied_fraction_e`` / ``denied_fraction_d``, the same among the robot-steps in
  E and in D (NaN where a run has none in that state);
- ``largest_cluster``: size of the largest connected component of the
  "within range" graph as a fraction of the swarm, mean over steps;
- ``coverage``: fraction of the arena's cells that some robot has stood on (the
  start positions, and the position after every step).

:class:`MapError` accumulates ``map_error``, the mean over robots and sampled steps of
|GP mean - true q_c| at each robot's own position, every ``run.map_error_every`` steps (never at 0).
"""

from __future__ import annotations

import numpy as np

from swarmsim.jit import arg
from swarmsim.kernels import diagnostics as kdiag
from swarmsim.world import cells_of

#: The diagnostics of a run, in the order results and traces list them.
DIAGNOSTIC_FIELDS = (
    "mean_neighbours", "mean_neighbours_e", "mean_neighbours_d",
    "denied_fraction", "denied_fraction_e", "denied_fraction_d",
    "largest_cluster", "coverage",
)


def largest_component(count: int, i: np.ndarray, j: np.ndarray) -> int:
    """Size of the largest connected component of the graph on ``count`` nodes with edges (i, j)
    (union-find, compiled: :func:`swarmsim.kernels.diagnostics.largest_component`)."""
    return int(kdiag.largest_component(int(count), arg(i, np.int64), arg(j, np.int64)))


def _ratio(num: float, den: float) -> float:
    return num / den if den else float("nan")


class Diagnostics:
    """Running sums of the diagnostics of one run; :meth:`summary` gives the run's figures."""

    def __init__(self, count: int, size: int, ix: np.ndarray, iy: np.ndarray):
        self.count = int(count)
        # summed over steps: steps, within-range unordered pairs, neighbours of robots in D (a pair
        # counts once for each end in D), largest component sizes, robot-steps in D, robot-steps on
        # a denied cell, of which in D
        self._sums = np.zeros(7, dtype=np.int64)
        self._counts = np.zeros(5, dtype=np.int64)  # the last step's (kernels/diagnostics.count_step)
        self.visited = np.zeros((size, size), dtype=bool)
        self.visited[ix, iy] = True
        self._packed_of, self._packed = None, np.empty((0, 0, 2))  # the maps sampled last, packed

    @property
    def steps(self) -> int:
        """The steps observed so far."""
        return int(self._sums[0])

    def observe(self, pair_i: np.ndarray, pair_j: np.ndarray, on_denied: np.ndarray,
                in_d: np.ndarray, values: bool = True) -> dict[str, float] | None:
        """Account for one step: the within-range pairs, and per robot whether it stands
        on a denied cell and whether it is in D, all at the start of the step.

        Returns this step's values of every diagnostic but ``coverage`` (see :attr:`coverage`),
        or None without ``values`` (a step that keeps no trace).
        """
        return self.observe_states(pair_i, pair_j, on_denied, arg(in_d, bool).view(np.int8), 1, values)

    def observe_states(self, pair_i: np.ndarray, pair_j: np.ndarray, on_denied: np.ndarray,
                       state: np.ndarray, in_d: int, values: bool = True) -> dict[str, float] | None:
        """:meth:`observe` with the robots in D those whose ``state`` (int8) is ``in_d``, in one compiled call."""
        kdiag.count_step(arg(pair_i, np.int64), arg(pair_j, np.int64), arg(on_denied, bool), arg(state, np.int8),
                         in_d, self._counts, self._sums)
        return self.values(len(pair_i)) if values else None

    def sample_and_observe(self, maps, positions: np.ndarray, pair_i: np.ndarray, pair_j: np.ndarray,
                           state: np.ndarray, in_d: int, values: bool = True) -> tuple:
        """The maps (a :class:`swarmsim.world.WorldMaps`) sampled at ``positions`` (N, 2) as
        :func:`swarmsim.world.sample_maps_at` does (q_c, features, denied flags), and then
        :meth:`observe_states` with those denied flags, in one compiled call: the three arrays and
        the step's values (None without ``values``)."""
        packed, counts, sums = self.counting(maps)
        quality, features, on_denied = kdiag.sample_packed_and_count(
            arg(positions, np.float64), packed, arg(pair_i, np.int64), arg(pair_j, np.int64), arg(state, np.int8),
            in_d, counts, sums)
        return quality, features, on_denied, self.values(len(pair_i)) if values else None

    def counting(self, maps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The maps packed (:func:`swarmsim.kernels.diagnostics.pack_maps`, once per maps object) and the
        arrays a step's counts go to: what a compiled call that samples and counts is given."""
        if self._packed_of is not maps:
            self._packed_of, self._packed = maps, kdiag.pack_maps(maps.quality, maps.features, maps.denied)
        return self._packed, self._counts, self._sums

    def values(self, pairs: int) -> dict[str, float]:
        """This step's diagnostics (as :meth:`observe` gives them) from its counts, once it is counted,
        and its number of pairs."""
        n = self.count
        cluster, d_robots, denied, denied_d, degree_d = (int(c) for c in self._counts)
        return {
            "mean_neighbours": 2.0 * pairs / n,
            "mean_neighbours_e": _ratio(2 * pairs - degree_d, n - d_robots),
            "mean_neighbours_d": _ratio(degree_d, d_robots),
            "denied_fraction": denied / n,
            "denied_fraction_e": _ratio(denied - denied_d, n - d_robots),
            "denied_fraction_d": _ratio(denied_d, d_robots),
            "largest_cluster": cluster / n,
        }

    def visit(self, ix: np.ndarray, iy: np.ndarray) -> None:
        """Mark the cells the robots stand on after a step."""
        kdiag.mark(arg(ix, np.int64), arg(iy, np.int64), self.visited)

    def visit_at(self, positions: np.ndarray) -> None:
        """:meth:`visit` the cells of ``positions`` (N, 2) (:func:`swarmsim.world.cells_of`), in one call."""
        kdiag.mark_at(arg(positions, np.float64), self.visited)

    def visit_and_record(self, positions: np.ndarray, trajectory_hash, state: np.ndarray, belief: np.ndarray) -> bool:
        """:meth:`visit_at` and ``trajectory_hash.update(positions, state, belief)`` (a
        :class:`swarmsim.outcomes.TrajectoryHash`) in one compiled call; whether every belief is the first."""
        positions, state, belief = arg(positions, np.float64), arg(state, np.int8), arg(belief, np.int8)
        nbytes = positions.nbytes + state.nbytes + belief.nbytes
        same = kdiag.visit_and_record(positions, self.visited, state, belief, *trajectory_hash.room(nbytes))
        trajectory_hash.wrote(nbytes)
        return same

    @property
    def coverage(self) -> float:
        """Fraction of the arena's cells visited so far."""
        return float(self.visited.mean())

    def summary(self) -> dict[str, float]:
        """The run's diagnostics (:data:`DIAGNOSTIC_FIELDS`); NaN for means over no steps."""
        steps, pairs, degree_d, cluster, in_d, denied, denied_d = (int(c) for c in self._sums)
        robot_steps = steps * self.count
        return {
            "mean_neighbours": _ratio(2.0 * pairs, robot_steps),
            "mean_neighbours_e": _ratio(2 * pairs - degree_d, robot_steps - in_d),
            "mean_neighbours_d": _ratio(degree_d, in_d),
            "denied_fraction": _ratio(denied, robot_steps),
            "denied_fraction_e": _ratio(denied - denied_d, robot_steps - in_d),
            "denied_fraction_d": _ratio(denied_d, in_d),
            "largest_cluster": _ratio(cluster, robot_steps),
            "coverage": self.coverage,
        }


class MapError:
    """``map_error``: the mean of |clip(GP mean, 0, 1) - q_c| over the sampled robots and steps.

    Sampled at t = 0, k, 2k, ... completed steps with k = ``every`` (``run.map_error_every``);
    never with ``every`` = 0. A sample reads at most ``most`` robots (``run.map_error_robots``),
    the same ones every time, evenly spread over the robot ids (:attr:`robots`): every robot of
    a swarm of at most ``most``. Each sample fits the GPs of those robots whose store changed:
    docs/model.md gives the cost.
    """

    def __init__(self, every: int, count: int, most: int):
        self.every = int(every)
        take = min(int(most), count)
        self._every_robot = take >= count
        #: The sampled robots' ids, ascending (``take`` of ``count`` at even spacing; all if ``take = count``).
        self.robots = (np.arange(count, dtype=np.int64) if self._every_robot
                       else np.round(np.linspace(0, count - 1, take)).astype(np.int64))
        self._sum = 0.0
        self._samples = 0  # robot-samples

    def due(self, t: int) -> bool:
        """Whether the step that starts after ``t`` completed steps is sampled."""
        return self.every > 0 and t % self.every == 0

    def sample(self, t: int, gp, store, positions: np.ndarray, quality: np.ndarray) -> float:
        """The step's sample after ``t`` completed steps (NaN if not :meth:`due`): the GP mean of
        ``gp`` (a :class:`swarmsim.commsmap.GPBackend` over ``store``) of each sampled robot at its
        position (``positions``, every robot's) against q_c of its cell (``quality``, the map's)."""
        if not self.due(t):
            return float("nan")
        here = positions if self._every_robot else positions[self.robots]
        ix, iy = cells_of(here, quality.shape[0])
        return self.observe(gp.predict_mean(store, self.robots, np.ascontiguousarray(here[:, None, :]))[:, 0],
                            quality[ix, iy])

    def observe(self, mean: np.ndarray, truth: np.ndarray) -> float:
        """Account for one sample: each robot's GP mean and the true q_c at its cell; returns its mean error."""
        err = kdiag.abs_errors(arg(mean, np.float64), arg(truth, np.float64))
        total = float(err.sum())  # numpy's sum, as err.mean() takes it (the mean is the sum / the count)
        self._sum += total
        self._samples += len(err)
        return total / len(err) if len(err) else float("nan")

    @property
    def value(self) -> float:
        """The run's map error so far (NaN before the first sample)."""
        return _ratio(self._sum, self._samples)
