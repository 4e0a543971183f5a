"""The legend is drawn from the scene's own colours, and labels every layer's scale (viewer/legend.py)."""

import re

import numpy as np
import pytest

from swarmsim.viewer import legend, textures
from swarmsim.viewer.frame import LAYERS


def _rgb(text: str) -> set[tuple[int, int, int]]:
    return {tuple(map(int, m)) for m in re.findall(r"rgb\((\d+), (\d+), (\d+)\)", text)}


@pytest.mark.parametrize("cmap", sorted(textures.COLORMAPS))
def test_colour_bar_runs_through_the_textures_colours(cmap):
    stops = re.findall(r"rgb\((\d+), (\d+), (\d+)\) ([\d.]+)%", legend.gradient(cmap))
    assert float(stops[0][3]) == 0.0 and float(stops[-1][3]) == 100.0
    for r, g, b, at in stops:  # the texture's colour at each stop's position is the stop's colour
        expected = textures.colorize(np.array(float(at) / 100.0), cmap=cmap)
        assert np.abs(np.array((int(r), int(g), int(b))) - expected).max() <= 1


def test_every_layer_has_a_legend_with_its_scale():
    for layer in LAYERS:
        html = legend.layer_legend(layer, robot=4, variance=4.0, fill_ratio=0.65)
        assert f'data-legend="layer-{layer}"' in html and "Gallery" in html
    features = legend.layer_legend("features", fill_ratio=0.65)
    assert _rgb(features) >= {tuple(map(int, c)) for c in textures.FEATURE_COLOURS}
    assert "feature 0" in features and "feature 1" in features and "r_f = 0.65" in features
    quality = legend.layer_legend("quality")
    assert re.search(r"<span>0</span><span>0.5</span><span>1</span>", quality) and "denied" in quality
    assert "robot 4's GP mean" in legend.layer_legend("gp_mean", robot=4)
    std = legend.layer_legend("gp_std", robot=4, variance=4.0)
    assert re.search(r"<span>0</span><span>1</span><span>2</span>", std)  # 0 .. sqrt(gp.variance)
    assert 'data-legend="bar-magma"' in std
    with pytest.raises(ValueError):
        legend.layer_legend("weather")


def test_marker_legend_uses_the_scenes_marker_colours():
    html = legend.marker_legend()
    colours = _rgb(html)
    assert {tuple(map(int, c)) for c in textures.BELIEF_COLOURS} <= colours
    assert {tuple(c) for c in textures.MARKER_COLOURS.values()} <= colours
    for label in ("belief 0", "belief 1", "in D", "MFDM lock", "selected", "message delivered"):
        assert label in html
    plot = legend.plot_legend()
    assert legend.PLOT_COLOURS["one"] in plot and legend.PLOT_COLOURS["d"] in plot


def test_the_gallerys_legend_tells_denied_from_unknown_with_a_readable_bar():
    for layer in LAYERS:
        html = legend.layer_legend(layer)
        known = html[html.index('data-legend="known"'):]
        colours = _rgb(known)
        assert tuple(textures.UNKNOWN_COLOUR) in colours and tuple(textures.colorize(0.0)) in colours
        assert "learnt denied" in known and "never visited" in known and "grey" in known
        # q-hat's own bar with ticks, unless the arena layer's bar above is the same scale
        has_bar = 'data-legend="gallery-bar"' in known
        assert has_bar == (layer not in legend.VIRIDIS_LAYERS)
        assert has_bar or 'data-legend="bar-viridis"' in html
        if has_bar:
            assert re.search(r"width:9em", known) and "<span>0.5</span>" in known
