"""No text of a ``swarmsim plot`` figure is clipped: every text artist lies inside its figure.

Every figure the command makes (swarmsim/plots.py's consensus and estimates figures of a
batch and of a sweep, swarmsim/trends.py's figure against a swept key, swarmsim/tuneplots.py's
history, Pareto front and importances) is drawn, and each visible text's window extent
(matplotlib's own measure of the rendered text) must lie inside the figure's bbox.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text
from test_plots import fake_sweep
from test_trends import fake_patch_sweep

from swarmsim.files import write_atomic
from swarmsim.plots import plot_results
from swarmsim.results import FORMAT, results_csv
from swarmsim.row import ROW_FIELDS
from swarmsim.trends import plot_trend
from swarmsim.tuneio import import_optuna
from swarmsim.tuneplots import history_figure, importances_figure, pareto_figure

SLACK = 1.0  # pixels: rounding of the extents


def clipped_texts(fig) -> list[str]:
    """The texts drawn on ``fig`` that reach outside its bbox (as it is saved without
    ``bbox_inches``): each text the drawing draws, measured as it is drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    drawn: list[Text] = []
    original = Text.draw

    def draw(self, renderer):  # the texts drawn, not every one the figure holds (ticks off the axis)
        if self.get_visible() and self.get_text().strip():
            drawn.append(self)
        return original(self, renderer)

    Text.draw = draw
    try:
        canvas.draw()
    finally:
        Text.draw = original
    renderer, box = canvas.get_renderer(), fig.bbox
    out = []
    for text in drawn:
        ext = text.get_window_extent(renderer)
        if (ext.x0 < box.x0 - SLACK or ext.x1 > box.x1 + SLACK or ext.y0 < box.y0 - SLACK
                or ext.y1 > box.y1 + SLACK):
            out.append(f"{text.get_text()!r} at x {ext.x0:.0f}..{ext.x1:.0f}, y {ext.y0:.0f}..{ext.y1:.0f} "
                       f"in a {box.width:.0f}x{box.height:.0f} figure")
    return out


@pytest.fixture
def saved_figures(monkeypatch):
    """The figures saved while the test runs, each checked as it is saved."""
    seen: list[tuple[int, list[str]]] = []
    original = Figure.savefig

    def spy(self, *args, **kwargs):
        seen.append((len(seen), clipped_texts(self)))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    return seen


def fake_batch(folder: Path, description: str | None = None) -> Path:
    """A batch folder of made-up rows (one panel: the narrowest figure)."""
    rows = {}
    for rep, outcome in enumerate(("correct", "correct", "incorrect", "none")):
        row = {k: None for k in ROW_FIELDS}
        row.update(replicate=rep, seed=3, outcome=outcome, true_fill_ratio=0.65, mean_estimate=0.6 + 0.01 * rep,
                   estimate_error=0.02 * rep, consensus_step=None if outcome == "none" else 500 + 50 * rep)
        rows[(0, rep)] = row
    folder.mkdir(parents=True)
    write_atomic(folder / "results.csv", results_csv(rows, list(ROW_FIELDS)))
    manifest = {"format": FORMAT, "kind": "batch", "scenario": {
        "comms": {"denied_ratio": 0.5, "layout": "continuous"}, "features": {"fill_ratio": 0.65}}}
    if description:
        manifest["description"] = description
    write_atomic(folder / "manifest.json", json.dumps(manifest))
    return folder


@pytest.mark.parametrize("title", [None, "continuous layout, DC with random walk, the default scenario"])
def test_batch_figures_keep_their_text_inside(tmp_path, saved_figures, title):
    plot_results(fake_batch(tmp_path / "a-batch-folder-with-a-long-name"), tmp_path / "b.png", title)
    assert len(saved_figures) == 2
    assert [c for _, c in saved_figures] == [[], []]


def test_sweep_figures_keep_their_text_inside(tmp_path, saved_figures):
    plot_results(fake_sweep(tmp_path / "fig2", variants=True), tmp_path / "s.png")
    assert len(saved_figures) == 2
    assert [c for _, c in saved_figures] == [[], []]


def test_trend_figure_keeps_its_text_inside(tmp_path, saved_figures):
    plot_trend(fake_patch_sweep(tmp_path / "patches"), "comms.patch_size", tmp_path / "t.png")
    assert [c for _, c in saved_figures] == [[]]


def _fake_study():
    optuna = import_optuna()
    study = optuna.create_study(directions=["maximize", "maximize"])
    dists = {"robot.max_speed": optuna.distributions.FloatDistribution(0.3, 1.0),
             "planner.samples": optuna.distributions.IntDistribution(2, 6)}
    for i in range(8):
        study.add_trial(optuna.trial.create_trial(
            params={"robot.max_speed": 0.3 + 0.08 * i, "planner.samples": 2 + i % 5}, distributions=dists,
            values=[1.0 + 0.1 * i, 1.0 - 0.05 * ((i * 3) % 8)]))
    objectives = [SimpleNamespace(name="speedup_min", sign=1), SimpleNamespace(name="correct_fraction_mean", sign=1)]
    spec = SimpleNamespace(path=Path("a-study-with-a-long-file-name.yaml"), objectives=objectives,
                           search={"robot.max_speed": None, "planner.samples": None})
    return spec, study


def test_tune_figures_keep_their_text_inside():
    spec, study = _fake_study()
    values = [{"robot.max_speed": 0.7, "planner.samples": 0.3}, {"robot.max_speed": 0.4, "planner.samples": 0.6}]
    for fig in (history_figure(spec, study), pareto_figure(spec, study), importances_figure(spec, values)):
        assert clipped_texts(fig) == []


def test_the_check_sees_a_clipped_title():
    fig = Figure(figsize=(3, 2))
    fig.suptitle("a title far too long for a figure three inches wide, clipped at both edges")
    assert len(clipped_texts(fig)) == 1
