"""The gallery of GP maps: its pages, where each tile lies, and its nodes in the viser scene.

A swarm of any size is shown a page at a time: :data:`PAGE_TILES` robots per page
(fewer when the swarm is smaller), on a square grid in the ``size x size`` block right
of the arena (:func:`extent`, the one home of where the gallery lies, which the camera
frames). Robot numbers are the viewer's (0-based, as in *View > Robot*); the title
names the robots shown and the swarm's size, never more than it shows.

:class:`GalleryPage` is the layout of one page, plain arithmetic (no viser), shared by
the session (which robots' textures to make: only the page's) and the scene.
:class:`GalleryView` owns the gallery's scene nodes: one image, one number label per
slot, the title, and the frame around the selected robot's tile. Tiles are not viser
clickables (viser covers a hovered clickable with an opaque outline); a click anywhere
in the scene is mapped to a tile here instead (:meth:`GalleryPage.robot_at`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarmsim.viewer import textures
from swarmsim.viewer.textures import MARKER_COLOURS

#: Robots per gallery page: 6 x 6 tiles, each a sixth of the arena's side.
PAGE_TILES = 36
GAP = 1.08  # the gallery's left edge, in arena sides from the origin
HIDDEN_Z = -5.0  # under the arena plane: invisible from above


def extent(size: float) -> tuple[float, float, float, float]:
    """Where the gallery lies (x0, y0, x1, y1) beside an arena of side ``size``, whatever the page."""
    return (GAP * size, 0.0, (GAP + 1.0) * size, size)


def pages(robots: int, per_page: int = PAGE_TILES) -> int:
    """How many pages a swarm of ``robots`` takes."""
    return max(1, math.ceil(int(robots) / per_page))


def page_of(robot: int, per_page: int = PAGE_TILES) -> int:
    """The page that shows ``robot``."""
    return int(robot) // per_page


@dataclass(frozen=True)
class GalleryPage:
    """Page ``page`` of the gallery of a swarm of ``robots`` beside an arena of side ``size``."""

    size: float
    robots: int
    page: int = 0
    per_page: int = PAGE_TILES

    def __post_init__(self):
        object.__setattr__(self, "page", min(max(int(self.page), 0), pages(self.robots, self.per_page) - 1))

    @property
    def pages(self) -> int:
        """How many pages the swarm takes."""
        return pages(self.robots, self.per_page)

    @property
    def shown(self) -> range:
        """The robots on this page."""
        first = self.page * self.per_page
        return range(first, min(first + self.per_page, self.robots))

    @property
    def slots(self) -> int:
        """Tiles a page has room for (every page of a swarm has the same grid)."""
        return max(1, min(self.robots, self.per_page))

    @property
    def cols(self) -> int:
        """Columns (and, at most, rows) of the page's grid."""
        return max(1, math.ceil(math.sqrt(self.slots)))

    @property
    def pitch(self) -> float:
        """Distance between the centres of neighbouring tiles."""
        rows = math.ceil(self.slots / self.cols)
        return self.size / max(self.cols, rows)

    @property
    def tile(self) -> float:
        """A tile's side (the rest of the pitch is the gap that the selection frame lies in)."""
        return self.pitch * 0.86

    def centre(self, slot: int) -> tuple[float, float]:
        """The centre of tile ``slot`` (0 is the top left, row by row)."""
        r, c = divmod(int(slot), self.cols)
        x0 = extent(self.size)[0]
        return x0 + (c + 0.5) * self.pitch, self.size - (r + 0.5) * self.pitch

    def slot_of(self, robot: int) -> int | None:
        """The slot of ``robot``'s tile, or None when it is on another page."""
        return robot - self.shown.start if robot in self.shown else None

    def robot_at(self, x: float, y: float) -> int | None:
        """The robot whose tile covers the floor point ``(x, y)``, or None (a gap, elsewhere)."""
        x0 = extent(self.size)[0]
        c, r = math.floor((x - x0) / self.pitch), math.floor((self.size - y) / self.pitch)
        if not (0 <= c < self.cols and 0 <= r < self.cols):
            return None
        cx, cy = self.centre(r * self.cols + c)
        if max(abs(x - cx), abs(y - cy)) > self.tile / 2:
            return None
        robot = self.shown.start + r * self.cols + c
        return robot if robot in self.shown else None

    def title(self) -> str:
        """What the page shows, in words (robot numbers as in *View > Robot*): never more than it shows."""
        shown = self.shown
        what = f"robot {shown.start}" if len(shown) == 1 else f"robots {shown.start}-{shown.stop - 1}"
        page = f" (page {self.page + 1} of {self.pages})" if self.pages > 1 else ""
        return f"GP maps: {what} of {self.robots}{page}"


def floor_point(origin, direction) -> tuple[float, float] | None:
    """Where a ray from ``origin`` along ``direction`` meets the floor z = 0 (None: it does not)."""
    ox, oy, oz = (float(v) for v in origin)
    dx, dy, dz = (float(v) for v in direction)
    if dz == 0 or -oz / dz < 0:
        return None
    s = -oz / dz
    return ox + s * dx, oy + s * dy


class GalleryView:
    """The gallery's nodes in ``server.scene`` for one page layout at a time.

    ``on_select(robot)`` is called (on viser's thread pool) when a browser clicks a tile.
    """

    def __init__(self, server, size: float, on_select):
        self.server, self.size, self.on_select = server, float(size), on_select
        self._grey = np.full((8, 8, 3), 128, dtype=np.uint8)
        self.layout = GalleryPage(self.size, 1)
        self.images: list = []
        self.labels: list = []
        self._shown: range | None = None
        self.title = server.scene.add_label("/gallery/title", "", position=(extent(self.size)[0], self.size * 1.01, 0.0),
                                            anchor="bottom-left")
        self.frame = None

        @server.scene.on_click()
        def _(event) -> None:
            at = floor_point(event.ray_origin, event.ray_direction)
            robot = self.layout.robot_at(*at) if at is not None else None
            if robot is not None:
                self.on_select(robot)

    def build(self, robots: int) -> None:
        """(Re)build the slots for a swarm of ``robots`` (its page grid)."""
        scene = self.server.scene
        for handle in (*self.images, *self.labels):
            handle.remove()
        if self.frame is not None:
            self.frame.remove()
        layout = self.layout = GalleryPage(self.size, robots)
        self.images, self.labels = [], []
        for k in range(layout.slots):
            x, y = layout.centre(k)
            self.images.append(scene.add_image(f"/gallery/tile_{k}", self._grey, layout.tile, layout.tile,
                                               format="png", position=(x, y, 0.0),
                                               cast_shadow=False, receive_shadow=False))
            self.labels.append(scene.add_label(
                f"/gallery/number_{k}", "", position=(x - layout.tile / 2, y + layout.tile / 2, 0.02),
                anchor="top-left", font_size_mode="scene", font_scene_height=layout.pitch * 0.16))
        # The selected robot's frame: just outside its tile, inside the gap to its neighbours.
        half, width = layout.tile / 2 + (layout.pitch - layout.tile) * 0.3, (layout.pitch - layout.tile) * 0.25
        self.frame = scene.add_line_segments(
            "/gallery/selected", textures.rectangle_segments(-half, -half, half, half, 0.05),
            MARKER_COLOURS["selected"], thickness=width, position=(0, 0, HIDDEN_Z))
        self._shown = None

    def show_page(self, page: int, put) -> bool:
        """Lay out page ``page`` (``put`` is the scene's :meth:`LastSent.set`); True when the page changed."""
        layout = self.layout = GalleryPage(self.size, self.layout.robots, page)
        put(self.title, "text", f"{layout.title()} · click one to select it")
        if layout.shown == self._shown:
            return False
        self._shown = layout.shown
        for k, (image, label) in enumerate(zip(self.images, self.labels, strict=True)):
            on = k < len(layout.shown)
            image.image = self._grey  # the tiles of the page are made anew
            put(image, "visible", on)
            put(label, "visible", on)
            put(label, "text", str(layout.shown.start + k) if on else "")
        return True

    def draw(self, selected: int, tiles: dict[int, np.ndarray], put) -> None:
        """Frame robot ``selected``'s tile (if on the page) and show new ``tiles`` (robot -> image)."""
        slot = self.layout.slot_of(selected)
        put(self.frame, "position", (*self.layout.centre(slot), 0.05) if slot is not None else (0.0, 0.0, HIDDEN_Z))
        for robot, image in tiles.items():
            slot = self.layout.slot_of(robot)
            if slot is not None:
                self.images[slot].image = image

    def clear(self) -> None:
        """A new run: the old run's maps are not this run's."""
        for image in self.images:
            image.image = self._grey
