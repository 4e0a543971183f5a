"""Crash safety of batches (issue 8): kill -9 at random moments, resume, and compare.

A batch is killed with SIGKILL ten times at random moments (from start-up to the
last row), resumed each time. After every kill the folder holds no torn,
duplicated or foreign rows, and the final results equal an uninterrupted batch
exactly (ignoring ``wall_s``).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from swarmsim.batch import run_batch
from swarmsim.results import read_results_csv, read_rows

REPO = Path(__file__).resolve().parents[1]
N = 10


def _strip(row: dict) -> dict:
    return {k: v for k, v in row.items() if k != "wall_s"}


def _children(pid: int) -> list[int]:
    """Pids whose parent is ``pid`` (Linux /proc), empty elsewhere."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _check_consistent(out: Path, reference: list[dict]) -> int:
    """Assert the invariants of a results folder at an arbitrary instant; return the number of rows."""
    expected = [_strip(r) for r in reference]
    if (out / "manifest.json").exists():
        json.loads((out / "manifest.json").read_text())  # never torn
    rows = read_rows(out)
    for (cell, rep), row in rows.items():
        assert cell == 0 and 0 <= rep < N
        assert _strip({k: ("" if v is None else str(v)) for k, v in row.items()}) == expected[rep]
    files = [p.name for p in (out / "rows").iterdir()] if (out / "rows").is_dir() else []
    assert len([f for f in files if not f.startswith(".")]) == len(rows), "no unreadable row files"
    if (out / "results.csv").exists():
        with open(out / "results.csv", newline="") as fh:
            table = list(csv.reader(fh))
        header, body = table[0], table[1:]
        assert all(len(line) == len(header) for line in body), "a torn line"
        reps = [int(line[header.index("replicate")]) for line in body]
        assert reps == sorted(set(reps)), "duplicated or unsorted rows"
        assert set(reps) <= {rep for _, rep in rows}, "results.csv only holds durable rows"
        for line in body:
            assert _strip(dict(zip(header, line, strict=True))) == expected[int(line[1])]
    return len(rows)


@pytest.fixture(scope="module")
def setup(tmp_path_factory, write_tiny):
    folder = tmp_path_factory.mktemp("crash")
    scenario = write_tiny(folder, max_steps=250)
    ref = folder / "ref"
    assert run_batch(scenario, [], N, workers=1, root_seed=99, out_dir=ref, progress=False) == 0
    return scenario, read_results_csv(ref / "results.csv")


@pytest.mark.slow
def test_kill_9_at_random_moments_then_resume(setup, tmp_path):
    scenario, reference = setup
    assert len(reference) == N
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "swarmsim", "batch", str(scenario), "--replicates", str(N),
           "--workers", "2", "--seed", "99", "--out", str(out), "--no-progress"]
    rng = np.random.default_rng(20240613)
    progress = []
    for attempt in range(10):
        before = len(read_rows(out))
        proc = subprocess.Popen(cmd, cwd=REPO, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if attempt % 2 == 0:  # anywhere from start-up on
            deadline = time.monotonic() + rng.uniform(0.2, 3.5)
            while time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.01)
        else:  # just after some replicate finished, mid-write of the next ones
            target, delay = before + 1 + int(rng.integers(0, 2)), rng.uniform(0.0, 0.3)
            deadline = time.monotonic() + 60
            while (proc.poll() is None and time.monotonic() < deadline
                   and len(list((out / "rows").glob("c*.json"))) < target):
                time.sleep(0.005)
            time.sleep(delay)
        kids = _children(proc.pid)
        if proc.poll() is None:
            if attempt % 3 == 2:
                os.kill(proc.pid, signal.SIGKILL)  # the parent alone: its workers must not linger
            else:
                os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        stderr = proc.stderr.read().decode()
        proc.stderr.close()
        assert proc.returncode in (0, -signal.SIGKILL), stderr
        deadline = time.monotonic() + 20
        while any(_alive(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.1)
        lingering = [k for k in kids if _alive(k)]
        for k in lingering:
            os.kill(k, signal.SIGKILL)
        assert not lingering, "worker processes outlived a killed batch"
        progress.append(_check_consistent(out, reference))
    final = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120, check=False)
    assert final.returncode == 0, final.stderr
    rows = read_results_csv(out / "results.csv")
    assert len(rows) == N and len({r["replicate"] for r in rows}) == N
    assert [_strip(r) for r in rows] == [_strip(r) for r in reference]
    assert _check_consistent(out, reference) == N
    assert progress == sorted(progress), "rows are never lost"
