"""The viser scene of the viewer: the arena, the robots and the gallery, drawn from frames.

Everything here is server-wide state (``server.scene``), so every browser sees the same
run, and a browser that closes takes nothing with it. :meth:`ViewerScene.draw` is
called from the session thread, inside the ``server.atomic()`` group of a frame.

Layout (world units, z up, seen from above): the arena plane covers ``[0, size]^2`` at
z = 0; the gallery of GP tiles, a page at a time, is a ``size x size`` block to its
right (:mod:`swarmsim.viewer.gallery`). Robots are point clouds at their true size (a
point's ``point_size`` is its radius in world units): a dark outline of the robot's
radius, a fill coloured by belief inside it, a halo a little wider under robots in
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
from swarmsim.viewer.gallery import HIDDEN_Z, GalleryView, extent
from swarmsim.viewer.textures import MARKER_COLOURS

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

    ``on_select(i)`` is called (on viser's thread pool) when a browser clicks robot ``i``'s tile.
    """

    def __init__(self, server, size: int, robots: int, radio_range: float, robot_radius: float, on_select):
        self.server = server
        self.size = float(size)
        self._sent = LastSent()
        self._set = self._sent.set
        self._grey = np.full((8, 8, 3), 128, dtype=np.uint8)
        self.robots = -1
        self._build_arena()
        self.gallery = GalleryView(server, self.size, on_select)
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
                                             MARKER_COLOURS["link"], thickness=min(size / 500, 0.15))

    def full_view(self, aspect: float) -> TopDown:
        """The top-down view of the arena and the gallery, framed for a canvas of ``aspect`` (width / height)."""
        return full_view(extent(self.size)[2], self.size * 1.06, FOV, aspect if aspect > 0 else FIRST_ASPECT)

    def resize(self, robots: int, radio_range: float, robot_radius: float) -> None:
        """(Re)build the parts whose size is the swarm's: robot markers, selection rings, gallery."""
        if robots == self.robots:
            return
        self.robots = robots
        scene, n = self.server.scene, robots
        hidden = np.full((n, 3), HIDDEN_Z, dtype=np.float32)
        r = robot_radius
        cloud = {"point_shape": "circle", "precision": "float32", "point_shading": "flat"}
        self.halo = scene.add_point_cloud("/robots/halo", hidden, MARKER_COLOURS["halo"], point_size=r * 1.4, **cloud)
        self.outline = scene.add_point_cloud("/robots/outline", hidden, MARKER_COLOURS["outline"],
                                             point_size=r, **cloud)
        self.body = scene.add_point_cloud("/robots/body", hidden, textures.belief_colours(np.zeros(n)),
                                          point_size=r * 0.8, **cloud)
        self.lock = scene.add_point_cloud("/robots/lock", hidden, MARKER_COLOURS["lock"], point_size=r * 0.3, **cloud)
        # The selected robot: its radio range and a ring around it (one node, moved as a whole),
        # and the path to its waypoint with a cross on the waypoint (world coordinates). The
        # ring's line is as thick as a fifth of a robot, so that neighbours' rings stay apart
        # (and at least a thousandth of the arena, so that it shows on a large one).
        line = max(r * 0.2, self.size / 1000)
        rings = np.concatenate([textures.circle_segments(radio_range, 72, z=-0.25),
                                textures.circle_segments(r * 1.7, 32, z=0.05)])
        self.selected = scene.add_line_segments("/selected/rings", rings, MARKER_COLOURS["selected"],
                                                thickness=line, position=(0, 0, HIDDEN_Z))
        c = r * 0.9
        self._cross = np.array([[(-c, -c, 0), (c, c, 0)], [(-c, c, 0), (c, -c, 0)]], dtype=np.float32)
        self.path = scene.add_line_segments("/selected/path", np.full((3, 2, 3), HIDDEN_Z, dtype=np.float32),
                                            MARKER_COLOURS["selected"], thickness=line)
        self._sent.clear()
        self.gallery.build(n)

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
        if frame.restarted:
            self.gallery.clear()
        self.gallery.show_page(s.page, put)
        if frame.layer_image is not None:
            self.arena.image = frame.layer_image
        label = LAYERS[s.layer] + (f" (robot {i})" if s.layer.startswith("gp") else "")
        put(self.arena_label, "text", f"arena: {label}")
        start = time.perf_counter()
        self.gallery.draw(i, frame.tiles, put)
        return time.perf_counter() - start if frame.tiles else 0.0
