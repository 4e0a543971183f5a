"""The viewer's simulation thread: commands in, frames out. No viser here.

:class:`Session` owns the one :class:`~swarmsim.Simulation` a viewer watches (its
:class:`Run`) and is driven by a single thread (:meth:`Session.run`, or
:meth:`Session.tick` called by a test). Everything else talks to it through
:meth:`Session.submit`, which only puts a command on a queue: GUI callbacks (run on
viser's thread pool) never read or write simulation state. Each command is handled,
between two steps, by one small method of :attr:`Session.handlers`; a malformed value
raises :class:`~swarmsim.viewer.commands.CommandError`, whose message the panel shows next to the
control it came from, and never reaches the core.

The session uses the core's public API only (``step``, ``snapshot``, ``predict_map``,
``predict_mean_map``, ``done``, ``result``, the read-only world maps), so the run
watched here is the run ``swarmsim run`` makes with the same scenario and seed,
whatever the display does. The simulation clock is the step counter: wall time only
decides *when* frames are shown (at most ``fps`` per second), how many steps fit
between two frames at full speed (and, when steps are slow, how many of the steps per
frame: :data:`~swarmsim.viewer.pacing.MIN_FPS`), and how long ``--loop`` shows an outcome.
"""

from __future__ import annotations

import math
import queue
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, replace

from swarmsim.config import Scenario
from swarmsim.viewer.commands import CommandError, parse_bool, parse_choice, parse_int, short
from swarmsim.viewer.edits import ScenarioEdits, value_text
from swarmsim.viewer.frame import LAYERS, MAX_STEPS_PER_FRAME, Frame, RunInfo, Settings
from swarmsim.viewer.gallery import GalleryPage, page_of
from swarmsim.viewer.pacing import BATCH_SECONDS, Pacing
from swarmsim.viewer.runspec import MAX_SEED, Run, RunSpec, SeedChoice
from swarmsim.viewer.texturework import TextureWork

#: The note (the message place beside a control) each command reports to.
NOTE_OF = {"browser": "run", "play": "run", "pause": "run", "toggle": "run", "step": "run", "speed": "run",
           "full_speed": "run", "replay": "run", "next_seed": "run", "reset": "reset", "revert": "reset",
           "seed": "seed", "replicate": "seed", "select": "robot", "layer": "view", "links": "view",
           "gallery": "view", "page": "view"}


@dataclass
class Stats:
    """Counters of a session, for tests, logs and the benchmark."""

    frames: int = 0
    steps: int = 0  # steps taken, all runs included
    step_time: float = 0.0
    render_time: float = 0.0
    render_errors: int = 0
    rejected: int = 0  # commands refused


class Session:
    """The simulation thread of a viewer.

    ``renderer`` (optional) has ``render(frame)``, called from the session thread at
    most ``fps`` times a second whenever something changed (``fps=math.inf``: at every
    :meth:`tick`, for tests). ``wait_for_browser``: do not step until the ``browser``
    command (the first browser connected). ``loop``: when a run finishes, show its
    outcome for ``loop_pause`` seconds, then run the next seed. Other keyword
    arguments go to :class:`~swarmsim.viewer.texturework.TextureWork`.
    """

    def __init__(self, spec: RunSpec, *, renderer=None, fps: float = 30.0, steps_per_frame: int = Settings.steps_per_frame,
                 playing: bool = True, full_speed: bool = False, wait_for_browser: bool = False,
                 loop: bool = False, loop_pause: float = 3.0, history_points: int = 400,
                 clock: Callable[[], float] = time.perf_counter, log: Callable[[str], None] | None = None,
                 **texture_options):
        self.spec, self.renderer, self.clock = spec, renderer, clock
        self.log = log or (lambda message: None)
        self.pacing = Pacing(fps)
        self.loop_pause = float(loop_pause) if loop else None  # None: no --loop
        self.history_points = int(history_points)
        self.settings = Settings(playing=playing, full_speed=full_speed,
                                 steps_per_frame=parse_int(steps_per_frame, 1, MAX_STEPS_PER_FRAME, "steps per frame"))
        self.waiting = wait_for_browser
        self.edits = ScenarioEdits(spec.scenario, spec.source)
        self.reset_seed = spec.seed  # what Reset uses: the Seed and Replicate controls
        self.textures = TextureWork(spec.scenario.arena.size, clock=clock, **texture_options)
        self.stats = Stats()
        self.handlers: dict[str, Callable[[object], None]] = {
            name: getattr(self, f"_on_{name}") for name in NOTE_OF} | {"edit": self._on_edit}
        self._commands: queue.Queue = queue.Queue()
        self._pending: list[tuple[str, object]] = []
        self._notes: dict[str, str] = {}
        self._controls: dict[str, object] = {}
        self._dirty = True
        self.current: Run
        self._restart(spec.scenario, spec.seed, (), play=playing, generation=0)

    @property
    def sim(self):
        """The simulation of the current run (read it from the session thread only)."""
        return self.current.sim

    # -- commands (any thread) ---------------------------------------------------------------

    def submit(self, command: str, value: object = None) -> None:
        """Queue a command for the session thread; safe from any thread, never blocks."""
        self._commands.put((command, value))

    # -- the loop (one thread) ---------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        """Tick until ``stop`` is set; never raises (an error pauses the run and is reported)."""
        while not stop.is_set():
            try:
                self.tick()
            except Exception as exc:  # pragma: no cover - a bug; keep serving
                self.settings.playing = False
                self._note("run", f"error: {short(exc)} (run paused)")
                self.log("viewer loop error:\n" + traceback.format_exc())
            self._wait(stop)

    def _stepping(self) -> bool:
        return self.settings.playing and not self.waiting and not self.sim.done

    def _wait(self, stop: threading.Event) -> None:
        if self._stepping() and self.settings.full_speed:
            return  # the next tick steps until the next frame is due
        timeout = self.pacing.next_frame - self.clock()
        if not self._stepping() and not self._dirty:
            timeout = max(timeout, self.pacing.interval)  # idle: wake for commands and texture work
        if self.loop_pause is not None and self.current.finished_at is not None:
            timeout = min(timeout, self.current.finished_at + self.loop_pause - self.clock())
        if timeout <= 0 or stop.is_set():
            return
        try:
            self._pending.append(self._commands.get(timeout=timeout))
        except queue.Empty:
            pass

    def tick(self) -> Frame | None:
        """One iteration: apply queued commands, advance the run, make a frame if one is due."""
        self._apply_commands()
        if self._stepping():
            self._advance()
        finished = self.current.finished_at
        if self.loop_pause is not None and finished is not None and not self.waiting \
                and self.clock() >= finished + self.loop_pause:
            self._restart(self.current.scenario, self.current.seed.next(), self.current.sets)
        now = self.clock()
        if now < self.pacing.next_frame:
            return None
        s = self.settings
        if not (self._dirty or self.textures.due(self.sim, s.layer, s.gallery, now)):
            return None
        return self._make_frame(now)

    def _advance(self) -> None:
        sim, start, stepped = self.sim, self.clock(), 0
        if self.settings.full_speed:
            deadline = max(self.pacing.next_frame, start)
            while True:
                sim.step()
                stepped += 1
                if sim.done or self.clock() >= deadline or not self._commands.empty():
                    break
        else:
            for _ in range(self.settings.steps_per_frame):
                if sim.done:
                    break
                sim.step()
                stepped += 1
                if (self.clock() - start) * (stepped + 1) / stepped > BATCH_SECONDS:
                    break  # one more step would keep the frame past BATCH_SECONDS (a large swarm)
        self._account(start, stepped)

    def _account(self, start: float, stepped: int) -> None:
        self.stats.step_time += self.clock() - start
        self.stats.steps += stepped
        self._dirty = True
        if self.sim.done:
            self.settings.playing = False
            self.current.finished_at = self.clock()

    # -- applying commands -------------------------------------------------------------------

    def _apply_commands(self) -> None:
        pending, self._pending = self._pending, []
        while True:
            try:
                pending.append(self._commands.get_nowait())
            except queue.Empty:
                break
        for command, value in pending:
            self._dirty = True
            handler = self.handlers.get(command) if isinstance(command, str) else None
            place = NOTE_OF.get(command, "run") if command != "edit" else self._edit_place(value)
            try:
                if handler is None:
                    raise CommandError(f"unknown command {command!r}")
                self._note(place, "")
                handler(value)
            except CommandError as exc:
                self._reject(command, exc.control or place, str(exc))
            except Exception as exc:  # a bug in a handler must not stop the run
                self._reject(command, place, f"{command} failed: {short(exc)}")
                self.log(f"viewer: command {command} failed:\n" + traceback.format_exc())

    def _reject(self, command, place: str, message: str) -> None:
        self.stats.rejected += 1
        self._note(place, message)
        self._show_settings()  # every browser is shown the valid values again
        self.log(f"viewer: refused {command!r}: {short(message)}")

    def _note(self, place: str, message: str) -> None:
        if self._notes.get(place, "") != message:
            self._notes[place] = message
            self._dirty = True

    @staticmethod
    def _edit_place(value) -> str:
        key = value[0] if isinstance(value, (tuple, list)) and value and isinstance(value[0], str) else "?"
        return f"edit:{key}"

    @staticmethod
    def _finished_message() -> str:
        return "the run has finished: press Replay or Next seed to run again"

    def _on_browser(self, value) -> None:
        if self.waiting:
            self.waiting = False
            self.log(f"viewer: a browser connected at timestep {self.sim.t}; the run starts")

    def _on_play(self, value) -> None:
        if self.sim.done:
            raise CommandError(self._finished_message())
        self.settings.playing = True

    def _on_pause(self, value) -> None:
        self.settings.playing = False

    def _on_toggle(self, value) -> None:
        self._on_pause(value) if self.settings.playing else self._on_play(value)

    def _on_step(self, value) -> None:
        if self.sim.done:
            raise CommandError(self._finished_message())
        self.settings.playing = False
        start = self.clock()
        self.sim.step()
        self._account(start, 1)

    def _on_speed(self, value) -> None:
        self.settings.steps_per_frame = parse_int(value, 1, MAX_STEPS_PER_FRAME, "steps per frame")

    def _on_full_speed(self, value) -> None:
        self.settings.full_speed = parse_bool(value, "full speed")

    def _on_replay(self, value) -> None:
        self._restart(self.current.scenario, self.current.seed, self.current.sets)

    def _on_next_seed(self, value) -> None:
        self._restart(self.current.scenario, self.current.seed.next(), self.current.sets)

    def _on_reset(self, value) -> None:
        self._restart(self.edits.scenario(), self.reset_seed, self.edits.sets())

    def _on_revert(self, value) -> None:
        self.edits.clear()
        for key in self.edits.fields:
            self._note(f"edit:{key}", "")
        self.reset_seed = self.spec.seed
        self._show_settings()

    def _on_seed(self, value) -> None:
        self.reset_seed = replace(self.reset_seed, root=parse_int(value, 0, MAX_SEED, "seed"))

    def _on_replicate(self, value) -> None:
        text = value.strip() if isinstance(value, str) else value
        replicate = None if text in ("", None) else parse_int(text, 0, 2**31 - 1, "replicate")
        self.reset_seed = replace(self.reset_seed, replicate=replicate)

    def _on_edit(self, value) -> None:
        if not (isinstance(value, (tuple, list)) and len(value) == 2):
            raise CommandError(f"edit: expected (key, value), got {value!r}")
        self.edits.set(*value)  # a malformed value raises; an invalid one is kept, with its error noted
        for key in self.edits.fields:
            self._note(f"edit:{key}", self.edits.errors.get(key, ""))
        self._note_pending()

    def _note_pending(self) -> None:
        pending = self.edits.pending(self.current.scenario)
        self._note("reset", f"{len(pending)} change{'s' * (len(pending) != 1)}, applied on Reset" if pending else "")

    def _on_select(self, value) -> None:
        self.settings.robot = parse_int(value, 0, self.sim.count - 1, "robot")
        self.textures.invalidate_layer()
        self._controls["robot"] = self.settings.robot  # a gallery click moves the Robot control too
        self._show_page(page_of(self.settings.robot))  # the selected robot's tile is on the page shown

    def _on_page(self, value) -> None:
        """``next``, ``previous`` or a page number (0-based); the first and last pages stop there."""
        step = {"next": 1, "previous": -1}.get(value) if isinstance(value, str) else None
        last = self._page().pages - 1
        self._show_page(self.settings.page + step if step is not None else parse_int(value, 0, last, "page"))

    def _page(self, page: int | None = None) -> GalleryPage:
        page = self.settings.page if page is None else page
        return GalleryPage(self.sim.scenario.arena.size, self.sim.count, page)

    def _show_page(self, page: int) -> None:
        layout = self._page(page)
        self.settings.page = layout.page
        self.textures.show_page(layout.shown)

    def _on_layer(self, value) -> None:
        self.settings.layer = parse_choice(value, list(LAYERS), "layer", LAYERS)
        self.textures.invalidate_layer()

    def _on_links(self, value) -> None:
        self.settings.links = parse_bool(value, "links")

    def _on_gallery(self, value) -> None:
        self.settings.gallery = parse_bool(value, "gallery")

    def _show_settings(self) -> None:
        """Have the display set every control to the session's values (after a refusal or a reset)."""
        s, seed = self.settings, self.reset_seed
        self._controls.update(speed=s.steps_per_frame, full_speed=s.full_speed, robot=s.robot, layer=LAYERS[s.layer],
                              links=s.links, gallery=s.gallery, seed=seed.root,
                              replicate="" if seed.replicate is None else str(seed.replicate))
        for key, field in self.edits.fields.items():
            if key not in self.edits.errors:  # an invalid text stays, for the user to fix
                text = self.edits.texts.get(key, value_text(self.edits.base, key))
                self._controls[f"edit:{key}"] = text if field.choices is None else text.strip("'\"")

    # -- runs --------------------------------------------------------------------------------

    def _restart(self, scenario: Scenario, seed: SeedChoice, sets: tuple[str, ...], *, play: bool = True,
                 generation: int | None = None) -> None:
        """Start a run of ``scenario`` (the loaded one with ``--set`` ``sets``) with ``seed``."""
        gen = self.current.generation + 1 if generation is None else generation
        self.current = Run(scenario, seed, gen, sets)
        self.reset_seed = seed
        self.settings.playing = play
        self.settings.robot = min(self.settings.robot, self.sim.count - 1)
        self.settings.page = self._page().page  # the same page, or the last one of a smaller swarm
        self.textures.restart(self.sim.count, self._page().shown)
        self._notes = {k: v for k, v in self._notes.items() if k.startswith("edit:")}
        self._note_pending()
        self._show_settings()
        self.pacing.next_plot = -math.inf
        self._dirty = True

    def run_info(self) -> RunInfo:
        """What the display shows about the current run."""
        cur, done = self.current, self.sim.done
        return RunInfo(cur.seed.label, self.spec.command(cur.seed, cur.sets), cur.generation, waiting=self.waiting,
                       finished=self.current.outcome_line() if done else "",
                       trajectory_hash=self.sim.trajectory_hash if done else "",
                       row_check=self.current.row_check(self.spec) if done else "")

    # -- frames ------------------------------------------------------------------------------

    def _make_frame(self, now: float) -> Frame:
        cur, s = self.current, self.settings
        snap = self.sim.snapshot()
        cur.record(snap)
        frame = Frame(snap, cur.scenario, replace(s), self.run_info(), dict(self._notes),
                      restarted=not cur.shown, controls=self._controls)
        cur.shown = True
        self._controls = {}
        frame.layer_image = self.textures.layer_image(self.sim, s.layer, s.robot, now)
        if s.gallery:
            frame.tiles = self.textures.tiles(self.sim)
        if self.pacing.plot_due(now, force=not self._stepping()):
            frame.history = cur.history_arrays(self.history_points)
        self.pacing.frame_made(now)
        self._dirty = False
        self.stats.frames += 1
        if self.renderer is not None:
            start = self.clock()
            try:
                costs = self.renderer.render(frame) or {}
                self.textures.charge_gallery(costs.get("tiles", 0.0))
            except Exception:  # a renderer problem (e.g. a client gone mid-frame) never stops the run
                self.stats.render_errors += 1
                if self.stats.render_errors <= 5:
                    self.log("viewer: frame not sent:\n" + traceback.format_exc())
            self.stats.render_time += self.clock() - start
        return frame
