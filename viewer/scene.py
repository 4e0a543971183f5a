"""The viser scene of the viewer: the arena, the robots and the gallery, drawn from frames.

Everything here is server-wide state (``server.scene``), so every browser sees the same
run, and a browser that closes takes nothing with it. :meth:`ViewerScene.draw` is
called from the session thread, inside the ``server.atomic()`` group of a frame.

Layout (world units, z up, seen from above): the arena plane covers ``[0, size]^2`` at
z = 0; the gallery of GP-mean tiles is a ``size x size`` block to its right. Robots are
point clouds: an outline, a fill coloured by belief, a halo under robots in
dissemination (D) and a dot on MFDM-locked robots (colours: :data:`swarmsim.viewer.textures.
MARKER_COLOURS`). Markers that are off are parked under the opaque arena plane, so an
unchanged set of markers is an unchanged array and is not sent again.
"""

from __future__ import annotations

import math
import time

import numpy as np

from swarmsim.viewer import textures
from swarmsim.viewer.camera import FIRST_ASPECT, TopDown, full_view
from swarmsim.viewer.frame import LAYERS, Frame
from swarmsim.viewer.textures import MARKER_COLOURS

HIDDEN_Z = -5.0  # under the arena plane: invisible from above
FOV = math.radians(50.0)


class LastSent:
    """Assigns scene and GUI properties, skipping values equal to the last ones sent (viser's check is slower)."""

    def __init__(self):
        self._last: dict = {}

    def set(self, handle, name: str, value) -> None:
        """``handle.name = value``, unless that is the value last set here."""
        key = (id(handle), name)
        if key in self._last:
            last = self._last[key]
            if isinstance(value, np.ndarray):
                if last.shape == value.shape and np.array_equal(last, value):
                    return
            elif last == value:
                return
        setattr(handle, name, value)
        self._last[key] = value.copy() if isinstance(value, np.ndarray) else value

    def clear(self) -> None:
        """Forget what was sent (the handles were rebuilt)."""
        self._last.clear()


class ViewerScene:
    """Builds the 3D scene on ``server`` for arenas of ``size`` and swarms of ``robots``; draws frames.

    ``gallery_count(robots)`` says how many robots get a gallery tile. ``on_tile_click(i)``
    is called (on viser's thread pool) when a browser clicks robot ``i``'s tile.
    """

    def __init__(self, server, size: int, robots: int, radio_range: float, robot_radius: float,
                 gallery_count, on_tile_click):
        self.server = server
        self.size = float(size)
        self.gallery_count = gallery_count
        self.on_tile_click = on_tile_click
        self._sent = LastSent()
        self._set = self._sent.set
        self._grey = np.full((8, 8, 3), 128, dtype=np.uint8)
        self.robots = -1
        self.tiles: list = []
        self._build_arena()
        self.x0 = self.size * 1.08  # the gallery's left edge
        view = self.full_view(FIRST_ASPECT)
        cam = server.initial_camera
        cam.fov = FOV
        cam.far = max(1000.0, 10 * view.height)
        cam.position = view.position
        cam.look_at = view.look_at
        cam.up = (0.0, 1.0, 0.0)
        self.resize(robots, radio_range, robot_radius)

    def _build_arena(self) -> None:
        scene, size = self.server.scene, self.size
        self.arena = scene.add_image("/arena/layer", self._grey, size, size, format="png",
                                     position=(size / 2, size / 2, 0.0), cast_shadow=False, receive_shadow=False)
        scene.add_line_segments("/arena/border", textures.rectangle_segments(0, 0, size, size, 0.02),
                                (40, 40, 40), thickness=size / 300)
        self.arena_label = scene.add_label("/arena/title", "", position=(0.0, size * 1.01, 0.0), anchor="bottom-left")
        self.links = scene.add_line_segments("/links", np.full((1, 2, 3), HIDDEN_Z, dtype=np.float32),
                                             MARKER_COLOURS["link"], thickness=size / 500)

    def full_view(self, aspect: float) -> TopDown:
        """The top-down view of the arena and the gallery, framed for a canvas of ``aspect`` (width / height)."""
        return full_view(self.x0 + self.size, self.size * 1.06, FOV, aspect if aspect > 0 else FIRST_ASPECT)

    def resize(self, robots: int, radio_range: float, robot_radius: float) -> None:
        """(Re)build the parts whose size is the swarm's: robot markers, selection rings, gallery."""
        if robots == self.robots:
            return
        self.robots = robots
        scene, size, n = self.server.scene, self.size, robots
        hidden = np.full((n, 3), HIDDEN_Z, dtype=np.float32)
        r = max(robot_radius, size / 80.0)  # larger than life on big arenas, so that colours stay readable
        cloud = {"point_shape": "circle", "precision": "float32", "point_shading": "flat"}
        self.halo = scene.add_point_cloud("/robots/halo", hidden, MARKER_COLOURS["halo"], point_size=r * 1.9, **cloud)
        self.outline = scene.add_point_cloud("/robots/outline", hidden, MARKER_COLOURS["outline"],
                                             point_size=r * 1.25, **cloud)
        self.body = scene.add_point_cloud("/robots/body", hidden, textures.belief_colours(np.zeros(n)),
                                          point_size=r, **cloud)
        self.lock = scene.add_point_cloud("/robots/lock", hidden, MARKER_COLOURS["lock"], point_size=r * 0.45, **cloud)
        # The selected robot: its radio range and a ring around it (one node, moved as a whole),
        # and the path to its waypoint with a cross on the waypoint (world coordinates).
        rings = np.concatenate([textures.circle_segments(radio_range, 72, z=-0.25),
                                textures.circle_segments(r * 1.5, 32, z=0.05)])
        self.selected = scene.add_line_segments("/selected/rings", rings, MARKER_COLOURS["selected"],
                                                thickness=size / 300, position=(0, 0, HIDDEN_Z))
        c = r * 0.9
        self._cross = np.array([[(-c, -c, 0), (c, c, 0)], [(-c, c, 0), (c, -c, 0)]], dtype=np.float32)
        self.path = scene.add_line_segments("/selected/path", np.full((3, 2, 3), HIDDEN_Z, dtype=np.float32),
                                            MARKER_COLOURS["selected"], thickness=size / 300)
        self._sent.clear()
        self._build_gallery(self.gallery_count(n))

    def _build_gallery(self, g: int) -> None:
        scene, size = self.server.scene, self.size
        for handle in self.tiles:
            handle.remove()
        self.cols = max(1, math.ceil(math.sqrt(g)))
        rows = max(1, math.ceil(g / self.cols))
        self.pitch = size / max(self.cols, rows)
        self.tile = self.pitch * 0.9
        self.tiles = []
        for i in range(g):
            handle = scene.add_image(f"/gallery/robot_{i}", self._grey, self.tile, self.tile, format="png",
                                     position=(*self._tile_centre(i), 0.0), cast_shadow=False, receive_shadow=False)
            handle.on_click(self._tile_clicked(i))
            self.tiles.append(handle)
        scene.add_label("/gallery/title", f"GP mean map of every robot ({g} tiles; click one to select it)",
                        position=(self.x0, size * 1.01, 0.0), anchor="bottom-left")
        # The frame of the selected robot's tile: just outside the tile, inside the gap to its neighbours.
        half = self.tile / 2 + (self.pitch - self.tile) * 0.3
        self.tile_frame = scene.add_line_segments(
            "/gallery/selected", textures.rectangle_segments(-half, -half, half, half, 0.05),
            MARKER_COLOURS["selected"], thickness=size / 400, position=(0, 0, HIDDEN_Z))

    def _tile_centre(self, i: int) -> tuple[float, float]:
        r, c = divmod(i, self.cols)
        return self.x0 + (c + 0.5) * self.pitch, self.size - (r + 0.5) * self.pitch

    def _tile_clicked(self, i: int):
        def on_click(event) -> None:
            self.on_tile_click(i)

        return on_click


    def draw(self, frame: Frame) -> float:
        """Draw one frame (inside the caller's ``server.atomic()``); returns the seconds spent on tiles."""
        snap, s, put = frame.snapshot, frame.settings, self._set
        n = len(snap.positions)
        self.resize(n, frame.scenario.radio.range, frame.scenario.robot.radius)
        pos3 = np.empty((n, 3), dtype=np.float32)
        pos3[:, :2] = snap.positions
        pos3[:, 2] = 0.3
        put(self.body, "points", pos3)
        put(self.body, "colors", textures.belief_colours(snap.belief))
        pos3[:, 2] = 0.25
        put(self.outline, "points", pos3)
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
        tile_at = (*self._tile_centre(i), 0.05) if i < len(self.tiles) else (0.0, 0.0, HIDDEN_Z)
        put(self.tile_frame, "position", tile_at)

        if frame.restarted:
            for handle in self.tiles:  # the old run's maps are not this run's
                handle.image = self._grey
        if frame.layer_image is not None:
            self.arena.image = frame.layer_image
        label = LAYERS[s.layer] + (f" (robot {i})" if s.layer.startswith("gp") else "")
        put(self.arena_label, "text", f"arena: {label}")
        start = time.perf_counter()
        for k, image in frame.tiles.items():
            if k < len(self.tiles):
                self.tiles[k].image = image
        return time.perf_counter() - start if frame.tiles else 0.0
