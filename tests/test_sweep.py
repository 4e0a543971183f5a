"""swarmsim sweep: sweep-file validation, grids, variants, the paper's sweep files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from swarmsim.batch import read_results_csv
from swarmsim.cli import main
from swarmsim.errors import ScenarioError, UsageError
from swarmsim.rng import replicate_seed
from swarmsim.runner import run_once
from swarmsim.scenario import load_scenario, parse_override
from swarmsim.sweep import load_sweep, override_text, run_sweep, sweep_cells, sweep_plan

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper"
TINY = """\
arena: {size: 16}
swarm: {count: 6}
run: {max_steps: 300}
planner: {movement: rb}
"""


@pytest.fixture
def folder(tmp_path) -> Path:
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "tiny.yaml").write_text(TINY)
    (tmp_path / "sweeps").mkdir()
    return tmp_path


def write_sweep(folder: Path, doc: dict, name: str = "s.yaml") -> Path:
    path = folder / "sweeps" / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_two_cell_sweep(folder):
    sweep = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 2, "seed": 7,
                                 "set": {"swarm.count": 5},
                                 "axes": {"planner.movement": ["rb", "caco"]}})
    out = folder / "out"
    assert run_sweep(sweep, out, workers=2, progress=False) == 0
    rows = read_results_csv(out / "results.csv")
    assert [(r["cell"], r["replicate"], r["planner.movement"], r["swarm.count"]) for r in rows] == [
        ("0", "0", "rb", "5"), ("0", "1", "rb", "5"), ("1", "0", "caco", "5"), ("1", "1", "caco", "5")]
    # each row reproduces with `swarmsim run BASE --set ... --seed 7 --replicate i`
    scenario = load_scenario(folder / "scenarios" / "tiny.yaml", ["swarm.count=5", "planner.movement=caco"])
    row, _ = run_once(scenario, replicate_seed(7, 1), replicate=1)
    assert row["trajectory_hash"] == rows[3]["trajectory_hash"]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "sweep" and manifest["root_seed"] == 7 and len(manifest["cells"]) == 2
    assert manifest["cells"][1]["overrides"] == ["swarm.count=5", "planner.movement=caco"]
    # resuming a finished sweep runs nothing; a changed grid is refused
    assert run_sweep(sweep, out, workers=1, progress=False) == 0
    changed = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 2, "seed": 7,
                                   "set": {"swarm.count": 5},
                                   "axes": {"planner.movement": ["rb", "cag"]}})
    with pytest.raises(UsageError, match="different sweep grid"):
        run_sweep(changed, out, workers=1, progress=False)


def test_variants_are_one_at_a_time_against_the_baseline(folder):
    sweep = load_sweep(write_sweep(folder, {
        "scenario": "../scenarios/tiny.yaml", "replicates": 1,
        "axes": {"comms.layout": ["continuous", "distributed"]},
        "variants": {"dmmd.tie": ["one"], "robot.max_speed": [0.25, 1.0]}}))
    cells = sweep_cells(sweep)
    assert [label for label, _ in cells] == ["baseline"] * 2 + ["dmmd.tie=one"] * 2 + \
        ["robot.max_speed=0.25"] * 2 + ["robot.max_speed=1.0"] * 2
    assert cells[5][1] == {"robot.max_speed": 0.25, "comms.layout": "distributed"}
    plan = sweep_plan(sweep)
    assert plan.columns[-4:] == ["variant", "comms.layout", "dmmd.tie", "robot.max_speed"]
    assert plan.cells[0].columns == {"variant": "baseline", "comms.layout": "continuous",
                                     "dmmd.tie": "keep", "robot.max_speed": 0.5}
    no_base = load_sweep(write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1,
                                              "baseline": False, "variants": {"dmmd.tie": ["one"]}}))
    assert [label for label, _ in sweep_cells(no_base)] == ["dmmd.tie=one"]


@pytest.mark.parametrize(("doc", "message"), [
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 1, "axis": {}}, "axis: unknown key (did you mean 'axes'?)"),
    ({"scenario": "../scenarios/tiny.yaml"}, "missing required key 'replicates'"),
    ({"scenario": "../scenarios/nope.yaml", "replicates": 1}, "no such file"),
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 0}, "replicates: expected an integer >= 1"),
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 1, "axes": {"planner.movement": "rb"}},
     "expected a non-empty list"),
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 1, "axes": {"planner.movement": ["rb", "rb"]}},
     "listed twice"),
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 1, "axes": {"movement": ["rb"]}}, "SECTION.NAME"),
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 1, "set": {"run.seed": 3}}, "top-level 'seed'"),
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 1, "set": {"planner.movement": "rb"},
      "axes": {"planner.movement": ["cag"]}}, "both set and axes"),
    ({"scenario": "../scenarios/tiny.yaml", "replicates": 1, "baseline": False}, "needs some variants"),
])
def test_sweep_files_are_validated_strictly(folder, doc, message):
    with pytest.raises(ScenarioError) as info:
        load_sweep(write_sweep(folder, doc))
    assert message in str(info.value) and "\n" not in str(info.value)


def test_every_cell_is_validated_before_anything_runs(folder, capsys):
    sweep = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1,
                                 "axes": {"planner.movement": ["rb", "cagg"]}})
    out = folder / "out"
    assert main(["sweep", str(sweep), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cell 1 (planner.movement=cagg)" in err and "did you mean 'cag'" in err
    assert not out.exists()
    typo = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1,
                                "axes": {"planner.movment": ["rb"]}})
    assert main(["sweep", str(typo), "--out", str(out)]) == 2
    assert "did you mean 'planner.movement'" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("value", ["dmmd", True, False, 0.5, 1e-5, 16, "1.0", "yes", 0.1 + 0.2])
def test_override_text_round_trips(value):
    parts, parsed = parse_override(override_text("a.b", value))
    assert parts == ["a", "b"] and parsed == value and type(parsed) is type(value)


EXPECTED = {  # SPEC section 9
    "fig2": (18, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dc", "dmmd", "mfdm"},
                  "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                  "features.fill_ratio": {0.65}}),
    "fig3": (6, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dc"},
                 "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                 "features.fill_ratio": {0.65}}),
    "fig4a": (9, {"comms.layout": {"uniform"}, "decision.strategy": {"dc", "dmmd", "mfdm"},
                  "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.0},
                  "features.fill_ratio": {0.65}}),
    "fig4b": (18, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dc", "dmmd", "mfdm"},
                   "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                   "features.fill_ratio": {0.53}}),
    "ablation": (48, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dmmd"},
                      "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                      "features.fill_ratio": {0.65}}),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_paper_sweep_files(name):
    cells, values = EXPECTED[name]
    sweep = load_sweep(PAPER / f"{name}.yaml")
    assert sweep.replicates == 20
    plan = sweep_plan(sweep)
    assert len(plan.cells) == cells
    for key, expected in values.items():
        got = {c.scenario[key.split(".")[0]][key.split(".")[1]] for c in plan.cells}
        assert got == expected, key
    for cell in plan.cells:  # everything else at the SPEC defaults of section 1
        assert cell.scenario["arena"]["size"] == 64 and cell.scenario["swarm"]["count"] == 36
        assert cell.scenario["run"]["max_steps"] == 9000


def test_ablation_covers_each_alternative_against_the_default():
    sweep = load_sweep(PAPER / "ablation.yaml")
    plan = sweep_plan(sweep)
    variants = {c.columns["variant"] for c in plan.cells}
    assert variants == {"baseline", "planner.explore_reward=uncertainty", "planner.include_centre=true",
                        "swarm.initial_phase=zero", "dmmd.tie=one", "radio.loss_model=both",
                        "robot.max_speed=0.25", "robot.max_speed=1.0"}
    base = next(c for c in plan.cells if c.columns["variant"] == "baseline").scenario
    assert (base["planner"]["explore_reward"], base["planner"]["include_centre"], base["swarm"]["initial_phase"],
            base["dmmd"]["tie"], base["radio"]["loss_model"], base["robot"]["max_speed"]) == (
        "certainty", False, "random", "keep", "sender", 0.5)


def test_sweep_replicates_override_and_cli(folder, capsys):
    sweep = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 5,
                                 "axes": {"swarm.count": [4, 6]}})
    out = folder / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--replicates", "1", "--workers", "1",
                 "--no-progress"]) == 0
    assert "2/2 replicates" in capsys.readouterr().out
    rows = read_results_csv(out / "results.csv")
    assert [(r["cell"], r["swarm.count"]) for r in rows] == [("0", "4"), ("1", "6")]
    # the base scenario's own run.seed is the default root seed
    assert {r["seed"] for r in rows} == {"0"}
