"""The viewer's simulation thread: commands in, frames out. No viser here.

:class:`RunLoop` owns the one :class:`~swarmsim.Simulation` a viewer watches. It is
driven by a single thread (:meth:`RunLoop.run`, or :meth:`RunLoop.tick` called by a
test) and is the only code that touches the simulation. Everything else talks to it
through :meth:`RunLoop.submit`, which only puts a command on a queue: GUI callbacks
(run on viser's thread pool) never read or write simulation state. Commands are
validated and applied by the loop between steps, so a malformed value from a browser
is rejected with a status message and never reaches the core.

The loop uses the core's public API only: ``Simulation.step``, ``snapshot``,
``predict_map``, ``predict_mean_map``, ``done``, ``result`` (plus the read-only world maps and seed for
display). Reading a GP map never changes the run, so the run watched here is the
run ``swarmsim run`` makes with the same scenario and seed, whatever the display
does; ``tests/viewer/test_server.py`` checks the trajectory hashes.

The simulation clock is the step counter and never depends on wall time: wall time
only decides *when* frames are shown (at most ``fps`` per second) and how many steps
fit between two frames at full speed. Texture work (the selected robot's GP layer,
the gallery of every robot's GP mean) is throttled to a fixed fraction of wall time
so that watching does not slow the run down much.
"""

from __future__ import annotations

import math
import queue
import secrets
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from swarmsim import Scenario, Snapshot, make_simulation
from swarmsim.errors import ScenarioError
from swarmsim.planners import PLANNERS
from swarmsim.scenario import scenario_from_dict
from swarmsim.strategies import STRATEGIES
from viewer import textures

#: Arena layers: key -> label shown in the layer selector.
LAYERS: dict[str, str] = {
    "features": "features",
    "quality": "true comm. quality",
    "gp_mean": "selected robot's GP mean",
    "gp_std": "selected robot's GP std",
}

#: Commands accepted by :meth:`RunLoop.submit`.
COMMANDS = ("play", "pause", "toggle", "step", "speed", "full_speed", "reset", "new_seed",
            "seed", "strategy", "movement", "select", "layer", "links", "gallery")

MAX_STEPS_PER_FRAME = 1000
MAX_SEED = 2**63 - 1


@dataclass
class Settings:
    """What the viewer shows and how fast it runs; owned by the loop thread."""

    playing: bool = True
    steps_per_frame: int = 5
    full_speed: bool = False
    robot: int = 0
    layer: str = "features"
    links: bool = True
    gallery: bool = True
    # Applied on the next reset:
    seed: int = 0
    strategy: str = "dc"
    movement: str = "rb"


@dataclass
class Frame:
    """Everything a renderer needs to draw one frame (arrays are copies or read-only)."""

    snapshot: Snapshot
    settings: Settings
    run_seed: int
    run_strategy: str
    run_movement: str
    max_steps: int
    status: str
    generation: int  # increases at every reset
    layer_image: np.ndarray | None = None  # a new arena texture, when it changed
    tiles: dict[int, np.ndarray] = field(default_factory=dict)  # new gallery tiles
    history: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # t, fraction 1, fraction D
    reset: bool = False
    sync_gui: bool = False  # controls should show ``settings`` again (a value was rejected)


class Throttle:
    """Spend at most ``fraction`` of wall time on a task, and start it at most every ``min_interval`` s."""

    def __init__(self, fraction: float, min_interval: float = 0.0):
        self.fraction = float(fraction)
        self.min_interval = float(min_interval)
        self.next_allowed = -math.inf
        self.spent_total = 0.0
        self.last_start = self.last_cost = math.nan

    def allowed(self, now: float) -> bool:
        """Whether the task may run at ``now``."""
        return now >= self.next_allowed

    def spent(self, start: float, cost: float) -> None:
        """Record that a run of the task started at ``start`` took ``cost`` seconds (all of it, so far)."""
        if start == self.last_start:
            self.spent_total -= self.last_cost  # the same run, now with more of its cost known
        self.last_start, self.last_cost = start, cost
        self.spent_total += cost
        self.next_allowed = start + max(self.min_interval, cost / self.fraction if self.fraction > 0 else math.inf)

    def force(self) -> None:
        """Allow the next run at once (the display changed)."""
        self.next_allowed = -math.inf


class CommandError(ValueError):
    """A command's value is malformed or out of range."""


def parse_int(value, lo: int, hi: int, what: str) -> int:
    """An integer in ``lo..hi`` from an int, an integral float or a numeric string."""
    if isinstance(value, bool):
        raise CommandError(f"{what}: expected an integer, got {value!r}")
    if isinstance(value, float):
        if not math.isfinite(value) or not value.is_integer():
            raise CommandError(f"{what}: expected an integer, got {value!r}")
        value = int(value)
    elif isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise CommandError(f"{what}: expected an integer, got {value!r}") from None
    elif isinstance(value, (int, np.integer)):
        value = int(value)
    else:
        raise CommandError(f"{what}: expected an integer, got {type(value).__name__}")
    if not lo <= value <= hi:
        raise CommandError(f"{what}: {value} is outside {lo}..{hi}")
    return value


def parse_bool(value, what: str) -> bool:
    """A strict boolean (no truthiness of strings)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise CommandError(f"{what}: expected true or false, got {value!r}")


def parse_choice(value, choices, what: str, labels: dict[str, str] | None = None) -> str:
    """One of ``choices`` (or the key whose label is ``value``)."""
    if isinstance(value, str):
        if value in choices:
            return value
        if labels:
            for key, label in labels.items():
                if label == value:
                    return key
    raise CommandError(f"{what}: {value!r} is not one of {', '.join(map(str, choices))}")


def _short(text: str, limit: int = 120) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class RunLoop:
    """The simulation thread of a viewer.

    ``renderer`` (optional) has ``render(frame)``; it is called from the loop thread
    at most ``fps`` times a second, whenever something changed. ``fps=math.inf``
    makes a frame at every :meth:`tick` (tests). ``gallery_fraction`` and
    ``layer_fraction`` are the shares of wall time the GP textures may use.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        *,
        renderer=None,
        fps: float = 30.0,
        steps_per_frame: int = 5,
        playing: bool = True,
        full_speed: bool = False,
        gallery_cells: int = 32,
        layer_cells: int | None = None,
        gallery_fraction: float = 0.08,
        layer_fraction: float = 0.04,
        gallery_batch: int = 1,
        max_gallery: int = 100,
        history_points: int = 400,
        scenario_source: str = "<scenario>",
        clock: Callable[[], float] = time.perf_counter,
        log: Callable[[str], None] | None = None,
    ):
        self.base_scenario = scenario
        self.scenario_source = scenario_source
        self.renderer = renderer
        self.frame_interval = 0.0 if math.isinf(fps) else 1.0 / float(fps)
        self.clock = clock
        self.log = log or (lambda message: None)
        self.gallery_cells = int(gallery_cells)
        self.layer_cells = int(layer_cells) if layer_cells else min(scenario.arena.size, 128)
        self.gallery_batch = max(1, int(gallery_batch))
        self.history_points = int(history_points)
        self.gallery_count = min(scenario.swarm.count, int(max_gallery))
        self._gallery_throttle = Throttle(gallery_fraction)
        self._layer_throttle = Throttle(layer_fraction, min_interval=0.15)
        self._plot_throttle = Throttle(1.0, min_interval=0.2)
        self._commands: queue.Queue = queue.Queue()
        self._pending: list[tuple[str, object]] = []
        self.settings = Settings(
            playing=playing,
            steps_per_frame=parse_int(steps_per_frame, 1, MAX_STEPS_PER_FRAME, "steps per frame"),
            full_speed=full_speed,
            seed=scenario.run.seed if seed is None else int(seed),
            strategy=scenario.decision.strategy,
            movement=scenario.planner.movement,
        )
        self.status = ""
        self.generation = -1
        self.rejected = 0  # malformed commands, for tests and logs
        self.frames = 0
        self.steps = 0  # steps taken by this loop, all resets included
        self.step_time = 0.0
        self.render_time = 0.0
        self.render_errors = 0
        self._next_frame = -math.inf  # when the next frame is due (a fixed grid of frame_interval)
        self._dirty = True
        self._layer_dirty = True
        self._new_generation = False
        self._sync_gui = True
        self._gallery_points = textures.grid_points(scenario.arena.size, self.gallery_cells)
        self._layer_points = textures.grid_points(scenario.arena.size, self.layer_cells)
        self._start(scenario, self.settings.seed)

    # -- commands (any thread) ---------------------------------------------------------------

    def submit(self, command: str, value: object = None) -> None:
        """Queue a command for the loop thread; safe from any thread, never blocks."""
        self._commands.put((command, value))

    # -- the loop (one thread) ---------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        """Tick until ``stop`` is set; never raises (errors pause the run and are reported)."""
        while not stop.is_set():
            try:
                self.tick()
            except Exception as exc:  # pragma: no cover - a bug; keep serving
                self.settings.playing = False
                self.status = f"error: {_short(exc)} (run paused)"
                self._dirty = True
                self.log("viewer loop error:\n" + traceback.format_exc())
            self._wait(stop)

    def _wait(self, stop: threading.Event) -> None:
        s = self.settings
        if s.playing and s.full_speed and not self.sim.done:
            return  # the next tick steps until the next frame is due
        timeout = self._next_frame - self.clock()
        if not (s.playing and not self.sim.done) and not (self._dirty or self._layer_dirty):
            timeout = max(timeout, self.frame_interval)  # idle: wake for commands and texture work
        if timeout <= 0 or stop.is_set():
            return
        try:
            self._pending.append(self._commands.get(timeout=timeout))
        except queue.Empty:
            pass

    def tick(self) -> Frame | None:
        """One iteration: apply queued commands, advance the run, make a frame if one is due."""
        self._apply_commands()
        s, sim = self.settings, self.sim
        stepped = 0
        if s.playing and not sim.done:
            start = self.clock()
            if s.full_speed:
                deadline = max(self._next_frame, start)
                while True:
                    sim.step()
                    stepped += 1
                    if sim.done or self.clock() >= deadline or not self._commands.empty():
                        break
            else:
                for _ in range(s.steps_per_frame):
                    if sim.done:
                        break
                    sim.step()
                    stepped += 1
            self.step_time += self.clock() - start
            self.steps += stepped
            if sim.done:
                s.playing = False
                self.status = self._finished_status()
        if stepped:
            self._dirty = True
        now = self.clock()
        if now < self._next_frame:
            return None
        gallery_due = self._gallery_stale() and self._gallery_throttle.allowed(now)
        layer_due = self._layer_is_gp() and self._layer_t != sim.t and self._layer_throttle.allowed(now)
        if not (self._dirty or self._layer_dirty or gallery_due or layer_due):
            return None
        return self._make_frame(now)

    # -- applying commands -------------------------------------------------------------------

    def _apply_commands(self) -> None:
        pending, self._pending = self._pending, []
        while True:
            try:
                pending.append(self._commands.get_nowait())
            except queue.Empty:
                break
        for command, value in pending:
            try:
                self._apply(command, value)
            except CommandError as exc:
                self.rejected += 1
                self._sync_gui = True
                self.status = f"ignored: {_short(exc)}"
                self.log(f"viewer: ignored command {command}: {_short(exc)}")
            except Exception as exc:  # a bug in a handler must not stop the run
                self.rejected += 1
                self._sync_gui = True
                self.status = f"ignored {command}: {_short(exc)}"
                self.log(f"viewer: command {command} failed:\n" + traceback.format_exc())
            self._dirty = True

    def _apply(self, command: str, value) -> None:
        s = self.settings
        if command == "play":
            s.playing = not self.sim.done
            self.status = "" if s.playing else self._finished_status()
        elif command == "pause":
            s.playing = False
        elif command == "toggle":
            s.playing = not s.playing and not self.sim.done
        elif command == "step":
            s.playing = False
            if self.sim.done:
                self.status = self._finished_status()
                return
            start = self.clock()
            self.sim.step()
            self.step_time += self.clock() - start
            self.steps += 1
            if self.sim.done:
                self.status = self._finished_status()
        elif command == "speed":
            s.steps_per_frame = parse_int(value, 1, MAX_STEPS_PER_FRAME, "steps per frame")
        elif command == "full_speed":
            s.full_speed = parse_bool(value, "full speed")
        elif command == "seed":
            s.seed = parse_int(value, 0, MAX_SEED, "seed")
        elif command == "strategy":
            s.strategy = parse_choice(value, sorted(STRATEGIES), "strategy")
        elif command == "movement":
            s.movement = parse_choice(value, sorted(PLANNERS), "movement")
        elif command == "reset":
            self._reset(s.seed if value is None else parse_int(value, 0, MAX_SEED, "seed"))
        elif command == "new_seed":
            self._reset(secrets.randbelow(2**31))
        elif command == "select":
            s.robot = parse_int(value, 0, self.sim.count - 1, "robot")
            self._layer_dirty = True
            self._layer_throttle.force()
        elif command == "layer":
            s.layer = parse_choice(value, list(LAYERS), "layer", LAYERS)
            self._layer_dirty = True
            self._layer_throttle.force()
        elif command == "links":
            s.links = parse_bool(value, "links")
        elif command == "gallery":
            s.gallery = parse_bool(value, "gallery")
        else:
            raise CommandError(f"unknown command {command!r}")

    def _reset(self, seed: int) -> None:
        s = self.settings
        scenario = self.base_scenario
        if (s.strategy, s.movement) != (scenario.decision.strategy, scenario.planner.movement):
            data = scenario.to_dict()
            data["decision"]["strategy"] = s.strategy
            data["planner"]["movement"] = s.movement
            try:
                scenario = scenario_from_dict(data, f"{self.scenario_source} (viewer reset)")
            except ScenarioError as exc:
                raise CommandError(str(exc)) from None
        finished = self.sim.done
        self._start(scenario, seed)
        s.seed = seed
        s.playing = s.playing or finished
        self.status = f"reset: seed {seed}, {s.strategy}/{s.movement}"

    def _start(self, scenario: Scenario, seed: int) -> None:
        self.sim = make_simulation(scenario, seed=seed)
        self.scenario = scenario
        self.generation += 1
        self._new_generation = True
        self._history_t: list[int] = []
        self._history_one: list[float] = []
        self._history_d: list[float] = []
        self._tile_t = np.full(self.gallery_count, -1, dtype=np.int64)
        self._tile_cursor = 0
        self._layer_t = -1
        self._layer_dirty = True
        self._sync_gui = True
        self._layer_throttle.force()
        self._gallery_throttle.force()
        self._plot_throttle.force()
        self._dirty = True
        self.settings.robot = min(self.settings.robot, self.sim.count - 1)

    def _finished_status(self) -> str:
        r = self.sim.result()
        when = f"at step {r.consensus_step}" if r.consensus_step is not None else f"after {r.steps_run} steps"
        return f"run finished: {r.outcome} {when}"

    # -- frames ---------------------------------------------------------------------------------

    def _layer_is_gp(self) -> bool:
        return self.settings.layer in ("gp_mean", "gp_std")

    def _gallery_stale(self) -> bool:
        return self.settings.gallery and bool((self._tile_t < self.sim.t).any())

    def _make_frame(self, now: float) -> Frame:
        sim, s = self.sim, self.settings
        snap = sim.snapshot()
        if not self._history_t or self._history_t[-1] != snap.t:
            if self._history_t and self._history_t[-1] > snap.t:  # pragma: no cover - defensive
                self._history_t, self._history_one, self._history_d = [], [], []
            self._history_t.append(snap.t)
            self._history_one.append(snap.fraction_one)
            self._history_d.append(snap.fraction_d)
        frame = Frame(
            snapshot=snap,
            settings=replace(s),
            run_seed=sim.seed,
            run_strategy=self.scenario.decision.strategy,
            run_movement=self.scenario.planner.movement,
            max_steps=self.scenario.run.max_steps,
            status=self.status,
            generation=self.generation,
            reset=self._new_generation,
            sync_gui=self._sync_gui,
        )
        self._new_generation = False
        self._sync_gui = False
        frame.layer_image = self._layer_texture(now)
        if s.gallery:
            frame.tiles = self._gallery_tiles()
        if self._plot_throttle.allowed(now) or frame.reset or not s.playing:
            frame.history = self._history_arrays()
            self._plot_throttle.spent(now, 0.0)
        due = self._next_frame
        self._next_frame = due + self.frame_interval if now - due < self.frame_interval else now + self.frame_interval
        self._dirty = False
        self.frames += 1
        if self.renderer is not None:
            start = self.clock()
            try:
                costs = self.renderer.render(frame) or {}
                if costs.get("tiles"):  # encoding tiles is gallery work too
                    self._gallery_throttle.spent(self._gallery_throttle.last_start, self._gallery_throttle.last_cost
                                                 + costs["tiles"])
            except Exception:  # a renderer problem (e.g. a client gone mid-frame) never stops the run
                self.render_errors += 1
                if self.render_errors <= 5:
                    self.log("viewer: frame not sent:\n" + traceback.format_exc())
            self.render_time += self.clock() - start
        return frame

    def _layer_texture(self, now: float) -> np.ndarray | None:
        s, sim = self.settings, self.sim
        if not self._layer_is_gp():
            if not self._layer_dirty:
                return None
            self._layer_dirty = False
            up = max(1, 256 // sim.scenario.arena.size)
            maps = sim.maps  # read-only world maps
            if s.layer == "features":
                return textures.feature_image(maps.features, upscale=up)
            return textures.quality_image(maps.quality, upscale=up)
        if not (self._layer_dirty or (self._layer_t != sim.t and self._layer_throttle.allowed(now))):
            return None
        start = self.clock()
        mean, std = sim.predict_map([s.robot], self._layer_points)
        n = self.layer_cells  # GP maps are smooth: no upscaling, the browser's filtering is fine
        if s.layer == "gp_mean":
            image = textures.mean_image(mean[0].reshape(n, n))
        else:
            image = textures.std_image(std[0].reshape(n, n), self.scenario.gp.variance)
        self._layer_throttle.spent(start, self.clock() - start)
        self._layer_t = sim.t
        self._layer_dirty = False
        return image

    def _gallery_tiles(self) -> dict[int, np.ndarray]:
        sim = self.sim
        tiles: dict[int, np.ndarray] = {}
        n = self.gallery_cells
        while self._gallery_throttle.allowed(self.clock()):
            if not (self._tile_t < sim.t).any():
                break
            # Stalest tiles first; among equally stale ones, round-robin from the cursor.
            order = np.roll(np.arange(self.gallery_count), -self._tile_cursor)
            order = order[np.argsort(self._tile_t[order], kind="stable")]
            batch = [int(i) for i in order[: self.gallery_batch] if self._tile_t[i] < sim.t]
            start = self.clock()
            mean = sim.predict_mean_map(batch, self._gallery_points)
            for row, i in enumerate(batch):
                tiles[i] = textures.mean_image(mean[row].reshape(n, n))
                self._tile_t[i] = sim.t
            self._tile_cursor = (batch[-1] + 1) % max(1, self.gallery_count)
            self._gallery_throttle.spent(start, self.clock() - start)
        return tiles

    def _history_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(self._history_t, dtype=np.float64)
        one = np.asarray(self._history_one, dtype=np.float64)
        d = np.asarray(self._history_d, dtype=np.float64)
        if len(t) > self.history_points:
            keep = np.unique(np.linspace(0, len(t) - 1, self.history_points).round().astype(np.intp))
            t, one, d = t[keep], one[keep], d[keep]
        return t, one, d
