"""The legend of the viewer, as small HTML fragments built from the very colours the scene uses.

No viser here. :func:`layer_legend` explains the arena layer shown (the two feature
colours, or a labelled colour bar for q_c, the GP mean or the GP std) and the gallery;
:func:`marker_legend` the robot markers (belief fill, D halo, MFDM lock, the selected
robot, message links); :func:`plot_legend` the live plot's lines. Colour bars are CSS
gradients through the colour maps' own anchors (:data:`swarmsim.viewer.textures.COLORMAPS`), so
the legend and the textures cannot drift apart (``tests/viewer/test_legend.py``).
"""

from __future__ import annotations

import html
import math

import numpy as np

from swarmsim.viewer.textures import (
    BELIEF_COLOURS,
    COLORMAPS,
    FEATURE_COLOURS,
    MARKER_COLOURS,
    UNKNOWN_COLOUR,
)

#: The arena layers whose colour bar is the gallery's (viridis, 0..1).
VIRIDIS_LAYERS = ("quality", "gp_mean")

#: Colours of the live plot's lines (CSS).
PLOT_COLOURS = {"one": "#f28e2b", "d": "#59a14f", "denied": "#555555", "change": "#d62728"}

#: The padding viser gives its markdown elements, for HTML elements to line up with them.
PAD = "padding:0 0.75rem 0.3rem"
_BOX = "display:flex;align-items:center;gap:0.35em;flex-wrap:wrap;margin:0.1em 0"
_SMALL = "font-size:0.72rem;line-height:1.25;color:#333"


def css(rgb) -> str:
    """``rgb(r, g, b)`` of a colour triple."""
    r, g, b = (int(c) for c in rgb)
    return f"rgb({r}, {g}, {b})"


def gradient(cmap: str) -> str:
    """A CSS ``linear-gradient`` through the anchors of a colour map, left (0) to right (1)."""
    anchors = COLORMAPS[cmap]
    stops = ", ".join(f"{css(c)} {100 * i / (len(anchors) - 1):.2f}%" for i, c in enumerate(anchors))
    return f"linear-gradient(to right, {stops})"


def _number(x: float) -> str:
    return f"{x:.3g}"


def colour_bar(cmap: str, lo: float, hi: float, title: str, unit: str) -> str:
    """A labelled colour bar: ``title``, the gradient, and ticks ``lo``, the middle, ``hi`` with ``unit``."""
    ticks = "".join(f"<span>{_number(v)}</span>" for v in (lo, (lo + hi) / 2, hi))
    return (f'<div style="{_SMALL}"><div>{title}</div>'
            f'<div data-legend="bar-{cmap}" style="height:0.7em;border:1px solid #777;background:{gradient(cmap)}">'
            f'</div><div style="display:flex;justify-content:space-between">{ticks}</div>'
            f'<div style="text-align:center;color:#666">{unit}</div></div>')


def _swatch(rgb, label: str) -> str:
    return (f'<span style="display:inline-flex;align-items:center;gap:0.25em"><span style="display:inline-block;'
            f'width:0.9em;height:0.9em;border:1px solid #777;background:{css(rgb)}"></span>{label}</span>')


def layer_legend(layer: str, robot: int = 0, variance: float = 1.0, fill_ratio: float | None = None) -> str:
    """The legend of arena layer ``layer`` (see :data:`swarmsim.viewer.frame.LAYERS`) and of the gallery."""
    if layer == "features":
        share = f" (share r_f = {_number(fill_ratio)})" if fill_ratio is not None else ""
        body = (f'<div style="{_SMALL}"><div>Arena: floor features</div><div style="{_BOX}">'
                f'{_swatch(FEATURE_COLOURS[0], "feature 0")}{_swatch(FEATURE_COLOURS[1], "feature 1" + share)}'
                f'</div></div>')
    elif layer == "quality":
        body = colour_bar("viridis", 0.0, 1.0, "Arena: true comm. quality q<sub>c</sub>",
                          "probability a message gets through (0 = denied)")
    elif layer == "gp_mean":
        body = colour_bar("viridis", 0.0, 1.0, f"Arena: robot {robot}'s GP mean q&#770;",
                          "estimated delivery probability (clipped to 0..1), grey where unknown")
    elif layer == "gp_std":
        top = math.sqrt(variance)
        body = colour_bar("magma", 0.0, top, f"Arena: robot {robot}'s GP std &sigma;&#770;",
                          f"same units as q (dark = certain; prior &radic;gp.variance = {_number(top)})")
    else:
        raise ValueError(f"unknown layer {layer!r}")
    return f'<div data-legend="layer-{html.escape(layer)}" style="{PAD}">{body}{known_legend(layer not in VIRIDIS_LAYERS)}</div>'


def known_legend(bar: bool = True) -> str:
    """How the gallery (and the GP mean layer) show what a robot does not know: the mean where its
    map is confident, faded to grey as its std nears the prior's; with ``bar``, q-hat's own colour
    bar (left out when the arena layer's bar above is the same one)."""
    scale = ""
    if bar:
        ticks = "".join(f"<span>{t}</span>" for t in ("0", "0.5", "1"))
        scale = (f'<span style="display:inline-block;width:9em"><span data-legend="gallery-bar" style="display:block;'
                 f'height:0.8em;border:1px solid #777;background:{gradient("viridis")}"></span><span style="display:'
                 f'flex;justify-content:space-between">{ticks}</span></span>')
    fade = f"linear-gradient(to right, {css(COLORMAPS['viridis'][-1])}, {css(UNKNOWN_COLOUR)})"
    return (f'<div data-legend="known" style="{_SMALL};margin-top:0.2em"><div>Gallery: each robot\'s GP mean '
            f'q&#770;{"" if bar else " (bar above)"}, faded to grey where its map is unsure (&sigma;&#770;&sup2; '
            f'near the prior)</div><div style="{_BOX}">{scale}{_swatch(COLORMAPS["viridis"][0], "learnt denied")}'
            f'{_swatch(UNKNOWN_COLOUR, "never visited")}<span style="display:inline-flex;align-items:center;'
            f'gap:0.25em">· sure<span data-legend="fade" style="display:inline-block;width:3em;height:0.7em;'
            f'border:1px solid #777;background:{fade}"></span>unknown</span></div></div>')


def _icon(inner: str) -> str:
    # A grey backdrop, like the floor, so that white halos show.
    return (f'<svg width="18" height="18" viewBox="0 0 18 18" style="flex:none">'
            f'<rect width="18" height="18" rx="3" fill="#9a9a9a"/>{inner}</svg>')


def _robot(fill, cx: float = 9, cy: float = 9, r: float = 4.2) -> str:
    return (f'<circle cx="{cx}" cy="{cy}" r="{r + 1.1}" fill="{css(MARKER_COLOURS["outline"])}"/>'
            f'<circle cx="{cx}" cy="{cy}" r="{r}" fill="{css(fill)}"/>')


def _item(icon: str, label: str) -> str:
    return f'<span style="display:inline-flex;align-items:center;gap:0.25em">{icon}{label}</span>'


def marker_legend() -> str:
    """The legend of the robot markers."""
    mid = np.asarray(BELIEF_COLOURS, dtype=float).mean(axis=0)
    halo = css(MARKER_COLOURS["halo"])
    select, link = css(MARKER_COLOURS["selected"]), css(MARKER_COLOURS["link"])
    items = [
        _item(_icon(_robot(BELIEF_COLOURS[0])), "belief 0"),
        _item(_icon(_robot(BELIEF_COLOURS[1])), "belief 1"),
        _item(_icon(f'<circle cx="9" cy="9" r="8" fill="{halo}"/>' + _robot(mid)), "in D (no halo: E)"),
        _item(_icon(_robot(mid) + f'<circle cx="9" cy="9" r="1.9" fill="{css(MARKER_COLOURS["lock"])}"/>'),
              "MFDM lock"),
        _item(_icon(_robot(mid, 6, 11) + f'<circle cx="6" cy="11" r="6.5" fill="none" stroke="{select}" '
                    f'stroke-width="1.3"/><path d="M6 11 L14 4 M12 2 L16 6 M12 6 L16 2" stroke="{select}" '
                    f'stroke-width="1.3"/>'), "selected: radio range, waypoint"),
        _item(_icon(_robot(mid, 4, 13, 2.6) + _robot(mid, 14, 5, 2.6) + f'<path d="M4 13 L14 5" stroke="{link}" '
                    f'stroke-width="1.6"/>'), "message delivered this step"),
    ]
    return f'<div data-legend="markers" style="{PAD}"><div style="{_SMALL};{_BOX}">Robots: {"".join(items)}</div></div>'


def plot_legend() -> str:
    """The live plot's lines, always shown (uPlot's own legend shows values only on hover)."""
    def line(colour: str, label: str) -> str:
        return (f'<span style="display:inline-flex;align-items:center;gap:0.25em"><span style="display:inline-block;'
                f'width:1.2em;height:0;border-top:2px solid {colour}"></span>{label}</span>')

    dot = (f'<span style="display:inline-flex;align-items:center;gap:0.25em"><span style="display:inline-block;'
           f'width:0.55em;height:0.55em;border-radius:50%;background:{PLOT_COLOURS["change"]}"></span>map change</span>')
    dashed = line(PLOT_COLOURS["denied"], "denied cells").replace("solid", "dashed")
    return (f'<div data-legend="plot" style="{PAD}"><div style="{_SMALL};{_BOX}">Fraction over time: '
            f'{line(PLOT_COLOURS["one"], "believing 1")}{line(PLOT_COLOURS["d"], "in D")}{dashed}{dot}</div></div>')
