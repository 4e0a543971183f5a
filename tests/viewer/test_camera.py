"""The flat camera's geometry (viewer/camera.py): what counts as top-down, and the pose it is put back to."""

import math

import numpy as np
import pytest

from swarmsim.viewer.camera import (
    FIRST_ASPECT,
    TOLERANCE,
    canvas_aspect,
    frame,
    full_view,
    is_top_down,
    orientation,
    top_down_of,
)


def _wxyz(position, look_at, up=(0.0, 1.0, 0.0)):
    from viser import transforms

    position, look_at, up = (np.asarray(v, dtype=float) for v in (position, look_at, up))
    z = (look_at - position) / np.linalg.norm(look_at - position)
    y = -(up - (up @ z) * z)
    y /= np.linalg.norm(y)
    return transforms.SO3.from_matrix(np.stack([np.cross(y, z), y, z], axis=1)).wxyz


def test_orientation_matches_viser():
    from viser import transforms

    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        matrix = transforms.SO3(q).as_matrix()
        look, up = orientation(q)
        assert np.allclose(look, matrix[:, 2]) and np.allclose(up, -matrix[:, 1])


def test_top_down_within_the_tolerance_only():
    assert is_top_down(_wxyz((10, 20, 50), (10, 20, 0)))
    for angle, expected in ((TOLERANCE * 0.5, True), (TOLERANCE * 2, False), (math.radians(30), False)):
        tilted = (10 + 50 * math.sin(angle), 20, 50 * math.cos(angle))
        assert is_top_down(_wxyz(tilted, (10, 20, 0))) is expected
        turned = (math.sin(angle), math.cos(angle), 0.0)  # screen-up turned about the vertical
        assert is_top_down(_wxyz((10, 20, 50), (10, 20, 0), turned)) is expected
    assert not is_top_down(_wxyz((10, 20, 50), (10, 20, 0), (0, -1, 0)))  # upside down


def test_put_back_over_the_same_point_at_the_same_distance():
    assert top_down_of(_wxyz((10, 20, 50), (10, 20, 0)), (10, 20, 50), (10, 20, 0)) is None
    pose = top_down_of(_wxyz((40, -20, 60), (30, 30, 0)), (40, -20, 60), (30, 30, 0))
    assert (pose.x, pose.y) == (30, 30) and pose.height == pytest.approx(math.dist((40, -20, 60), (30, 30, 0)))
    assert pose.look_at == (30, 30, 0.0) and pose.position == (30, 30, pose.height)


@pytest.mark.parametrize("aspect", [0.8, 4 / 3, 2.0])
def test_full_view_shows_the_whole_scene(aspect):
    fov = math.radians(50)
    view = full_view(140.0, 68.0, fov, aspect)
    half_h = view.height * math.tan(fov / 2)  # half the visible height on the floor
    assert (view.x, view.y) == (70.0, 34.0)
    assert half_h >= 34.0 and half_h * aspect >= 70.0
    assert half_h <= 34.0 * 1.06 or half_h * aspect <= 70.0 * 1.06  # and not much more


class _Camera:
    """What :func:`frame` reads and writes of a viser camera handle."""

    def __init__(self, width, height):
        self.image_width, self.image_height = width, height
        self.client = self

    def atomic(self):
        import contextlib

        return contextlib.nullcontext()


def test_framed_for_the_canvas_reported_or_the_first_aspect_before_any_report():
    assert canvas_aspect(_Camera(956, 800)) == pytest.approx(1.195)
    assert canvas_aspect(_Camera(0, 0)) is None  # viser's CameraHandle.aspect would divide by zero
    asked = []

    def full(aspect):
        asked.append(aspect)
        return full_view(140.0, 68.0, math.radians(50), aspect)

    for camera, expected in ((_Camera(476, 900), 476 / 900), (_Camera(0, 0), FIRST_ASPECT)):
        assert frame(camera, full) == pytest.approx(expected) == asked[-1]
        assert camera.position == full(expected).position and camera.up_direction == (0.0, 1.0, 0.0)
