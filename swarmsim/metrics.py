"""What a tuning study optimises: per-cell statistics of a trial's rows, and the objectives over cells.

Metrics of one cell (its replicates' rows):

- ``median_steps``: median time to consensus over the correct replicates; a cell with
  no correct replicate counts as its ``run.max_steps``.
- ``correct_fraction``: correct replicates over all replicates.
- ``speedup``: the baseline cell's ``median_steps`` over this cell's. The baseline is
  named by keys (``baseline: {planner.movement: rb}``) and matched on every other cell key.
- ``module:function``: a user's metric, called with the trial's rows as a pandas
  DataFrame (one row per replicate, the cell keys as columns) and returning a number.

An objective aggregates a metric over its cells (``cells:`` filters the grid; baseline
cells are left out of a metric that has a baseline) by ``min``, ``median`` or ``mean``.
A constraint bounds a metric: ``at_least``/``at_most`` a number (of the aggregate), or
``at_least: baseline`` with a ``margin``: every cell's metric at least its baseline
cell's minus the margin. Its value is <= 0 when it holds (Optuna's convention).
"""

from __future__ import annotations

import importlib
import math
import statistics
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from swarmsim.errors import ScenarioError
from swarmsim.outcomes import OUTCOMES, count_outcomes

AGGREGATES: dict[str, Callable[[Sequence[float]], float]] = {
    "min": min, "median": statistics.median, "mean": statistics.fmean}
BUILTIN_METRICS = ("median_steps", "correct_fraction", "speedup")
DIRECTIONS = ("maximize", "minimize")
_OBJECTIVE_KEYS = ("maximize", "minimize", "aggregate", "cells", "baseline")
_CONSTRAINT_KEYS = ("metric", "aggregate", "cells", "baseline", "at_least", "at_most", "margin")


@dataclass(frozen=True)
class CellStats:
    """One cell's replicates summarised: outcome counts, median time, correct fraction."""

    n: int
    counts: dict[str, int]
    median_steps: float
    correct_fraction: float

    def as_dict(self) -> dict[str, Any]:
        return {"n": self.n, **self.counts, "median_steps": self.median_steps,
                "correct_fraction": self.correct_fraction}


def cell_stats(rows: Sequence[Mapping], max_steps: int) -> CellStats:
    """Summarise one cell's rows; no correct replicate means ``median_steps = max_steps``."""
    counts = count_outcomes(rows)
    times = [float(r["consensus_step"]) for r in rows
             if r.get("outcome") == "correct" and r.get("consensus_step") is not None]
    median = statistics.median(times) if times else float(max_steps)
    fraction = counts["correct"] / len(rows) if rows else 0.0
    return CellStats(len(rows), {o: counts[o] for o in OUTCOMES}, float(median), fraction)


def _load_function(where: str, name: str, folder: str | None = None) -> Callable:
    module, _, attr = name.partition(":")
    if folder is not None and folder not in sys.path:
        sys.path.insert(0, folder)  # a metric module beside the study file is found
    try:
        fn = getattr(importlib.import_module(module), attr)
    except Exception as exc:  # ImportError, AttributeError, or the module's own failure
        raise ScenarioError(f"{where}: metric {name!r}: cannot load it ({type(exc).__name__}: {exc})") from None
    if not callable(fn):
        raise ScenarioError(f"{where}: metric {name!r}: not a function")
    return fn


def _matches(cell: Mapping, selector: Mapping[str, Any]) -> bool:
    return all(cell.get(k) == v for k, v in selector.items())


@dataclass(frozen=True)
class Objective:
    """One objective (or constraint) of a study: a metric aggregated over cells."""

    metric: str
    direction: str | None  # None for a constraint
    aggregate: str = "median"
    cells: dict[str, list] = field(default_factory=dict)
    baseline: dict[str, Any] | None = None
    at_least: float | str | None = None
    at_most: float | str | None = None
    margin: float = 0.0
    function: Callable | None = field(default=None, compare=False, repr=False)

    @property
    def name(self) -> str:
        """The column name of its value in trials.csv, e.g. ``speedup_min``."""
        if self.function is not None:
            return self.metric.replace(":", ".")
        return f"{self.metric}_{self.aggregate}"

    @property
    def sign(self) -> float:
        """+1 where larger is better."""
        return 1.0 if self.direction == "maximize" else -1.0

    @classmethod
    def parse(cls, where: str, spec: Any, grid_keys: Sequence[str], constraint: bool = False,
              folder: str | None = None) -> Objective:
        """Validate one entry of ``objectives`` (or ``constraints``); ``folder``: the study file's."""
        allowed = _CONSTRAINT_KEYS if constraint else _OBJECTIVE_KEYS
        if not isinstance(spec, Mapping):
            shape = "{metric: M, at_least: X}" if constraint else "{maximize: METRIC} or {minimize: METRIC}"
            raise ScenarioError(f"{where}: expected {shape}, got {spec!r}")
        for k in spec:
            if k not in allowed:
                raise ScenarioError(f"{where}: {k}: unknown key; it takes {', '.join(allowed)}")
        if constraint:
            metric, direction = spec.get("metric"), None
            bounds = [k for k in ("at_least", "at_most") if k in spec]
            if len(bounds) != 1:
                raise ScenarioError(f"{where}: give exactly one of at_least or at_most")
        else:
            given = [d for d in DIRECTIONS if d in spec]
            if len(given) != 1:
                raise ScenarioError(f"{where}: give exactly one of maximize: METRIC or minimize: METRIC")
            direction = given[0]
            metric = spec[direction]
        if not isinstance(metric, str) or not (metric in BUILTIN_METRICS or ":" in metric):
            raise ScenarioError(f"{where}: unknown metric {metric!r}; choose one of "
                                f"{', '.join(BUILTIN_METRICS)} or module:function")
        function = _load_function(where, metric, folder) if ":" in metric else None
        aggregate = spec.get("aggregate", "median")
        if aggregate not in AGGREGATES:
            raise ScenarioError(f"{where}: aggregate {aggregate!r}: choose one of {', '.join(AGGREGATES)}")
        cells = spec.get("cells") or {}
        baseline = spec.get("baseline")
        for what, sel in (("cells", cells), ("baseline", baseline or {})):
            if not isinstance(sel, Mapping):
                raise ScenarioError(f"{where}: {what}: expected a mapping of cell keys")
            for k in sel:
                if k not in grid_keys:
                    raise ScenarioError(f"{where}: {what}: {k} is not a key of the study's cells "
                                        f"({', '.join(grid_keys) or 'none'})")
        cells = {k: v if isinstance(v, list) else [v] for k, v in cells.items()}
        relative = constraint and "baseline" in (spec.get("at_least"), spec.get("at_most"))
        if (metric == "speedup" or relative) and not baseline:
            raise ScenarioError(f"{where}: {'speedup' if metric == 'speedup' else 'a bound of baseline'} needs "
                                "baseline: {KEY: VALUE} naming the baseline cells")
        bound: dict[str, Any] = {}
        for k in ("at_least", "at_most"):
            if k in spec:
                v = spec[k]
                if v != "baseline" and (isinstance(v, bool) or not isinstance(v, int | float)):
                    raise ScenarioError(f"{where}: {k}: expected a number or 'baseline', got {v!r}")
                bound[k] = v if v == "baseline" else float(v)
        margin = spec.get("margin", 0.0)
        if isinstance(margin, bool) or not isinstance(margin, int | float) or margin < 0:
            raise ScenarioError(f"{where}: margin: expected a number >= 0, got {margin!r}")
        return cls(metric, direction, aggregate, cells, dict(baseline) if baseline else None,
                   bound.get("at_least"), bound.get("at_most"), float(margin), function)

    def selected(self, grid: Sequence[Mapping]) -> list[int]:
        """Indices of the cells it aggregates (baseline cells left out where it has a baseline)."""
        out = []
        for i, cell in enumerate(grid):
            if any(cell.get(k) not in v for k, v in self.cells.items()):
                continue
            if self.baseline and _matches(cell, self.baseline):
                continue
            out.append(i)
        return out

    def baseline_of(self, grid: Sequence[Mapping], index: int) -> int | None:
        """The baseline cell matched to cell ``index`` on every other cell key."""
        want = {**grid[index], **(self.baseline or {})}
        for j, cell in enumerate(grid):
            if dict(cell) == want:
                return j
        return None

    def _per_cell(self, grid: Sequence[Mapping], stats: Sequence[CellStats]) -> dict[int, float]:
        values = {}
        for i in self.selected(grid):
            s = stats[i]
            if self.metric == "speedup":
                values[i] = stats[self.baseline_of(grid, i)].median_steps / max(s.median_steps, 1.0)
            else:
                values[i] = getattr(s, self.metric)
        return values

    def value(self, grid: Sequence[Mapping], stats: Sequence[CellStats], frame: Callable[[], Any]) -> float:
        """The objective's value (or the constraint's, <= 0 when it holds)."""
        if self.function is not None:
            data = frame()
            keep = self.selected(grid)
            if "cell" in data:
                data = data[data["cell"].isin(keep)]
            result = float(self.function(data))
            if self.direction is None:
                return self._bound(result)
            return result
        per_cell = self._per_cell(grid, stats)
        if self.direction is not None:
            return float(AGGREGATES[self.aggregate](list(per_cell.values())))
        if "baseline" in (self.at_least, self.at_most):
            gaps = []
            for i, v in per_cell.items():
                b = getattr(stats[self.baseline_of(grid, i)], self.metric)
                gaps.append(b - self.margin - v if self.at_least == "baseline" else v - b - self.margin)
            return float(max(gaps))
        return self._bound(float(AGGREGATES[self.aggregate](list(per_cell.values()))))

    def _bound(self, value: float) -> float:
        if self.at_least is not None:
            return float(self.at_least) - value
        return value - float(self.at_most)


def check_baseline(where: str, objective: Objective, grid: Sequence[Mapping]) -> None:
    """A baseline must match some cell, and every cell it is compared with must have one."""
    selected = objective.selected(grid)
    if not selected:
        raise ScenarioError(f"{where}: its cells match no cell of the study")
    if not objective.baseline:
        return
    if not any(_matches(c, objective.baseline) for c in grid):
        shown = ", ".join(f"{k}={v}" for k, v in objective.baseline.items())
        raise ScenarioError(f"{where}: baseline {shown} matches no cell of the study")
    for i in selected:
        if objective.baseline_of(grid, i) is None:
            shown = ", ".join(f"{k}={v}" for k, v in grid[i].items())
            raise ScenarioError(f"{where}: cell ({shown}) has no baseline cell")


def finite(value: float) -> bool:
    """Whether a metric's value can be told to the sampler."""
    return value is not None and math.isfinite(value)


__all__ = ["AGGREGATES", "BUILTIN_METRICS", "CellStats", "Objective", "cell_stats", "check_baseline", "finite"]
