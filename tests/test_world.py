"""World maps (docs/model.md): feature map, denied layouts, quality falloff, map files."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from swarmsim.config import CommsConfig
from swarmsim.errors import ScenarioError
from swarmsim.layouts.continuous import continuous_mask
from swarmsim.layouts.distributed import distributed_mask, patch_offsets
from swarmsim.mapfile import load_quality_map
from swarmsim.world import (
    cells_of,
    denied_mask,
    feature_map,
    make_world,
    quality_from_mask,
    sample_maps,
    sample_maps_at,
)

FOUR_NEIGHBOURHOOD = ndimage.generate_binary_structure(2, 1)  # the cross: 4-connectivity


# -- feature map ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("size", "ratio", "ones"),
    [
        (64, 0.65, 2662),  # round(0.65 * 4096) = round(2662.4) = 2662
        (64, 0.53, 2171),  # round(0.53 * 4096) = round(2170.88) = 2171
        (64, 0.5, 2048),
        (10, 0.65, 65),
        (7, 0.3, 15),  # round(0.3 * 49) = round(14.7) = 15
        (16, 0.0, 0),
        (16, 1.0, 256),
    ],
)
def test_feature_map_has_exactly_round_rf_size2_ones(size, ratio, ones, rng):
    features = feature_map(size, ratio, rng)
    assert features.shape == (size, size)
    assert set(np.unique(features)) <= {0, 1}
    assert int(features.sum()) == ones


def test_feature_map_placement_is_random_but_seeded():
    a = feature_map(32, 0.65, np.random.default_rng(1))
    b = feature_map(32, 0.65, np.random.default_rng(1))
    c = feature_map(32, 0.65, np.random.default_rng(2))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    # a random permutation, not a block: every row holds some of each feature
    assert np.all(a.sum(axis=1) > 0) and np.all(a.sum(axis=1) < 32)


def test_world_ground_truth_comes_from_the_map(make_scenario, rng):
    world = make_world(make_scenario({"arena.size": 20, "features.fill_ratio": 0.35}), rng)
    assert world.true_fill_ratio == 140 / 400  # round(0.35 * 400) = 140
    assert world.dominant_feature == 0  # the engine must not assume feature 1
    world = make_world(make_scenario({"arena.size": 20, "features.fill_ratio": 0.65}), rng)
    assert world.dominant_feature == 1
    world = make_world(make_scenario({"arena.size": 20, "features.fill_ratio": 0.5}), rng)
    assert world.dominant_feature is None  # 200 vs 200: an exact tie


# -- denied masks -----------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize(("size", "ratio"), [(64, 0.5), (64, 0.1), (32, 0.9), (20, 1.0), (10, 0.01)])
def test_continuous_mask_exact_count_and_connected(seed, size, ratio):
    target = int(round(ratio * size * size))
    mask = continuous_mask(size, target, np.random.default_rng(seed))
    assert int(mask.sum()) == target
    _, components = ndimage.label(mask, structure=FOUR_NEIGHBOURHOOD)
    assert components == 1


def test_continuous_mask_is_not_a_fixed_shape():
    a = continuous_mask(64, 2048, np.random.default_rng(0))
    b = continuous_mask(64, 2048, np.random.default_rng(1))
    assert not np.array_equal(a, b)


def test_continuous_mask_of_zero_cells_is_empty(rng):
    assert not continuous_mask(16, 0, rng).any()


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("shape", ["square", "disc"])
@pytest.mark.parametrize(("size", "ratio", "patch"), [(64, 0.5, 4), (64, 0.1, 4), (32, 0.3, 3), (16, 0.95, 6), (8, 0.5, 20)])
def test_distributed_mask_exact_count(seed, shape, size, ratio, patch):
    target = int(round(ratio * size * size))
    mask = distributed_mask(size, target, patch, shape, np.random.default_rng(seed))
    assert int(mask.sum()) == target


def test_distributed_mask_is_many_small_patches():
    # 10 % of 64x64 = 410 cells in 4x4 patches: at most 26 patches, overlaps allowed.
    mask = distributed_mask(64, 410, 4, "square", np.random.default_rng(3))
    labels, components = ndimage.label(mask, structure=FOUR_NEIGHBOURHOOD)
    assert components >= 5
    sizes = np.bincount(labels.ravel())[1:]
    assert sizes.max() < 410 / 2


def test_disc_patch_is_round():
    # one 5-cell-wide disc: centre (2, 2), keep offsets with squared distance <= 2.5^2 = 6.25,
    # i.e. the 5x5 square minus its 4 corners (squared distance 8): 21 cells.
    offsets = patch_offsets(5, "disc")
    expected = np.ones((5, 5), dtype=bool)
    expected[[0, 0, 4, 4], [0, 4, 0, 4]] = False
    got = np.zeros((5, 5), dtype=bool)
    got[offsets[:, 0], offsets[:, 1]] = True
    assert len(offsets) == 21 and np.array_equal(got, expected)


def test_distributed_patches_cover_the_walls_as_often_as_the_middle():
    # patches are clipped at the walls, so P(denied) is r_c = 0.5 in every column:
    # over 60 maps of 64 x 64 the edge columns' mean is within 0.05 of the middle's
    cover = np.zeros((64, 64))
    for seed in range(60):
        cover += distributed_mask(64, 2048, 4, "square", np.random.default_rng(seed))
    cover /= 60
    edge = np.concatenate([cover[0], cover[-1], cover[:, 0], cover[:, -1]]).mean()
    middle = cover[16:48, 16:48].mean()
    assert abs(edge - 0.5) < 0.05 and abs(middle - 0.5) < 0.05


@pytest.mark.parametrize("layout", ["continuous", "distributed"])
@pytest.mark.parametrize("ratio", [0.5, 0.25, 0.0])
def test_make_world_denied_count_is_exact(make_scenario, layout, ratio):
    # the model allows +-1 cell; the implementation is exact: round(r_c * 64^2)
    scenario = make_scenario({"comms.layout": layout, "comms.denied_ratio": ratio})
    world = make_world(scenario, np.random.default_rng(11))
    target = int(round(ratio * 64 * 64))
    assert int(world.denied.sum()) == target
    assert int((world.quality == 0).sum()) == target
    assert np.all((world.quality >= 0) & (world.quality <= 1))


def test_continuous_world_region_is_connected(make_scenario):
    world = make_world(make_scenario({"comms.layout": "continuous"}), np.random.default_rng(5))
    _, components = ndimage.label(world.denied, structure=FOUR_NEIGHBOURHOOD)
    assert components == 1


def test_uniform_layout_has_q_one_everywhere(make_scenario, rng):
    world = make_world(make_scenario({"comms.layout": "uniform"}), rng)
    assert np.all(world.quality == 1.0)
    assert not world.denied.any()


@pytest.mark.parametrize("layout", ["continuous", "distributed"])
def test_zero_denied_ratio_is_q_one_everywhere(make_scenario, rng, layout):
    world = make_world(make_scenario({"comms.layout": layout, "comms.denied_ratio": 0.0}), rng)
    assert np.all(world.quality == 1.0)


def test_denied_mask_for_uniform_ignores_rng(rng):
    assert not denied_mask(CommsConfig(layout="uniform"), 16, rng).any()


def test_world_arrays_are_read_only(make_scenario, rng):
    world = make_world(make_scenario({"arena.size": 16}), rng)
    for array in (world.features, world.quality, world.denied):
        with pytest.raises(ValueError):
            array[0, 0] = 1


# -- the falloff formula ----------------------------------------------------------------------


def test_quality_falloff_on_a_hand_built_mask():
    # one denied cell at (2, 2) of a 7x7 grid, edge 0.3, falloff 8:
    # q = min(1, 0.3 + 0.7 * d / 8), d the Euclidean distance to (2, 2)
    mask = np.zeros((7, 7), dtype=bool)
    mask[2, 2] = True
    q = quality_from_mask(mask, 0.3, 8.0)
    assert q[2, 2] == 0.0
    assert q[2, 3] == pytest.approx(0.3 + 0.7 * 1 / 8)  # d = 1 -> 0.3875
    assert q[3, 3] == pytest.approx(0.3 + 0.7 * np.sqrt(2) / 8)  # d = sqrt 2 -> 0.42374
    assert q[6, 6] == pytest.approx(0.3 + 0.7 * np.sqrt(32) / 8)  # d = sqrt 32 -> 0.79497
    assert q[2, 6] == pytest.approx(0.3 + 0.7 * 4 / 8)  # d = 4 -> 0.65


def test_quality_is_capped_at_one():
    # falloff 2: d = 3 gives 0.3 + 0.7 * 1.5 = 1.35 -> 1
    mask = np.zeros((7, 7), dtype=bool)
    mask[0, 0] = True
    q = quality_from_mask(mask, 0.3, 2.0)
    assert q[0, 3] == 1.0
    assert q[0, 1] == pytest.approx(0.3 + 0.7 * 0.5)  # d = 1 -> 0.65
    assert q.max() == 1.0


def test_quality_uses_the_nearest_denied_cell():
    # denied cells at (0, 0) and (0, 6); cell (0, 4) is 2 from the second, 4 from the first
    mask = np.zeros((1, 7), dtype=bool)
    mask[0, [0, 6]] = True
    q = quality_from_mask(mask, 0.2, 10.0)
    assert q[0, 4] == pytest.approx(0.2 + 0.8 * 2 / 10)
    assert q[0, 3] == pytest.approx(0.2 + 0.8 * 3 / 10)


def test_quality_with_edge_zero_is_still_positive_outside_the_mask():
    mask = np.zeros((5, 5), dtype=bool)
    mask[:, 0] = True
    q = quality_from_mask(mask, 0.0, 8.0)
    assert np.all(q[:, 1:] > 0)
    assert q[0, 1] == pytest.approx(1 / 8)


def test_empty_mask_is_q_one():
    assert np.all(quality_from_mask(np.zeros((4, 4), dtype=bool), 0.3, 8.0) == 1.0)


# -- cells ------------------------------------------------------------------------------------


def test_cells_of_floors_and_clips():
    positions = np.array([[0.0, 0.0], [63.99, 0.5], [64.0, 64.0], [-0.1, 10.2], [31.5, 32.0]])
    ix, iy = cells_of(positions, 64)
    assert ix.tolist() == [0, 63, 63, 0, 31]
    assert iy.tolist() == [0, 0, 63, 10, 32]


# -- a given quality map ----------------------------------------------------------------------


def test_make_world_accepts_a_given_quality_map(make_scenario, rng):
    q = np.linspace(0, 1, 64)[:, None] * np.ones((1, 64))
    world = make_world(make_scenario(), rng, quality=q)
    assert np.array_equal(world.quality, q)
    assert int(world.denied.sum()) == 64  # the x = 0 column has q = 0


@pytest.mark.parametrize(
    ("array", "reason"),
    [(np.ones((10, 10)), "shape"), (np.full((64, 64), 1.5), r"\[0, 1\]"), (np.full((64, 64), np.nan), r"\[0, 1\]")],
)
def test_make_world_rejects_bad_quality_maps(make_scenario, rng, array, reason):
    with pytest.raises(ValueError, match=reason):
        make_world(make_scenario(), rng, quality=array)


# -- map files (swarmsim/mapfile.py) ----------------------------------------------------------


def test_npy_map_file(tmp_path, rng):
    q = rng.random((16, 16))
    np.save(tmp_path / "q.npy", q)
    assert np.array_equal(load_quality_map(tmp_path / "q.npy", 16), q)


def test_png_map_file_orientation(tmp_path):
    # image row 0 is the arena's top (largest y); column c is x = c
    pixels = np.zeros((4, 4), dtype=np.uint8)
    pixels[0, 1] = 255  # top row, second column -> x = 1, y = 3
    pixels[3, 0] = 51  # bottom row, first column -> x = 0, y = 0, 51/255 = 0.2
    Image.fromarray(pixels, mode="L").save(tmp_path / "q.png")
    q = load_quality_map(tmp_path / "q.png", 4)
    assert q.shape == (4, 4)
    assert q[1, 3] == 1.0
    assert q[0, 0] == pytest.approx(0.2)
    assert q.sum() == pytest.approx(1.2)


def test_rgb_png_is_read_as_greyscale(tmp_path):
    Image.fromarray(np.full((8, 8, 3), 255, dtype=np.uint8), mode="RGB").save(tmp_path / "white.png")
    assert np.all(load_quality_map(tmp_path / "white.png", 8) == 1.0)


@pytest.mark.parametrize(
    ("array", "reason"),
    [
        (np.ones((8, 9)), "shape"),
        (np.ones(64), "shape"),
        (np.full((8, 8), 1.01), r"values must lie in \[0, 1\]"),
        (np.full((8, 8), -0.01), r"values must lie in \[0, 1\]"),
        (np.full((8, 8), np.inf), r"values must lie in \[0, 1\]"),
    ],
)
def test_bad_npy_map_file(tmp_path, array, reason):
    np.save(tmp_path / "bad.npy", array)
    with pytest.raises(ScenarioError, match=reason) as info:
        load_quality_map(tmp_path / "bad.npy", 8)
    assert str(info.value).startswith("comms.map_file: ")
    assert "\n" not in str(info.value)


def test_png_of_the_wrong_size(tmp_path):
    Image.fromarray(np.zeros((5, 4), dtype=np.uint8), mode="L").save(tmp_path / "q.png")
    with pytest.raises(ScenarioError, match=r"shape \(4, 5\)"):
        load_quality_map(tmp_path / "q.png", 4)


def test_missing_and_corrupt_map_files(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        load_quality_map(tmp_path / "absent.npy", 8)
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    with pytest.raises(ScenarioError, match="cannot read map"):
        load_quality_map(tmp_path / "junk.png", 8)
    (tmp_path / "junk.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(ScenarioError, match="cannot read map"):
        load_quality_map(tmp_path / "junk.npy", 8)


def test_map_file_through_a_scenario(tmp_path):
    from swarmsim import Simulation, load_scenario, make_simulation

    q = np.ones((16, 16))
    q[:8] = 0.0
    np.save(tmp_path / "half.npy", q)
    (tmp_path / "s.yaml").write_text("arena:\n  size: 16\nswarm:\n  count: 4\ncomms:\n  map_file: half.npy\n")
    scenario = load_scenario(tmp_path / "s.yaml")
    sim = make_simulation(scenario, seed=1)
    assert np.array_equal(sim.maps.quality, q)
    assert int(sim.maps.denied.sum()) == 128
    with pytest.raises(ValueError, match="map_file"):
        Simulation(scenario, seed=1)  # the core never reads files itself


def test_every_registered_layout_draws_its_exact_count():
    """Each entry of the layout registry is named by its key, carries a label and a colour for
    the plots, and draws exactly the asked-for denied cells (none, for a layout that denies none)."""
    from swarmsim.config import CommsConfig
    from swarmsim.layouts import LAYOUTS

    assert list(LAYOUTS) == ["continuous", "distributed", "uniform"]
    for name, layout in LAYOUTS.items():
        assert layout.name == name and layout.label and layout.colour
        mask = layout.draw(CommsConfig(layout=name, denied_ratio=0.0 if not layout.denies else 0.3), 12, 40,
                           np.random.default_rng(1))
        assert mask.shape == (12, 12) and int(mask.sum()) == (40 if layout.denies else 0)


def test_sampling_at_positions_is_sampling_at_their_cells(make_scenario, rng):
    """sample_maps_at(positions) = sample_maps at cells_of(positions), walls and outside included."""
    maps = make_world(make_scenario(), rng)
    size = maps.size
    positions = np.concatenate([rng.uniform(-2, size + 2, (200, 2)), [[0.0, 0.0], [size, size], [size - 1e-12, 0.5]]])
    ix, iy = cells_of(positions, size)
    for got, want in zip(sample_maps_at(maps, positions), sample_maps(maps, ix, iy), strict=True):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
