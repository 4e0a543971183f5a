"""swarmsim batch: seeding, result files, resume, refusals, error rows, backends."""

from __future__ import annotations

import csv
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from swarmsim import executors
from swarmsim.batch import batch_plan, run_batch, run_plan
from swarmsim.cli import main
from swarmsim.errors import ScenarioError, UsageError
from swarmsim.executors import run_local
from swarmsim.plan import Task
from swarmsim.results import locked, read_results_csv, read_rows
from swarmsim.rng import replicate_seed
from swarmsim.row import ROW_FIELDS, run_once
from swarmsim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
def strip_wall(rows):
    """Rows without the one field that differs between identical runs."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``folder`` with its size and mtime (to prove nothing was written)."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*"))} if folder.exists() else {}


@pytest.fixture(scope="module")
def reference(tmp_path_factory, write_tiny):
    """An uninterrupted 6-replicate batch (root seed 11) of the tiny scenario, run in this process."""
    folder = tmp_path_factory.mktemp("ref")
    scenario = write_tiny(folder)
    out = folder / "out"
    assert run_batch(scenario, [], 6, workers=1, root_seed=11, out_dir=out, progress=False) == 0
    return scenario, out, read_results_csv(out / "results.csv")


# ----------------------------------------------------------------------- seeding


def test_replicates_differ_and_each_reproduces_alone(reference):
    scenario_path, out, rows = reference
    assert [int(r["replicate"]) for r in rows] == list(range(6))
    assert len({r["trajectory_hash"] for r in rows}) == 6, "replicates must differ"
    assert all(r["seed"] == "11" for r in rows)
    scenario = load_scenario(scenario_path)
    for i in (0, 4):
        row, _ = run_once(scenario, replicate_seed(11, i), replicate=i)
        assert row["trajectory_hash"] == rows[i]["trajectory_hash"]


def test_run_replicate_command_reproduces_a_batch_row(reference, cli):
    scenario_path, _, rows = reference
    proc = cli("run", str(scenario_path), "--seed", "11", "--replicate", "3", "--json")
    assert proc.returncode == 0, proc.stderr
    solo = json.loads(proc.stdout)
    assert solo["trajectory_hash"] == rows[3]["trajectory_hash"]
    assert solo["seed"] == 11 and solo["replicate"] == 3


@pytest.mark.slow
def test_pool_gives_the_same_rows_as_one_process(reference, tmp_path):
    scenario_path, _, rows = reference
    out = tmp_path / "pool"
    assert run_batch(scenario_path, [], 6, workers=2, root_seed=11, out_dir=out, progress=False) == 0
    assert strip_wall(read_results_csv(out / "results.csv")) == strip_wall(rows)


# ------------------------------------------------------------------ result files


def test_results_and_manifest_record_the_request(tiny, tmp_path):
    out = tmp_path / "out"
    code = run_batch(tiny, ["swarm.count=5", "decision.strategy=dmmd"], 2, workers=1, root_seed=3,
                     out_dir=out, progress=False)
    assert code == 0
    with open(out / "results.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == [*ROW_FIELDS, "decision.strategy", "swarm.count"]
    rows = read_results_csv(out / "results.csv")
    assert [(r["swarm.count"], r["decision.strategy"]) for r in rows] == [("5", "dmmd")] * 2
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["root_seed"] == 3 and manifest["replicates"] == 2
    assert manifest["overrides"] == ["swarm.count=5", "decision.strategy=dmmd"]
    assert manifest["scenario"]["swarm"]["count"] == 5
    assert manifest["scenario"]["gp"]["capacity"] == 100, "the full resolved scenario, defaults included"
    from swarmsim import __version__

    assert manifest["version"] == __version__
    assert sorted(p.name for p in (out / "rows").iterdir()) == ["c00000-r000000.json", "c00000-r000001.json"]
    # the order of --set options does not matter on resume
    assert run_batch(tiny, ["decision.strategy=dmmd", "swarm.count=5"], 2, workers=1, root_seed=3,
                     out_dir=out, progress=False) == 0


def test_progress_bar_shows_counts_when_forced(tiny, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SWARMSIM_PROGRESS", "always")
    assert run_batch(tiny, [], 3, workers=1, root_seed=0, out_dir=tmp_path / "o") == 0
    err = capsys.readouterr().err
    assert "3/3" in err and "none" in err and "correct" in err


def test_no_progress_bar_without_a_terminal(tiny, tmp_path, capsys):
    assert run_batch(tiny, [], 1, workers=1, root_seed=0, out_dir=tmp_path / "o") == 0
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------------------ resume


def test_resume_runs_only_missing_replicates(reference, tmp_path, monkeypatch):
    scenario_path, _, rows = reference
    out = tmp_path / "out"
    assert run_batch(scenario_path, [], 6, workers=1, root_seed=11, out_dir=out, progress=False) == 0
    (out / "rows" / "c00000-r000002.json").unlink()
    (out / "rows" / "c00000-r000005.json").unlink()
    ran = []
    real = executors.execute_task
    monkeypatch.setattr(executors, "execute_task", lambda task: ran.append(task.replicate) or real(task))
    assert run_batch(scenario_path, [], 6, workers=1, root_seed=11, out_dir=out, progress=False) == 0
    assert ran == [2, 5]
    assert strip_wall(read_results_csv(out / "results.csv")) == strip_wall(rows)
    ran.clear()
    assert run_batch(scenario_path, [], 6, workers=1, root_seed=11, out_dir=out, progress=False) == 0
    assert ran == [], "a finished batch runs nothing"


def test_more_replicates_extend_a_batch_and_fewer_are_refused(tiny, tmp_path):
    out = tmp_path / "out"
    assert run_batch(tiny, [], 2, workers=1, root_seed=5, out_dir=out, progress=False) == 0
    first = read_results_csv(out / "results.csv")
    assert run_batch(tiny, [], 3, workers=1, root_seed=5, out_dir=out, progress=False) == 0
    rows = read_results_csv(out / "results.csv")
    assert len(rows) == 3 and rows[:2] == first
    assert json.loads((out / "manifest.json").read_text())["replicates"] == 3
    with pytest.raises(UsageError, match="at least"):
        run_batch(tiny, [], 2, workers=1, root_seed=5, out_dir=out, progress=False)


def _wait_for_rows(folder: Path, n: int, proc: subprocess.Popen, timeout: float = 90) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (folder / "rows").is_dir() and len(list((folder / "rows").glob("*.json"))) >= n:
            return
        if proc.poll() is not None:
            return
        time.sleep(0.05)
    raise AssertionError("the batch made no progress")


@pytest.mark.slow
def test_resume_after_kill_9(reference, tmp_path, cli):
    scenario_path, _, rows = reference
    out = tmp_path / "out"
    args = ["batch", str(scenario_path), "--replicates", "6", "--workers", "2", "--seed", "11", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "swarmsim", *args], cwd=REPO, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for_rows(out, 2, proc)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    partial = read_results_csv(out / "results.csv")
    assert len({r["replicate"] for r in partial}) == len(partial) <= 6
    assert all(r in strip_wall(rows) for r in strip_wall(partial))
    finished = read_rows(out)  # the durable rows: results.csv may lag them by one completion
    assert {int(r["replicate"]) for r in partial} <= {rep for _, rep in finished}
    again = cli(*args)
    assert again.returncode == 0, again.stderr
    assert f"ran {6 - len(finished)} in" in again.stdout
    assert strip_wall(read_results_csv(out / "results.csv")) == strip_wall(rows)


# --------------------------------------------------------------------- refusals


def test_mismatched_resume_is_refused_and_writes_nothing(reference, tmp_path, capsys):
    scenario_path, _, _ = reference
    out = tmp_path / "out"
    assert main(["batch", str(scenario_path), "--replicates", "2", "--workers", "1", "--seed", "11",
                 "--out", str(out), "--no-progress"]) == 0
    before = snapshot(out)
    capsys.readouterr()
    assert main(["batch", str(scenario_path), "--replicates", "2", "--seed", "12", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "different seed" in err and "11" in err
    assert main(["batch", str(scenario_path), "--replicates", "2", "--seed", "11", "--out", str(out),
                 "--set", "decision.strategy=mfdm"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "decision.strategy" in err
    other = tmp_path / "other.yaml"
    other.write_text(scenario_path.read_text().replace("size: 16", "size: 18"))
    assert main(["batch", str(other), "--replicates", "2", "--seed", "11", "--out", str(out)]) == 2
    assert "arena.size" in capsys.readouterr().err
    assert snapshot(out) == before


def test_bad_input_writes_nothing(tiny, tmp_path, capsys):
    out = tmp_path / "new" / "out"
    with pytest.raises(ScenarioError):
        run_batch(tiny, ["planner.movement=nope"], 2, out_dir=out, progress=False)
    with pytest.raises(ScenarioError, match="map_file"):
        run_batch(tiny, ["comms.map_file=missing.npy"], 2, out_dir=out, progress=False)
    assert not (tmp_path / "new").exists()
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["batch", str(tiny), "--replicates", "1", "--out", str(foreign)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    afile = tmp_path / "afile"
    afile.write_text("x")
    assert main(["batch", str(tiny), "--replicates", "1", "--out", str(afile)]) == 2
    assert main(["batch", str(tmp_path / "nope.yaml"), "--replicates", "1", "--out", str(out)]) == 2
    assert not (tmp_path / "new").exists()


def test_a_folder_in_use_is_refused(tiny, tmp_path):
    out = tmp_path / "out"
    assert run_batch(tiny, [], 1, workers=1, root_seed=0, out_dir=out, progress=False) == 0
    with locked(out):
        with pytest.raises(UsageError, match="another swarmsim process"):
            run_batch(tiny, [], 2, workers=1, root_seed=0, out_dir=out, progress=False)


def test_missing_ray_is_a_clear_usage_error(tiny, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(UsageError, match=r"pip install 'swarmsim\[ray\]'"):
        run_batch(tiny, [], 1, out_dir=tmp_path / "o", backend="ray", progress=False)
    assert not (tmp_path / "o").exists()


# -------------------------------------------------------------------- error rows


def test_a_failing_replicate_is_an_error_row_and_the_batch_goes_on(tiny, tmp_path, monkeypatch, capsys):
    import swarmsim.executors

    real = swarmsim.executors.run_once

    def flaky(scenario, seed, replicate=None, **kw):
        if replicate == 1:
            raise RuntimeError("sensor\nexploded")
        return real(scenario, seed, replicate=replicate, **kw)

    monkeypatch.setattr(swarmsim.executors, "run_once", flaky)
    out = tmp_path / "out"
    assert run_batch(tiny, [], 3, workers=1, root_seed=2, out_dir=out, progress=False) == 1
    assert "1 replicates failed" in capsys.readouterr().err
    rows = read_results_csv(out / "results.csv")
    assert [r["outcome"] for r in rows][1] == "error"
    assert rows[1]["error"] == "RuntimeError: sensor exploded"
    assert rows[1]["replicate"] == "1" and rows[1]["seed"] == "2" and rows[1]["trajectory_hash"] == ""
    assert rows[0]["outcome"] != "error" and rows[2]["outcome"] != "error"
    # an error row counts as finished ...
    assert run_batch(tiny, [], 3, workers=1, root_seed=2, out_dir=out, progress=False) == 1
    # ... unless asked to retry it
    monkeypatch.setattr(swarmsim.executors, "run_once", real)
    assert run_batch(tiny, [], 3, workers=1, root_seed=2, out_dir=out, progress=False, retry_errors=True) == 0
    rows = read_results_csv(out / "results.csv")
    assert all(r["outcome"] != "error" for r in rows) and len(rows) == 3


def test_pool_workers_return_error_rows(tiny):
    good = load_scenario(tiny).to_dict()
    bad = {**good, "arena": {"size": "huge"}}
    got = {}
    run_local([Task(0, 0, 1, bad), Task(0, 1, 1, good)], 2, lambda t, row: got.setdefault(t.replicate, row))
    assert got[0]["outcome"] == "error" and "arena.size" in got[0]["error"]
    assert got[1]["outcome"] in ("correct", "incorrect", "none")


@pytest.mark.slow
def test_pool_survives_a_killed_worker(tiny):
    scenario = load_scenario(tiny).to_dict()
    tasks = [Task(0, i, 4, scenario) for i in range(6)]
    got = {}

    def on_result(task, row):
        if not got:
            victims = [p for p in multiprocessing.active_children() if p.is_alive()]
            os.kill(victims[0].pid, signal.SIGKILL)
        got[task.replicate] = row

    run_local(tasks, 2, on_result)
    assert sorted(got) == list(range(6))
    assert all(r["outcome"] != "error" for r in got.values())


# -------------------------------------------------------------------------- ray


@pytest.mark.ray
@pytest.mark.slow
def test_ray_backend_on_a_tiny_batch(reference, tmp_path, cli):
    pytest.importorskip("ray")
    scenario_path, _, rows = reference
    out = tmp_path / "ray"
    proc = cli("batch", str(scenario_path), "--replicates", "3", "--workers", "2", "--seed", "11",
               "--out", str(out), "--backend", "ray", timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert strip_wall(read_results_csv(out / "results.csv")) == strip_wall(rows[:3])


@pytest.mark.ray
def test_an_unreachable_ray_cluster_is_refused_before_writing(tiny, tmp_path):
    pytest.importorskip("ray")
    with pytest.raises(UsageError, match="cannot reach"):
        run_batch(tiny, [], 1, out_dir=tmp_path / "o", backend="ray", ray_address="127.0.0.1:1",
                  progress=False)
    assert not (tmp_path / "o").exists()


@pytest.mark.ray
@pytest.mark.slow
def test_a_ray_worker_killed_mid_task_is_retried_and_no_row_is_lost_or_doubled(reference, tmp_path):
    pytest.importorskip("ray")
    scenario_path, _, rows = reference
    marker = tmp_path / "killed"

    def die_once(task):
        row = executors.execute_task(task)
        if task.replicate == 1 and not marker.exists():
            marker.write_text(str(os.getpid()))
            os._exit(1)  # the worker dies with the row computed but not yet handed back
        return row

    out = tmp_path / "out"
    executor = executors.RayExecutor(1, execute=die_once)
    assert run_plan(batch_plan(scenario_path, [], 3, 11), out, executor=executor, progress=False) == 0
    assert marker.exists(), "the worker was not killed"
    got = read_results_csv(out / "results.csv")
    assert [int(r["replicate"]) for r in got] == [0, 1, 2]
    assert strip_wall(got) == strip_wall(rows[:3])
    assert sorted(p.name for p in (out / "rows").iterdir()) == [f"c00000-r00000{i}.json" for i in range(3)]


def test_a_resumed_batch_says_how_many_were_done_before(tiny, tmp_path, cli):
    out = tmp_path / "out"
    args = ["batch", str(tiny), "--replicates", "2", "--seed", "3", "--workers", "1", "--out", str(out)]
    first = cli(*args)
    assert first.returncode == 0 and "resumed:" not in first.stdout and "); ran 2 in " in first.stdout
    args[args.index("--replicates") + 1] = "3"
    again = cli(*args)
    assert again.returncode == 0, again.stderr
    assert "3/3 replicates" in again.stdout and "; resumed: 2 done before, ran 1 in " in again.stdout
    done = cli(*args)
    assert "; resumed: 3 done before, ran 0 in " in done.stdout


def test_an_empty_scenario_batch_notes_its_defaults_once_accepted(tmp_path, cli):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    out = tmp_path / "out"
    args = ["batch", str(empty), "--replicates", "1", "--workers", "1", "--set", "run.max_steps=2",
            "--set", "swarm.count=3", "--out", str(out), "--no-progress"]
    proc = cli(*args)
    assert proc.returncode == 0, proc.stderr
    assert f"note: {empty} sets no keys, so it runs the model's defaults and its overrides (decision.strategy=dc" \
        in proc.stderr
    refused = cli(*args[:-3], "--seed", "5", "--out", str(out))  # bad input: one line, no note
    assert refused.returncode == 2 and len(refused.stderr.splitlines()) == 1, refused.stderr
