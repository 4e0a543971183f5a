"""What the outside world reads of a run: links, maps, outcomes, results, snapshots, GP maps.

:class:`Reading` is the read-only side of :class:`swarmsim.simulation.Simulation` (its base class):
every method here copies or derives, and none changes the run (a GP map is read from a synced copy).
"""

from __future__ import annotations

import numpy as np

from swarmsim.kernels.decision import DISSEMINATION
from swarmsim.outcomes import RunResult, Snapshot, classify, estimate_error, frozen


class Reading:
    """The readers of a :class:`~swarmsim.simulation.Simulation` (which owns the state they read)."""

    @property
    def links(self) -> np.ndarray:
        """The heartbeats delivered in the last step, ``(M, 2)`` rows of (sender, receiver)."""
        return np.stack([self._link_sender, self._link_receiver], axis=1)

    @property
    def quality_map(self) -> np.ndarray:
        """The current q_c map, ``(size, size)`` indexed ``[x, y]`` (read-only; replaced, never
        written, when the map changes: compare :attr:`map_version` to see a change)."""
        return self.maps.quality

    @property
    def denied_ratio(self) -> float:
        """The fraction of denied cells (q_c = 0) in the current map."""
        return self._denied_count / self.maps.denied.size

    @property
    def trajectory_hash(self) -> str:
        """Hex sha256 over every timestep so far (equal hashes mean identical runs)."""
        return self._hash.hexdigest()

    @property
    def outcome(self) -> str | None:
        """``correct``/``incorrect``/``none`` once :attr:`done`, else None."""
        if not self.done:
            return None
        return classify(self.consensus_value, self.maps.dominant_feature)

    def result(self) -> RunResult:
        """The outcomes of the run so far, with its mechanism diagnostics (docs/model.md)."""
        d = self.decisions
        outcome = classify(self.consensus_value, self.maps.dominant_feature)
        return RunResult(
            seed=self.seed,
            outcome=outcome,
            consensus_step=self.consensus_step,
            consensus_belief=self.consensus_value,
            correct=outcome == "correct",
            steps_run=self.t,
            estimate_error=estimate_error(d.estimate, self.maps.true_fill_ratio),
            trajectory_hash=self.trajectory_hash,
            true_fill_ratio=self.maps.true_fill_ratio,
            mean_estimate=float(d.estimate.mean()),
            locked_fraction=float(d.locked.mean()),
            messages_delivered=self.total_messages,
            map_error=self.map_error.value,
            **self.diagnostics.summary(),
        )

    def snapshot(self) -> Snapshot:
        """Copies of the current state, safe to hand to another thread."""
        d = self.decisions
        return Snapshot(
            t=self.t,
            positions=frozen(self.positions),
            waypoints=frozen(self.waypoints),
            state=frozen(d.state),
            belief=frozen(d.belief),
            locked=frozen(d.locked),
            concentration=frozen(d.concentration),
            estimate=frozen(d.estimate),
            obs_c=frozen(self.obs_c),
            store_count=frozen(self.store.count),
            links=frozen(self.links),
            messages_delivered=self.messages_delivered,
            fraction_one=float(d.belief.mean()),
            fraction_d=float((d.state == DISSEMINATION).mean()),
            consensus_step=self.consensus_step,
            consensus_belief=self.consensus_value,
            outcome=self.outcome,
            done=self.done,
            map_version=self.map_version,
            map_changed_at=self.map_changed_at,
            denied_ratio=self.denied_ratio,
        )

    def predict_map(self, robots, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """GP mean and std of ``robots`` at ``points`` (P, 2); arrays of shape (len(robots), P).

        Reading a map never changes the run: refits are deterministic functions of the stores.
        """
        return self.gp.predict(self.store, *self._map_request(robots, points), update=False)

    def predict_mean_map(self, robots, points: np.ndarray) -> np.ndarray:
        """GP mean alone of ``robots`` at ``points`` (P, 2), shape (len(robots), P); cheaper than
        :meth:`predict_map` because the variance is not solved for."""
        return self.gp.predict_mean(self.store, *self._map_request(robots, points), update=False)

    @staticmethod
    def _map_request(robots, points) -> tuple[np.ndarray, np.ndarray]:
        """Robot indices and the points repeated per robot, as the GP backends take them."""
        robots = np.atleast_1d(np.asarray(robots, dtype=np.intp))
        pts = np.broadcast_to(np.asarray(points, dtype=float), (len(robots), *np.shape(points)))
        return robots, np.ascontiguousarray(pts)

    def observations(self, robot: int):
        """Copies of one robot's stored (positions, obs_c values, times)."""
        return self.store.observations(robot)
