"""Texture builders: numpy maps to RGB ``uint8`` images for the viewer's image planes.

Pure numpy, no viser, no I/O, no randomness: every function maps arrays to arrays
and is unit-tested in ``tests/viewer/test_textures.py``.

**Orientation.** The core indexes its maps ``[ix, iy]``: cell ``(ix, iy)`` covers
``x in [ix, ix + 1)``, ``y in [iy, iy + 1)`` (see :func:`swarmsim.world.cells_of`).
viser's ``scene.add_image`` draws image row ``r`` at local ``y`` increasing with
``r`` and column ``c`` at local ``x`` increasing with ``c`` (its plane mesh is
rotated by pi about x, which turns the texture's top row to ``-y``). So the image of
a map is its transpose, ``image[iy, ix] = colour(map[ix, iy])``, with no flip:
:func:`map_image` does exactly that, and an image plane of the arena's size centred
on the arena centre then shows every cell where the robots see it.

**Colour maps.** ``viridis`` (communication quality and the GP mean: the same scale,
so a robot's map can be compared with the truth by eye), ``magma`` (GP standard
deviation) and a two-tone map for the binary features. The perceptual maps are
17-point tables sampled from matplotlib's, interpolated linearly.
"""

from __future__ import annotations

import numpy as np

#: 17 samples (0, 1/16, ..., 1) of matplotlib's colour maps, RGB 0..255.
COLORMAPS: dict[str, np.ndarray] = {
    "viridis": np.array([
        (68, 1, 84), (72, 24, 106), (71, 45, 123), (66, 64, 134), (59, 82, 139), (51, 99, 141),
        (44, 114, 142), (38, 130, 142), (33, 145, 140), (31, 160, 136), (40, 174, 128),
        (63, 188, 115), (94, 201, 98), (132, 212, 75), (173, 220, 48), (216, 226, 25),
        (253, 231, 37),
    ], dtype=np.float64),
    "magma": np.array([
        (0, 0, 4), (10, 8, 34), (29, 17, 71), (54, 16, 107), (81, 18, 124), (106, 28, 129),
        (131, 38, 129), (156, 46, 127), (183, 55, 121), (208, 65, 111), (231, 82, 99),
        (245, 107, 92), (252, 137, 97), (254, 167, 114), (254, 196, 136), (253, 226, 163),
        (252, 253, 191),
    ], dtype=np.float64),
}

#: Feature 0 (light) and feature 1 (dark) floor tiles.
FEATURE_COLOURS = np.array([(222, 222, 214), (70, 78, 92)], dtype=np.uint8)

#: Robot fill colour by belief: 0 blue, 1 orange (Tableau 10).
BELIEF_COLOURS = np.array([(78, 121, 167), (242, 142, 43)], dtype=np.uint8)

#: Colours of the robot markers and overlays drawn over the arena (see :mod:`swarmsim.viewer.scene`).
MARKER_COLOURS: dict[str, tuple[int, int, int]] = {
    "outline": (20, 20, 20),  # every robot's outline
    "halo": (255, 255, 255),  # a robot in dissemination (D)
    "lock": (0, 0, 0),  # an MFDM-locked robot's centre dot
    "selected": (235, 30, 30),  # the selected robot's ring, radio range, waypoint; its gallery tile's frame
    "link": (200, 0, 200),  # a heartbeat delivered this step
}

#: What a GP map shows where it knows nothing (its std is the prior's): a neutral grey, no colour of viridis.
UNKNOWN_COLOUR = np.array((175, 175, 175), dtype=np.uint8)

#: Colour of cells / pixels whose value is not finite (NaN).
NAN_COLOUR = np.array((255, 0, 255), dtype=np.uint8)

_LUT_SIZE = 256


def _lut(name: str) -> np.ndarray:
    """A (256, 3) uint8 lookup table for a colour map of :data:`COLORMAPS`."""
    if name not in COLORMAPS:
        raise ValueError(f"unknown colour map {name!r}; choose one of {', '.join(sorted(COLORMAPS))}")
    anchors = COLORMAPS[name]
    x = np.linspace(0.0, 1.0, len(anchors))
    u = np.linspace(0.0, 1.0, _LUT_SIZE)
    table = np.stack([np.interp(u, x, anchors[:, ch]) for ch in range(3)], axis=1)
    return np.round(table).astype(np.uint8)


_LUTS = {name: _lut(name) for name in COLORMAPS}


def colorize(values: np.ndarray, vmin: float = 0.0, vmax: float = 1.0, cmap: str = "viridis") -> np.ndarray:
    """Map values to RGB uint8 through a colour map; shape ``values.shape + (3,)``.

    Values are scaled linearly so that ``vmin`` is the first colour and ``vmax`` the
    last, and clipped outside that range (a GP mean may overshoot [0, 1]). Non-finite
    values get :data:`NAN_COLOUR`.
    """
    if cmap not in _LUTS:
        raise ValueError(f"unknown colour map {cmap!r}; choose one of {', '.join(sorted(_LUTS))}")
    if not vmax > vmin:
        raise ValueError(f"vmax must be greater than vmin, got {vmin}..{vmax}")
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v)
    scaled = np.where(finite, (v - vmin) / (vmax - vmin), 0.0)
    index = np.clip(np.round(scaled * (_LUT_SIZE - 1)), 0, _LUT_SIZE - 1).astype(np.intp)
    out = _LUTS[cmap][index]
    if not finite.all():
        out[~finite] = NAN_COLOUR
    return out


def map_image(values_xy: np.ndarray, vmin: float = 0.0, vmax: float = 1.0, cmap: str = "viridis",
              upscale: int = 1) -> np.ndarray:
    """The image of a map indexed ``[ix, iy]``: ``image[iy, ix]`` (see the module docstring)."""
    values_xy = np.asarray(values_xy)
    if values_xy.ndim != 2:
        raise ValueError(f"a map must be 2-D, got shape {values_xy.shape}")
    return upscale_nearest(colorize(values_xy.T, vmin, vmax, cmap), upscale)


def feature_image(features_xy: np.ndarray, upscale: int = 1) -> np.ndarray:
    """The binary feature map as two-tone tiles (feature 0 light, feature 1 dark)."""
    f = np.asarray(features_xy)
    if f.ndim != 2:
        raise ValueError(f"a map must be 2-D, got shape {f.shape}")
    if f.size and (f.min() < 0 or f.max() > 1):
        raise ValueError("features must be 0 or 1")
    return upscale_nearest(FEATURE_COLOURS[f.T.astype(np.intp)], upscale)


def quality_image(quality_xy: np.ndarray, upscale: int = 1) -> np.ndarray:
    """The true communication quality q_c in [0, 1] (viridis: denied cells dark purple)."""
    return map_image(quality_xy, 0.0, 1.0, "viridis", upscale)


def mean_image(mean_xy: np.ndarray, upscale: int = 1) -> np.ndarray:
    """A GP mean map q_hat on the quality scale (clipped to [0, 1])."""
    return map_image(mean_xy, 0.0, 1.0, "viridis", upscale)


def unknown_share(std_xy: np.ndarray, variance: float = 1.0) -> np.ndarray:
    """How much of the prior's variance a GP map keeps, ``(sigma / sqrt(variance))**2`` clipped to [0, 1]:
    0 where the map is certain, 1 where it knows nothing."""
    if not variance > 0:
        raise ValueError(f"variance must be positive, got {variance}")
    share = np.asarray(std_xy, dtype=np.float64) ** 2 / float(variance)
    return np.clip(np.nan_to_num(share, nan=1.0), 0.0, 1.0)


def known_mean_image(mean_xy: np.ndarray, std_xy: np.ndarray, variance: float = 1.0, upscale: int = 1) -> np.ndarray:
    """A GP mean on the quality scale where the map is confident, faded to :data:`UNKNOWN_COLOUR` as
    its std nears the prior's (by :func:`unknown_share`): a cell never visited (prior mean 0,
    prior std) is grey, a cell learnt to be denied (mean 0, small std) viridis' dark purple."""
    mean = np.asarray(mean_xy, dtype=np.float64)
    if mean.ndim != 2 or np.shape(std_xy) != mean.shape:
        raise ValueError(f"mean and std must be 2-D maps of one shape, got {mean.shape} and {np.shape(std_xy)}")
    w = unknown_share(std_xy, variance).T[..., None]
    image = (1.0 - w) * colorize(mean.T, 0.0, 1.0, "viridis") + w * UNKNOWN_COLOUR
    return upscale_nearest(np.round(image).astype(np.uint8), upscale)


def std_image(std_xy: np.ndarray, variance: float = 1.0, upscale: int = 1) -> np.ndarray:
    """A GP standard-deviation map sigma_hat in [0, sqrt(variance)] (magma: dark = certain)."""
    if not variance > 0:
        raise ValueError(f"variance must be positive, got {variance}")
    return map_image(std_xy, 0.0, float(np.sqrt(variance)), "magma", upscale)


def upscale_nearest(image: np.ndarray, factor: int) -> np.ndarray:
    """Repeat every pixel ``factor`` x ``factor`` times (crisp cells under linear filtering)."""
    if int(factor) != factor or factor < 1:
        raise ValueError(f"upscale factor must be a positive integer, got {factor}")
    factor = int(factor)
    if factor == 1:
        return np.ascontiguousarray(image)
    return np.repeat(np.repeat(image, factor, axis=0), factor, axis=1)


def grid_points(size: float, cells: int) -> np.ndarray:
    """Centres of a ``cells x cells`` grid over a ``size x size`` arena, shape ``(cells**2, 2)``.

    Ordered ``[ix, iy]`` (x slowest), so ``values.reshape(cells, cells)`` is indexed
    ``[ix, iy]`` like the core's maps and goes straight into :func:`map_image`.
    """
    if cells < 1:
        raise ValueError(f"cells must be positive, got {cells}")
    c = (np.arange(cells) + 0.5) * (float(size) / cells)
    gx, gy = np.meshgrid(c, c, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def belief_colours(belief: np.ndarray) -> np.ndarray:
    """Robot fill colours (N, 3) uint8 from beliefs 0/1."""
    b = np.asarray(belief).astype(np.intp)
    if b.size and (b.min() < 0 or b.max() > 1):
        raise ValueError("beliefs must be 0 or 1")
    return BELIEF_COLOURS[b]


def circle_segments(radius: float, segments: int = 64, z: float = 0.0) -> np.ndarray:
    """A circle of ``radius`` around the origin as line segments, shape ``(segments, 2, 3)``."""
    a = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    pts = np.stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, z)], axis=1)
    return np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)


def rectangle_segments(x0: float, y0: float, x1: float, y1: float, z: float = 0.0) -> np.ndarray:
    """The outline of an axis-aligned rectangle as 4 line segments, shape ``(4, 2, 3)``."""
    c = np.array([(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)], dtype=np.float32)
    return np.stack([c, np.roll(c, -1, axis=0)], axis=1)
