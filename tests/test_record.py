"""``swarmsim record``: videos that decode with the asked frames and size, the run's hash, refusals."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from PIL import Image
from test_plots import fake_sweep

from swarmsim.batch import run_batch
from swarmsim.cli import main
from swarmsim.record import BAND, Options, Painter
from swarmsim.scenario import load_scenario
from swarmsim.viewer import textures
from swarmsim.viewer.runspec import Run, SeedChoice

#: 40 steps (no stop at consensus), a frame every 10: t = 0, 10, 20, 30, 40.
STEPS = ["--set", "run.stop_at_consensus=false", "--every", "10", "--size", "128", "--no-progress"]


@pytest.fixture
def scenario(tmp_path, write_tiny):
    return write_tiny(tmp_path, max_steps=40)


def _hash_of_run(scenario, capsys, *args) -> str:
    assert main(["run", str(scenario), "--set", "run.stop_at_consensus=false", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)["trajectory_hash"]


def _recorded(capsys, *args) -> str:
    assert main(["record", *args]) == 0
    out = capsys.readouterr().out.strip()
    assert out.startswith("wrote ") and "5 frames" in out
    return out.rsplit("hash ", 1)[1].split()[0]


def test_a_gif_decodes_with_the_asked_frames_and_size_and_the_run_hash(tmp_path, scenario, capsys):
    out = tmp_path / "run.gif"
    recorded = _recorded(capsys, str(scenario), "--seed", "3", "--out", str(out), *STEPS)
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == 5 and gif.size == (128, 128 + BAND)
    assert recorded == _hash_of_run(scenario, capsys, "--seed", "3")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif", "tiny.yaml"], "no temporary file is left"


def test_an_mp4_decodes_with_the_asked_frames_and_size_and_the_gp_map_beside(tmp_path, scenario, capsys):
    import imageio.v2 as imageio

    out = tmp_path / "run.mp4"
    recorded = _recorded(capsys, str(scenario), "--replicate", "1", "--gp-robot", "2", "--out", str(out), *STEPS)
    with imageio.get_reader(out) as reader:
        frames = [np.asarray(f) for f in reader]
    assert len(frames) == 5 and {f.shape for f in frames} == {(128 + BAND, 256, 3)}
    assert recorded == _hash_of_run(scenario, capsys, "--replicate", "1")


def test_a_frame_draws_the_layer_y_up_and_the_robots_at_their_place(tmp_path, scenario):
    sc = load_scenario(str(scenario), ["robot.radius=0.5"])
    run = Run(sc, SeedChoice(5), generation=0)
    painter = Painter(run, Options(size=320))
    image = painter.frame()
    snap = run.sim.snapshot()
    s, side = painter.scale, painter.options.size
    assert image.shape == (side + BAND, side, 3) and s == 20
    for i, (x, y) in enumerate(snap.positions):  # each robot's centre pixel has its belief's colour
        assert tuple(image[BAND + int(side - y * s), int(x * s)]) == tuple(textures.BELIEF_COLOURS[snap.belief[i]])
    quality = textures.quality_image(run.sim.quality_map)
    far = [(ix, iy) for ix in range(sc.arena.size) for iy in range(sc.arena.size)
           if np.hypot(*(snap.positions - (ix + 0.5, iy + 0.5)).T).min() > 2]
    assert far
    for ix, iy in far:  # cell (ix, iy) at x right, y up, with the colour of its q_c
        assert tuple(image[BAND + int(side - (iy + 0.5) * s), int((ix + 0.5) * s)]) == tuple(quality[iy, ix])


def test_shipped_scenario_names_work(tmp_path, capsys):
    out = tmp_path / "c.gif"
    assert main(["record", "continuous", "--set", "run.max_steps=2", "--every", "1", "--size", "64",
                 "--out", str(out), "--no-progress"]) == 0
    assert "3 frames of 64x96" in capsys.readouterr().out


@pytest.mark.parametrize(("args", "message"), [
    (["--out", "{tmp}/run.avi"], "expected a .mp4 or .gif file name"),
    (["--out", "{tmp}/missing/run.mp4"], "folder {tmp}/missing does not exist"),
    (["--out", "{tmp}"], "is a directory"),
    (["--out", "{tmp}/run.gif", "--size", "100"], "--size 100: expected a multiple of 16"),
    (["--out", "{tmp}/run.gif", "--gp-robot", "6"], "--gp-robot 6: the swarm has robots 0..5"),
    (["--out", "{tmp}/run.gif", "--layer", "nope"], "invalid choice: 'nope'"),
    (["--out", "{tmp}/run.gif", "--row", "1"], "--row needs --from DIR"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, scenario, capsys, args, message):
    args = [a.format(tmp=tmp_path) for a in args]
    assert main(["record", str(scenario), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message.format(tmp=tmp_path) in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"]


def test_bad_results_folder_or_row_is_one_line_and_exit_2(tmp_path, capsys):
    out = str(tmp_path / "run.gif")
    assert main(["record", "--from", str(tmp_path / "nope"), "--row", "0", "--out", out]) == 2
    assert "no such folder" in capsys.readouterr().err
    folder = fake_sweep(tmp_path / "fig")
    assert main(["record", "--from", str(folder), "--row", "999", "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--row 999:" in err and "rows, numbered 0.." in err
    assert main(["record", "--from", str(folder), "--out", out]) == 2
    assert "needs --row K" in capsys.readouterr().err
    assert not (tmp_path / "run.gif").exists()


@pytest.mark.slow
def test_a_row_of_a_batch_is_recorded_with_the_row_hash(tmp_path, write_tiny, capsys):
    scenario = write_tiny(tmp_path, max_steps=40)
    batch = tmp_path / "batch"
    assert run_batch(scenario, ["run.stop_at_consensus=false"], 2, workers=1, root_seed=7, out_dir=batch,
                     progress=False) == 0
    capsys.readouterr()
    with open(batch / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and rows[0]["trajectory_hash"] != rows[1]["trajectory_hash"]
    for k in (0, 1):
        out = tmp_path / f"row{k}.mp4"
        assert main(["record", "--from", str(batch), "--row", str(k), "--out", str(out), "--every", "10",
                     "--size", "64", "--no-progress"]) == 0
        printed = capsys.readouterr().out
        assert f"hash {rows[k]['trajectory_hash']}" in printed
        assert f"same trajectory hash as row {k} of {batch}" in printed
        assert out.stat().st_size > 0


def test_the_gp_panel_fades_to_grey_where_the_robot_knows_nothing(scenario):
    """The recording's GP panel is drawn as the viewer's tiles: grey where never visited."""
    sc = load_scenario(str(scenario))
    run = Run(sc, SeedChoice(5), generation=0)
    painter = Painter(run, Options(size=128, gp_robot=1))
    image = painter.frame()
    panel = image[BAND:, 128:].reshape(-1, 3).astype(int)
    grey = np.asarray(textures.UNKNOWN_COLOUR, dtype=int)
    unknown = np.abs(panel - grey).max(axis=1) <= 2
    # at t = 0 the robot has at most its first observations: most of its map is unknown
    assert unknown.mean() > 0.8
    plain = textures.mean_image(np.zeros((4, 4)))[0, 0].astype(int)  # what a plain mean of 0 would draw
    assert np.abs(plain - grey).max() > 40, "never visited does not look like learnt denied"
