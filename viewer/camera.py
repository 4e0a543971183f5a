"""A flat camera for a flat scene: top-down, +y up on screen, pan and zoom only, no orbit.

viser 1.x has no switch for "no orbit", so the lock has two layers:

- the guarantee, through viser's public API: every camera update a browser sends
  (``client.camera.on_update``) is checked, and a camera that is tilted or turned
  by more than :data:`TOLERANCE` is put back top-down over the point it looked at,
  at the same distance (:func:`top_down_of`). Whatever a browser does (a drag, the
  arrow keys, an old client), it ends up looking straight down;
- the comfort, in the browser: :data:`ORBIT_OFF_JS` turns the drag's rotation off and
  makes the left button (and one finger) pan, on viser's camera-controls instance
  (``window.__viserMutable.cameraControl``, which viser exposes for its own
  end-to-end tests). Where that is missing the script does nothing and the first
  layer still holds.

Framing (:func:`frame`): the whole scene is framed for the canvas each browser reports in its
camera updates (``image_width`` / ``image_height``, viser's ``CameraHandle.aspect``): at its
first update, whenever that shape changes by more than :data:`RESHAPE` (a window resized, the
panel collapsed or docked late: viser's resize observer sends the camera again) and on Reset
view. viser 1.x docks the control panel beside the canvas, not over it (the dock surface
insets the canvas), so that canvas is the visible part and no script has to measure the
panel: the framing is the server's alone. A user who drags the panel off its dock to float
over the scene chooses to cover it.

``tests/viewer/test_browser.py`` drags the scene in Chromium and checks the view is
still top-down, and projects the arena's and the gallery's corners at six window sizes;
``tests/viewer/test_server.py`` sends a tilted camera and checks the server turns it back.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: How far a camera may be tilted or turned before it is put back (radians).
TOLERANCE = math.radians(0.5)
UP = (0.0, 1.0, 0.0)  # +y points up on the screen
#: The canvas shape (width / height) of the scene's initial camera, shown until a browser has
#: reported its canvas (the scene's part of a 1280 x 720 window beside the docked panel).
FIRST_ASPECT = 4 / 3
#: A canvas whose shape (width / height) changes by more than this fraction is framed again;
#: smaller changes are viser's adaptive resolution rounding the canvas's pixel size.
RESHAPE = 0.01

ORBIT_OFF_JS = """
(function () {
  function apply() {
    var m = window.__viserMutable, cc = m && m.cameraControl;
    if (!cc || cc.__swarmsimFlat) return;
    cc.mouseButtons.left = cc.mouseButtons.right;  // a drag pans (camera-controls' TRUCK)
    cc.touches.one = cc.touches.three;  // so does a one-finger drag
    cc.azimuthRotateSpeed = 0;
    cc.polarRotateSpeed = 0;
    cc.dollyToCursor = true;  // the wheel zooms toward the pointer, as on a map
    cc.__swarmsimFlat = true;
  }
  apply();
  setInterval(apply, 500);  // the controls may not exist yet, or be re-created
})();
"""


@dataclass(frozen=True)
class TopDown:
    """Looking straight down at ``(x, y, 0)`` from ``height`` above it, +y up on the screen."""

    x: float
    y: float
    height: float

    @property
    def position(self) -> tuple[float, float, float]:
        """Where the camera is."""
        return (self.x, self.y, self.height)

    @property
    def look_at(self) -> tuple[float, float, float]:
        """The floor point at the centre of the view."""
        return (self.x, self.y, 0.0)


def full_view(width: float, height: float, fov: float, aspect: float = 1.3) -> TopDown:
    """The top-down view of a ``width x height`` scene from ``(0, 0)``, with a 5 % margin.

    ``fov`` is the vertical field of view (radians); ``aspect`` the canvas's width over
    height that the view is framed for (a wider canvas shows more at the sides).
    """
    half = math.tan(fov / 2)
    distance = 1.05 * max(height / 2 / half, width / 2 / (half * aspect))
    return TopDown(width / 2, height / 2, distance)


def orientation(wxyz) -> tuple[np.ndarray, np.ndarray]:
    """The view direction and the screen's up direction (world) of a camera orientation ``wxyz``.

    viser follows OpenCV's camera convention: the camera looks along its +z and its
    +y points down the screen.
    """
    w, x, y, z = (float(v) for v in wxyz)
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    return rotation[:, 2], -rotation[:, 1]


def is_top_down(wxyz, tolerance: float = TOLERANCE) -> bool:
    """Whether a camera looks straight down (-z) with +y up on the screen, within ``tolerance``."""
    look, up = orientation(wxyz)
    limit = math.cos(tolerance)
    return bool(-look[2] >= limit and up[1] >= limit)


def top_down_of(wxyz, position, look_at) -> TopDown | None:
    """None if the camera is top-down already; else the top-down pose over its look-at point, as far."""
    if is_top_down(wxyz):
        return None
    position, look_at = np.asarray(position, dtype=float), np.asarray(look_at, dtype=float)
    distance = float(np.linalg.norm(position - look_at))
    if not math.isfinite(distance) or distance <= 0:
        return None
    return TopDown(float(look_at[0]), float(look_at[1]), distance)


def apply(camera, pose: TopDown) -> None:
    """Move a client's camera (a viser ``CameraHandle``) to ``pose``, in one atomic update."""
    with camera.client.atomic():
        camera.position = pose.position  # viser moves the look-at point along with the position,
        camera.look_at = pose.look_at  # so the look-at point is set after it
        camera.up_direction = UP


def canvas_aspect(camera) -> float | None:
    """The width / height of the canvas a client's camera reported, or None before it reported one."""
    width, height = camera.image_width, camera.image_height
    return width / height if width > 0 and height > 0 else None


def frame(camera, full: Callable[[float], TopDown]) -> float:
    """Frame a client's camera on the whole scene, ``full(aspect)``, for its canvas; returns that aspect."""
    aspect = canvas_aspect(camera) or FIRST_ASPECT
    apply(camera, full(aspect))
    return aspect


def lock(client, full: Callable[[float], TopDown]) -> None:
    """Keep a connected client's camera top-down and framed for its canvas (see the module docstring).

    The client's first camera update is framed whatever it shows (it may still be the browser's
    default camera, sent before the scene's initial camera reached it); so is every update whose
    canvas shape differs from the one last framed for by more than :data:`RESHAPE` (the canvas
    before the panel docked, a resized window). Other updates are only kept top-down.
    """
    framed: list[float | None] = [None]  # the canvas aspect the view was last framed for

    def on_update(camera) -> None:
        try:
            aspect = canvas_aspect(camera)
            last = framed[0]
            if last is None or (aspect is not None and abs(aspect / last - 1) > RESHAPE):
                framed[0] = frame(camera, full)
                return
            pose = top_down_of(camera.wxyz, camera.position, camera.look_at)
            if pose is not None:
                apply(camera, pose)
        except Exception:  # the browser left meanwhile (or sent a degenerate camera): nothing to keep flat
            pass

    client.camera.on_update(on_update)
