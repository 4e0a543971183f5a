"""The viser scene and GUI of the viewer: draws :class:`~viewer.runner.Frame` objects.

Everything here is shared by all connected browsers (``server.scene`` and
``server.gui``, never per-client state), so every browser sees the same run and the
same controls, and a browser that closes takes nothing with it. GUI callbacks only
call :meth:`RunLoop.submit`; :meth:`ViewerScene.render` is called from the loop
thread and groups each frame's updates in ``server.atomic()``.

Scene layout (world units, z up, seen from above): the arena plane covers
``[0, size]^2`` at z = 0; the gallery of GP-mean tiles is a ``size x size`` block to
its right. Robots are drawn as point clouds: a black outline, a fill coloured by
belief, a white halo under robots in dissemination (D) and a black dot on MFDM-locked
robots. Markers that are "off" are parked under the opaque arena plane, so every
point cloud keeps a fixed size and updates in place.
"""

from __future__ import annotations

import math
import time

import numpy as np

from swarmsim.planners import PLANNERS
from swarmsim.strategies import STRATEGIES
from viewer import textures
from viewer.runner import LAYERS, MAX_STEPS_PER_FRAME, Frame, RunLoop

HIDDEN_Z = -5.0  # under the arena plane: invisible from above
LINK_COLOUR = (200, 0, 200)
SELECT_COLOUR = (235, 30, 30)
PLOT_STYLE = {"one": "#f28e2b", "d": "#59a14f"}


def _md_number(x: float) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.3f}"


class ViewerScene:
    """Builds the scene and GUI on ``server`` for the run of ``loop``; renders its frames."""

    def __init__(self, server, loop: RunLoop, *, title: str = "swarmsim"):
        import viser
        import viser.uplot

        self.server = server
        self.loop = loop
        sc = loop.scenario
        self.size = float(sc.arena.size)
        self.count = sc.swarm.count
        self.radius = float(sc.robot.radius)
        self.radio_range = float(sc.radio.range)
        # Robots are drawn larger than life on big arenas so that their colours stay readable.
        self.draw_radius = max(self.radius, self.size / 80.0)
        self._viser = viser
        self._generation = None
        self._sent: dict = {}
        self._build_scene()
        self._build_gui(title, viser.uplot)

    # -- construction --------------------------------------------------------------------------

    def _build_scene(self) -> None:
        scene, size, n = self.server.scene, self.size, self.count
        hidden = np.full((n, 3), HIDDEN_Z, dtype=np.float32)
        grey = np.full((8, 8, 3), 128, dtype=np.uint8)
        self.arena = scene.add_image("/arena/layer", grey, size, size, format="png",
                                     position=(size / 2, size / 2, 0.0), cast_shadow=False, receive_shadow=False)
        scene.add_line_segments("/arena/border", textures.rectangle_segments(0, 0, size, size, 0.02),
                                (40, 40, 40), thickness=size / 300)
        self.arena_label = scene.add_label("/arena/title", "", position=(0.0, size * 1.01, 0.0), anchor="bottom-left")
        self.links = scene.add_line_segments("/links", np.full((1, 2, 3), HIDDEN_Z, dtype=np.float32),
                                             LINK_COLOUR, thickness=size / 500)
        r = self.draw_radius
        self.halo = scene.add_point_cloud("/robots/halo", hidden, (255, 255, 255), point_size=r * 1.9,
                                          point_shape="circle", precision="float32", point_shading="flat")
        self.outline = scene.add_point_cloud("/robots/outline", hidden, (20, 20, 20), point_size=r * 1.25,
                                             point_shape="circle", precision="float32", point_shading="flat")
        self.body = scene.add_point_cloud("/robots/body", hidden, textures.belief_colours(np.zeros(n)),
                                          point_size=r * 1.0, point_shape="circle", precision="float32",
                                          point_shading="flat")
        self.lock = scene.add_point_cloud("/robots/lock", hidden, (0, 0, 0), point_size=r * 0.45,
                                          point_shape="circle", precision="float32", point_shading="flat")
        # The selected robot: its radio range and a ring around it (one node, moved as a whole),
        # and the path to its waypoint with a cross on the waypoint (world coordinates).
        rings = np.concatenate([textures.circle_segments(self.radio_range, 72, z=-0.25),
                                textures.circle_segments(r * 1.5, 32, z=0.05)])
        self.selected = scene.add_line_segments("/selected/rings", rings, SELECT_COLOUR, thickness=size / 300,
                                                position=(0, 0, HIDDEN_Z))
        c = r * 0.9
        self._cross = np.array([[(-c, -c, 0), (c, c, 0)], [(-c, c, 0), (c, -c, 0)]], dtype=np.float32)
        self.path = scene.add_line_segments("/selected/path", np.full((3, 2, 3), HIDDEN_Z, dtype=np.float32),
                                            SELECT_COLOUR, thickness=size / 300)
        # Gallery of every robot's GP mean, to the right of the arena.
        g = self.loop.gallery_count
        self.cols = max(1, math.ceil(math.sqrt(g)))
        rows = max(1, math.ceil(g / self.cols))
        self.pitch = size / max(self.cols, rows)
        self.tile = self.pitch * 0.9
        self.x0 = size * 1.08
        self.tiles = []
        for i in range(g):
            handle = scene.add_image(f"/gallery/robot_{i}", grey, self.tile, self.tile, format="png",
                                     position=(*self._tile_centre(i), 0.0), cast_shadow=False, receive_shadow=False)
            handle.on_click(self._tile_clicked(i))
            self.tiles.append(handle)
        self.gallery_label = scene.add_label(
            "/gallery/title", f"GP mean map of every robot ({g} tiles; click one to select it)",
            position=(self.x0, size * 1.01, 0.0), anchor="bottom-left")
        half = self.pitch * 0.5
        self.tile_frame = scene.add_line_segments(
            "/gallery/selected", textures.rectangle_segments(-half, -half, half, half, 0.05),
            SELECT_COLOUR, thickness=size / 250, position=(0, 0, HIDDEN_Z))
        # Camera: top-down over arena and gallery.
        width = self.x0 + size
        fov = math.radians(50.0)
        height = 1.05 * max(size / 2 / math.tan(fov / 2), width / 2 / (math.tan(fov / 2) * 1.3))
        cam = self.server.initial_camera
        cam.fov = fov
        cam.far = max(1000.0, 10 * height)
        cam.position = (width / 2, size / 2 - 1e-3 * size, height)
        cam.look_at = (width / 2, size / 2, 0.0)
        cam.up = (0.0, 1.0, 0.0)

    def _tile_centre(self, i: int) -> tuple[float, float]:
        r, c = divmod(i, self.cols)
        return self.x0 + (c + 0.5) * self.pitch, self.size - (r + 0.5) * self.pitch

    def _tile_clicked(self, i: int):
        def on_click(event) -> None:
            self.loop.submit("select", i)

        return on_click

    def _build_gui(self, title: str, uplot) -> None:
        gui, s, loop = self.server.gui, self.loop.settings, self.loop
        self.readout = gui.add_markdown("timestep 0")
        self.status = gui.add_markdown("")
        self.plot = gui.add_uplot(
            data=(np.zeros(1), np.zeros(1), np.zeros(1)),
            series=(
                uplot.Series(label="t"),
                uplot.Series(label="believe 1", stroke=PLOT_STYLE["one"], width=2),
                uplot.Series(label="in D", stroke=PLOT_STYLE["d"], width=1),
            ),
            scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(range=(0.0, 1.0))},
            legend=uplot.Legend(show=True),
            aspect=1.8,
        )
        with gui.add_folder("Run"):
            self.play = gui.add_button("Play", icon=self._viser.Icon.PLAYER_PLAY)
            self.pause = gui.add_button("Pause", icon=self._viser.Icon.PLAYER_PAUSE)
            self.step = gui.add_button("Step", icon=self._viser.Icon.PLAYER_TRACK_NEXT)
            self.speed = gui.add_slider("Steps / frame", min=1, max=min(200, MAX_STEPS_PER_FRAME), step=1,
                                        initial_value=min(s.steps_per_frame, 200))
            self.full_speed = gui.add_checkbox("Full speed", s.full_speed,
                                               hint="as many steps as fit between two frames")
        with gui.add_folder("View"):
            self.layer = gui.add_dropdown("Layer", tuple(LAYERS.values()), initial_value=LAYERS[s.layer])
            self.robot = gui.add_number("Robot", s.robot, min=0, max=self.count - 1, step=1)
            self.links_box = gui.add_checkbox("Message links", s.links, hint="heartbeats delivered this step")
            self.gallery_box = gui.add_checkbox("GP gallery", s.gallery)
            self.robot_info = gui.add_markdown("")
            gui.add_markdown(
                "Fill: belief (blue 0, orange 1). White halo: dissemination (D), none: exploration (E). "
                "Black dot: MFDM lock. Red: the selected robot, its radio range and waypoint. "
                "Magenta lines: heartbeats delivered this step."
            )
        with gui.add_folder("Reset"):
            self.seed = gui.add_number("Seed", s.seed, min=0, step=1)
            self.strategy = gui.add_dropdown("Strategy", tuple(sorted(STRATEGIES)), initial_value=s.strategy)
            self.movement = gui.add_dropdown("Movement", tuple(sorted(PLANNERS)), initial_value=s.movement)
            self.reset = gui.add_button("Reset", hint="restart with this seed, strategy and movement")
            self.new_seed = gui.add_button("New seed", hint="restart with a fresh random seed")

        def on(handle, command, with_value=True, click=False):
            def callback(event) -> None:
                if event.client is None:
                    return  # a programmatic update from the loop thread, not a user
                loop.submit(command, event.target.value if with_value else None)

            (handle.on_click if click else handle.on_update)(callback)

        on(self.play, "play", False, click=True)
        on(self.pause, "pause", False, click=True)
        on(self.step, "step", False, click=True)
        on(self.reset, "reset", False, click=True)
        on(self.new_seed, "new_seed", False, click=True)
        on(self.speed, "speed")
        on(self.full_speed, "full_speed")
        on(self.layer, "layer")
        on(self.robot, "select")
        on(self.links_box, "links")
        on(self.gallery_box, "gallery")
        on(self.seed, "seed")
        on(self.strategy, "strategy")
        on(self.movement, "movement")

    # -- rendering (loop thread) ------------------------------------------------------------------

    def render(self, frame: Frame) -> dict:
        """Push one frame to every connected browser, as one atomic update; returns costs (s)."""
        with self.server.atomic():
            return self._render(frame)

    def _set(self, handle, name: str, value) -> None:
        """Assign ``handle.name = value`` unless the last value sent is equal (viser's own check is slower)."""
        key = (id(handle), name)
        last = self._sent.get(key)
        if last is not None:
            if isinstance(value, np.ndarray):
                if last.shape == value.shape and np.array_equal(last, value):
                    return
            elif last == value:
                return
        setattr(handle, name, value)
        self._sent[key] = value.copy() if isinstance(value, np.ndarray) else value

    def _render(self, frame: Frame) -> dict:
        snap, s, put = frame.snapshot, frame.settings, self._set
        n = len(snap.positions)
        pos3 = np.empty((n, 3), dtype=np.float32)
        pos3[:, :2] = snap.positions
        pos3[:, 2] = 0.3
        put(self.body, "points", pos3)
        put(self.body, "colors", textures.belief_colours(snap.belief))
        pos3[:, 2] = 0.25
        put(self.outline, "points", pos3)
        # Markers that are off are parked at one fixed point under the plane, so that an
        # unchanged set of markers is an unchanged array (and is not sent again).
        parked = np.array([self.size / 2, self.size / 2, HIDDEN_Z], dtype=np.float32)
        halo = pos3.copy()
        halo[:, 2] = 0.2
        halo[snap.state != 1] = parked
        put(self.halo, "points", halo)
        lock = pos3.copy()
        lock[:, 2] = 0.35
        lock[~snap.locked] = parked
        put(self.lock, "points", lock)

        links = snap.links
        if s.links and len(links):
            seg = np.empty((len(links), 2, 3), dtype=np.float32)
            seg[:, 0, :2] = snap.positions[links[:, 0]]
            seg[:, 1, :2] = snap.positions[links[:, 1]]
            seg[:, :, 2] = 0.12
            put(self.links, "points", seg)
        else:
            put(self.links, "points", np.full((1, 2, 3), HIDDEN_Z, dtype=np.float32))

        i = s.robot if s.robot < n else 0
        p, w = snap.positions[i], snap.waypoints[i]
        put(self.selected, "position", (float(p[0]), float(p[1]), 0.33))
        path = np.empty((3, 2, 3), dtype=np.float32)
        path[0] = [(p[0], p[1], 0.2), (w[0], w[1], 0.2)]
        path[1:] = self._cross + np.array([w[0], w[1], 0.2], dtype=np.float32)
        put(self.path, "points", path)
        if i < len(self.tiles):
            put(self.tile_frame, "position", (*self._tile_centre(i), 0.05))
        else:
            put(self.tile_frame, "position", (0.0, 0.0, HIDDEN_Z))

        if frame.layer_image is not None:
            self.arena.image = frame.layer_image
        label = LAYERS[s.layer] + (f" (robot {i})" if s.layer.startswith("gp") else "")
        put(self.arena_label, "text", f"arena: {label}")
        tiles_start = time.perf_counter()
        for k, image in frame.tiles.items():
            self.tiles[k].image = image
        tiles_cost = time.perf_counter() - tiles_start if frame.tiles else 0.0
        if frame.history is not None and len(frame.history[0]):
            self.plot.data = frame.history

        put(self.readout, "content", self._readout(frame))
        put(self.status, "content", f"_{frame.status}_" if frame.status else "")
        put(self.robot_info, "content", self._robot_info(snap, i))
        force = frame.reset or frame.sync_gui or self._generation != frame.generation
        self._sync_gui(s, force)
        self._generation = frame.generation
        return {"tiles": tiles_cost}

    def _readout(self, frame: Frame) -> str:
        snap = frame.snapshot
        state = "playing" if frame.settings.playing else ("finished" if snap.done else "paused")
        if snap.consensus_step is not None:
            consensus = f"consensus on **{snap.consensus_belief}** at step {snap.consensus_step}"
        else:
            consensus = "no consensus yet"
        if snap.done:
            consensus += f" — outcome **{snap.outcome}**"
        locked = float(np.mean(snap.locked)) if len(snap.locked) else 0.0
        return (
            f"timestep **{snap.t}** of {frame.max_steps} ({state})  \n"
            f"believing 1: **{_md_number(snap.fraction_one)}** · in D: **{_md_number(snap.fraction_d)}**"
            f" · locked: {_md_number(locked)}  \n"
            f"{consensus}  \n"
            f"seed {frame.run_seed} · {frame.run_strategy} / {frame.run_movement} · "
            f"{snap.messages_delivered} messages this step"
        )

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

    def _sync_gui(self, s, force: bool = False) -> None:
        """Show the loop's settings in the controls.

        A control is set only when the setting changed since this method last set it
        (e.g. a gallery tile was clicked, or a reset changed the seed), so a value a
        user has just entered is never overwritten before the loop applied it. With
        ``force`` (after a reset or a rejected value) every control is set again.
        """
        values = (
            (self.speed, min(s.steps_per_frame, 200)), (self.full_speed, s.full_speed), (self.layer, LAYERS[s.layer]),
            (self.robot, s.robot), (self.links_box, s.links), (self.gallery_box, s.gallery), (self.seed, s.seed),
            (self.strategy, s.strategy), (self.movement, s.movement),
        )
        for handle, value in values:
            if force:
                self._sent.pop((id(handle), "value"), None)
            self._set(handle, "value", value)
