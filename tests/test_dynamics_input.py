"""Dynamic maps at the edges of the engine: bad input (one line, exit 2, the key named, before
the run starts), the trace's map history, and determinism across processes (swarmsim check)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from swarmsim.check import check_determinism
from swarmsim.cli import main
from swarmsim.files import map_history_path

pytestmark = pytest.mark.usefixtures("one_blas_thread")

SMALL = "arena:\n  size: 16\nswarm:\n  count: 6\nrun:\n  max_steps: {steps}\n"


def _scenario(tmp_path, text: str, steps: int = 40):
    path = tmp_path / "s.yaml"
    path.write_text(SMALL.format(steps=steps) + text)
    return path


def _bad(capsys, argv) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:")
    return lines[0]


@pytest.mark.parametrize(("text", "key"), [
    ("dynamics:\n  kind: grow\n  period: 0\n", "dynamics.period"),
    ("dynamics:\n  kind: grow\n  period: -100\n", "dynamics.period"),
    ("dynamics:\n  kind: redraw\n  every: 0\n", "dynamics.every"),
    ("dynamics:\n  kind: drift\n  update_every: -1\n", "dynamics.update_every"),
    ("dynamics:\n  kind: drift\n  velocity: [1.5, 0]\n", "dynamics.velocity"),
    ("dynamics:\n  kind: drift\n  velocity: [0, -1.01]\n", "dynamics.velocity"),
    ("dynamics:\n  kind: drift\n  velocity: [0.1]\n", "dynamics.velocity"),
    ("dynamics:\n  kind: grow\n  ratio_min: 0.7\n  ratio_max: 0.6\n", "dynamics.ratio_min"),
    ("dynamics:\n  kind: grow\n  ratio_min: 0.6\n", "comms.denied_ratio"),
    ("dynamics:\n  kind: grow\n  velocity: [0.1, 0]\n", "dynamics.velocity"),
    ("dynamics:\n  kind: drift\n  every: 50\n", "dynamics.every"),
    ("dynamics:\n  kind: static\n  edges: reflect\n", "dynamics.edges"),
    ("dynamics:\n  kind: redraw\n  period: 50\n", "dynamics.period"),
    ("dynamics:\n  kind: drift\n  speed: 0.1\n", "dynamics.speed"),
    ("dynamics:\n  kind: spin\n", "dynamics.kind"),
    ("dynamics:\n  kind: drift\ncomms:\n  layout: uniform\n", "dynamics.kind"),
    ("dynamics:\n  kind: redraw\ncomms:\n  map_file: q.npy\n", "dynamics.kind"),
    ("dynamics:\n  kind: schedule\n", "dynamics.schedule"),
    ("dynamics:\n  kind: schedule\n  schedule: [[20, a.npy], [10, a.npy]]\n", "dynamics.schedule"),
    ("dynamics:\n  kind: schedule\n  schedule: [[0, a.npy]]\n", "dynamics.schedule"),
    ("dynamics:\n  kind: schedule\n  schedule: [[10, a.npy], [20, missing.npy]]\n", "dynamics.schedule"),
    ("dynamics:\n  kind: schedule\n  schedule: [[10, small.npy]]\n", "dynamics.schedule"),
    ("gp:\n  max_age: 0\n", "gp.max_age"),
    ("gp:\n  time_scale: -5.0\n", "gp.time_scale"),
])
def test_bad_dynamics_are_one_line_naming_the_key(tmp_path, capsys, text, key):
    np.save(tmp_path / "a.npy", np.full((16, 16), 0.5))
    np.save(tmp_path / "small.npy", np.ones((8, 8)))
    np.save(tmp_path / "q.npy", np.ones((16, 16)))
    path = _scenario(tmp_path, text)
    trace = tmp_path / "t.csv"
    line = _bad(capsys, ["run", str(path), "--trace", str(trace)])
    assert f"{key}:" in line or f"{key} " in line
    assert not trace.exists() and not map_history_path(trace).exists()  # nothing ran


def test_bad_schedule_is_rejected_before_a_batch_starts(tmp_path, capsys):
    path = _scenario(tmp_path, "dynamics:\n  kind: schedule\n  schedule: [[10, gone.npy]]\n")
    line = _bad(capsys, ["batch", str(path), "--replicates", "2", "--out", str(tmp_path / "out")])
    assert "dynamics.schedule" in line and "no such file" in line
    assert not (tmp_path / "out" / "results.csv").exists()


def test_velocity_cannot_be_a_scalar_on_the_command_line(tmp_path, capsys):
    path = _scenario(tmp_path, "")
    assert "dynamics.velocity" in _bad(capsys, ["run", str(path), "--set", "dynamics.kind=drift",
                                                "--set", "dynamics.velocity=0.5"])


def test_trace_writes_the_map_history_of_a_dynamic_run(tmp_path, capsys):
    path = _scenario(tmp_path, "dynamics:\n  kind: redraw\n  every: 10\n", steps=25)
    trace = tmp_path / "run.csv"
    assert main(["run", str(path), "--trace", str(trace), "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert 0 <= row["map_error"] <= 1
    with trace.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 25 and {r["denied_ratio"] for r in rows} == {str(128 / 256)}
    sampled = [int(r["t"]) for r in rows if r["map_error"] != ""]
    assert sampled == [1, 11, 21]  # the starts of the steps after t = 0, 10, 20 completed steps
    history = np.load(map_history_path(trace))
    assert list(history["step"]) == [0, 10, 20]
    assert history["denied"].shape == (3, 16, 16) and (history["denied"].sum(axis=(1, 2)) == 128).all()


def test_trace_of_a_static_run_writes_no_map_history(tmp_path):
    path = _scenario(tmp_path, "")
    trace = tmp_path / "run.csv"
    assert main(["run", str(path), "--trace", str(trace)]) == 0
    assert trace.exists() and not map_history_path(trace).exists()


def test_schedule_history_keeps_the_scheduled_quality(tmp_path):
    q = np.linspace(0, 1, 16)[:, None] * np.ones((1, 16))
    np.save(tmp_path / "ramp.npy", q)
    path = _scenario(tmp_path, "dynamics:\n  kind: schedule\n  schedule: [[5, ramp.npy]]\n")
    trace = tmp_path / "run.csv"
    assert main(["run", str(path), "--trace", str(trace)]) == 0
    history = np.load(map_history_path(trace))
    assert list(history["step"]) == [0, 5] and np.array_equal(history["quality"][1], q)
    assert np.array_equal(history["denied"][1], q <= 0)


@pytest.mark.parametrize("text", [
    "dynamics:\n  kind: drift\n  velocity: [0.4, -0.3]\n",
    "dynamics:\n  kind: grow\n  period: 20\ncomms:\n  layout: distributed\n  patch_size: 2\n",
    "dynamics:\n  kind: grow\n  period: 20\n",
    "dynamics:\n  kind: redraw\n  every: 7\nplanner:\n  movement: caco\n",
])
@pytest.mark.slow
def test_dynamic_runs_are_deterministic_across_processes(tmp_path, text):
    path = _scenario(tmp_path, text)
    report = check_determinism(path, [], seed=3, steps=30)
    assert report.ok, report.message
    assert all(run.steps_run == 30 for run in report.runs)
    # the map digest is recorded at every step of a dynamic run, and it changes
    maps = [f["maps"] for f in report.runs[0].fields]
    assert len(maps) == 31 and len(set(maps)) > 1


@pytest.mark.slow
def test_swarmsim_check_passes_on_a_shipped_dynamic_scenario(capsys):
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scenarios" / "dynamic" / "bounce.yaml"
    # velocity (0.02, 0.013), updates every 5 steps: the region moves after steps 50, 80 and 100
    assert main(["check", str(path), "--steps", "110", "--set", "planner.movement=rb"]) == 0
    assert "OK, deterministic" in capsys.readouterr().out
