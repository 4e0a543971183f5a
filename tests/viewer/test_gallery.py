"""The gallery shows every robot a page at a time, says what it shows, and makes the tiles of
its page only (viewer/gallery.py, viewer/texturework.py, the session's page commands)."""

import math
import re

import numpy as np
import pytest
from viewer_helpers import SCENARIO, free_port

from swarmsim import load_scenario, make_simulation
from swarmsim.viewer import gallery, textures
from swarmsim.viewer.gallery import PAGE_TILES, GalleryPage, floor_point
from swarmsim.viewer.probe import Probe
from swarmsim.viewer.runspec import from_scenario
from swarmsim.viewer.server import ViewerApp
from swarmsim.viewer.session import Session
from swarmsim.viewer.texturework import TextureWork


@pytest.mark.parametrize("robots", [1, 7, 36, 37, 150, 1000])
def test_pages_show_every_robot_once_and_say_so(robots):
    layouts = [GalleryPage(64, robots, p) for p in range(gallery.pages(robots))]
    shown = [r for layout in layouts for r in layout.shown]
    assert shown == list(range(robots))
    for layout in layouts:
        assert 1 <= len(layout.shown) <= PAGE_TILES and layout.slots <= PAGE_TILES
        numbers = [int(x) for x in re.findall(r"\d+", layout.title())]
        first, last = layout.shown.start, layout.shown.stop - 1
        expected = [first, robots] if first == last else [first, last, robots]
        if layout.pages > 1:
            expected += [layout.page + 1, layout.pages]
        assert numbers == expected, layout.title()  # never a count it does not show
    assert GalleryPage(64, robots, 10**6).page == gallery.pages(robots) - 1  # pages clamp
    assert GalleryPage(64, robots, -3).page == 0


def test_the_150_robot_title():
    assert GalleryPage(128, 150).title() == "GP maps: robots 0-35 of 150 (page 1 of 5)"
    assert GalleryPage(128, 150, 4).title() == "GP maps: robots 144-149 of 150 (page 5 of 5)"
    assert GalleryPage(64, 36).title() == "GP maps: robots 0-35 of 36"


@pytest.mark.parametrize("robots", [5, 36, 150])
def test_tiles_lie_in_the_gallerys_extent_and_a_click_finds_its_robot(robots):
    size = 128
    x0, y0, x1, y1 = gallery.extent(size)
    assert x0 > size and x1 - x0 == y1 - y0 == size  # right of the arena, its size
    for page in range(gallery.pages(robots)):
        layout = GalleryPage(size, robots, page)
        assert layout.tile >= size / 6 * 0.8  # six tiles a side at most: readable
        for robot in layout.shown:
            x, y = layout.centre(layout.slot_of(robot))
            half = layout.tile / 2
            assert x0 <= x - half and x + half <= x1 and y0 <= y - half and y + half <= y1
            assert layout.robot_at(x, y) == robot
            assert layout.robot_at(x + 0.99 * half, y - 0.99 * half) == robot
            assert layout.robot_at(x + (layout.pitch / 2), y) is None  # the gap between tiles
        assert layout.slot_of(layout.shown.stop) is None  # the next page's robot
    assert GalleryPage(size, robots).robot_at(size / 2, size / 2) is None  # the arena
    last = GalleryPage(size, 150, 4)  # robots 144-149: the other slots are empty
    assert last.robot_at(*last.centre(6)) is None


def test_a_click_ray_meets_the_floor():
    assert floor_point((3.0, 4.0, 10.0), (0.0, 0.0, -1.0)) == (3.0, 4.0)
    x, y = floor_point((0.0, 0.0, 10.0), (0.1, 0.2, -1.0))
    assert math.isclose(x, 1.0) and math.isclose(y, 2.0)
    assert floor_point((0.0, 0.0, 10.0), (0.0, 0.0, 1.0)) is None  # away from the floor
    assert floor_point((0.0, 0.0, 10.0), (1.0, 0.0, 0.0)) is None  # parallel to it


def _session(robots: int, **options) -> Session:
    side = int(round(64 * math.sqrt(robots / 36)))
    overrides = [f"swarm.count={robots}", f"arena.size={side}", "planner.movement=rb", "run.max_steps=400"]
    scenario = load_scenario(SCENARIO, overrides)
    return Session(from_scenario(scenario, str(SCENARIO), overrides, 3), fps=math.inf, gallery_fraction=1.0,
                   gallery_batch=8, **options)


def _spy(session: Session) -> list[int]:
    """Every robot whose GP map is read for a gallery tile, from now on."""
    asked: list[int] = []
    sim = session.sim
    predict = sim.predict_map

    def counting(robots, points):
        asked.extend(int(r) for r in robots)
        return predict(robots, points)

    sim.predict_map = counting  # the layer's reads go through it too: keep the layer off the GP
    return asked


def test_off_page_tiles_are_never_computed():
    s = _session(150)
    asked = _spy(s)
    for _ in range(3):
        frame = s.tick()
    assert asked and set(asked) <= set(range(36))  # the first page only
    assert set(frame.tiles) <= set(range(36))
    assert len(asked) == s.textures.tile_predictions
    assert (s.textures.tile_t[36:] == -1).all()
    s.submit("page", "next")
    asked.clear()
    first_page = s.textures.tile_t[:36].copy()
    for _ in range(3):
        frame = s.tick()
    assert frame.settings.page == 1 and asked and set(asked) <= set(range(36, 72))
    assert set(frame.tiles) <= set(range(36, 72)) and (s.textures.tile_t[:36] == first_page).all()


def test_page_commands_and_the_selected_robots_page():
    s = _session(150)
    s.submit("page", "previous")
    assert s.tick().settings.page == 0  # the first page stops there
    for _ in range(7):
        s.submit("page", "next")
    assert s.tick().settings.page == 4  # and so does the last
    s.submit("page", 2)
    assert s.tick().settings.page == 2
    s.submit("page", 9)
    frame = s.tick()
    assert frame.settings.page == 2 and "outside 0..4" in frame.notes["view"]
    s.submit("select", 100)  # the Robot control (or a tile click) shows the robot's page
    frame = s.tick()
    assert frame.settings.robot == 100 and frame.settings.page == 100 // PAGE_TILES
    s.submit("edit", ("swarm.count", "40"))
    s.submit("reset")
    frame = s.tick()
    assert s.sim.count == 40 and frame.settings.page == 1  # a smaller swarm: its last page
    assert s.textures.page == range(36, 40)


def test_a_swarm_of_one_page():
    s = _session(12)
    asked = _spy(s)
    s.tick()
    assert set(asked) == set(range(12)) and s.tick().settings.page == 0


def test_a_tile_tells_learnt_denied_from_never_visited():
    """A robot's gallery tile: where it learnt a cell is denied vs where it has never been.

    Both have a GP mean near 0 (the prior mean is 0), so the plain mean map draws both dark;
    the tile draws the first dark purple and the second grey."""
    sim = make_simulation(load_scenario(SCENARIO, ["run.stop_at_consensus=false"]), seed=1)
    for _ in range(300):
        sim.step()
    work = TextureWork(sim.scenario.arena.size, gallery_fraction=1.0, gallery_batch=36)
    work.restart(sim.count)
    tiles = work.tiles(sim)
    n, size = work.gallery_cells, sim.scenario.arena.size
    points = textures.grid_points(size, n)
    for robot in range(sim.count):
        mean, std = (a[0].reshape(n, n) for a in sim.predict_map([robot], points))
        denied = (mean < 0.05) & (std < 0.3)  # learnt: low and sure
        unknown = std > 0.99  # the prior: never visited
        if denied.any() and unknown.any():
            break
    else:
        pytest.fail("no robot has both learnt denied cells and unvisited ones after 300 steps")
    (dx, dy), (ux, uy) = np.argwhere(denied)[0], np.argwhere(unknown)[0]
    assert abs(mean[ux, uy]) < 0.05  # the prior mean: the plain mean map draws both alike...
    plain = textures.mean_image(mean)
    assert np.abs(plain[dy, dx].astype(int) - plain[uy, ux]).max() <= 20
    tile = tiles[robot]  # ...the tile does not
    assert np.abs(tile[dy, dx].astype(int) - tile[uy, ux]).max() > 80
    assert np.abs(tile[uy, ux].astype(int) - textures.UNKNOWN_COLOUR).max() <= 2


def _click(probe: Probe, x: float, y: float) -> None:
    """A browser's click on the floor point (x, y), seen from straight above."""
    from viser import _messages

    probe.send(_messages.ScenePointerMessage("click", (x, y, 40.0), (0.0, 0.0, -1.0), ((0.5, 0.5),), None))


def test_a_click_on_a_tile_selects_its_robot_and_pages_turn(scenario):
    big = scenario.model_copy(update={"swarm": scenario.swarm.model_copy(update={"count": 150}),
                                      "arena": scenario.arena.model_copy(update={"size": 128})})
    with ViewerApp(big, seed=2, port=free_port(), steps_per_frame=1) as app, Probe("127.0.0.1", app.port) as probe:
        assert probe.wait_for(lambda: probe.find_text(r"GP maps: robots 0-35 of 150 \(page 1 of 5\)"))
        layout = GalleryPage(128, 150)
        _click(probe, *layout.centre(layout.slot_of(7)))
        assert probe.wait_for(lambda: app.session.settings.robot == 7 and probe.value("Robot") == 7, 10)
        _click(probe, 60.0, 60.0)  # the arena: no tile, no change
        _click(probe, layout.centre(0)[0] + layout.pitch / 2, layout.centre(0)[1])  # a gap between tiles
        probe.click("Gallery page", "Next")
        assert probe.wait_for(lambda: probe.find_text(r"GP maps: robots 36-71 of 150 \(page 2 of 5\)"), 10)
        assert app.session.settings.robot == 7
        _click(probe, *layout.centre(0))  # the first tile of page 2
        assert probe.wait_for(lambda: app.session.settings.robot == 36 and probe.value("Robot") == 36, 10)
        probe.set_value("Robot", 149)  # the selected robot's page is shown
        assert probe.wait_for(lambda: probe.find_text(r"robots 144-149 of 150 \(page 5 of 5\)"), 10)
        assert app.session.stats.render_errors == 0
