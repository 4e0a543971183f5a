"""``swarmsim serve --from DIR --row K``: the viewer runs that row's replicate and ends with its hash.

Batch and sweep folders are made by the real ``run_batch`` / ``run_sweep``; the
viewer's session is driven headless (no server) to the end of the run. Bad folders
and rows are one line on stderr and exit 2, before any server starts.
"""

import csv
import json
import math
import subprocess

import pytest
import yaml
from viewer_helpers import REPO, SCENARIO, swarmsim_command

from swarmsim.batch import run_batch
from swarmsim.cli import main
from swarmsim.rng import replicate_seed
from swarmsim.sweep import run_sweep
from swarmsim.viewer.runspec import SeedChoice, from_results
from swarmsim.viewer.session import Session

SMALL = ["swarm.count=12", "run.max_steps=50", "planner.movement=rb"]


def rows_of(folder):
    with open(folder / "results.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def watched_hash(spec) -> tuple[str, str]:
    """Run the spec's run in a headless session to its end; (trajectory hash, the row check line)."""
    session = Session(spec, fps=math.inf, gallery_fraction=0.02)
    for _ in range(10_000):
        session.tick()
        if session.sim.done:
            info = session.run_info()
            return info.trajectory_hash, info.row_check
    raise AssertionError("the run did not finish")


@pytest.fixture(scope="module")
def batch_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("from") / "batch"
    assert run_batch(SCENARIO, SMALL, replicates=3, workers=1, root_seed=9, out_dir=out, progress=False) == 0
    return out


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("from")
    sweep = folder / "grid.yaml"
    sweep.write_text(yaml.safe_dump({"scenario": str(SCENARIO), "replicates": 2, "seed": 4,
                                     "set": {"run.max_steps": 40, "planner.movement": "rb"},
                                     "axes": {"swarm.count": [8, 12]}}))
    out = folder / "sweep"
    assert run_sweep(sweep, out, workers=1, progress=False) == 0
    return out


def test_every_row_of_a_batch_ends_with_its_hash(batch_dir):
    rows = rows_of(batch_dir)
    for k, row in enumerate(rows):
        spec = from_results(batch_dir, k)
        assert spec.seed == SeedChoice(9, int(row["replicate"])) and spec.scenario.swarm.count == 12
        watched, check = watched_hash(spec)
        assert watched == row["trajectory_hash"]
        assert check == f"same trajectory hash as row {k} of {batch_dir}"
    spec = from_results(batch_dir, 2)
    assert spec.seed.sequence().spawn_key == replicate_seed(9, 2).spawn_key
    cli = subprocess.run([*swarmsim_command(*spec.command(spec.seed).split()[1:]), "--json"],
                         capture_output=True, text=True, timeout=120, cwd=REPO)
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["trajectory_hash"] == rows[2]["trajectory_hash"]


def test_a_sweep_row_runs_its_cells_scenario(sweep_dir):
    rows = rows_of(sweep_dir)
    k = next(i for i, r in enumerate(rows) if r["cell"] == "1" and r["replicate"] == "1")
    spec = from_results(sweep_dir, k)
    assert spec.scenario.swarm.count == 12 and spec.seed == SeedChoice(4, 1)
    assert spec.source == f"{sweep_dir} row {k} (cell 1, replicate 1)"
    assert watched_hash(spec)[0] == rows[k]["trajectory_hash"]


def test_the_row_check_says_when_the_hash_differs(batch_dir, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(batch_dir, copy)
    rows = rows_of(copy)
    rows[0]["trajectory_hash"] = "0" * 64
    with open(copy / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    assert watched_hash(from_results(copy, 0))[1] == f"differs from row 0 of {copy} ({'0' * 16})"


def _bad_folders(tmp_path, batch_dir, sweep_dir):
    import shutil

    def copy(src, name):
        dst = tmp_path / name
        shutil.copytree(src, dst)
        return dst

    not_json = copy(batch_dir, "not_json")
    (not_json / "manifest.json").write_text("{not json")
    foreign = copy(batch_dir, "foreign")
    (foreign / "manifest.json").write_text(json.dumps({"format": "something-else/1"}))
    no_csv = copy(batch_dir, "no_csv")
    (no_csv / "results.csv").unlink()
    empty = copy(batch_dir, "empty")
    (empty / "results.csv").write_text((batch_dir / "results.csv").read_text().splitlines()[0] + "\n")
    tampered = copy(sweep_dir, "tampered")
    manifest = json.loads((tampered / "manifest.json").read_text())
    manifest["cells"][0]["overrides"].append("robot.max_speed=0.25")  # not the scenario the rows were run with
    (tampered / "manifest.json").write_text(json.dumps(manifest))
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    (tmp_path / "plain").mkdir()
    return [
        (tmp_path / "missing", 0, "no such folder"),
        (a_file, 0, "not a folder"),
        (tmp_path / "plain", 0, "no manifest.json: not a swarmsim batch or sweep results folder"),
        (not_json, 0, "manifest.json is unreadable"),
        (foreign, 0, "manifest.json is not a swarmsim results manifest"),
        (no_csv, 0, "no results.csv yet"),
        (empty, 0, "has no rows yet"),
        (batch_dir, 3, "has 3 rows, numbered 0..2"),
        (tampered, 0, "cell 0's scenario does not match the digest in manifest.json"),
    ]


def test_bad_folders_and_rows_are_one_line_and_exit_2(tmp_path, batch_dir, sweep_dir, capsys, monkeypatch):
    def no_server(*args, **kwargs):
        raise AssertionError("bad input must be refused before a server starts")

    monkeypatch.setattr("swarmsim.cli.serve", no_server)
    for folder, row, reason in _bad_folders(tmp_path, batch_dir, sweep_dir):
        assert main(["serve", "--from", str(folder), "--row", str(row)]) == 2, folder
        captured = capsys.readouterr()
        assert captured.out == "" and len(captured.err.splitlines()) == 1, captured.err
        assert captured.err.startswith("error: ") and reason in captured.err, captured.err
    for argv, reason in ((["--from", str(batch_dir)], "needs --row K"),
                         (["--row", "1", str(SCENARIO)], "--row needs --from DIR"),
                         (["--from", str(batch_dir), "--row", "0", "--seed", "3"], "drop --seed"),
                         (["--from", str(batch_dir), "--row", "0", str(SCENARIO)], "drop SCENARIO"),
                         (["--from", str(batch_dir), "--row", "-1"], "expected a non-negative integer"),
                         ([], "give a SCENARIO file, or --from DIR --row K")):
        assert main(["serve", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and reason in err, err


def test_a_bad_row_through_the_command_line_has_no_traceback(batch_dir):
    proc = subprocess.run(swarmsim_command("serve", "--from", str(batch_dir), "--row", "7"),
                          capture_output=True, text=True, timeout=60, cwd=REPO)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == f"error: --row 7: {batch_dir}/results.csv has 3 rows, numbered 0..2\n"
