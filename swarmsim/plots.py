"""Paper-style figures from a batch or sweep results folder (``swarmsim plot``).

Two figures, drawn with matplotlib's Agg canvas (no display, no pyplot state):

- **time to consensus**: box plots of ``consensus_step`` over the *correct*
  replicates, one panel per strategy (or per variant, or per any other swept
  value), one group per movement, the layouts side by side (continuous blue,
  distributed red, as in the paper), with the number of incorrect and
  no-consensus (and failed) replicates written above each box;
- **estimates**: box plots of the swarm's mean estimate of the feature-1 ratio
  (every finished replicate), the same grouping, with the ground truth as a
  black dotted line and the median ``estimate_error`` above each box (paper fig. 3).

Grouping is read from the rows: the layout is the hue when ``comms.layout``
varies, the movement is the x axis when ``planner.movement`` varies, and every
other varying column makes panels. A plain batch gives a single box.
"""

from __future__ import annotations

import io
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarmsim.errors import UsageError
from swarmsim.files import write_atomic
from swarmsim.layouts import LAYOUTS
from swarmsim.outcomes import count_outcomes
from swarmsim.overrides import get_dotted
from swarmsim.planners import PLANNERS
from swarmsim.results import MANIFEST, RESULTS, read_results_csv
from swarmsim.row import ROW_FIELDS
from swarmsim.strategies import STRATEGIES
from swarmsim.summary import summarise, summary_csv, summary_markdown

# The registries give the conventional order (registration order), labels and colours.
_REGISTRIES = {"decision.strategy": STRATEGIES, "planner.movement": PLANNERS, "comms.layout": LAYOUTS}
ORDER = {key: list(registry) for key, registry in _REGISTRIES.items()}
LABELS = {name: entry.label for registry in _REGISTRIES.values() for name, entry in registry.items()}
COLOURS = {name: layout.colour for name, layout in LAYOUTS.items()}
FALLBACK_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:grey")
FORMATS = (".png", ".pdf", ".svg")


def _label(value: str) -> str:
    return LABELS.get(value, value)


def _float(text: Any) -> float | None:
    if text is None or text == "":
        return None
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _ordered(key: str, values: Sequence[str]) -> list[str]:
    """Distinct values in the conventional order for known keys, else in first-seen order."""
    seen = list(dict.fromkeys(values))
    known = ORDER.get(key)
    if known:
        return sorted(seen, key=lambda v: (known.index(v) if v in known else len(known), seen.index(v)))
    return seen


def _read(results_dir: Path) -> tuple[list[dict], dict]:
    if not results_dir.is_dir():
        raise UsageError(f"{results_dir}: no such results folder")
    path = results_dir / RESULTS
    if not path.is_file():
        raise UsageError(f"{results_dir}: no {RESULTS} (not a swarmsim batch or sweep folder?)")
    try:
        rows = read_results_csv(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise UsageError(f"{path}: cannot read ({exc})") from None
    if not rows:
        raise UsageError(f"{path}: no finished replicates yet")
    if "outcome" not in rows[0]:
        raise UsageError(f"{path}: not a swarmsim results table (no 'outcome' column)")
    manifest: dict = {}
    mpath = results_dir / MANIFEST
    if mpath.is_file():
        try:
            manifest = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            manifest = {}
    return rows, manifest if isinstance(manifest, dict) else {}


def _grouping(rows: list[dict]) -> tuple[str | None, str | None, list[str]]:
    """(hue key, x key, panel keys) from the columns whose values vary."""
    factors = [c for c in rows[0] if c not in ROW_FIELDS and c != "cell"]
    varying = [c for c in factors if len({r[c] for r in rows}) > 1]
    hue = "comms.layout" if "comms.layout" in varying else None
    x = "planner.movement" if "planner.movement" in varying else None
    rest = [c for c in varying if c not in (hue, x)]
    if "variant" in rest:  # the variant's own keys are implied by it
        by_variant: dict[str, set] = {}
        implied = []
        for c in rest:
            if c == "variant":
                continue
            by_variant = {}
            for r in rows:
                by_variant.setdefault(r["variant"], set()).add(r[c])
            if all(len(v) == 1 for v in by_variant.values()):
                implied.append(c)
        rest = ["variant", *(c for c in rest if c != "variant" and c not in implied)]
    if x is None and rest:
        x = rest.pop()
    return hue, x, rest


def _title(rows: list[dict], manifest: dict, results_dir: Path, title: str | None = None) -> str:
    """``title`` (default: the sweep's description or the folder name) with r_c, r_f and the
    replicate count, leaving out what the title already says."""
    title = title or manifest.get("description") or results_dir.name
    scenario = manifest.get("scenario") or {}
    bits = []
    for key, name in (("comms.denied_ratio", "r_c"), ("features.fill_ratio", "r_f")):
        values = {r[key] for r in rows} if key in rows[0] else set()
        if len(values) == 1:
            bits.append(f"{name} = {values.pop()}")
        elif not values and get_dotted(scenario, key) is not None:
            bits.append(f"{name} = {get_dotted(scenario, key)}")
    bits = [b for b in bits if b not in title]
    n = len({r.get("replicate") for r in rows})
    bits.append(f"{n} replicates")
    return f"{title} ({', '.join(bits)})"


class _FigureGrid:
    """Where every group of rows goes: panels, x positions and hue offsets."""

    def __init__(self, rows: list[dict], manifest: dict):
        self.hue, self.x, self.panel_keys = _grouping(rows)
        scenario = manifest.get("scenario") or {}
        self.default_hue = str(get_dotted(scenario, "comms.layout") or "")
        self.panels = list(dict.fromkeys(self.panel_of(r) for r in rows))
        if len(self.panel_keys) == 1:
            order = _ordered(self.panel_keys[0], [p[0] for p in self.panels])
            self.panels = [(v,) for v in order]
        self.xs = _ordered(self.x, [r[self.x] for r in rows]) if self.x else [""]
        self.hues = _ordered(self.hue, [r[self.hue] for r in rows]) if self.hue else [self.default_hue]
        self.default_x = str(get_dotted(scenario, "planner.movement") or "")
        self.default_panel = str(get_dotted(scenario, "decision.strategy") or "")

    def panel_of(self, row: dict) -> tuple:
        return tuple(row[k] for k in self.panel_keys)

    def key_of(self, row: dict) -> tuple:
        return (self.panel_of(row), row[self.x] if self.x else "", row[self.hue] if self.hue else self.default_hue)

    def panel_title(self, panel: tuple) -> str:
        return " / ".join(_label(v) for v in panel)

    def colour(self, hue: str, i: int) -> str:
        return COLOURS.get(hue, FALLBACK_COLOURS[i % len(FALLBACK_COLOURS)])

    def positions(self) -> tuple[dict[tuple[str, str], float], float]:
        n = len(self.hues)
        width = 0.8 / n
        pos = {}
        for xi, xv in enumerate(self.xs):
            for hi, hv in enumerate(self.hues):
                pos[(xv, hv)] = xi + (hi - (n - 1) / 2) * width
        return pos, width * 0.85


def _figure(grid: _FigureGrid):
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # matplotlib only to draw a figure
    from matplotlib.figure import Figure

    n = max(1, len(grid.panels))
    ncols = min(n, 4)
    nrows = math.ceil(n / ncols)
    width = max(3.2, 0.55 * len(grid.xs) * len(grid.hues) + 1.4)
    if ncols == 1:
        width = max(width, 5.0)
    fig = Figure(figsize=(width * ncols, 3.6 * nrows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharey=True, squeeze=False)
    flat = [ax for row in axes for ax in row]
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def suptitle(fig, title: str, fontsize: float = 10) -> None:
    """``fig``'s title, broken into lines at spaces so that each fits the figure's width (a
    one-panel figure is narrower than the title of a long description)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    measure, prop = TextToPath().get_text_width_height_descent, FontProperties(size=fontsize)
    limit = 0.95 * fig.get_figwidth() * 72  # points
    lines, line = [], ""
    for word in re.split(r"(?<!=) (?!=)", title):  # "r_c = 0.5" stays on one line
        longer = f"{line} {word}" if line else word
        if line and measure(longer, prop, ismath=False)[0] > limit:
            lines.append(line)
            longer = word
        line = longer
    fig.suptitle("\n".join([*lines, line]), fontsize=fontsize)


def _legend(fig, grid: _FigureGrid, note: str) -> None:
    from matplotlib.patches import Patch

    handles = []
    if grid.hue or grid.default_hue:
        handles = [Patch(facecolor=grid.colour(h, i), alpha=0.6, label=_label(h) or "all")
                   for i, h in enumerate(grid.hues)]
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles) + 1, frameon=False,
                   title=note, title_fontsize=7, fontsize=8)
    else:
        fig.text(0.5, 0.005, note, ha="center", va="bottom", fontsize=7)


def _draw(grid: _FigureGrid, rows: list[dict], value_of, annotate, ylabel: str, title: str, note: str,
          fmt: str = "png", truth_of=None) -> bytes:
    fig, axes = _figure(grid)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(grid.key_of(r), []).append(r)
    pos, width = grid.positions()
    for ax, panel in zip(axes, grid.panels, strict=True):
        for hi, hv in enumerate(grid.hues):
            for xv in grid.xs:
                group = groups.get((panel, xv, hv), [])
                if not group:
                    continue
                p = pos[(xv, hv)]
                values = [v for v in (value_of(r) for r in group) if v is not None]
                colour = grid.colour(hv, hi)
                if values:
                    box = ax.boxplot(values, positions=[p], widths=width, patch_artist=True,
                                     manage_ticks=False, showfliers=True,
                                     flierprops={"marker": ".", "markersize": 3, "markeredgecolor": colour},
                                     medianprops={"color": "black", "linewidth": 1.2})
                    for patch in box["boxes"]:
                        patch.set_facecolor(colour)
                        patch.set_alpha(0.6)
                if truth_of is not None:
                    truths = [t for t in (truth_of(r) for r in group) if t is not None]
                    if truths:
                        t = sorted(truths)[len(truths) // 2]
                        ax.plot([p - width / 2 - 0.02, p + width / 2 + 0.02], [t, t], color="black",
                                linestyle=":", linewidth=1.4, zorder=5)
                ax.text(p, 1.0, annotate(group, values), transform=ax.get_xaxis_transform(),
                        ha="center", va="bottom", fontsize=6, linespacing=1.0, clip_on=False)
        ax.set_xticks(range(len(grid.xs)), [_label(x or grid.default_x) for x in grid.xs])
        ax.set_xlim(-0.6, len(grid.xs) - 0.4)
        if grid.panel_keys:
            ax.set_title(grid.panel_title(panel), fontsize=9, pad=22)
        else:
            ax.set_title(_label(grid.default_panel) or " ", fontsize=9, pad=22)
        ax.grid(axis="y", alpha=0.3)
    for i, ax in enumerate(axes):
        if i % 4 == 0:
            ax.set_ylabel(ylabel)
    suptitle(fig, title)
    _legend(fig, grid, note)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=150)
    return buf.getvalue()


def consensus_figure(rows: list[dict], manifest: dict, title: str, fmt: str = "png") -> bytes:
    """Box plots of time to consensus over the correct replicates, as image bytes."""
    grid = _FigureGrid(rows, manifest)

    def value(r):
        return _float(r.get("consensus_step")) if r.get("outcome") == "correct" else None

    def annotate(group, values):
        c = count_outcomes(group)
        text = f"{c['incorrect']} inc\n{c['none']} none"
        if c["error"]:
            text += f"\n{c['error']} err"
        return text

    return _draw(grid, rows, value, annotate, "time to consensus (timesteps)", f"{title}: time to consensus",
                   "boxes: correct replicates; above each box: incorrect and no-consensus replicates", fmt)


def estimates_figure(rows: list[dict], manifest: dict, title: str, fmt: str = "png") -> bytes:
    """Box plots of the swarm's mean estimate against the ground truth (dotted), as image bytes."""
    grid = _FigureGrid(rows, manifest)

    def value(r):
        return _float(r.get("mean_estimate")) if r.get("outcome") != "error" else None

    def annotate(group, values):
        errors = sorted(e for e in (_float(r.get("estimate_error")) for r in group) if e is not None)
        return f"err {errors[len(errors) // 2]:.2f}" if errors else ""

    return _draw(grid, rows, value, annotate, "mean estimate of the feature-1 ratio",
                 f"{title}: estimates of the feature-1 ratio",
                   "dotted: ground truth; above each box: median relative estimate error", fmt,
                   truth_of=lambda r: _float(r.get("true_fill_ratio")))


def _outputs(results_dir: Path, out: str | Path | None) -> tuple[Path, Path, Path]:
    if out is None:
        return results_dir / "consensus.png", results_dir / "estimates.png", results_dir / "summary.md"
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise UsageError(f"--out {out}: choose a .png, .pdf or .svg file name")
    if out.is_dir():
        raise UsageError(f"--out {out}: is a folder; give a file name such as {out / 'figure.png'}")
    if not out.parent.is_dir():
        raise UsageError(f"--out {out}: folder {out.parent} does not exist")
    return out, out.with_name(f"{out.stem}-estimates{out.suffix}"), out.with_name(f"{out.stem}-summary.md")


def plot_results(results_dir: str | Path, out: str | Path | None = None, title: str | None = None) -> list[Path]:
    """Write the time-to-consensus and estimate figures of a results folder; return their paths.

    ``out=None`` writes ``DIR/consensus.png``, ``DIR/estimates.png`` and the per-cell
    table ``DIR/summary.md`` (with ``summary.csv``); ``out=FILE`` writes FILE,
    ``FILE-estimates`` and ``FILE-summary.md``/``.csv`` beside it (.png, .pdf or .svg).
    ``title`` replaces the sweep's description at the head of the figures and the table.
    Bad input raises :class:`UsageError` before anything is written.
    """
    results_dir = Path(results_dir)
    rows, manifest = _read(results_dir)
    first, second, table = _outputs(results_dir, out)
    fmt = first.suffix.lower().lstrip(".")
    title = _title(rows, manifest, results_dir, title)
    summary = summarise(rows)
    images = [(first, consensus_figure(rows, manifest, title, fmt)),
              (second, estimates_figure(rows, manifest, title, fmt)),
              (table, f"# {title}\n\n" + summary_markdown(summary)),
              (table.with_suffix(".csv"), summary_csv(summary))]
    for path, data in images:
        write_atomic(path, data)
    return [path for path, _ in images]


__all__ = ["consensus_figure", "estimates_figure", "plot_results"]
