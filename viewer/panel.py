"""The viewer's control panel: readouts, run controls and legend on top, the rest in tabs.

At 1280 x 720 the readouts, the run controls and the legend fit without scrolling;
the plot, the view settings and the scenario controls are tabs below them. Each
control that can be refused has a *note* beside it (the places of
:data:`swarmsim.viewer.session.NOTE_OF`, and ``edit:KEY`` beside each scenario control) where
the session's message about it appears. GUI callbacks only call ``submit``; values the
session sets itself (a refused value put back, a new run's seed) come in a frame's
``controls`` and are the only values this module writes into controls, so what a
user is typing is never overwritten. Everything is server-wide (``server.gui``):
every browser sees the same panel.
"""

from __future__ import annotations

import html
import math

import numpy as np

from swarmsim.viewer import camera, legend
from swarmsim.viewer.edits import EDITABLE, editable_fields, value_text
from swarmsim.viewer.frame import LAYERS, Frame, Settings
from swarmsim.viewer.gallery import GalleryPage
from swarmsim.viewer.scene import LastSent

RUN_BUTTONS = {"Play": "play", "Pause": "pause", "Step": "step"}
RESTART_BUTTONS = {"Replay": "replay", "Next seed": "next_seed"}
PAGE_BUTTONS = {"Previous": "previous", "Next": "next"}
SLIDER_MAX = 200


def _number(x: float) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.3f}"


def note_html(message: str) -> str:
    """A note: the message in small dark-red text (escaped: it may echo a browser's value)."""
    return (f'<div data-note style="{legend.PAD};color:#a61b1b;font-size:0.75rem;line-height:1.2">'
            f'{html.escape(message)}</div>')


class Panel:
    """The GUI of a viewer on ``server``; ``submit(command, value)`` queues a command for the session."""

    def __init__(self, server, submit, scene, spec):
        import viser  # lazily, as everywhere in the viewer: importing the package needs no viser
        import viser.uplot as uplot

        self.server, self.submit, self.scene = server, submit, scene
        self._sent = LastSent()
        self._legend_key = None
        gui = server.gui
        self.notes: dict = {}
        self.readout = gui.add_html("")
        self.outcome = gui.add_html("", visible=False)
        self.run_buttons = gui.add_button_group("Run", tuple(RUN_BUTTONS))
        self.restart_buttons = gui.add_button_group("Restart", tuple(RESTART_BUTTONS))
        self.speed = gui.add_slider("Steps / frame", min=1, max=SLIDER_MAX, step=1, initial_value=Settings.steps_per_frame)
        self.full_speed = gui.add_checkbox("Full speed", False)
        self._note("run")
        self.layer_legend = gui.add_html("")
        self.markers = gui.add_html(legend.marker_legend())
        tabs = gui.add_tab_group()
        with tabs.add_tab("Plot", viser.Icon.CHART_LINE):
            gui.add_html(legend.plot_legend())
            self.plot = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.full(1, np.nan)),
                series=(uplot.Series(label="t"),
                        uplot.Series(label="believing 1", stroke=legend.PLOT_COLOURS["one"], width=2),
                        uplot.Series(label="in D", stroke=legend.PLOT_COLOURS["d"], width=1),
                        uplot.Series(label="denied cells", stroke=legend.PLOT_COLOURS["denied"], width=1,
                                     dash=(4.0, 3.0)),
                        uplot.Series(label="map change", stroke=legend.PLOT_COLOURS["change"], width=0,
                                     points={"show": True, "size": 7.0, "fill": legend.PLOT_COLOURS["change"]})),
                scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(range=(0.0, 1.0))},
                legend=uplot.Legend(show=False), padding=(12, 16, 0, 0), aspect=2.0)
        with tabs.add_tab("View", viser.Icon.EYE):
            self.layer = gui.add_dropdown("Layer", tuple(LAYERS.values()), initial_value=LAYERS[Settings.layer])
            self._note("view")
            self.robot = gui.add_number("Robot", 0, min=0, max=spec.scenario.swarm.count - 1, step=1)
            self._note("robot")
            self.robot_info = gui.add_markdown("")
            self.links = gui.add_checkbox("Message links", True)
            self.gallery = gui.add_checkbox("GP gallery", True)
            self.page_buttons = gui.add_button_group("Gallery page", tuple(PAGE_BUTTONS))
            self.page_info = gui.add_markdown("")
            self.reset_view = gui.add_button("Reset view", icon=viser.Icon.FOCUS_CENTERED)
        with tabs.add_tab("Scenario", viser.Icon.ADJUSTMENTS):
            self.seed = gui.add_number("Seed", spec.seed.root, min=0, step=1)
            self.replicate = gui.add_text("Replicate", "" if spec.seed.replicate is None else str(spec.seed.replicate))
            self._note("seed")
            self.edits = {}
            for field in editable_fields():
                value = value_text(spec.scenario, field.key)
                if field.choices is None:
                    self.edits[field.key] = gui.add_text(EDITABLE[field.key], value)
                else:
                    self.edits[field.key] = gui.add_dropdown(EDITABLE[field.key], field.choices,
                                                             initial_value=value.strip("'\""))
                self._note(f"edit:{field.key}")
            self.reset = gui.add_button_group("Apply", ("Reset", "Revert"))
            self._note("reset")
            self.command = gui.add_markdown("")
        self._controls = {"speed": self.speed, "full_speed": self.full_speed, "robot": self.robot, "layer": self.layer,
                          "links": self.links, "gallery": self.gallery, "seed": self.seed, "replicate": self.replicate,
                          **{f"edit:{key}": handle for key, handle in self.edits.items()}}
        self._connect()

    def _note(self, place: str) -> None:
        self.notes[place] = self.server.gui.add_html("", visible=False)

    def _connect(self) -> None:
        submit = self.submit

        def on(handle, command, edit_key=None):
            def callback(event) -> None:
                if event.client is None:
                    return  # this module set the value (the session's own value), not a user
                value = event.target.value
                submit(command, (edit_key, value) if edit_key else value)

            handle.on_update(callback)

        for name, handle in (("speed", self.speed), ("full_speed", self.full_speed), ("layer", self.layer),
                             ("select", self.robot), ("links", self.links), ("gallery", self.gallery),
                             ("seed", self.seed), ("replicate", self.replicate)):
            on(handle, name)
        for key, handle in self.edits.items():
            on(handle, "edit", key)
        self.page_buttons.on_click(lambda event: submit("page", PAGE_BUTTONS.get(event.target.value, "?")))
        for group, commands in ((self.run_buttons, RUN_BUTTONS), (self.restart_buttons, RESTART_BUTTONS),
                                (self.reset, {"Reset": "reset", "Revert": "revert"})):
            group.on_click(lambda event, c=commands: submit(c.get(event.target.value, "?"), None))

        @self.reset_view.on_click
        def _(event) -> None:
            if event.client is not None:
                camera.frame(event.client.camera, self.scene.full_view)

    # -- drawing (session thread) -------------------------------------------------------------

    def draw(self, frame: Frame) -> None:
        """Show one frame's readouts, notes, legend and plot (inside the caller's ``server.atomic()``)."""
        snap, s, run, put = frame.snapshot, frame.settings, frame.run, self._sent.set
        put(self.readout, "content", self._readout(frame))
        put(self.outcome, "content", self._outcome(frame))
        put(self.outcome, "visible", bool(run.finished))
        for place, handle in self.notes.items():
            message = frame.notes.get(place, "")
            put(handle, "content", note_html(message) if message else "")
            put(handle, "visible", bool(message))
        i = s.robot if s.robot < len(snap.positions) else 0
        key = (s.layer, i, frame.scenario.gp.variance, frame.scenario.features.fill_ratio)
        if key != self._legend_key:
            self.layer_legend.content = legend.layer_legend(s.layer, i, key[2], key[3])
            self._legend_key = key
        put(self.robot_info, "content", self._robot_info(snap, i))
        put(self.page_info, "content", GalleryPage(frame.scenario.arena.size, len(snap.positions), s.page).title())
        put(self.robot, "max", frame.scenario.swarm.count - 1)
        put(self.command, "content", f"This run: `{run.command}`" if run.command else "")
        if frame.history is not None and len(frame.history[0]):
            self.plot.data = frame.history
        for name, value in frame.controls.items():
            handle = self._controls.get(name)
            if handle is not None:
                handle.value = min(value, SLIDER_MAX) if name == "speed" else value

    @staticmethod
    def _readout(frame: Frame) -> str:
        snap, run, sc = frame.snapshot, frame.run, frame.scenario
        state = ("waiting for a browser" if run.waiting else "finished" if snap.done
                 else "playing" if frame.settings.playing else "paused")
        if snap.consensus_step is not None:
            consensus = f"consensus on <b>{snap.consensus_belief}</b> at step {snap.consensus_step}"
        else:
            consensus = "no consensus yet"
        locked = float(np.mean(snap.locked)) if len(snap.locked) else 0.0
        lines = (
            f"timestep <b>{snap.t}</b> of {sc.run.max_steps} ({state})",
            f"believing 1 <b>{_number(snap.fraction_one)}</b> · in D <b>{_number(snap.fraction_d)}</b>"
            f" · locked {_number(locked)}",
            consensus,
            f"{html.escape(run.seed_label)} · {sc.decision.strategy} / {sc.planner.movement} · "
            f"{sc.swarm.count} robots · {snap.messages_delivered} msgs",
        )
        if sc.dynamics.kind != "static":
            changed = f"last changed at step {snap.map_changed_at}" if snap.map_version else "not changed yet"
            lines += (f"map: {sc.dynamics.kind}, denied {_number(snap.denied_ratio)} · {changed} "
                      f"(version {snap.map_version})",)
        return (f'<div data-readout style="{legend.PAD};font-size:0.82rem;line-height:1.45">'
                + "".join(f"<div>{line}</div>" for line in lines) + "</div>")

    @staticmethod
    def _outcome(frame: Frame) -> str:
        run = frame.run
        if not run.finished:
            return ""
        check = ""
        if run.row_check:
            mark = "&#10003;" if run.row_check.startswith("same") else "&#10007;"
            check = f"<div>{mark} {html.escape(run.row_check)}</div>"
        return (f'<div style="{legend.PAD}"><div data-outcome style="border-left:3px solid #2f7d32;'
                f'padding:0.1em 0.5em;font-size:0.8rem"><div><b>Run finished: {html.escape(run.finished)}</b></div>'
                f'<div>trajectory hash <code data-hash>{run.trajectory_hash[:16]}</code></div>{check}'
                f'<div>Replay: the same run again · Next seed: a new one</div></div></div>')

    @staticmethod
    def _robot_info(snap, i: int) -> str:
        state = "D" if snap.state[i] == 1 else "E"
        lock = ", locked" if snap.locked[i] else ""
        conc = snap.concentration[i]
        conc_txt = f", C {conc:.2f}" if math.isfinite(conc) else ""
        obs = snap.obs_c[i]
        obs_txt = f"{obs:.2f}" if math.isfinite(obs) else "none"
        return (
            f"robot **{i}**: state **{state}**, belief **{int(snap.belief[i])}**{lock}{conc_txt}  \n"
            f"estimate {snap.estimate[i]:.3f} · obs_c {obs_txt} · {int(snap.store_count[i])} stored"
        )
