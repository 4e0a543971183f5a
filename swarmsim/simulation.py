"""Simulation: the state of one run and its fixed-step loop.

Each :meth:`Simulation.step` is one timestep of the paper's Algorithm 1 for all
robots at once: radio (heartbeats, acknowledgements, obs_c), observation store,
decision work (E/D, beliefs), planning and movement; between steps a dynamic map
changes (:mod:`swarmsim.dynamics`). The simulation owns all mutable state; the
outside world reads it through :meth:`snapshot` (copies), :attr:`quality_map` and
:meth:`predict_map`, and never writes into it. Nothing here does I/O.

>>> from swarmsim import Scenario, Simulation
>>> sim = Simulation(Scenario(), seed=1)
>>> sim.step(); sim.snapshot().t
1
"""

from __future__ import annotations

import numpy as np

from swarmsim import jit
from swarmsim.commsmap import make_backend
from swarmsim.config import Scenario
from swarmsim.decision import DecisionLoop, DecisionState, initial_beliefs, initial_phases
from swarmsim.diagnostics import Diagnostics, MapError
from swarmsim.dynamics import make_dynamics
from swarmsim.jit import arg
from swarmsim.kernels import act as kact
from swarmsim.kernels import motion as kmotion
from swarmsim.kernels.decision import DISSEMINATION
from swarmsim.outcomes import (
    MapHistory,
    RunResult,
    Snapshot,
    Trace,
    TrajectoryHash,
    consensus_belief,
)
from swarmsim.physics import Arena, place_robots, substeps_for
from swarmsim.planners import PLANNERS
from swarmsim.planners.base import TIE_TOLERANCE
from swarmsim.radio import NeighbourSearch, Radio
from swarmsim.reading import Reading
from swarmsim.rng import Streams, as_seed_sequence
from swarmsim.store import ObservationStore
from swarmsim.strategies import STRATEGIES
from swarmsim.world import WorldMaps, cells_of, make_world

__all__ = ["Simulation", "Snapshot"]  # Snapshot: still importable from here (CHANGELOG)

_NO_REWARDS = np.empty((0, 0))  # what a planner that needs no rewards is given (not read)


class Simulation(Reading):
    """One seeded run of a scenario.

    ``seed`` is an int or a ``numpy.random.SeedSequence`` (a batch replicate's child);
    ``None`` takes ``scenario.run.seed``. ``quality_map`` replaces the generated q_c
    (see :func:`swarmsim.mapfile.load_quality_map`); ``schedule_maps`` are the q_c maps
    of ``dynamics.schedule`` (see :func:`swarmsim.mapfile.load_schedule_maps`).
    ``record_trace`` keeps the per-timestep series of docs/model.md (outcomes and
    diagnostics) and the history of the map (:attr:`map_history`).
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int | np.random.SeedSequence | None = None,
        quality_map: np.ndarray | None = None,
        record_trace: bool = False,
        schedule_maps: list[np.ndarray] | None = None,
    ):
        if scenario.comms.map_file and quality_map is None:
            raise ValueError("scenario sets comms.map_file: load it with swarmsim.mapfile.load_quality_map "
                             "and pass it as quality_map (or use swarmsim.make_simulation)")
        jit.load()  # the compiled kernels (EngineUnavailable, one line, if they cannot be had)
        self.scenario = scenario
        self.seed_sequence = as_seed_sequence(scenario.run.seed if seed is None else seed)
        self.seed = int(self.seed_sequence.entropy)
        self.streams = Streams(self.seed_sequence)
        sc = scenario
        n, size = sc.swarm.count, sc.arena.size
        self.count = n
        self.maps = make_world(sc, self.streams.maps, quality_map)
        self.dynamics = make_dynamics(sc, self.maps.denied, schedule_maps)
        self.map_version = 0
        self.map_changed_at = 0
        self._denied_count = int(self.maps.denied.sum())
        self.map_history = None
        if record_trace and self.dynamics is not None:
            self.map_history = MapHistory(keep_quality=sc.dynamics.kind == "schedule")
            self.map_history.record(0, self.maps.denied, self.maps.quality)
        start = place_robots(n, size, sc.robot.radius, self.streams.placement)
        self.arena = Arena(size, start, sc.robot.radius, substeps_for(sc.robot.max_speed, sc.robot.substeps))
        self.positions = self.arena.positions()
        beliefs = initial_beliefs(n, sc.swarm.initial_belief, self.streams.beliefs)
        phases = initial_phases(n, sc.swarm.initial_phase, sc.decision.explore_steps, self.streams.beliefs)
        self.decisions = DecisionState.initial(n, beliefs, phases, sc.decision.explore_steps)
        self.strategy = STRATEGIES[sc.decision.strategy](sc)
        self.strategy.setup(self.decisions)
        self.loop = DecisionLoop(self.strategy, sc.decision.explore_steps, sc.decision.disseminate_steps)
        self.store = ObservationStore(n, sc.gp.capacity, sc.gp.max_age)
        self.gp = make_backend(sc.gp, n)
        self.planner = PLANNERS[sc.planner.movement](sc.planner)
        self.planner.setup(sc, n)
        self.window_geometry = self.planner.window_geometry
        self.waypoints = self.positions.copy()
        self.has_waypoint = np.zeros(n, dtype=bool)
        self.since_plan = np.zeros(n, dtype=np.int64)
        self.t = 0
        self.obs_c = np.full(n, np.nan)
        self._link_sender = self._link_receiver = np.empty(0, dtype=np.int64)
        self._all = np.arange(n, dtype=np.int64)
        self._near = NeighbourSearch(max(sc.radio.range, sc.robot.avoid_distance))
        self.radio = Radio(sc.radio.loss_model, sc.radio.empty_observation)
        self.messages_delivered = 0
        self.total_messages = 0
        self.trace = Trace(maps=self.map_history) if record_trace else None
        self.diagnostics = Diagnostics(n, size, *cells_of(self.positions, size))
        self.map_error = MapError(sc.run.map_error_every, n, sc.run.map_error_robots)
        self._step_constants(sc)
        self._hash = TrajectoryHash()
        self._hash.update(self.positions, self.decisions.state, self.decisions.belief)
        self.consensus_step: int | None = None
        self.consensus_value: int | None = None
        self._check_consensus()

    def _step_constants(self, sc: Scenario) -> None:
        """The keys every step reads, looked up once (the scenario is frozen)."""
        r, p = sc.robot, sc.planner
        self._radio_range = float(sc.radio.range) if r.avoid_distance > sc.radio.range else None  # None: all pairs
        self._every_observes = sc.radio.empty_observation == "zero"
        self._steering = (float(r.max_speed), float(r.avoid_distance))
        self._replanning = (float(r.arrive_tolerance), int(p.replan_after))
        self._size = float(sc.arena.size)
        self._include_centre, self._explore_reward = bool(p.include_centre), p.explore_reward
        self._waypoint_bounds = (float(r.radius), float(sc.arena.size - r.radius))
        # the kernels draw from the streams' own state (None: in Python); a Simulation is not copied
        self._words = tuple(self.streams.words(name) for name in ("radio", "store", "planner"))
        self._drawn = self._words[0] is not None and self._words[1] is not None  # exchange_and_log can
        self._at_once = self._drawn and self._radio_range is None  # and Radio.sense (every pair a radio pair)
        self._choice_rule, self._planner_hooks = self.planner.compiled_rule(), vars(self.planner)  # None: plan()
        self._centre = self.window_geometry.left_out(p.include_centre)
        self._acts = self._at_once  # Simulation._act may, where the hooks allow (tests switch it off)

    # -- the loop -------------------------------------------------------------------------

    @property
    def done(self) -> bool:
        """True once ``run.max_steps`` steps ran, or at consensus when ``run.stop_at_consensus``."""
        if self.t >= self.scenario.run.max_steps:
            return True
        return self.scenario.run.stop_at_consensus and self.consensus_step is not None

    def step(self) -> None:
        """Advance one timestep (even past ``done``: the caller decides when to stop)."""
        d = self.decisions
        pos = self.positions
        self.store.now = self.t  # maps are read at the current step (forgetting, docs/model.md)
        denied_ratio = self.denied_ratio if self.trace is not None else None  # before the map changes
        # first: the map error reads the stores as the last step left them
        map_error = self._observe_map_error(pos) if self.map_error.due(self.t) else float("nan")
        acted = self._acts and self._act(pos)  # senses, decisions, plans, steering: one call, or None
        if acted:
            obs_c, messages, pairs = acted
            step_diag = self.diagnostics.values(pairs) if self.trace is not None else None
        else:
            obs_c, messages, step_diag = self._sense_and_steer(pos)
        arena = self.arena
        arena.set_velocities(arena.velocity)
        arena.step()
        self.positions = arena.positions()
        same = self.diagnostics.visit_and_record(self.positions, self._hash, d.state, d.belief)  # visits, hash
        self.t += 1
        if self.dynamics is not None:
            self._change_map()
        if self.consensus_step is None and same:  # every belief equal: maybe consensus
            self._check_consensus()
        if self.trace is not None:
            self.trace.append(
                t=self.t,
                fraction_one=float(d.belief.mean()),
                fraction_d=float((d.state == DISSEMINATION).mean()),
                mean_obs_c=float(np.nanmean(obs_c)) if not np.isnan(obs_c).all() else float("nan"),
                messages_delivered=messages,
                locked_fraction=float(d.locked.mean()),
                coverage=self.diagnostics.coverage,
                denied_ratio=denied_ratio,
                map_error=map_error,
                **step_diag,
            )

    def _act(self, pos: np.ndarray) -> tuple | None:
        """The step's senses, decisions, plans and steering in one compiled call (:func:`swarmsim.kernels.act.act`)
        where each has its compiled form: obs_c, the messages delivered and the number of pairs; else None."""
        rule, choice, radio = self.loop.compiled(), self._choice(), self.radio.compiled
        if rule is None or choice is None or radio is None or self.planner.needs_rewards or self.planner.hears_links:
            return None
        d, b, near, pos = self.decisions, self.decisions.beliefs, self._near, arg(pos, np.float64)
        packed, counts, sums = self.diagnostics.counting(self.maps)
        rest = (packed, d.state, DISSEMINATION, counts, sums, self._words[0], *radio, self.t,
                self._words[1], *self.store.log_room(), d.belief, d.estimate, b.sender, b.opinion, b.rho, b.size,
                d.phase_t, d.phase_len, d.samples_one, d.samples_total, d.g, self.loop.explore_steps,
                self.loop.disseminate_steps, rule, self.waypoints, self.has_waypoint, self.since_plan, *self._replanning,
                self.window_geometry.centroids, self._size, self._centre, self._words[2], choice, TIE_TOLERANCE,
                *self._waypoint_bounds, *self._steering, self.arena.velocity)
        held = near.candidates(pos)
        out = kact.act(*held[:2], pos, *held[2:], *rest) if held is not None else None
        if out is None or out[0] == kact.NOTHING:  # the candidates no longer hold: as NeighbourSearch.pairs would
            near.rebuild(pos)
            held = near.candidates(pos)
            out = kact.act(*held[:2], pos, *held[2:], *rest)
        done, start, pi, pj, pd, features, obs_c, senders, receivers, messages, offers = out
        if done == kact.NOTHING:  # (a fresh list always holds: NaN positions)
            raise RuntimeError(f"step {self.t}: the neighbour candidates do not hold the positions they were built at")
        self.store.logged(int(offers))
        messages = self._heard(obs_c, senders, receivers, messages)
        if done == kact.DECIDING:  # a full B: the decisions' hooks from there, then the plans and the steering
            self.loop.resume(d, self.t, senders, receivers, features, start, self.streams.strategy)
            self._plan_and_steer(pos, pi, pj, pd)
        return obs_c, messages, len(pi)

    def _sense_and_steer(self, pos: np.ndarray) -> tuple:
        """What :meth:`_act` does, call by call: the senses (:meth:`Radio.sense` in one call where it can),
        the decisions, the planner's links, the plans and the steering."""
        d = self.decisions
        at_once = self._at_once and self.radio.sense(
            self._near, pos, self.diagnostics.counting(self.maps), d.state, DISSEMINATION, self._words[0], self.store,
            self.t, self._words[1])
        if at_once:
            near, _, features, obs_c, senders, receivers, messages = at_once
            step_diag = self.diagnostics.values(len(near)) if self.trace is not None else None
        else:
            near, features, obs_c, senders, receivers, messages, step_diag = self._sense_apart(pos)
        messages = self._heard(obs_c, senders, receivers, messages)
        self.loop.step(d, self.t, senders, receivers, features, self.streams.strategy)
        if self.planner.hears_links:
            self.planner.on_links(self.t, senders, receivers, pos)
        self._plan_and_steer(pos, near.i, near.j, near.distance)
        return obs_c, messages, step_diag

    def _plan_and_steer(self, pos: np.ndarray, pair_i: np.ndarray, pair_j: np.ndarray, pair_d: np.ndarray) -> None:
        """The plans, then the velocities toward the waypoints (:func:`swarmsim.physics.steer`, avoiding the
        pairs within ``robot.avoid_distance``) and every robot's plan counter one step on."""
        self._plan(pos)
        kmotion.steer_and_count(pos, self.waypoints, pair_i, pair_j, pair_d, *self._steering, self.arena.velocity,
                                self.since_plan)

    def _heard(self, obs_c: np.ndarray, senders: np.ndarray, receivers: np.ndarray, messages) -> int:
        """Keep the step's radio outcome (obs_c, the heartbeats delivered, the messages) where the
        snapshots and the hooks that run after it read it; returns the messages."""
        self.obs_c = obs_c
        self._link_sender, self._link_receiver = senders, receivers
        self.messages_delivered = messages = int(messages)
        self.total_messages += messages
        return messages

    def _sense_apart(self, pos: np.ndarray) -> tuple:
        """The step's senses call by call: neighbours, the maps and counts, the exchange and the store's
        log (what :meth:`Radio.sense` does in one call where it can)."""
        d = self.decisions
        near = self._near.pairs(pos)
        radio_pairs = near if self._radio_range is None else near.within(self._radio_range)
        quality, features, _, step_diag = self.diagnostics.sample_and_observe(  # world.sample_maps_at and the counts
            self.maps, pos, radio_pairs.i, radio_pairs.j, d.state, DISSEMINATION, self.trace is not None)
        sensed = self._drawn and self.radio.exchange_and_log(radio_pairs, quality, self._words[0], self.store, pos,
                                                             self.t, self._words[1])  # one call, or None / False
        obs_c, senders, receivers, messages = sensed or self._sense(radio_pairs, quality, pos)
        return near, features, obs_c, senders, receivers, messages, step_diag

    def _observe_map_error(self, pos: np.ndarray) -> float:
        """This step's map error (NaN on a step that is not sampled), at the start of the step: the
        positions ``pos``, the current maps and the stores before the step's observations (its senses
        come after, in whichever way the step makes them). It draws no random number."""
        return self.map_error.sample(self.t, self.gp, self.store, pos, self.maps.quality)

    def _sense(self, radio_pairs, quality: np.ndarray, pos: np.ndarray) -> tuple:
        """The exchange and the store's offers as two calls (a plug-in's loss model; Python draws)."""
        streams, words = self.streams, self._words
        obs_c, senders, receivers, messages = self.radio.exchange(radio_pairs, quality, streams.radio, words[0])
        if self._every_observes:  # radio.empty_observation: zero
            self.store.add(self._all, pos, obs_c, self.t, streams.store, words[1])
        else:
            observing = np.flatnonzero(~np.isnan(obs_c))
            self.store.add(observing, pos[observing], obs_c[observing], self.t, streams.store, words[1])
        return obs_c, senders, receivers, messages

    def _change_map(self) -> None:
        """Apply the dynamics after ``t`` completed steps (docs/model.md, "Dynamic maps")."""
        new = self.dynamics.change(self.t, self.streams.maps)
        if new is None:
            return
        denied, quality = new
        denied.setflags(write=False)
        quality.setflags(write=False)
        self.maps = WorldMaps(features=self.maps.features, quality=quality, denied=denied)
        self.map_version += 1
        self.map_changed_at = self.t
        self._denied_count = int(denied.sum())
        if self.map_history is not None:
            self.map_history.record(self.t, denied, quality)

    def _plan(self, pos: np.ndarray) -> None:
        idx, here, exploring = kmotion.planning(pos, self.waypoints, self.has_waypoint, self.since_plan,
                                                *self._replanning, self.decisions.state)
        if len(idx) == 0:
            return
        geometry, size = self.window_geometry, self._size
        rewards = None
        if self.planner.needs_rewards:
            rewards, valid = self.gp.window_rewards(self.store, idx, here, exploring, geometry, size,
                                                    self._include_centre, self._explore_reward)
        else:
            valid = kmotion.candidate_flags(here, geometry.centroids, size, self._centre)
        rule = self._choice()
        if rule is not None:
            kmotion.choose_waypoints(idx, here, _NO_REWARDS if rewards is None else rewards, valid, self._words[2],
                                     rule, TIE_TOLERANCE, geometry.centroids, *self._waypoint_bounds,
                                     self.waypoints, self.has_waypoint, self.since_plan)
            return
        choice = self.planner.plan(idx, here, rewards, valid, self.streams.planner)
        kmotion.set_waypoints(idx, here, geometry.centroids, arg(choice, np.int64), valid, *self._waypoint_bounds,
                              self.waypoints, self.has_waypoint, self.since_plan)

    def _choice(self) -> int | None:
        """The built-in planner's choice as one compiled call with the waypoints' (its rule), or None:
        none, Python draws, or ``choose`` or ``plan`` replaced on the instance."""
        hooks = self._planner_hooks
        if self._choice_rule is None or self._words[2] is None or "choose" in hooks or "plan" in hooks:
            return None
        return self._choice_rule

    def _check_consensus(self) -> None:
        if self.consensus_step is None:
            value = consensus_belief(self.decisions.belief)
            if value is not None:
                self.consensus_step = self.t
                self.consensus_value = value

    def run(self, max_steps: int | None = None, callback=None) -> RunResult:
        """Step until :attr:`done` (or ``max_steps`` more steps); ``callback(sim)`` after each step."""
        limit = None if max_steps is None else self.t + max_steps
        while not self.done and (limit is None or self.t < limit):
            self.step()
            if callback is not None:
                callback(self)
        return self.result()
