"""swarmsim plot: figures from sweep and batch folders, valid images, refusals."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import pytest

from swarmsim.batch import run_batch
from swarmsim.cli import main
from swarmsim.errors import UsageError
from swarmsim.files import write_atomic
from swarmsim.plots import _grouping, plot_results
from swarmsim.results import FORMAT, results_csv
from swarmsim.row import ROW_FIELDS

PNG = b"\x89PNG\r\n\x1a\n"


def fake_sweep(folder: Path, variants: bool = False) -> Path:
    """A fig2-like results folder with made-up rows (no simulation needed)."""
    columns = ["cell", *ROW_FIELDS, *(["variant"] if variants else []), "comms.layout", "decision.strategy",
               "planner.movement", "dmmd.tie"]
    rows, cell = {}, 0
    outcomes = ("correct", "correct", "incorrect", "none", "correct", "error")
    for variant in (["baseline", "dmmd.tie=one"] if variants else [None]):
        for layout in ("continuous", "distributed"):
            for strategy in ("dc", "dmmd", "mfdm"):
                for movement in ("rb", "cag", "caco"):
                    for rep, outcome in enumerate(outcomes):
                        row = {k: None for k in columns}
                        row.update(cell=cell, replicate=rep, seed=1, outcome=outcome, true_fill_ratio=0.6484,
                                   consensus_step=300 + 100 * rep + 7 * cell if outcome != "none" else None,
                                   mean_estimate=None if outcome == "error" else 0.6 + 0.01 * rep,
                                   estimate_error=None if outcome == "error" else 0.02 * rep,
                                   **{"comms.layout": layout, "decision.strategy": strategy,
                                      "planner.movement": movement,
                                      "dmmd.tie": "one" if variant == "dmmd.tie=one" else "keep"})
                        if variants:
                            row["variant"] = variant
                        rows[(cell, rep)] = row
                    cell += 1
    folder.mkdir(parents=True)
    write_atomic(folder / "results.csv", results_csv(rows, columns))
    write_atomic(folder / "manifest.json", json.dumps({
        "format": FORMAT, "kind": "sweep", "description": "fake figure",
        "scenario": {"comms": {"denied_ratio": 0.5, "layout": "continuous"}, "features": {"fill_ratio": 0.65}}}))
    return folder


def assert_png(path: Path) -> None:
    assert path.is_file()
    assert path.read_bytes()[:8] == PNG
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100


def test_sweep_figures_are_valid_pngs(tmp_path):
    folder = fake_sweep(tmp_path / "fig2")
    written = plot_results(folder, tmp_path / "fig2.png")
    assert written == [tmp_path / "fig2.png", tmp_path / "fig2-estimates.png",
                       tmp_path / "fig2-summary.md", tmp_path / "fig2-summary.csv"]
    for path in written[:2]:
        assert_png(path)
    table = written[2].read_text()
    assert table.startswith("# ") and "| n | correct | incorrect | none | error | median_steps |" in table


def test_title_names_the_figure_once(tmp_path):
    folder = fake_sweep(tmp_path / "fig2")
    default = plot_results(folder, tmp_path / "a.png")[2].read_text().splitlines()[0]
    assert default == "# fake figure (r_c = 0.5, r_f = 0.65, 6 replicates)"
    # a given title replaces the description; what it already says is not repeated
    given = plot_results(folder, tmp_path / "b.png", title="Figure 2, r_c = 0.5")[2].read_text().splitlines()[0]
    assert given == "# Figure 2, r_c = 0.5 (r_f = 0.65, 6 replicates)"


def test_default_outputs_go_into_the_folder(tmp_path):
    folder = fake_sweep(tmp_path / "fig2")
    written = plot_results(folder)
    assert written == [folder / "consensus.png", folder / "estimates.png",
                       folder / "summary.md", folder / "summary.csv"]
    for path in written[:2]:
        assert_png(path)
    assert written[3].read_text().splitlines()[0].split(",")[-1] == "median_estimate_error"


def test_grouping_follows_the_paper():
    folder_rows = []
    for layout in ("continuous", "distributed"):
        for strategy in ("dc", "dmmd"):
            for movement in ("rb", "caco"):
                folder_rows.append({"cell": "0", "outcome": "correct", "comms.layout": layout,
                                    "decision.strategy": strategy, "planner.movement": movement,
                                    "features.fill_ratio": "0.65"})
    assert _grouping(folder_rows) == ("comms.layout", "planner.movement", ["decision.strategy"])


def test_ablation_panels_per_variant(tmp_path):
    folder = fake_sweep(tmp_path / "abl", variants=True)
    from swarmsim.results import read_results_csv

    hue, x, panels = _grouping(read_results_csv(folder / "results.csv"))
    assert (hue, x) == ("comms.layout", "planner.movement")
    assert panels == ["variant", "decision.strategy"], "dmmd.tie is implied by the variant"
    for path in plot_results(folder, tmp_path / "abl.svg"):
        if path.suffix == ".svg":
            assert path.read_text().lstrip().startswith("<?xml")


def test_plot_of_a_real_batch_and_the_cli(tmp_path, capsys, write_tiny):
    scenario = write_tiny(tmp_path, max_steps=200)
    out = tmp_path / "batch"
    assert run_batch(scenario, [], 2, workers=1, root_seed=0, out_dir=out, progress=False) == 0
    capsys.readouterr()
    assert main(["plot", str(out), "--out", str(tmp_path / "b.png")]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [str(tmp_path / p) for p in ("b.png", "b-estimates.png", "b-summary.md", "b-summary.csv")]
    for path in printed[:2]:
        assert_png(Path(path))


def test_bad_input_is_refused_and_writes_nothing(tmp_path, capsys):
    with pytest.raises(UsageError, match="no such results folder"):
        plot_results(tmp_path / "nope")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(UsageError, match="no results.csv"):
        plot_results(empty)
    folder = fake_sweep(tmp_path / "fig")
    with pytest.raises(UsageError, match=r"\.png, \.pdf or \.svg"):
        plot_results(folder, tmp_path / "figure.jpeg")
    with pytest.raises(UsageError, match="does not exist"):
        plot_results(folder, tmp_path / "missing" / "f.png")
    (empty / "results.csv").write_text(",".join(ROW_FIELDS) + "\n")
    assert main(["plot", str(empty)]) == 2
    assert "no finished replicates" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "fig"]
    assert sorted(p.name for p in folder.iterdir()) == ["manifest.json", "results.csv"]
