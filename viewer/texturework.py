"""The viewer's GP textures, throttled to a share of wall time: one object owns all their state.

No viser here. Reading a robot's GP map (``Simulation.predict_map``,
``predict_mean_map``) never changes the run, but it costs CPU the simulation
thread could use, so :class:`TextureWork` spends at most a fixed fraction of wall
time on it: the arena layer when it shows the selected robot's GP mean or std, and
the gallery page's GP maps (round-robin, stalest tile first): only the robots of the
page shown (:meth:`TextureWork.show_page`) are ever predicted for tiles. The
feature layer is fixed for a run and drawn once; the true-quality layer is drawn
again whenever the map changes (``Simulation.map_version``, dynamic maps).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from swarmsim.viewer import textures
from swarmsim.viewer.gallery import PAGE_TILES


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

    def add(self, cost: float) -> None:
        """Charge ``cost`` more seconds to the last run (work done for it elsewhere)."""
        if not math.isnan(self.last_start):
            self.spent(self.last_start, self.last_cost + cost)

    def force(self) -> None:
        """Allow the next run at once (the display changed)."""
        self.next_allowed = -math.inf


class TextureWork:
    """Arena-layer and gallery textures of one run at a time, within their wall-time budgets.

    ``gallery_fraction`` and ``layer_fraction`` are the shares of wall time the
    gallery and the selected robot's GP layer may use; ``gallery_batch`` robots are
    predicted per gallery call. ``tile_t[i]`` is the timestep robot ``i``'s tile shows
    (-1: none); ``tile_predictions`` counts the robots predicted for tiles so far.
    """

    def __init__(self, arena_size: int, *, gallery_cells: int = 32, layer_cells: int | None = None,
                 gallery_fraction: float = 0.08, layer_fraction: float = 0.04, gallery_batch: int = 1,
                 clock: Callable[[], float] = time.perf_counter):
        self.gallery_cells = int(gallery_cells)
        self.layer_cells = int(layer_cells) if layer_cells else min(arena_size, 128)
        self.gallery_batch = max(1, int(gallery_batch))
        self.clock = clock
        self.gallery = Throttle(gallery_fraction)
        self.layer = Throttle(layer_fraction, min_interval=0.15)
        self._gallery_points = textures.grid_points(arena_size, self.gallery_cells)
        self._layer_points = textures.grid_points(arena_size, self.layer_cells)
        self.tile_t = np.zeros(0, dtype=np.int64)
        self.page = range(0)  # the robots of the gallery page shown
        self.tile_predictions = 0
        self._cursor = 0
        self._layer_t = -1  # the timestep the GP layer shows
        self._map_version = -1  # the map version the true-quality layer shows
        self._layer_dirty = True

    def restart(self, robots: int, page: range | None = None) -> None:
        """A new run of ``robots`` robots showing gallery ``page`` (by default the first): every
        texture is stale and may be made at once."""
        page = range(PAGE_TILES) if page is None else page
        self.tile_t = np.full(int(robots), -1, dtype=np.int64)
        self.page = range(page.start, min(page.stop, int(robots)))
        self._cursor = 0
        self._layer_t = -1
        self._map_version = -1
        self.invalidate_layer()
        self.gallery.force()

    def show_page(self, page: range) -> None:
        """The gallery shows the robots of ``page`` (a range of robot numbers) from now on, as new tiles."""
        page = range(page.start, min(page.stop, len(self.tile_t)))
        if page != self.page:
            self.page = page
            self.tile_t[page.start:page.stop] = -1  # the display's new slots show nothing yet
            self._cursor = 0
            self.gallery.force()

    def invalidate_layer(self) -> None:
        """The arena layer or the selected robot changed: redraw the layer at the next chance."""
        self._layer_dirty = True
        self.layer.force()

    def due(self, sim, layer: str, gallery: bool, now: float) -> bool:
        """Whether some texture would be made if a frame were made at ``now``."""
        if self._layer_dirty or (layer == "quality" and sim.map_version != self._map_version):
            return True
        layer_due = layer.startswith("gp_") and self._layer_t != sim.t and self.layer.allowed(now)
        return layer_due or (gallery and self._gallery_stale(sim) and self.gallery.allowed(now))

    def _gallery_stale(self, sim) -> bool:
        return bool((self.tile_t[self.page.start:self.page.stop] < sim.t).any())

    def layer_image(self, sim, layer: str, robot: int, now: float) -> np.ndarray | None:
        """A new arena texture for ``layer`` (robot ``robot``'s map for the GP layers), or None."""
        if not layer.startswith("gp_"):
            moved = layer == "quality" and sim.map_version != self._map_version
            if not (self._layer_dirty or moved):
                return None
            self._layer_dirty = False
            up = max(1, 256 // sim.scenario.arena.size)
            if layer == "features":
                return textures.feature_image(sim.maps.features, upscale=up)
            self._map_version = sim.map_version
            return textures.quality_image(sim.quality_map, upscale=up)
        if not (self._layer_dirty or (self._layer_t != sim.t and self.layer.allowed(now))):
            return None
        start = self.clock()
        mean, std = sim.predict_map([robot], self._layer_points)
        n = self.layer_cells  # GP maps are smooth: no upscaling, the browser's filtering is fine
        if layer == "gp_mean":
            image = textures.known_mean_image(mean[0].reshape(n, n), std[0].reshape(n, n), sim.scenario.gp.variance)
        else:
            image = textures.std_image(std[0].reshape(n, n), sim.scenario.gp.variance)
        self.layer.spent(start, self.clock() - start)
        self._layer_t = sim.t
        self._layer_dirty = False
        return image

    def tiles(self, sim) -> dict[int, np.ndarray]:
        """New tiles of the page's robots (robot -> image), as many as the gallery's budget allows now."""
        tiles: dict[int, np.ndarray] = {}
        first, count, n = self.page.start, len(self.page), self.gallery_cells
        variance = sim.scenario.gp.variance
        while count and self.gallery.allowed(self.clock()) and self._gallery_stale(sim):
            # Stalest tiles first; among equally stale ones, round-robin from the cursor.
            order = np.roll(np.arange(first, first + count), -self._cursor)
            order = order[np.argsort(self.tile_t[order], kind="stable")]
            batch = [int(i) for i in order[: self.gallery_batch] if self.tile_t[i] < sim.t]
            start = self.clock()
            mean, std = sim.predict_map(batch, self._gallery_points)
            self.tile_predictions += len(batch)
            for row, i in enumerate(batch):
                tiles[i] = textures.known_mean_image(mean[row].reshape(n, n), std[row].reshape(n, n), variance)
                self.tile_t[i] = sim.t
            self._cursor = (batch[-1] + 1 - first) % count
            self.gallery.spent(start, self.clock() - start)
        return tiles

    def charge_gallery(self, cost: float) -> None:
        """Charge ``cost`` seconds of work done elsewhere for the last tiles (the renderer
        encoding them) to the gallery's budget."""
        self.gallery.add(cost)

    @property
    def spent_total(self) -> float:
        """Seconds spent on GP textures so far (both budgets)."""
        return self.gallery.spent_total + self.layer.spent_total
