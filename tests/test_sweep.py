"""swarmsim sweep: sweep-file validation, grids, variants, the paper's sweep files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from swarmsim.cli import main
from swarmsim.errors import ScenarioError, UsageError
from swarmsim.overrides import override_text, parse_override
from swarmsim.results import read_results_csv
from swarmsim.rng import replicate_seed
from swarmsim.row import run_once
from swarmsim.scenario import load_scenario
from swarmsim.sweep import load_sweep, run_sweep, sweep_cells, sweep_plan

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper"


@pytest.fixture
def folder(tmp_path, write_tiny) -> Path:
    (tmp_path / "scenarios").mkdir()
    write_tiny(tmp_path / "scenarios")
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


def test_a_list_valued_key_takes_a_list_in_set_axes_variants_and_the_set_option(folder):
    sweep = load_sweep(write_sweep(folder, {
        "scenario": "../scenarios/tiny.yaml", "replicates": 1,
        "set": {"dynamics.kind": "drift", "dynamics.velocity": [0.05, 0.0]},
        "axes": {"comms.layout": ["continuous", "distributed"]}}))
    plan = sweep_plan(sweep)
    assert [c.scenario["dynamics"]["velocity"] for c in plan.cells] == [[0.05, 0.0]] * 2
    assert plan.cells[0].overrides[:2] == ("dynamics.kind=drift", "dynamics.velocity=[0.05, 0.0]")
    axes = load_sweep(write_sweep(folder, {
        "scenario": "../scenarios/tiny.yaml", "replicates": 1, "set": {"dynamics.kind": "drift"},
        "axes": {"dynamics.velocity": [[0.05, 0.0], [0.0, 0.1]]}}))
    plan = sweep_plan(axes)
    assert [c.columns["dynamics.velocity"] for c in plan.cells] == [[0.05, 0.0], [0.0, 0.1]]
    variants = load_sweep(write_sweep(folder, {
        "scenario": "../scenarios/tiny.yaml", "replicates": 1, "set": {"dynamics.kind": "drift"},
        "variants": {"dynamics.velocity": [[0.0, 0.1]]}}))
    assert [label for label, _ in sweep_cells(variants)] == ["baseline", "dynamics.velocity=[0.0, 0.1]"]
    command_line = sweep_plan(load_sweep(write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1})),
                              overrides=["dynamics.kind=drift", "dynamics.velocity=[0.0, 0.2]"])
    assert command_line.cells[0].scenario["dynamics"]["velocity"] == [0.0, 0.2]
    assert command_line.manifest["command_line_overrides"] == ["dynamics.kind=drift", "dynamics.velocity=[0.0, 0.2]"]


@pytest.mark.parametrize(("section", "message"), [
    ({"set": {"arena.size": [16, 16]}}, "set.arena.size: expected a single value, got [16, 16]"),
    ({"axes": {"arena.size": [[16]]}}, "axes.arena.size: values must be scalars, got [16]"),
    ({"set": {"dynamics.kind": "drift", "dynamics.velocity": [0.05]}},
     "set: dynamics.velocity: expected [vx, vy] (cells per step), got [0.05]"),
])
def test_a_list_for_a_single_value_key_is_refused_in_a_sweep(folder, section, message):
    with pytest.raises(ScenarioError) as info:
        sweep_plan(load_sweep(write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1, **section})))
    assert str(info.value).endswith(message) and "\n" not in str(info.value)


def test_sweep_set_option_refuses_a_list_for_a_single_value_key(folder):
    sweep = load_sweep(write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1}))
    with pytest.raises(ScenarioError, match=r"^--set arena.size: value must be a single scalar, got '\[16\]'$"):
        sweep_plan(sweep, overrides=["arena.size=[16]"])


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


EXPECTED = {  # name: (replicates, cells, values); the paper's experiments (docs/reproduction.md)
    "fig2": (20, 18, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dc", "dmmd", "mfdm"},
                  "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                  "features.fill_ratio": {0.65}}),
    "fig3": (20, 6, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dc"},
                 "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                 "features.fill_ratio": {0.65}}),
    "fig4a": (20, 9, {"comms.layout": {"uniform"}, "decision.strategy": {"dc", "dmmd", "mfdm"},
                  "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.0},
                  "features.fill_ratio": {0.65}}),
    "fig4b": (20, 18, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dc", "dmmd", "mfdm"},
                   "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                   "features.fill_ratio": {0.53}}),
    "ablation": (10, 120, {"comms.layout": {"continuous", "distributed"}, "decision.strategy": {"dmmd", "mfdm"},
                      "planner.movement": {"rb", "cag", "caco"}, "comms.denied_ratio": {0.5},
                      "features.fill_ratio": {0.65}}),
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_paper_sweep_files(name):
    replicates, cells, values = EXPECTED[name]
    sweep = load_sweep(PAPER / f"{name}.yaml")
    assert sweep.replicates == replicates
    plan = sweep_plan(sweep)
    assert len(plan.cells) == cells
    for key, expected in values.items():
        got = {c.scenario[key.split(".")[0]][key.split(".")[1]] for c in plan.cells}
        assert got == expected, key
    for cell in plan.cells:  # everything else at the defaults
        assert cell.scenario["arena"]["size"] == 64 and cell.scenario["swarm"]["count"] == 36
        assert cell.scenario["run"]["max_steps"] == 9000


def test_ablation_covers_each_alternative_against_the_default():
    sweep = load_sweep(PAPER / "ablation.yaml")
    plan = sweep_plan(sweep)
    variants = {c.columns["variant"] for c in plan.cells}
    assert variants == {"baseline", "radio.empty_observation=skip", "planner.explore_reward=certainty",
                        "mfdm.vote=belief", "dmmd.tie=one", "planner.include_centre=true",
                        "swarm.initial_phase=zero", "radio.loss_model=both", "robot.max_speed=0.25",
                        "robot.max_speed=1.0"}
    assert len(plan.cells) == 10 * 2 * 2 * 3
    base = next(c for c in plan.cells if c.columns["variant"] == "baseline").scenario
    assert (base["radio"]["empty_observation"], base["planner"]["explore_reward"], base["mfdm"]["vote"],
            base["planner"]["include_centre"], base["swarm"]["initial_phase"], base["dmmd"]["tie"],
            base["radio"]["loss_model"], base["robot"]["max_speed"]) == (
        "zero", "uncertainty", "estimate", False, "random", "keep", "sender", 0.5)


def test_readings_sweep_is_the_two_by_two_factorial_on_figure_twos_seeds():
    plan = sweep_plan(load_sweep(PAPER / "readings.yaml"))
    fig2 = sweep_plan(load_sweep(PAPER / "fig2.yaml"))
    assert plan.root_seed == fig2.root_seed
    readings = {(c.scenario["radio"]["empty_observation"], c.scenario["planner"]["explore_reward"])
                for c in plan.cells}
    assert readings == {("zero", "uncertainty"), ("zero", "certainty"), ("skip", "uncertainty"),
                        ("skip", "certainty")}
    assert {c.scenario["planner"]["movement"] for c in plan.cells} == {"cag", "caco"}
    assert len(plan.cells) == 4 * 2 * 3 * 2


PRINTED = ["radio.empty_observation=skip", "planner.explore_reward=certainty", "mfdm.vote=belief"]


def test_sweep_set_applies_on_top_of_the_file_and_is_recorded(folder):
    sweep = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1, "seed": 3,
                                 "set": {"swarm.count": 5},
                                 "axes": {"planner.movement": ["rb", "cag"]}})
    out = folder / "out"
    assert run_sweep(sweep, out, workers=1, progress=False,
                     overrides=[*PRINTED, "swarm.count=4"]) == 0
    rows = read_results_csv(out / "results.csv")
    # --set wins over the file's set (swarm.count 4, not 5), and its keys are columns
    assert [(r["planner.movement"], r["swarm.count"], r["radio.empty_observation"],
             r["planner.explore_reward"], r["mfdm.vote"]) for r in rows] == [
        ("rb", "4", "skip", "certainty", "belief"), ("cag", "4", "skip", "certainty", "belief")]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["command_line_overrides"] == [*PRINTED, "swarm.count=4"]
    assert manifest["cells"][1]["overrides"] == ["swarm.count=4", *sorted(PRINTED), "planner.movement=cag"]
    assert {c["columns"]["radio.empty_observation"] for c in manifest["cells"]} == {"skip"}
    # each row reproduces with `swarmsim run BASE --set ... --seed 3 --replicate 0`
    scenario = load_scenario(folder / "scenarios" / "tiny.yaml", ["swarm.count=4", *PRINTED, "planner.movement=cag"])
    row, _ = run_once(scenario, replicate_seed(3, 0), replicate=0)
    assert row["trajectory_hash"] == rows[1]["trajectory_hash"]
    # the same --set options in another order resume (nothing to run); other ones are refused
    assert run_sweep(sweep, out, workers=1, progress=False,
                     overrides=["swarm.count=4", *reversed(PRINTED)]) == 0
    for other in ([], PRINTED, [*PRINTED[:2], "swarm.count=4"]):
        with pytest.raises(UsageError, match="different set of --set options"):
            run_sweep(sweep, out, workers=1, progress=False, overrides=other)
    assert len(read_results_csv(out / "results.csv")) == 2


@pytest.mark.parametrize(("option", "message"), [
    ("planner.movement=caco", r"--set planner.movement: is an axis of s.yaml"),
    ("dmmd.tie=one", r"--set dmmd.tie: is a variant of s.yaml"),
    ("run.seed=4", r"run.seed cannot be swept or set"),
    ("radio.empty_observation=nan", r"--set: radio.empty_observation: .*'zero' or 'skip'"),
    ("radio.empty_obsrvation=zero", r"did you mean 'radio.empty_observation'"),
    ("radio", r"expected KEY=VALUE"),
])
def test_sweep_set_bad_input_is_one_line_and_writes_nothing(folder, option, message):
    sweep = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1,
                                 "axes": {"planner.movement": ["rb", "cag"]},
                                 "variants": {"dmmd.tie": ["one"]}})
    out = folder / "out"
    with pytest.raises(ScenarioError, match=message):
        run_sweep(sweep, out, workers=1, progress=False, overrides=[option])
    assert not out.exists()


def test_sweep_set_on_the_command_line(folder, capsys):
    sweep = write_sweep(folder, {"scenario": "../scenarios/tiny.yaml", "replicates": 1,
                                 "axes": {"planner.movement": ["rb"]}})
    out = folder / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-progress",
                 "--set", "radio.empty_observation=skip"]) == 0
    assert [r["radio.empty_observation"] for r in read_results_csv(out / "results.csv")] == ["skip"]
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-progress",
                 "--set", "planner.movement=cag"]) == 2
    assert "error: --set planner.movement: is an axis" in capsys.readouterr().err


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


def test_a_scenario_given_to_sweep_says_to_use_run_or_batch(folder, capsys):
    scenario = folder / "scenarios" / "tiny.yaml"
    assert main(["sweep", str(scenario), "--out", str(folder / "out")]) == 2
    err = capsys.readouterr().err
    assert err == (f"error: {scenario}: this is a scenario, not a sweep file: use swarmsim run {scenario}, "
                   f"or swarmsim batch {scenario} --replicates N --out DIR\n")
    assert not (folder / "out").exists()
