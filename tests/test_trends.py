"""swarmsim plot --against: figures along a numeric swept key, and its refusals."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from swarmsim.cli import main
from swarmsim.errors import UsageError
from swarmsim.files import write_atomic
from swarmsim.results import FORMAT, results_csv
from swarmsim.row import ROW_FIELDS
from swarmsim.trends import plot_trend, trend_figure

PNG = b"\x89PNG\r\n\x1a\n"
AXIS = "comms.patch_size"


def fake_patch_sweep(folder: Path, sizes=(2, 4, 8), strategies=("dc", "dmmd")) -> Path:
    """Made-up rows of a patch-size sweep (no simulation): correct runs get faster with size."""
    columns = ["cell", *ROW_FIELDS, AXIS, "decision.strategy", "planner.movement"]
    rows, cell = {}, 0
    for size in sizes:
        for strategy in strategies:
            for movement in ("rb", "cag", "caco"):
                for rep in range(4):
                    outcome = "none" if rep == 3 and movement == "cag" else "correct"
                    row = {k: None for k in columns}
                    row.update(cell=cell, replicate=rep, seed=2, outcome=outcome, true_fill_ratio=0.65,
                               consensus_step=None if outcome == "none" else 4000 // size + 10 * rep,
                               mean_neighbours_d=0.5 + 0.1 * size, denied_fraction=0.4, largest_cluster=0.2,
                               **{AXIS: size, "decision.strategy": strategy, "planner.movement": movement})
                    rows[(cell, rep)] = row
                cell += 1
    folder.mkdir(parents=True)
    write_atomic(folder / "results.csv", results_csv(rows, columns))
    write_atomic(folder / "manifest.json", json.dumps({
        "format": FORMAT, "kind": "sweep", "description": "patch sizes",
        "scenario": {"comms": {"denied_ratio": 0.5, "layout": "distributed"}, "features": {"fill_ratio": 0.65}}}))
    return folder


@pytest.mark.slow
def test_trend_figure_is_a_png_with_a_row_per_strategy(tmp_path):
    folder = fake_patch_sweep(tmp_path / "r")
    two = plot_trend(folder, AXIS)
    assert two == folder / f"against-{AXIS}.png" and two.read_bytes()[:8] == PNG
    one = fake_patch_sweep(tmp_path / "one", strategies=("dc",))
    single = plot_trend(one, AXIS, tmp_path / "one.png")
    # one row of panels against two: the second figure is taller, not wider
    h2, w2 = matplotlib.image.imread(two).shape[:2]
    h1, w1 = matplotlib.image.imread(single).shape[:2]
    assert w1 == w2 and h2 > h1 * 1.5


def test_trend_figure_draws_the_medians(tmp_path, monkeypatch):
    # the median correct time of DC + RB at patch size 4 is 4000 // 4 + 15 = 1015 (reps 0-3: +0, 10, 20, 30)
    from swarmsim.results import read_results_csv

    rows = read_results_csv(fake_patch_sweep(tmp_path / "r") / "results.csv")
    captured = {}
    import matplotlib.axes

    original = matplotlib.axes.Axes.plot

    def spy(self, xs, ys, *args, **kwargs):
        spec = self.get_subplotspec()
        captured.setdefault((spec.rowspan.start, spec.colspan.start), []).append((list(xs), list(ys)))
        return original(self, xs, ys, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", spy)
    trend_figure(rows, AXIS, "t")
    first_panel = captured[(0, 0)]  # row DC, column time to consensus; lines RB, CA-G, CA-Co
    xs, ys = first_panel[0]
    assert xs == [2.0, 4.0, 8.0]
    assert ys == pytest.approx([np.median([2000 + 10 * r for r in range(4)]), 1015, 515])
    # CA-G: its 4th replicate never converged: correct 3/4, none 1/4 (the outcomes panel)
    outcomes = captured[(0, 1)]
    assert outcomes[2] == ([2.0, 4.0, 8.0], [0.75] * 3) and outcomes[3] == ([2.0, 4.0, 8.0], [0.25] * 3)


@pytest.mark.parametrize(("key", "message"), [
    ("comms.layout", "not a column"),
    ("decision.strategy", "not all numbers"),
    ("seed", "a single value"),
])
def test_trend_refuses_a_key_that_is_no_numeric_axis(tmp_path, key, message):
    folder = fake_patch_sweep(tmp_path / "r")
    with pytest.raises(UsageError, match=message):
        plot_trend(folder, key)
    assert not list(folder.glob("against-*"))


def test_plot_against_on_the_command_line(tmp_path, capsys):
    folder = fake_patch_sweep(tmp_path / "r")
    out = tmp_path / "trend.svg"
    assert main(["plot", str(folder), "--against", AXIS, "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out) and out.read_text().lstrip().startswith("<?xml")
    assert main(["plot", str(folder), "--against", "nope"]) == 2
    assert "error: --against nope: not a column" in capsys.readouterr().err
