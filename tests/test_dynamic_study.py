"""scripts/dynamic_study.py: its statistics on rows made up here, and an analysis end to end."""

from __future__ import annotations

import csv
import importlib.util
import math
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("dynamic_study", REPO / "scripts" / "dynamic_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_holm_by_hand(study):
    # sorted 0.01, 0.02, 0.04 (+ NaN): 3 x 0.01, max(., 2 x 0.02), max(., 1 x 0.04)
    assert study.holm([0.04, 0.01, math.nan, 0.02]) == pytest.approx([0.04, 0.03, math.nan, 0.04], nan_ok=True)
    assert study.holm([0.5, 0.9]) == [1.0, 1.0]


def _results(folder: Path, layout: str, kind: str, fast_forgetting: bool) -> None:
    folder.mkdir(parents=True)
    fields = ["cell", "outcome", "consensus_step", "map_error", "variant", "dynamics.kind", "decision.strategy",
              "planner.movement", "replicate"]
    with (folder / "results.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        for k in ("static", kind):
            for s in ("dc", "dmmd"):
                for m in ("rb", "cag", "caco"):
                    for v in ("baseline", "gp.max_age=1000", "gp.time_scale=400"):
                        for i in range(6):
                            quick = fast_forgetting and v != "baseline" and k != "static"
                            writer.writerow({"cell": 0, "outcome": "correct" if i < 5 else "none",
                                             "consensus_step": (100 if quick else 1000) + i if i < 5 else "",
                                             "map_error": 0.1 if quick else 0.3, "variant": v,
                                             "dynamics.kind": k, "decision.strategy": s,
                                             "planner.movement": m, "replicate": i})


def test_forgetting_tests_see_a_made_up_difference(study, tmp_path):
    _results(tmp_path / "c", "continuous", "drift", fast_forgetting=True)
    _results(tmp_path / "d", "distributed", "redraw", fast_forgetting=False)
    rows = study.read_study({"continuous": tmp_path / "c", "distributed": tmp_path / "d"})
    tests = {t["comparison"]: t for t in study.comparisons(rows)}
    drift = tests["continuous drift, DMMD, CA-Co: max_age 1000 vs remembers"]
    assert (drift["median_steps_a"], drift["median_steps_b"]) == (102, 1002)
    assert drift["p_speed"] < 0.01 and drift["p_map_error"] < 0.01 and drift["p_correct"] == 1.0
    assert drift["p_speed_holm"] >= drift["p_speed"]
    redraw = tests["distributed redraw, DMMD, CA-Co: max_age 1000 vs remembers"]
    assert redraw["p_speed"] == 1.0 and redraw["correct_a"] == "5/6"


@pytest.mark.slow
def test_analyse_writes_every_output(study, tmp_path, monkeypatch):
    _results(tmp_path / "c", "continuous", "drift", fast_forgetting=True)
    _results(tmp_path / "d", "distributed", "redraw", fast_forgetting=False)
    out = tmp_path / "out"
    monkeypatch.setattr(sys, "argv", ["dynamic_study.py", "analyse", "--continuous", str(tmp_path / "c"),
                                      "--distributed", str(tmp_path / "d"), "--out", str(out)])
    study.main()
    names = {p.name for p in out.iterdir()}
    assert names == {"summary.md", "times.png", "outcomes.png", "map_error.png", "stats.md", "stats.csv"}
    assert (out / "times.png").read_bytes()[:4] == b"\x89PNG"
    assert "| continuous drift | dmmd | caco | gp.max_age=1000 | 6 | 5 |" in (out / "summary.md").read_text()
