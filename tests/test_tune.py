"""``swarmsim tune``: a tiny study end to end through the CLI, reproducibility, resume, the cache, bad input."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmsim.errors import ScenarioError
from swarmsim.executors import execute_task
from swarmsim.plan import Task
from swarmsim.runcache import RunCache, run_key
from swarmsim.scenario import load_scenario
from swarmsim.study import load_study
from swarmsim.sweep import load_sweep, sweep_plan
from swarmsim.tune import dominated

STUDY = """\
scenario: tiny.yaml
set: {{run.max_steps: 250}}
cells:
  planner.movement: [rb, cag]
search:
{search}
objectives:
  - {{maximize: speedup, baseline: {{planner.movement: rb}}, aggregate: min}}
  - {{maximize: correct_fraction, aggregate: mean}}
replicates: 2
trials: {trials}
seed: 4
race: {{block: 1, warmup: 2}}
"""
SEARCH = """\
  robot.max_speed: {low: 0.3, high: 1.0}
  planner.samples: {low: 2, high: 6}
"""


def write_study(folder: Path, write_tiny, trials: int = 3, search: str = SEARCH, text: str | None = None) -> Path:
    write_tiny(folder)
    path = folder / "study.yaml"
    path.write_text(text if text is not None else STUDY.format(search=search, trials=trials))
    return path


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_tiny_study_end_to_end_through_the_cli(tmp_path, write_tiny, cli):
    study = write_study(tmp_path, write_tiny, trials=3)
    out = tmp_path / "out"
    done = cli("tune", str(study), "--out", str(out), "--workers", "1", timeout=600)
    assert done.returncode == 0, done.stderr
    assert "3/3 trials" in done.stdout
    trials = read_csv(out / "trials.csv")
    assert [t["number"] for t in trials] == ["0", "1", "2"]
    assert {t["state"] for t in trials} <= {"COMPLETE", "PRUNED"}
    assert {"robot.max_speed", "speedup_min", "correct_fraction_mean", "median:rb", "correct:cag"} <= set(trials[0])
    best = load_sweep(out / "best.yaml")  # a loadable sweep file of the best trial
    plan = sweep_plan(best)
    assert [c.scenario["planner"]["movement"] for c in plan.cells] == ["rb", "cag"]
    assert list((out / "pareto").glob("trial-*.yaml"))
    # the same command again: nothing to do, nothing duplicated
    again = cli("tune", str(study), "--out", str(out), "--workers", "1", timeout=600)
    assert again.returncode == 0 and "ran 0 runs" in again.stdout
    assert len(read_csv(out / "trials.csv")) == 3
    # more trials continue the study
    more = cli("tune", str(study), "--out", str(out), "--workers", "1", "--trials", "4", timeout=600)
    assert more.returncode == 0 and len(read_csv(out / "trials.csv")) == 4
    drawn = cli("plot", str(out))
    assert drawn.returncode == 0, drawn.stderr
    assert {Path(p).name for p in drawn.stdout.split()} >= {"history.png", "pareto.png"}
    valid = cli("tune", "--validate", str(out), "--replicates", "2", "--workers", "1", timeout=600)
    assert valid.returncode == 0, valid.stderr
    rows = read_csv(out / "validation" / "results.csv")
    assert {r["variant"] for r in rows} >= {"defaults"}
    assert {r["seed"] for r in rows} != {"4"}  # held-out seeds
    assert "p_mannwhitney" in (out / "validation" / "report.md").read_text()
    table = read_csv(out / "validation" / "report.csv")
    defaults = {r["cell"]: r for r in table if r["configuration"] == "defaults"}
    chosen = [r for r in table if r["configuration"] != "defaults"]
    assert chosen and set(defaults) == {r["cell"] for r in chosen}
    for r in chosen:  # each trial's cell against the same cell of the defaults
        assert float(r["vs_defaults"]) == pytest.approx(float(defaults[r["cell"]]["median_steps"])
                                                        / max(float(r["median_steps"]), 1.0))
    script = Path(__file__).parents[1] / "scripts" / "tuning_report.py"
    report = subprocess.run([sys.executable, str(script), str(out)], capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr
    assert "## Pareto front" in report.stdout and "## Validation" in report.stdout


def _trials(out: Path) -> list[tuple]:
    return [(t["number"], t["state"], t["robot.max_speed"], t["planner.samples"], t["speedup_min"],
             t["correct_fraction_mean"]) for t in read_csv(out / "trials.csv")]


@pytest.mark.slow
def test_the_same_seed_gives_the_same_trials_and_values(tmp_path, write_tiny):
    from swarmsim.tune import run_tune

    study = write_study(tmp_path, write_tiny, trials=3)
    for name in ("a", "b"):
        assert run_tune(study, tmp_path / name, workers=1, progress=False) == 0
    assert _trials(tmp_path / "a") == _trials(tmp_path / "b")


def test_the_cache_reuses_an_unchanged_cell_and_its_rows_equal_a_fresh_run(tmp_path, write_tiny):
    """RB never reads planner.samples: with only that key searched, its cell runs once."""
    from swarmsim.tune import Tuner

    study_path = write_study(tmp_path, write_tiny, trials=3, search="  planner.samples: {low: 2, high: 6}\n")
    spec = load_study(study_path)
    tuner = Tuner(spec, tmp_path / "out", workers=1, progress=False)
    assert tuner.run() == 0
    # 3 trials x 2 replicates of the RB cell: 2 runs, then 4 hits (and the CA cell's repeats, if any)
    assert tuner.cache.hits >= 4
    cache = RunCache(tmp_path / "out" / "runs.db")
    scenario = load_scenario(spec.scenario, ["run.max_steps=250", "planner.movement=rb", "planner.samples=5"])
    fresh = execute_task(Task(0, 1, spec.seed, scenario.to_dict()))
    cached = cache.get(run_key(scenario.to_dict(), spec.seed, 1))
    assert cached is not None
    assert {k: v for k, v in cached.items() if k != "wall_s"} == {k: v for k, v in fresh.items() if k != "wall_s"}


def test_racing_rule_hand_computed():
    signs = [1.0, 1.0]  # both maximised
    assert dominated([1.0, 0.5], [[1.5, 0.5]], signs, 0.25)  # 50 % faster, as reliable
    assert not dominated([1.0, 0.5], [[1.2, 0.5]], signs, 0.25)  # 20 %: within the margin
    assert not dominated([1.0, 0.9], [[2.0, 0.5]], signs, 0.25)  # faster but less reliable: a trade-off
    assert dominated([2.0, 0.4], [[1.0, 1.0], [2.0, 0.6]], signs, 0.25)  # the second dominates
    assert dominated([900.0], [[500.0]], [-1.0], 0.25)  # minimised: 900 steps vs 500
    assert not dominated([600.0], [[500.0]], [-1.0], 0.25)


def _states(db: Path) -> list[str]:
    """The trials' states in an Optuna SQLite storage, read without Optuna (empty while it is created);
    a running trial counts as RUNNING once it has sampled its parameters."""
    import sqlite3

    if not db.exists():
        return []
    try:
        with contextlib.closing(sqlite3.connect(db, timeout=1)) as conn:
            sampled = {i for (i,) in conn.execute("SELECT DISTINCT trial_id FROM trial_params")}
            return [state if state != "RUNNING" or i in sampled else "ASKED"
                    for i, state in conn.execute("SELECT trial_id, state FROM trials")]
    except sqlite3.Error:
        return []


@pytest.mark.slow
def test_kill_9_mid_study_and_resume(tmp_path, write_tiny, cli):
    study = write_study(tmp_path, write_tiny, trials=5)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONHASHSEED="0")
    proc = subprocess.Popen([sys.executable, "-m", "swarmsim", "tune", str(study), "--out", str(out),
                             "--workers", "1", "--no-progress"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:  # one trial told and the next running
        states = _states(out / "study.db")
        if "RUNNING" in states and {"COMPLETE", "PRUNED"} & set(states):
            break
        time.sleep(0.1)
    assert proc.poll() is None, "the study ended before it could be killed mid-trial"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = cli("tune", str(study), "--out", str(out), "--workers", "1", timeout=600)
    assert done.returncode == 0, done.stderr
    trials = read_csv(out / "trials.csv")
    finished = [t for t in trials if t["state"] in ("COMPLETE", "PRUNED")]
    failed = [t for t in trials if t["state"] == "FAIL"]
    assert len(finished) == 5  # exactly the asked total: none lost, none counted twice
    assert len({t["number"] for t in trials}) == len(trials)
    assert failed, "the killed trial is failed on resume"
    retried = [t for t in trials if t["retry_of"]]
    assert sorted(t["retry_of"] for t in retried) == sorted(t["number"] for t in failed)
    for t in retried:  # asked again with the parameters the killed trial had been given
        old = next(f for f in failed if f["number"] == t["retry_of"])
        # A kill between two suggestions leaves the failed trial with the first parameter only;
        # the retry then draws the others anew.
        given = {key: old[key] for key in ("robot.max_speed", "planner.samples") if old[key] != ""}
        assert {key: t[key] for key in given} == given
        assert t["robot.max_speed"] != "" and t["planner.samples"] != ""


BAD = {
    "unknown search key": (SEARCH.replace("planner.samples", "planner.sampels"),
                           "search: planner.sampels: unknown scenario key (did you mean 'planner.samples'?)"),
    "set and search": ("  run.max_steps: {low: 100, high: 300}\n", "run.max_steps is both in search and in set"),
    "low >= high": ("  robot.max_speed: {low: 1.0, high: 0.5}\n", "low must be less than high"),
    "log with low <= 0": ("  comms.edge_quality: {low: 0.0, high: 0.5, log: true}\n", "log: true needs low > 0"),
    "bad choice": ("  dmmd.tie: {choices: [keep, sometimes]}\n", "search.dmmd.tie: 'sometimes'"),
    "out of the model's range": ("  robot.max_speed: {low: 0.5, high: 50.0}\n", "search.robot.max_speed: 50.0"),
    "categorical key as a range": ("  dmmd.tie: {low: 1, high: 2}\n", "dmmd.tie is not a number"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_search_is_one_line_exit_2_and_writes_nothing(case, tmp_path, write_tiny, cli):
    search, message = BAD[case]
    study = write_study(tmp_path, write_tiny, search=search)
    done = cli("tune", str(study), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and message in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


TWO = STUDY.format(search=SEARCH, trials=2)
OTHER_BAD = {
    "unknown metric": (TWO.replace("maximize: correct_fraction", "maximize: accuracy"), "unknown metric 'accuracy'"),
    "baseline matches no cell": (TWO.replace("baseline: {planner.movement: rb}", "baseline: {planner.movement: caco}"),
                                 "baseline planner.movement=caco matches no cell"),
    "baseline key not a cell key": (TWO.replace("baseline: {planner.movement: rb}", "baseline: {robot.max_speed: 1}"),
                                    "robot.max_speed is not a key of the study's cells"),
    "unknown study key": (TWO + "replicas: 3\n", "replicas: unknown key (did you mean 'replicates'?)"),
    "user metric that does not load": (TWO.replace("maximize: correct_fraction", "maximize: no_such_mod:f"),
                                       "metric 'no_such_mod:f': cannot load it"),
}


@pytest.mark.parametrize("case", sorted(OTHER_BAD))
def test_bad_study_is_one_line_exit_2(case, tmp_path, write_tiny, cli):
    text, message = OTHER_BAD[case]
    study = write_study(tmp_path, write_tiny, text=text)
    done = cli("tune", str(study), "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and message in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


def test_study_sweep_and_scenario_files_are_told_apart(tmp_path, write_tiny, cli):
    study = write_study(tmp_path, write_tiny)
    for args, message in ((("run", str(study)), "this is a study file, not a scenario: use swarmsim tune"),
                          (("sweep", str(study), "--out", str(tmp_path / "s")), "this is a study file, not a sweep"),
                          (("tune", str(Path(__file__).parents[1] / "scenarios/paper/fig2.yaml"), "--out",
                            str(tmp_path / "t")), "not a study file")):
        done = cli(*args)
        assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not (tmp_path / "s").exists() and not (tmp_path / "t").exists()


def test_a_storage_url_that_cannot_be_opened(tmp_path, write_tiny, cli):
    study = write_study(tmp_path, write_tiny)
    bad = f"sqlite:///{tmp_path}/no/such/folder/x.db"
    done = cli("tune", str(study), "--out", str(tmp_path / "out"), "--storage", bad)
    assert done.returncode == 2 and f"--storage {bad}: cannot open it" in done.stderr, done.stderr
    assert not (tmp_path / "out").exists()


def test_a_journal_file_storage_is_one_study(tmp_path, write_tiny):
    """The same command with --storage on a journal file: what several machines would share."""
    import optuna

    from swarmsim.tuneio import open_storage

    storage = open_storage(f"journal:{tmp_path / 'study.log'}", tmp_path)
    optuna.create_study(study_name="s", storage=storage).enqueue_trial({"x": 1})
    again = open_storage(str(tmp_path / "study.log"), tmp_path)
    assert len(optuna.load_study(study_name="s", storage=again).get_trials()) == 1


def test_user_metric_gets_the_trials_rows_as_a_dataframe(tmp_path, write_tiny, monkeypatch):
    module = tmp_path / "my_metrics.py"
    module.write_text("def correct_runs(rows):\n    return float((rows['outcome'] == 'correct').sum())\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    text = STUDY.format(search=SEARCH, trials=1).replace("{maximize: correct_fraction, aggregate: mean}",
                                                          "{maximize: 'my_metrics:correct_runs'}")
    spec = load_study(write_study(tmp_path, write_tiny, text=text))
    from swarmsim.tune import run_tune

    assert run_tune(spec.path, tmp_path / "out", workers=1, progress=False) == 0
    rows = read_csv(tmp_path / "out" / "trials.csv")
    counted = sum(int(rows[0][f"correct:{c}"]) for c in ("rb", "cag"))
    assert float(rows[0]["my_metrics.correct_runs"]) == counted
    manifest = json.loads((tmp_path / "out" / "study.json").read_text())
    assert manifest["kind"] == "tune"


def test_the_example_claims_metric_hand_computed():
    """examples/tuning/paper_claims.py: one cell >= 3x faster than RB and as reliable."""
    import importlib.util

    import pandas as pd

    path = Path(__file__).parents[1] / "examples" / "tuning" / "paper_claims.py"
    spec = importlib.util.spec_from_file_location("paper_claims", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)

    def rows(layout, movement, times, outcomes):
        return [{"comms.layout": layout, "decision.strategy": "dc", "planner.movement": movement, "outcome": o,
                 "consensus_step": t, "steps_run": t if t else 9000} for t, o in zip(times, outcomes, strict=True)]

    ok = ["correct", "correct"]
    data = pd.DataFrame(rows("continuous", "rb", [900, 900], ok) + rows("continuous", "cag", [300, 300], ok)
                        + rows("continuous", "caco", [400, 400], ok) + rows("distributed", "rb", [600, 600], ok)
                        + rows("distributed", "cag", [100, None], ["correct", "incorrect"])
                        + rows("distributed", "caco", [900, 900], ok))
    assert module.claims_held(data) == 1.0


def test_a_list_valued_key_in_set_and_the_set_option(tmp_path, write_tiny):
    text = STUDY.format(search=SEARCH, trials=2).replace(
        "set: {run.max_steps: 250}", "set: {run.max_steps: 250, dynamics.kind: drift, dynamics.velocity: [0.05, 0.0]}")
    study = write_study(tmp_path, write_tiny, text=text)
    assert load_study(study).fixed["dynamics.velocity"] == [0.05, 0.0]
    assert load_study(study, ["dynamics.velocity=[0.0, 0.1]"]).fixed["dynamics.velocity"] == [0.0, 0.1]
    with pytest.raises(ScenarioError, match=r"^--set arena.size: value must be a single scalar, got '\[16\]'$"):
        load_study(study, ["arena.size=[16]"])
