"""Per-cell summaries of results and speed comparisons (the tables of docs/reproduction.md).

A *cell* is one combination of the factors that vary across the rows of a
results table (the sweep's axes). For each cell: replicate count, correct /
incorrect / none / error counts, median and interquartile range of the time to
consensus over the correct replicates, and the median estimate error.
:func:`compare_speed` runs a two-sided Mann-Whitney U test between the times to
consensus (correct replicates) of two groups of rows; :func:`compare_reliability`
runs a two-sided Fisher exact test on their counts of correct replicates.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from swarmsim.outcomes import OUTCOMES, count_outcomes
from swarmsim.row import ROW_FIELDS

NON_FACTORS = set(ROW_FIELDS) | {"cell", "variant"}
SUMMARY_COLUMNS = ("n", "correct", "incorrect", "none", "error", "median_steps", "q1_steps", "q3_steps",
                   "median_estimate_error")


def factors(rows: Sequence[dict]) -> list[str]:
    """The columns that identify a cell: overridden keys that vary across rows (plus ``variant``)."""
    if not rows:
        return []
    keys = [k for k in rows[0] if k not in NON_FACTORS]
    varying = [k for k in keys if len({r.get(k) for r in rows}) > 1]
    if "variant" in rows[0] and len({r.get("variant") for r in rows}) > 1:
        varying.insert(0, "variant")
    return varying


def _number(value) -> float | None:
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def correct_times(rows: Iterable[dict]) -> np.ndarray:
    """Times to consensus of the correct replicates."""
    times = [_number(r.get("consensus_step")) for r in rows if r.get("outcome") == "correct"]
    return np.array([t for t in times if t is not None], dtype=float)


def summarise(rows: Sequence[dict], keys: Sequence[str] | None = None) -> list[dict]:
    """One summary dict per cell, in first-seen order of the cells."""
    keys = factors(rows) if keys is None else list(keys)
    cells: dict[tuple, list[dict]] = {}
    for r in rows:
        cells.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    out = []
    for values, group in cells.items():
        times = correct_times(group)
        errors = [e for e in (_number(r.get("estimate_error")) for r in group) if e is not None]
        counted = count_outcomes(group)
        count = {o: counted[o] for o in OUTCOMES}
        q1, med, q3 = (np.percentile(times, [25, 50, 75]) if len(times) else (math.nan,) * 3)
        out.append({**dict(zip(keys, values, strict=True)), "n": len(group), **count,
                    "median_steps": float(med), "q1_steps": float(q1), "q3_steps": float(q3),
                    "median_estimate_error": float(np.median(errors)) if errors else math.nan})
    return out


def _fmt(value) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.0f}" if abs(value) >= 10 else f"{value:.3f}"
    return str(value)


def summary_markdown(summary: Sequence[dict]) -> str:
    """The summary as a Markdown table."""
    if not summary:
        return ""
    cols = list(summary[0])
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(s[c]) for c in cols) + " |" for s in summary]
    return "\n".join(lines) + "\n"


def summary_csv(summary: Sequence[dict]) -> str:
    """The summary as CSV text."""
    if not summary:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(summary[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(summary)
    return buf.getvalue()


def compare_speed(rows: Sequence[dict], a: Callable[[dict], bool], b: Callable[[dict], bool]) -> dict:
    """Mann-Whitney U (two-sided) on the correct replicates' times to consensus of groups a and b."""
    ta = correct_times(r for r in rows if a(r))
    tb = correct_times(r for r in rows if b(r))
    result = {"n_a": len(ta), "n_b": len(tb),
              "median_a": float(np.median(ta)) if len(ta) else math.nan,
              "median_b": float(np.median(tb)) if len(tb) else math.nan, "u": math.nan, "p": math.nan}
    if len(ta) and len(tb):
        # scipy.stats takes most of a second to import: only a comparison loads it
        from scipy.stats import mannwhitneyu

        test = mannwhitneyu(ta, tb, alternative="two-sided")
        result["u"], result["p"] = float(test.statistic), float(test.pvalue)
    return result


def compare_reliability(rows: Sequence[dict], a: Callable[[dict], bool], b: Callable[[dict], bool]) -> dict:
    """Fisher's exact test (two-sided) on correct vs not-correct replicates of groups a and b.

    Error rows are left out: they say nothing about the model.
    """
    ga = [r for r in rows if a(r) and r.get("outcome") != "error"]
    gb = [r for r in rows if b(r) and r.get("outcome") != "error"]
    ca = sum(r.get("outcome") == "correct" for r in ga)
    cb = sum(r.get("outcome") == "correct" for r in gb)
    result = {"n_a": len(ga), "n_b": len(gb), "correct_a": ca, "correct_b": cb, "p": math.nan}
    if ga and gb:
        from scipy.stats import fisher_exact  # as in compare_speed

        result["p"] = float(fisher_exact([[ca, len(ga) - ca], [cb, len(gb) - cb]]).pvalue)
    return result
