"""Unit tests of the viewer's texture builders (pure numpy: colour maps, shapes, ranges, orientation)."""

import numpy as np
import pytest

from swarmsim.viewer import textures as tx


@pytest.mark.parametrize("cmap", sorted(tx.COLORMAPS))
def test_colorize_shape_dtype_and_ends(cmap):
    values = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    image = tx.colorize(values, cmap=cmap)
    assert image.shape == (3, 4, 3)
    assert image.dtype == np.uint8
    anchors = tx.COLORMAPS[cmap]
    assert tuple(image[0, 0]) == tuple(anchors[0].astype(int))
    assert tuple(image[-1, -1]) == tuple(anchors[-1].astype(int))


def test_colorize_clips_out_of_range_and_marks_nan():
    image = tx.colorize(np.array([-3.0, 0.0, 1.0, 7.5, np.nan]))
    assert (image[0] == image[1]).all()  # below vmin: the first colour
    assert (image[3] == image[2]).all()  # above vmax: the last colour
    assert (image[4] == tx.NAN_COLOUR).all()


def test_colorize_vmin_vmax_scale():
    image = tx.colorize(np.array([2.0, 4.0]), vmin=2.0, vmax=4.0)
    assert (image == tx.colorize(np.array([0.0, 1.0]))).all()


def test_colorize_rejects_bad_arguments():
    with pytest.raises(ValueError, match="colour map"):
        tx.colorize(np.zeros(3), cmap="jet")
    with pytest.raises(ValueError, match="vmax"):
        tx.colorize(np.zeros(3), vmin=1.0, vmax=1.0)


def test_viridis_luminance_is_monotonic():
    rgb = tx.colorize(np.linspace(0, 1, 256)).astype(float)
    luminance = rgb @ np.array([0.2126, 0.7152, 0.0722])
    assert (np.diff(luminance) >= -1.0).all()  # rounding may wobble by less than one level
    assert luminance[-1] - luminance[0] > 150


def test_colour_tables_match_matplotlib():
    matplotlib = pytest.importorskip("matplotlib")
    u = np.linspace(0, 1, 101)
    for name in tx.COLORMAPS:
        ours = tx.colorize(u, cmap=name).astype(int)
        theirs = np.round(matplotlib.colormaps[name](u)[:, :3] * 255).astype(int)
        assert np.abs(ours - theirs).max() <= 6, name


def test_map_image_orientation_is_transpose():
    # A map indexed [ix, iy], 4 cells wide in x and 3 in y: the image is 3 rows x 4 columns.
    m = np.zeros((4, 3))
    m[3, 0] = 1.0  # the cell at x in [3, 4), y in [0, 1): lower right in the world
    image = tx.map_image(m)
    assert image.shape == (3, 4, 3)
    hot = tx.colorize(np.array(1.0))
    # viser draws image row r at y increasing with r, column c at x increasing with c.
    assert (image[0, 3] == hot).all()
    assert (image[0, 0] != hot).any() and (image[2, 3] != hot).any()


def test_map_image_matches_colorize_per_cell():
    rng = np.random.default_rng(5)
    m = rng.random((7, 5))
    image = tx.map_image(m)
    for ix in range(7):
        for iy in range(5):
            assert (image[iy, ix] == tx.colorize(m[ix, iy])).all()


def test_map_image_rejects_non_2d():
    with pytest.raises(ValueError, match="2-D"):
        tx.map_image(np.zeros(5))


def test_feature_image_two_tones():
    f = np.array([[0, 1], [1, 1], [0, 0]], dtype=np.int8)  # [ix, iy], 3 x 2
    image = tx.feature_image(f)
    assert image.shape == (2, 3, 3) and image.dtype == np.uint8
    assert (image[1, 0] == tx.FEATURE_COLOURS[1]).all()  # f[0, 1] = 1
    assert (image[0, 2] == tx.FEATURE_COLOURS[0]).all()  # f[2, 0] = 0
    colours = {tuple(c) for c in image.reshape(-1, 3)}
    assert colours == {tuple(tx.FEATURE_COLOURS[0]), tuple(tx.FEATURE_COLOURS[1])}
    with pytest.raises(ValueError, match="0 or 1"):
        tx.feature_image(np.array([[0, 2]]))


def test_quality_mean_and_std_scales():
    q = np.array([[0.0, 0.5], [1.0, 0.25]])
    assert (tx.quality_image(q) == tx.map_image(q, 0, 1, "viridis")).all()
    assert (tx.mean_image(q) == tx.quality_image(q)).all()  # the GP mean shares the truth's scale
    std = np.array([[0.0, 2.0]])
    image = tx.std_image(std, variance=4.0)
    assert (image[0, 0] == tx.colorize(np.array(0.0), cmap="magma")).all()
    assert (image[1, 0] == tx.colorize(np.array(1.0), cmap="magma")).all()
    with pytest.raises(ValueError):
        tx.std_image(std, variance=0.0)


def test_upscale_nearest_blocks():
    image = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    big = tx.upscale_nearest(image, 4)
    assert big.shape == (8, 12, 3) and big.dtype == np.uint8
    assert (big[4:8, 8:12] == image[1, 2]).all()
    assert (tx.upscale_nearest(image, 1) == image).all()
    assert (tx.map_image(np.eye(2), upscale=3)[::3, ::3] == tx.map_image(np.eye(2))).all()
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError):
            tx.upscale_nearest(image, bad)


def test_grid_points_order_matches_map_indexing():
    pts = tx.grid_points(64, 32)
    assert pts.shape == (1024, 2)
    assert pts.min() == 1.0 and pts.max() == 63.0  # cell centres of 2-unit cells
    grid = pts.reshape(32, 32, 2)
    assert (grid[5, 7] == (11.0, 15.0)).all()  # [ix, iy] -> x from ix, y from iy
    with pytest.raises(ValueError):
        tx.grid_points(64, 0)


def test_gp_layer_of_a_real_run_has_the_arena_orientation():
    from swarmsim import Scenario, Simulation

    sim = Simulation(Scenario(arena={"size": 16}, swarm={"count": 4}), seed=2)
    for _ in range(5):
        sim.step()
    cells = 16
    mean, std = sim.predict_map([0], tx.grid_points(16, cells))
    image = tx.mean_image(mean[0].reshape(cells, cells))
    assert image.shape == (16, 16, 3) and image.dtype == np.uint8
    q = sim.maps.quality
    truth = tx.quality_image(q)
    assert (truth[3, 11] == tx.colorize(q[11, 3])).all()
    assert 0.0 <= std.min() and std.max() <= 1.0 + 1e-9


def test_belief_colours_and_shapes():
    colours = tx.belief_colours(np.array([0, 1, 1], dtype=np.int8))
    assert colours.shape == (3, 3) and colours.dtype == np.uint8
    assert (colours[0] == tx.BELIEF_COLOURS[0]).all() and (colours[2] == tx.BELIEF_COLOURS[1]).all()
    with pytest.raises(ValueError):
        tx.belief_colours(np.array([3]))
    ring = tx.circle_segments(5.0, 36)
    assert ring.shape == (36, 2, 3) and ring.dtype == np.float32
    assert np.allclose(np.hypot(ring[..., 0], ring[..., 1]), 5.0, atol=1e-5)
    assert np.allclose(ring[0, 0], ring[-1, 1], atol=1e-5)  # closed
    box = tx.rectangle_segments(0, 0, 2, 1)
    assert box.shape == (4, 2, 3)
    assert {tuple(p[:2]) for p in box[:, 0]} == {(0, 0), (2, 0), (2, 1), (0, 1)}


def test_known_mean_image_fades_to_grey_by_the_std():
    mean = np.array([[0.0, 0.0, 1.0, 0.5]])
    std = np.array([[0.0, 1.0, 0.0, np.sqrt(0.5)]])  # certain, prior (never visited), certain, half the variance
    image = tx.known_mean_image(mean, std, variance=1.0)
    assert image.shape == (4, 1, 3) and image.dtype == np.uint8  # transposed as map_image
    assert (image[0, 0] == tx.colorize(0.0)).all() and (image[2, 0] == tx.colorize(1.0)).all()
    assert (image[1, 0] == tx.UNKNOWN_COLOUR).all()
    halfway = (tx.colorize(0.5).astype(float) + tx.UNKNOWN_COLOUR) / 2
    assert np.abs(image[3, 0] - halfway).max() <= 1
    # The prior's std of another variance is as unknown.
    assert (tx.known_mean_image(mean, 2 * std, variance=4.0)[1, 0] == tx.UNKNOWN_COLOUR).all()
    with pytest.raises(ValueError, match="one shape"):
        tx.known_mean_image(mean, std[:, :2])
    with pytest.raises(ValueError, match="variance"):
        tx.known_mean_image(mean, std, variance=0.0)


def test_unknown_grey_is_no_colour_of_the_quality_scale():
    scale = tx.colorize(np.linspace(0.0, 1.0, 256)).astype(int)
    assert np.abs(scale - tx.UNKNOWN_COLOUR.astype(int)).max(axis=1).min() > 30

