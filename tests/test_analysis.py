"""Results as DataFrames (issue 23): ``load_results``'s types, ``load_traces``, ``--trace-every``
through the command line (resume, refusals, a kill between a trace and its row)."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import swarmsim
import swarmsim.executors
from swarmsim.batch import run_batch
from swarmsim.errors import UsageError
from swarmsim.outcomes import OUTCOMES, TRACE_COLUMNS
from swarmsim.results import read_rows
from swarmsim.row import ROW_FIELDS

REPO = Path(__file__).resolve().parents[1]
SETS = ["comms.patch_size=4", "robot.max_speed=0.5", "planner.include_centre=false", "decision.strategy=dmmd",
        "gp.max_age=500"]


def sets(overrides=SETS) -> list[str]:
    return [a for o in overrides for a in ("--set", o)]


def traces_on_disk(out: Path) -> set[str]:
    return {p.name for p in (out / "traces").glob("c*.csv")}


def rows_on_disk(out: Path) -> set[str]:
    return {p.name.replace(".json", ".csv") for p in (out / "rows").glob("c*.json")}


@pytest.fixture(scope="module")
def traced(tmp_path_factory, write_tiny):
    """A 3-replicate batch of the tiny scenario, traced every 25 steps, through the command line."""
    folder = tmp_path_factory.mktemp("traced")
    scenario = write_tiny(folder, max_steps=200)
    out = folder / "out"
    args = ["batch", str(scenario), "--replicates", "3", "--seed", "4", "--workers", "2", "--trace-every", "25",
            "--out", str(out), "--no-progress", *sets()]
    proc = subprocess.run([sys.executable, "-m", "swarmsim", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    return scenario, out, args


def test_load_results_types_every_column(traced):
    _, out, _ = traced
    df = swarmsim.load_results(out)
    assert list(df.columns) == [*ROW_FIELDS, *sorted(o.split("=")[0] for o in SETS)]
    assert list(df.replicate) == [0, 1, 2] and len(df) == 3
    expected = {"seed": "int64", "replicate": "int64", "consensus_step": "Int64", "steps_run": "Int64",
                "messages_delivered": "Int64", "correct": "boolean", "estimate_error": "float64",
                "wall_s": "float64", "trajectory_hash": "string", "error": "string",
                "comms.patch_size": "int64", "robot.max_speed": "float64", "planner.include_centre": "bool",
                "gp.max_age": "Int64"}  # gp.max_age may be null in the model
    assert {k: str(df[k].dtype) for k in expected} == expected
    assert isinstance(df.outcome.dtype, pd.CategoricalDtype) and tuple(df.outcome.cat.categories) == OUTCOMES
    assert isinstance(df["decision.strategy"].dtype, pd.CategoricalDtype)
    assert list(df["decision.strategy"]) == ["dmmd"] * 3 and list(df["comms.patch_size"]) == [4] * 3
    # the same values as results.csv, typed
    with open(out / "results.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [r["trajectory_hash"] for r in table] == list(df.trajectory_hash)
    assert [r["steps_run"] for r in table] == [str(v) for v in df.steps_run]


def test_load_traces_is_one_long_frame_of_every_nth_step(traced, tmp_path):
    scenario, out, _ = traced
    traces = swarmsim.load_traces(out)
    keys = sorted(o.split("=")[0] for o in SETS)
    assert list(traces.columns) == ["replicate", *keys, *TRACE_COLUMNS]
    assert traces.t.dtype == "int64" and traces.fraction_one.dtype == "float64"
    assert (traces.t % 25 == 0).all()
    results = swarmsim.load_results(out)
    for rep, group in traces.groupby("replicate"):
        assert list(group.t) == list(range(25, int(results.steps_run[rep]) + 1, 25))
    assert len(traces.groupby("t").fraction_one.mean()) == traces.t.nunique()
    # replicate 1's trace is `swarmsim run --trace`'s at those steps
    full = tmp_path / "run.csv"
    run = subprocess.run([sys.executable, "-m", "swarmsim", "run", str(scenario), "--seed", "4", "--replicate", "1",
                          "--trace", str(full), *sets()], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    ran = pd.read_csv(full)
    mine = traces[traces.replicate == 1][list(TRACE_COLUMNS)].reset_index(drop=True)
    pd.testing.assert_frame_equal(mine, ran[ran.t % 25 == 0].reset_index(drop=True), check_dtype=False)


def test_without_trace_every_nothing_changes_and_there_are_no_traces(tmp_path, tiny):
    out = tmp_path / "plain"
    assert run_batch(tiny, [], 2, workers=1, root_seed=4, out_dir=out, progress=False) == 0
    assert not (out / "traces").exists()
    assert "trace_every" not in json.loads((out / "manifest.json").read_text())
    with pytest.raises(UsageError, match="holds no traces .*--trace-every N"):
        swarmsim.load_traces(out)
    assert len(swarmsim.load_results(out)) == 2


def test_a_resume_with_another_trace_every_is_refused_in_one_line(traced, tmp_path, cli):
    _, out, args = traced
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    before = sorted((p.relative_to(copy), p.stat().st_mtime_ns) for p in copy.rglob("*"))
    at = args.index("--trace-every")
    for changed in (args[:at] + args[at + 2:], args[:at + 1] + ["5"] + args[at + 2:]):
        changed = [str(copy) if a == str(out) else a for a in changed]
        proc = cli(*changed)
        assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr
        assert "run with --trace-every 25, this command asks for" in proc.stderr
    assert sorted((p.relative_to(copy), p.stat().st_mtime_ns) for p in copy.rglob("*")) == before
    # the same N extends the batch, with the traces of the new replicates
    more = [str(copy) if a == str(out) else a for a in args]
    more[more.index("--replicates") + 1] = "4"
    proc = cli(*more)
    assert proc.returncode == 0, proc.stderr
    assert "resumed: 3 done before, ran 1" in proc.stdout
    assert traces_on_disk(copy) == rows_on_disk(copy) and len(rows_on_disk(copy)) == 4


def test_a_trace_without_its_row_is_redone_on_resume(traced, tmp_path, cli):
    """A kill between a replicate's trace and its row leaves a trace alone: the next run deletes it
    and runs the replicate again, so a replicate has a trace iff it has a row."""
    _, out, args = traced
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    reference = swarmsim.load_traces(out)
    (copy / "rows" / "c00000-r000002.json").unlink()
    (copy / "traces" / "c00000-r000002.csv").write_text("torn")
    (copy / "traces" / "c00000-r000007.csv").write_text("stray")
    proc = cli(*[str(copy) if a == str(out) else a for a in args])
    assert proc.returncode == 0, proc.stderr
    assert "resumed: 2 done before, ran 1" in proc.stdout
    assert traces_on_disk(copy) == rows_on_disk(copy) == {f"c00000-r00000{i}.csv" for i in range(3)}
    pd.testing.assert_frame_equal(swarmsim.load_traces(copy), reference)


def test_error_rows_are_typed_and_have_no_trace(tmp_path, tiny, monkeypatch):
    real = swarmsim.executors.run_once

    def fail_one(scenario, seed, replicate=None, **kwargs):
        if replicate == 1:
            raise RuntimeError("boom")
        return real(scenario, seed, replicate=replicate, **kwargs)

    monkeypatch.setattr(swarmsim.executors, "run_once", fail_one)
    out = tmp_path / "out"
    assert run_batch(tiny, [], 3, workers=1, root_seed=2, out_dir=out, progress=False, trace_every=50) == 1
    df = swarmsim.load_results(out)
    bad = df[df.replicate == 1].iloc[0]
    assert bad.outcome == "error" and bad.error == "RuntimeError: boom"
    assert bad.correct is pd.NA and bad.steps_run is pd.NA and pd.isna(bad.estimate_error)
    assert df.correct.dtype == "boolean" and df.steps_run.dtype == "Int64"
    assert sorted(swarmsim.load_traces(out).replicate.unique()) == [0, 2]
    assert traces_on_disk(out) == {"c00000-r000000.csv", "c00000-r000002.csv"}


def test_a_sweep_gives_cells_variants_and_keys_in_file_order(tmp_path, tiny, cli):
    sweep = tmp_path / "s.yaml"
    sweep.write_text("scenario: tiny.yaml\nreplicates: 1\nset: {run.max_steps: 60}\n"
                     "axes: {planner.movement: [rb, cag], robot.max_speed: [0.5, 1]}\n"
                     "variants: {decision.strategy: [mfdm]}\n")
    out = tmp_path / "out"
    proc = cli("sweep", str(sweep), "--out", str(out), "--workers", "2", "--trace-every", "30", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    df = swarmsim.load_results(out)
    assert list(df.cell) == list(range(8)) and df.cell.dtype == "int64"
    assert list(df.variant.cat.categories) == ["baseline", "decision.strategy=mfdm"]
    assert list(df["planner.movement"].cat.categories) == ["rb", "cag"]
    assert df["robot.max_speed"].dtype == "float64" and df["run.max_steps"].dtype == "int64"
    traces = swarmsim.load_traces(out)
    assert list(traces.columns[:6]) == ["cell", "replicate", "variant", "planner.movement", "robot.max_speed",
                                        "decision.strategy"]
    mean = traces.groupby(["variant", "planner.movement", "t"], observed=True).fraction_one.mean()
    assert set(mean.index.get_level_values("t")) == {30, 60}


def test_an_empty_folder_gives_typed_empty_frames(traced, tmp_path):
    _, out, _ = traced
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    for path in (copy / "rows").iterdir():
        path.unlink()
    empty, full = swarmsim.load_results(copy), swarmsim.load_results(out)
    assert len(empty) == 0 and list(empty.columns) == list(full.columns)
    assert list(empty.dtypes.astype(str)) == list(full.dtypes.astype(str))
    traces = swarmsim.load_traces(copy)
    assert len(traces) == 0 and list(traces.columns) == list(swarmsim.load_traces(out).columns)


def test_a_tune_folder_gives_its_validation_rows_or_says_it_has_none(traced, tmp_path):
    _, out, _ = traced
    tune = tmp_path / "tune"
    tune.mkdir()
    (tune / "study.json").write_text("{}")
    with pytest.raises(UsageError, match=r"a tune folder without validation results .*trials.csv"):
        swarmsim.load_results(tune)
    shutil.copytree(out, tune / "validation")
    pd.testing.assert_frame_equal(swarmsim.load_results(tune), swarmsim.load_results(out))
    pd.testing.assert_frame_equal(swarmsim.load_traces(tune), swarmsim.load_traces(out))


def test_not_a_results_folder_is_one_line(tmp_path):
    with pytest.raises(UsageError, match="no such results folder"):
        swarmsim.load_results(tmp_path / "nothing")
    with pytest.raises(UsageError, match=r"no manifest.json \(not a swarmsim batch or sweep folder\?\)"):
        swarmsim.load_results(tmp_path)
    (tmp_path / "manifest.json").write_text('{"format": "other"}')
    with pytest.raises(UsageError, match="not a swarmsim results manifest"):
        swarmsim.load_traces(tmp_path)


def test_import_swarmsim_does_not_import_pandas():
    code = "import sys, swarmsim; swarmsim.Simulation; swarmsim.load_scenario; print('pandas' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert proc.stdout.strip() == "False"
    assert swarmsim.load_results.__module__ == "swarmsim.analysis"


@pytest.mark.slow
def test_kill_9_mid_batch_then_resume_keeps_traces_with_their_rows(traced, tmp_path, write_tiny):
    """A traced batch killed with SIGKILL while it writes, then resumed: at every instant each row has
    its trace; at the end the traces are those of an uninterrupted batch."""
    scenario, _, _ = traced
    ref, out = tmp_path / "ref", tmp_path / "out"
    assert run_batch(scenario, [], 8, workers=1, root_seed=9, out_dir=ref, progress=False, trace_every=10) == 0
    cmd = [sys.executable, "-m", "swarmsim", "batch", str(scenario), "--replicates", "8", "--seed", "9",
           "--workers", "2", "--trace-every", "10", "--out", str(out), "--no-progress"]
    for target in (2, 5):
        proc = subprocess.Popen(cmd, cwd=REPO, start_new_session=True, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline and len(read_rows(out)) < target:
            time.sleep(0.005)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        assert rows_on_disk(out) <= traces_on_disk(out), "a row without its trace"
        assert len(traces_on_disk(out) - rows_on_disk(out)) <= 1, "only the trace being recorded lacks its row"
    final = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300, check=False)
    assert final.returncode == 0, final.stderr
    assert "resumed: " in final.stdout
    assert traces_on_disk(out) == rows_on_disk(out) and len(rows_on_disk(out)) == 8
    pd.testing.assert_frame_equal(swarmsim.load_traces(out), swarmsim.load_traces(ref))
    strip = ["wall_s"]
    pd.testing.assert_frame_equal(swarmsim.load_results(out).drop(columns=strip),
                                  swarmsim.load_results(ref).drop(columns=strip))
