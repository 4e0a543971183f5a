"""Figures against a numeric swept key (``swarmsim plot DIR --against KEY``).

Where :mod:`swarmsim.plots` draws box plots per cell, this draws how a run's
outcome changes along one numeric axis of a sweep (the distributed layout's
``comms.patch_size``, a swarm size, a speed): one row of panels per strategy (or
per combination of the other varying keys), one line per movement, and one
column per measure:

- time to consensus: median over the correct replicates, with the interquartile
  range as a band;
- outcomes: correct and no-consensus replicates as fractions of the finished ones;
- the mechanism diagnostics that explain them: neighbours per robot in D, the
  fraction of robot-steps on denied cells, the largest cluster (medians over
  replicates).

Drawn with matplotlib's Agg canvas; the image is written atomically.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from swarmsim.errors import UsageError
from swarmsim.files import write_atomic
from swarmsim.planners import PLANNERS
from swarmsim.plots import _float, _label, _ordered, _read, _title, suptitle
from swarmsim.summary import factors

#: (column, axis label) of the measures drawn after time to consensus and outcomes.
DIAGNOSTIC_PANELS = (
    ("mean_neighbours_d", "neighbours per robot in D"),
    ("denied_fraction", "robot-steps on denied cells"),
    ("largest_cluster", "largest cluster (fraction of swarm)"),
)
OUTCOME_STYLES = (("correct", "-"), ("none", ":"))
MOVEMENT_COLOURS = {name: planner.colour for name, planner in PLANNERS.items()}
FALLBACK = ("tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")


def _numeric_axis(rows: list[dict], key: str) -> list[float]:
    if key not in rows[0]:
        raise UsageError(f"--against {key}: not a column of these results (swept keys: "
                         f"{', '.join(factors(rows)) or 'none'})")
    values = {_float(r[key]) for r in rows}
    if None in values:
        raise UsageError(f"--against {key}: its values are not all numbers")
    if len(values) < 2:
        raise UsageError(f"--against {key}: takes a single value here; a trend needs at least two")
    return sorted(values)


def _groups(rows: list[dict], key: str) -> tuple[list[str], list[tuple], str | None]:
    """(other keys that make rows of panels, their value combinations, the line key)."""
    others = [k for k in factors(rows) if k != key]
    line = "planner.movement" if "planner.movement" in others else None
    panel_keys = [k for k in others if k != line]
    combos = list(dict.fromkeys(tuple(r[k] for k in panel_keys) for r in rows))
    if len(panel_keys) == 1:
        combos = [(v,) for v in _ordered(panel_keys[0], [c[0] for c in combos])]
    return panel_keys, combos, line


def trend_figure(rows: list[dict], key: str, title: str, fmt: str = "png") -> bytes:
    """The figure against ``key`` as image bytes (see the module docstring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib only to draw a figure
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    xs = _numeric_axis(rows, key)
    panel_keys, combos, line = _groups(rows, key)
    lines = _ordered(line, [r[line] for r in rows]) if line else [""]
    measures = [("consensus_step", "time to consensus (correct runs)"), ("outcomes", "fraction of replicates"),
                *DIAGNOSTIC_PANELS]
    fig = Figure(figsize=(3.1 * len(measures), 2.5 * len(combos) + 0.9), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(combos), len(measures), squeeze=False, sharex=True)
    for row_axes, combo in zip(axes, combos, strict=True):
        chosen = [r for r in rows if tuple(r[k] for k in panel_keys) == combo and r.get("outcome") != "error"]
        for li, value in enumerate(lines):
            colour = MOVEMENT_COLOURS.get(value, FALLBACK[li % len(FALLBACK)])
            mine = [r for r in chosen if not line or r[line] == value]
            by_x = {x: [r for r in mine if _float(r[key]) == x] for x in xs}
            _draw_line(row_axes, by_x, xs, colour)
        label = " / ".join(_label(v) for v in combo) if combo else ""
        for ax, (_, name) in zip(row_axes, measures, strict=True):
            ax.set_title(f"{label}: {name}" if label else name, fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xlabel(key, fontsize=8)
        ax.set_xticks(xs, [f"{x:g}" for x in xs])
    handles = [Line2D([], [], color=MOVEMENT_COLOURS.get(v, FALLBACK[i % len(FALLBACK)]), marker="o",
                      markersize=3, label=_label(v) or "all") for i, v in enumerate(lines)]
    handles += [Line2D([], [], color="black", linestyle=style, label="correct" if outcome == "correct" else
                       "no consensus") for outcome, style in OUTCOME_STYLES]
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False, fontsize=8,
               title="lines: medians over replicates; bands: interquartile range", title_fontsize=7)
    suptitle(fig, f"{title}: against {key}")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=150)
    return buf.getvalue()


def _quartiles(values: list[float]) -> tuple[float, float, float]:
    if not values:
        return (math.nan,) * 3
    q1, med, q3 = np.percentile(values, [25, 50, 75])
    return float(q1), float(med), float(q3)


def _draw_line(row_axes, by_x: dict[float, list[dict]], xs: list[float], colour: str) -> None:
    """One movement's line in every panel of a row."""
    times = [_quartiles([t for t in (_float(r.get("consensus_step")) for r in group if r.get("outcome") == "correct")
                         if t is not None]) for group in (by_x[x] for x in xs)]
    ax = row_axes[0]
    ax.plot(xs, [m for _, m, _ in times], marker="o", markersize=3, color=colour)
    ax.fill_between(xs, [q for q, _, _ in times], [q for _, _, q in times], color=colour, alpha=0.15, linewidth=0)
    ax = row_axes[1]
    n = [len(by_x[x]) for x in xs]
    for outcome, style in OUTCOME_STYLES:
        share = [sum(r["outcome"] == outcome for r in by_x[x]) / k if k else math.nan
                 for x, k in zip(xs, n, strict=True)]
        ax.plot(xs, share, linestyle=style, marker="o", markersize=3, color=colour)
    ax.set_ylim(-0.05, 1.05)
    for ax, (column, _) in zip(row_axes[2:], DIAGNOSTIC_PANELS, strict=True):
        medians = [_quartiles([v for v in (_float(r.get(column)) for r in by_x[x]) if v is not None])[1] for x in xs]
        ax.plot(xs, medians, marker="o", markersize=3, color=colour)


def plot_trend(results_dir: str | Path, key: str, out: str | Path | None = None, title: str | None = None) -> Path:
    """Write the figure of a results folder against ``key``; return its path.

    ``out=None`` writes ``DIR/against-KEY.png``. Bad input raises :class:`UsageError`
    before anything is written.
    """
    results_dir = Path(results_dir)
    rows, manifest = _read(results_dir)
    path = results_dir / f"against-{key}.png" if out is None else Path(out)
    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise UsageError(f"--out {path}: choose a .png, .pdf or .svg file name")
    if not path.parent.is_dir():
        raise UsageError(f"--out {path}: folder {path.parent} does not exist")
    image = trend_figure(rows, key, _title(rows, manifest, results_dir, title), path.suffix.lower().lstrip("."))
    write_atomic(path, image)
    return path


__all__ = ["plot_trend", "trend_figure"]
