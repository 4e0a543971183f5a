"""In headless Chromium: the arena and the gallery are framed whole in the canvas a window shows.

One viewer, one page, resized through the common screen sizes and a narrow window. At each,
the page itself says where things are: the arena's and the gallery's last tile's meshes are
projected with the page's own three.js camera (``window.__viserMutable``, which viser exposes
for its end-to-end tests) and every corner must lie inside the canvas and off the control
panel; the arena's title's anchor too, with room for the text above it. The scene must also
fill the canvas (not a view zoomed far out that would trivially contain everything).
"""

import pytest
from viewer_helpers import SCENARIO, free_port, opened, wait_until

pytestmark = [pytest.mark.browser, pytest.mark.slow]

SCREENS = [(1024, 768), (1280, 800), (1366, 768), (1440, 900), (1920, 1080), (2560, 1440)]
NARROW = (800, 900)
TITLE_ROOM = 20  # pixels above the title's anchor (its bottom-left corner) that the text needs

# The canvas's box, the panel's box (the widest ancestor of the readout narrower than the window),
# where each named scene node's mesh corners fall on the page and where the given scene points
# (viser's world coordinates, through the scene's root node) fall, projected with the page's camera,
# and where that camera is (viser's world coordinates).
WHERE = """
([names, points]) => {
  const m = window.__viserMutable, cam = m && m.camera, canvas = m && m.canvas;
  if (!cam || !canvas) return null;
  const box = (r) => ({left: r.left, top: r.top, right: r.right, bottom: r.bottom});
  let panel = document.querySelector('[data-readout]');
  while (panel && panel.parentElement && panel.parentElement.getBoundingClientRect().width < innerWidth)
    panel = panel.parentElement;
  const r = canvas.getBoundingClientRect();
  cam.updateMatrixWorld();  // as the next render will: a pose just set is in its matrices
  const page = (v) => { v.project(cam); return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height]; };
  const nodes = {};
  for (const name of names) {
    const node = m.nodeRefFromName[name];
    if (!node) { nodes[name] = null; continue; }
    node.updateWorldMatrix(true, true);
    const points = [];
    node.traverse((o) => {
      if (!o.isMesh) return;
      o.geometry.computeBoundingBox();
      const b = o.geometry.boundingBox;
      for (const x of [b.min.x, b.max.x]) for (const y of [b.min.y, b.max.y])
        points.push(page(o.localToWorld(o.position.clone().set(x, y, b.max.z))));
    });
    nodes[name] = points.length ? points : null;
  }
  const root = m.nodeRefFromName[''];
  if (!root) return null;
  for (const [label, xyz] of Object.entries(points))
    nodes[label] = [page(root.localToWorld(root.position.clone().set(...xyz)))];
  return {canvas: box(r), panel: panel ? box(panel.getBoundingClientRect()) : null, aspect: cam.aspect, nodes,
          camera: root.worldToLocal(cam.position.clone()).toArray()};
}
"""


def _inside(point, box, margin: float = 0.0) -> bool:
    x, y = point
    return box["left"] + margin <= x <= box["right"] - margin and box["top"] + margin <= y <= box["bottom"] - margin


def _settled(page, app, names, points):
    """Where the nodes are, once the page's camera is the one the server framed for this canvas."""
    from swarmsim.viewer.camera import canvas_aspect

    where = page.evaluate(WHERE, [names, points])
    if where is None or any(where["nodes"][n] is None for n in names):
        return None
    canvas = where["canvas"]
    aspect = (canvas["right"] - canvas["left"]) / (canvas["bottom"] - canvas["top"])
    clients = list(app.server.get_clients().values())
    if len(clients) != 1 or abs(where["aspect"] / aspect - 1) > 0.01:
        return None
    server = clients[0].camera  # framed for the canvas it reported (its pixels, rounded: not quite the CSS box)
    reported = canvas_aspect(server)
    if not reported or abs(reported / aspect - 1) > 0.01:
        return None  # the server has not heard of this canvas yet: the page's pose is the last canvas's
    full = app.scene.full_view(reported)
    framed = all(abs(a - b) <= 1e-3 * max(1.0, abs(b)) for a, b in zip(where["camera"], full.position, strict=True))
    return where if framed else None  # the page draws with the camera the server framed for this canvas


def _check(where, names, size, scene) -> None:
    """Every corner of ``names`` is in the canvas, off the panel; the nodes of ``scene`` fill the canvas."""
    canvas, panel = where["canvas"], where["panel"]
    x, y = where["nodes"]["title"][0]
    assert _inside((x, y), canvas), f"{size}: the arena's title at {(x, y)} is outside the canvas {canvas}"
    assert _inside((x, y - TITLE_ROOM), canvas), f"{size}: no room above the arena's title at {(x, y)}"
    for name in names:
        for point in where["nodes"][name]:
            assert _inside(point, canvas), f"{size}: a corner of {name} at {point} is outside the canvas {canvas}"
            assert panel is None or not _inside(point, panel), f"{size}: a corner of {name} is under the panel"
    corners = [p for name in scene for p in where["nodes"][name]]
    spans = (max(p[0] for p in corners) - min(p[0] for p in corners),
             max(p[1] for p in corners) - min(p[1] for p in corners))
    fills = max(spans[0] / (canvas["right"] - canvas["left"]), spans[1] / (canvas["bottom"] - canvas["top"]))
    assert fills > 0.8, f"{size}: the scene fills only {fills:.0%} of the canvas"


def test_the_scene_is_framed_whole_at_every_common_window_size_and_in_a_narrow_one(browser, scenario):
    from swarmsim.viewer.server import ViewerApp

    with ViewerApp(scenario, seed=3, port=free_port(), scenario_source=str(SCENARIO)) as app:
        names = ["/arena/layer", f"/gallery/tile_{app.scene.gallery.layout.slots - 1}"]  # the last slot: bottom right
        points = {"title": [float(v) for v in app.scene.arena_label.position]}  # its bottom-left corner
        with opened(browser, app.url, {"width": SCREENS[0][0], "height": SCREENS[0][1]}) as page:
            for width, height in [*SCREENS, NARROW]:
                page.set_viewport_size({"width": width, "height": height})
                where = wait_until(lambda: _settled(page, app, names, points), 60,
                                   f"the view framed at {width}x{height}", interval=0.3)
                # in the narrow window the arena is whole; the gallery beside it shrinks with it
                shown = names[:1] if (width, height) == NARROW else names
                _check(where, shown, f"{width}x{height}", names)
