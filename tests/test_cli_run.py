"""``swarmsim run`` (docs/model.md): --json, --trace, --set, --seed, --replicate, exit codes."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from swarmsim import Simulation, load_scenario, make_simulation
from swarmsim.cli import main
from swarmsim.outcomes import TRACE_COLUMNS
from swarmsim.rng import replicate_seed

REPO = Path(__file__).resolve().parents[1]
SCENARIO = str(REPO / "scenarios" / "uniform.yaml")
SHORT = ["--set", "run.max_steps=40", "--set", "planner.movement=rb"]
JSON_KEYS = {"seed", "outcome", "consensus_step", "consensus_belief", "steps_run", "estimate_error", "wall_s", "trajectory_hash"}


def in_process_hash(overrides, seed) -> str:
    sim = make_simulation(load_scenario(SCENARIO, overrides), seed=seed)
    sim.run()
    return sim.trajectory_hash


def run_json(capsys, *args) -> dict:
    assert main(["run", SCENARIO, *args, "--json"]) == 0
    out = capsys.readouterr().out
    assert len(out.splitlines()) == 1
    return json.loads(out)


def test_json_and_trace_through_a_subprocess(tmp_path, cli):
    trace = tmp_path / "trace.csv"
    proc = cli("run", SCENARIO, *SHORT, "--seed", "3", "--json", "--trace", str(trace))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 1  # exactly one JSON object, nothing else on stdout
    row = json.loads(lines[0])
    assert isinstance(row, dict) and JSON_KEYS <= set(row)
    assert row["seed"] == 3
    assert row["steps_run"] == 40 and row["outcome"] == "none"
    assert row["consensus_step"] is None and row["consensus_belief"] is None
    assert isinstance(row["estimate_error"], float) and row["wall_s"] >= 0
    assert re.fullmatch("[0-9a-f]{64}", row["trajectory_hash"])  # sha256, hex
    assert row["trajectory_hash"] == in_process_hash(SHORT[1::2], 3)
    with trace.open(newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == TRACE_COLUMNS
    assert len(rows) == 1 + 40
    assert [int(r[0]) for r in rows[1:]] == list(range(1, 41))


def test_json_reports_a_consensus(capsys):
    # r_c = 0, DC, seed 10 reaches the correct consensus; the JSON agrees with the in-process run
    args = ("--set", "decision.strategy=dc", "--set", "planner.movement=rb", "--seed", "10")
    row = run_json(capsys, *args)
    sc = load_scenario(SCENARIO, ["decision.strategy=dc", "planner.movement=rb"])
    expected = Simulation(sc, seed=10).run()
    assert expected.outcome == "correct" and expected.consensus_belief == 1
    assert (row["outcome"], row["consensus_step"], row["consensus_belief"], row["steps_run"]) == (
        "correct", expected.consensus_step, 1, expected.consensus_step)
    assert row["correct"] is True
    assert row["trajectory_hash"] == expected.trajectory_hash


def test_set_overrides_change_the_run(capsys):
    base = run_json(capsys, *SHORT, "--seed", "1")
    other = run_json(capsys, *SHORT, "--set", "radio.range=1.0", "--set", "decision.strategy=dc", "--seed", "1")
    assert base["trajectory_hash"] != other["trajectory_hash"]
    assert other["trajectory_hash"] == in_process_hash(["run.max_steps=40", "planner.movement=rb", "radio.range=1.0", "decision.strategy=dc"], 1)
    longer = run_json(capsys, "--set", "run.max_steps=15", "--set", "planner.movement=rb", "--seed", "1")
    assert longer["steps_run"] == 15


def test_seed_option_and_scenario_seed(capsys):
    a = run_json(capsys, *SHORT, "--seed", "2")
    b = run_json(capsys, *SHORT, "--set", "run.seed=2")
    assert a["trajectory_hash"] == b["trajectory_hash"] and b["seed"] == 2
    assert a["trajectory_hash"] != run_json(capsys, *SHORT, "--seed", "4")["trajectory_hash"]


def test_replicate_reproduces_a_batch_replicate(capsys):
    row = run_json(capsys, *SHORT, "--seed", "5", "--replicate", "2")
    assert row["seed"] == 5 and row["replicate"] == 2
    assert row["trajectory_hash"] == in_process_hash(SHORT[1::2], replicate_seed(5, 2))
    plain = run_json(capsys, *SHORT, "--seed", "5")
    assert plain["trajectory_hash"] != row["trajectory_hash"] and plain["replicate"] is None


def test_human_output_is_one_line(capsys):
    assert main(["run", SCENARIO, *SHORT, "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert len(out.splitlines()) == 1
    assert out.startswith("none: ") and "hash " in out


def test_trace_in_process(tmp_path, capsys):
    trace = tmp_path / "t.csv"
    assert main(["run", SCENARIO, *SHORT, "--trace", str(trace)]) == 0
    capsys.readouterr()
    with trace.open(newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert tuple(reader.fieldnames) == TRACE_COLUMNS
    assert len(rows) == 40
    for r in rows:
        assert 0.0 <= float(r["fraction_one"]) <= 1.0
        assert int(r["messages_delivered"]) >= 0


@pytest.mark.parametrize(
    "argv",
    [
        ["--seed", "-3"],
        ["--seed", "x"],
        ["--replicate", "-1"],
        ["--set", "nonsense"],
        ["--set", "arena.size=2.5"],
        ["--set", "comms.layout=distributed", "--set", "comms.patch_size=65"],
        ["--bogus"],
    ],
)
def test_bad_arguments_exit_2_with_one_line(capsys, argv):
    assert main(["run", SCENARIO, *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.splitlines()) == 1 and captured.err.startswith("error: ")


def test_trace_into_a_missing_folder_is_bad_input(tmp_path, cli):
    proc = cli("run", SCENARIO, *SHORT, "--trace", str(tmp_path / "nope" / "t.csv"))
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr
    assert "does not exist" in proc.stderr


def test_a_sweep_file_given_as_a_scenario_says_use_sweep(capsys):
    sweep = str(REPO / "scenarios" / "paper" / "fig2.yaml")
    for command in ("run", "serve", "check"):
        assert main([command, sweep]) == 2
        err = capsys.readouterr().err
        assert err.splitlines() == [f"error: {sweep}: this is a sweep file, not a scenario: "
                                    f"use swarmsim sweep {sweep} --out DIR"]


@pytest.mark.parametrize("command", ["batch", "sweep"])
@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_replicates_below_one_get_one_message(capsys, tmp_path, command, value):
    target = SCENARIO if command == "batch" else str(REPO / "scenarios" / "paper" / "fig2.yaml")
    shown = value if value != "two" else "'two'"
    assert main([command, target, "--replicates", value, "--out", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == (f"error: swarmsim {command}: argument --replicates: "
                                       f"expected a positive integer, got {shown}\n")
    assert not (tmp_path / "out").exists()


def test_progress_bar_shows_elapsed_and_rate_but_no_eta(monkeypatch):
    """A run usually stops at consensus long before run.max_steps: a percentage or an ETA would be false."""
    import io

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    err = Terminal()
    monkeypatch.setattr("sys.stderr", err)
    assert main(["run", SCENARIO, "--set", "run.max_steps=250", "--set", "planner.movement=rb"]) == 0
    shown = [line for line in err.getvalue().replace("\r", "\n").splitlines() if line.strip()]
    assert shown and all("steps (at most 250) [" in line and "steps/s]" in line for line in shown), shown
    assert not any("<" in line or "%" in line for line in shown), shown


def test_an_empty_scenario_says_which_defaults_it_runs(tmp_path, capsys):
    """An empty file is valid, but it runs the model's defaults (DC, RB), not the shipped scenarios'."""
    from swarmsim import Scenario

    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing set\n")
    assert main(["run", str(empty), "--json", "--set", "run.max_steps=3", "--set", "swarm.count=4"]) == 0
    captured = capsys.readouterr()
    json.loads(captured.out)  # stdout is still one JSON object
    defaults = Scenario()
    assert defaults.decision.strategy == "dc" and defaults.planner.movement == "rb"
    assert captured.err.startswith(f"note: {empty} sets no keys, so it runs the model's defaults and its "
                                   "overrides (decision.strategy=dc, planner.movement=rb, ")
    assert len(captured.err.splitlines()) == 1
    assert main(["run", SCENARIO, *SHORT, "--json"]) == 0
    assert "note:" not in capsys.readouterr().err
