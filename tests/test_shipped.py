"""Scenarios from anywhere (swarmsim/shipped.py): the shipped scenarios and sweeps by name from
any folder, a path as before, ``swarmsim scenarios``, one-line errors for a name that is neither."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import swarmsim
from swarmsim.errors import ScenarioError
from swarmsim.shipped import locate, shipped_files, shipped_listing
from swarmsim.sweep import load_sweep, sweep_plan

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "scenarios"
SHORT = ["--set", "run.max_steps=30", "--set", "planner.movement=rb", "--seed", "4", "--json"]


def test_every_file_of_the_scenarios_folder_is_shipped_under_its_name():
    expected = {p.relative_to(FOLDER).with_suffix("").as_posix() for p in FOLDER.rglob("*.yaml")}
    listed = {f.name: f for f in shipped_files()}
    assert set(listed) == expected
    assert listed["continuous"].kind == "scenario" and listed["dynamic/drift"].kind == "scenario"
    assert listed["paper/fig2"].kind == "sweep" and listed["dynamic/study-continuous"].kind == "sweep"
    assert listed["tune/caco"].kind == "study" and listed["tune/paper"].kind == "study"
    for f in listed.values():
        assert f.path.read_bytes() == (FOLDER / f"{f.name}.yaml").read_bytes()
        assert f.description and "\n" not in f.description and not f.description.startswith("#")


def test_descriptions_come_from_the_leading_comment_or_the_description_key():
    listed = {f.name: f.description for f in shipped_files()}
    assert listed["distributed"] == "Many small 4x4 communication-denied patches covering half of the arena (r_c = 0.5)."
    assert listed["uniform"].endswith("the setting of Ebert et al. (paper fig. 4a).")  # "al." ends no sentence
    assert listed["continuous"].endswith("36 robots.")  # the first sentence only
    assert listed["paper/fig2"] == "Figure 2: r_c = 0.5, r_f = 0.65"


def test_a_name_loads_the_shipped_file_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert swarmsim.load_scenario("continuous") == swarmsim.load_scenario(FOLDER / "continuous.yaml")
    assert swarmsim.load_scenario("continuous.yaml") == swarmsim.load_scenario("continuous")
    with_set = swarmsim.load_scenario("dynamic/drift", ["swarm.count=7"])
    assert with_set.swarm.count == 7 and with_set.dynamics.kind == "drift"
    schedule = swarmsim.load_scenario("dynamic/schedule")  # its maps resolve beside the shipped file
    assert schedule.dynamics.schedule and all(Path(name).is_file() for _, name in schedule.dynamics.schedule)


def test_a_path_that_exists_wins_over_a_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "continuous").write_text("swarm: {count: 6}\n")
    assert swarmsim.load_scenario("continuous").swarm.count == 6
    assert locate("continuous") == Path("continuous")


def test_a_shipped_sweep_resolves_its_base_scenario_beside_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sweep = load_sweep("paper/fig2")
    assert sweep.scenario == (FOLDER / "continuous.yaml").resolve()
    assert len(sweep_plan(sweep).cells) == 18


def test_a_shipped_study_loads_by_name(tmp_path, monkeypatch):
    from swarmsim.study import load_study

    monkeypatch.chdir(tmp_path)
    assert load_study("tune/caco").scenario == (FOLDER / "distributed.yaml").resolve()


def test_neither_a_file_nor_a_name_is_one_line_listing_the_names_of_its_kind(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as scenario_error:
        swarmsim.load_scenario("contnuous")
    message = str(scenario_error.value)
    assert message.startswith("contnuous: no such file, and no shipped scenario of that name (shipped: continuous, ")
    assert "dynamic/drift" in message and "paper/fig2" not in message and "\n" not in message
    with pytest.raises(ScenarioError, match=r"^fig2: no such file, and no shipped sweep .*paper/fig2"):
        load_sweep("fig2")


def test_cli_runs_a_name_from_any_folder_as_the_path_from_the_clone(tmp_path, cli):
    by_name = cli("run", "continuous", *SHORT, cwd=tmp_path)
    by_path = cli("run", "scenarios/continuous.yaml", *SHORT, cwd=ROOT)
    assert by_name.returncode == 0 and by_path.returncode == 0, by_name.stderr + by_path.stderr
    assert json.loads(by_name.stdout)["trajectory_hash"] == json.loads(by_path.stdout)["trajectory_hash"]


def test_cli_unknown_name_exit_2_one_line(tmp_path, cli):
    proc = cli("batch", "nowhere", "--replicates", "1", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.splitlines() == [f"error: nowhere: no such file, and no shipped scenario of that name "
                                        f"(shipped: {', '.join(f.name for f in shipped_files() if f.kind == 'scenario')}; "
                                        f"swarmsim scenarios describes them)"]
    assert not (tmp_path / "out").exists()


def test_cli_scenarios_lists_every_shipped_name_once(tmp_path, cli):
    proc = cli("scenarios", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == shipped_listing() + "\n"
    rows = [line.split()[0] for line in proc.stdout.splitlines() if line.startswith("  ")]
    assert rows == [f.name for kind in ("scenario", "sweep", "study") for f in shipped_files() if f.kind == kind]
    assert all(len(line) <= 120 for line in proc.stdout.splitlines()[:-1])
