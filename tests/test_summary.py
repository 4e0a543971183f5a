"""Per-cell summaries and the Mann-Whitney comparison, on hand-built rows."""

import math

import pytest

from swarmsim.summary import (
    compare_reliability,
    compare_speed,
    factors,
    summarise,
    summary_csv,
    summary_markdown,
)


def row(movement, outcome, step, err=0.1, layout="continuous"):
    return {"seed": "1", "replicate": "0", "outcome": outcome, "consensus_step": "" if step is None else str(step),
            "estimate_error": str(err), "planner.movement": movement, "comms.layout": layout,
            "features.fill_ratio": "0.65"}


ROWS = [
    row("rb", "correct", 100), row("rb", "correct", 200), row("rb", "correct", 300), row("rb", "none", None),
    row("caco", "correct", 10), row("caco", "incorrect", 50), row("caco", "correct", 30),
]


def test_factors_are_the_varying_override_columns():
    assert factors(ROWS) == ["planner.movement"]  # layout and fill ratio are constant


def test_summary_counts_and_quartiles():
    rb, caco = summarise(ROWS)
    assert rb["planner.movement"] == "rb" and rb["n"] == 4
    assert (rb["correct"], rb["incorrect"], rb["none"], rb["error"]) == (3, 0, 1, 0)
    # correct times 100, 200, 300: median 200, quartiles 150 and 250 (linear interpolation)
    assert (rb["q1_steps"], rb["median_steps"], rb["q3_steps"]) == (150, 200, 250)
    assert caco["median_steps"] == 20 and caco["incorrect"] == 1  # the incorrect run's 50 is excluded
    assert caco["median_estimate_error"] == pytest.approx(0.1)


def test_a_cell_without_correct_runs_has_no_time():
    (only,) = summarise([row("cag", "none", None)], keys=["planner.movement"])
    assert math.isnan(only["median_steps"])
    assert "| cag | 1 | 0 | 0 | 1 | 0 | - |" in summary_markdown([only])


def test_csv_has_a_header_and_one_line_per_cell():
    lines = summary_csv(summarise(ROWS)).splitlines()
    assert lines[0].startswith("planner.movement,n,correct") and len(lines) == 3


def test_mann_whitney_on_separated_groups():
    # rb {100, 200, 300} vs caco {10, 30}: every caco time is smaller -> U = 6 for rb, U = 0 for caco
    res = compare_speed(ROWS, lambda r: r["planner.movement"] == "rb", lambda r: r["planner.movement"] == "caco")
    assert (res["n_a"], res["n_b"], res["median_a"], res["median_b"]) == (3, 2, 200, 20)
    assert res["u"] == 6.0
    assert res["p"] == pytest.approx(0.2)  # exact two-sided p for the most extreme of C(5,2) = 10 orderings


def test_fisher_exact_on_correct_counts():
    # rb: 3 of 4 correct, caco: 2 of 3 correct. Tables with margins (5 correct, 7 runs, 4 in rb):
    # P(k correct in rb) = C(4,k) C(3,5-k) / C(7,5) = 6/21 (k=2), 12/21 (k=3), 3/21 (k=4); the
    # observed k=3 is the most likely table, so the two-sided p sums all three: 1.
    res = compare_reliability(ROWS, lambda r: r["planner.movement"] == "rb", lambda r: r["planner.movement"] == "caco")
    assert (res["n_a"], res["n_b"], res["correct_a"], res["correct_b"]) == (4, 3, 3, 2)
    assert res["p"] == pytest.approx(1.0)
    # all correct vs none correct, 3 runs each: p = 2 / C(6,3) = 0.1
    extreme = [row("rb", "correct", 1)] * 3 + [row("cag", "none", None)] * 3
    res = compare_reliability(extreme, lambda r: r["planner.movement"] == "rb", lambda r: r["planner.movement"] == "cag")
    assert res["p"] == pytest.approx(0.1)


def test_error_rows_are_left_out_of_the_reliability_test():
    rows = [row("rb", "correct", 1), {**row("rb", "error", None), "outcome": "error"}, row("cag", "none", None)]
    res = compare_reliability(rows, lambda r: r["planner.movement"] == "rb", lambda r: r["planner.movement"] == "cag")
    assert (res["n_a"], res["correct_a"]) == (1, 1)
