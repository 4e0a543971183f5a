"""The viewer's session, headless: the same run as ``swarmsim run``, waiting for a browser, Replay,
Next seed, --loop, notes beside controls, scenario edits validated as --set, the clock.

:class:`swarmsim.viewer.session.Session` is driven tick by tick, with no server and no browser.
"""

import json
import math
import subprocess

import pytest
from viewer_helpers import REPO, SCENARIO, swarmsim_command

from swarmsim import load_scenario, make_simulation
from swarmsim.errors import ScenarioError
from swarmsim.process import one_blas_thread
from swarmsim.rng import replicate_seed
from swarmsim.viewer.commands import CommandError, parse_bool, parse_choice, parse_int
from swarmsim.viewer.edits import EDITABLE, editable_fields
from swarmsim.viewer.runspec import MAX_ROBOTS, SeedChoice, from_scenario
from swarmsim.viewer.session import Session

QUICK = ["planner.movement=rb", "run.max_steps=40"]


def session(overrides=(), seed=5, **options) -> Session:
    overrides = list(overrides)
    scenario = load_scenario(SCENARIO, overrides)
    options = {"fps": math.inf, "gallery_fraction": 0.05, **options}
    return Session(from_scenario(scenario, str(SCENARIO), overrides, seed), **options)


def finish(s: Session, limit: int = 10_000):
    """Tick until the current run is done; the last frame made."""
    last = None
    for _ in range(limit):
        last = s.tick() or last
        if s.sim.done:
            return s.tick() or last
    raise AssertionError("the run did not finish")


def reference_hash(overrides, seed) -> str:
    sim = make_simulation(load_scenario(SCENARIO, list(overrides)), seed=seed)
    sim.run()
    return sim.trajectory_hash


def test_watched_run_is_the_cli_run():
    """Display commands and pending scenario edits in between steps leave `swarmsim run`'s run."""
    steps, seed = 90, 4  # the scenario's caco planner reads the GP maps every step (BLAS at work)
    overrides = [f"run.max_steps={steps}", "run.stop_at_consensus=false"]
    s = session(overrides, seed, steps_per_frame=7, gallery_fraction=0.25, layer_fraction=0.5)
    blas = one_blas_thread()  # as `swarmsim serve` runs (swarmsim/process.py)
    script = {2: [("layer", "gp_mean"), ("select", 5)], 4: [("pause", None), ("step", None), ("step", None)],
              5: [("play", None), ("layer", "gp_std"), ("links", False), ("edit", ("swarm.count", "12"))],
              7: [("full_speed", True), ("edit", ("comms.layout", "uniform"))],
              8: [("full_speed", False), ("speed", 3), ("select", "oops"), ("layer", "quality"), ("seed", 99)]}
    try:
        for tick in range(1000):
            for command, value in script.get(tick, []):
                s.submit(command, value)
            s.tick()
            if s.sim.done:
                break
    finally:
        if blas is not None:
            blas.restore_original_limits()
    assert s.sim.t == steps and s.stats.frames > 5 and s.stats.rejected == 1
    assert (s.textures.tile_t >= 0).any()  # gallery maps were read in between steps
    assert s.sim.count == 36  # edits wait for Reset
    assert s.sim.trajectory_hash == reference_hash(overrides, seed)
    cli = subprocess.run(swarmsim_command("run", str(SCENARIO), "--seed", str(seed), "--set", overrides[0],
                                          "--set", overrides[1], "--json"),
                         capture_output=True, text=True, timeout=120, cwd=REPO)
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["trajectory_hash"] == s.sim.trajectory_hash


def test_the_run_waits_for_the_first_browser():
    s = session(QUICK, wait_for_browser=True, steps_per_frame=5)
    frames = [s.tick() for _ in range(5)]
    assert s.sim.t == 0 and s.stats.steps == 0
    assert frames[0] is not None and frames[0].run.waiting and frames[0].snapshot.t == 0
    s.submit("layer", "features")  # the display works meanwhile
    assert s.tick().settings.layer == "features" and s.sim.t == 0
    s.submit("browser")
    frame = s.tick()
    assert s.sim.t == 5 and not frame.run.waiting
    s.submit("browser")  # a second browser changes nothing
    s.tick()
    assert s.sim.t == 10


def test_replay_is_the_same_run_and_next_seed_the_next_one():
    s = session(QUICK, seed=7)
    first = finish(s)
    assert first.run.finished == "no consensus after 40 steps" and first.run.trajectory_hash == s.sim.trajectory_hash
    assert first.run.trajectory_hash == reference_hash(QUICK, 7)
    s.submit("replay")
    frame = s.tick()
    assert frame.restarted and frame.run.generation == 1 and s.sim.seed == 7 and s.settings.playing
    assert finish(s).run.trajectory_hash == first.run.trajectory_hash
    s.submit("next_seed")
    s.tick()
    assert s.current.seed == SeedChoice(8) and finish(s).run.trajectory_hash == reference_hash(QUICK, 8)
    assert s.run_info().command.endswith("--set run.max_steps=40 --seed 8")


def test_next_seed_of_a_replicate_is_the_next_replicate():
    scenario = load_scenario(SCENARIO, QUICK)
    s = Session(from_scenario(scenario, str(SCENARIO), QUICK, seed=3, replicate=1), fps=math.inf)
    finish(s)
    s.submit("next_seed")
    s.tick()
    assert s.current.seed == SeedChoice(3, 2)
    reference = make_simulation(scenario, seed=replicate_seed(3, 2))
    reference.run()
    assert finish(s).run.trajectory_hash == reference.trajectory_hash
    assert s.run_info().command.endswith("--seed 3 --replicate 2") and s.run_info().seed_label == "seed 3, replicate 2"


def test_loop_runs_the_next_seed_after_showing_the_outcome():
    now = [0.0]
    s = session(QUICK, seed=2, loop=True, loop_pause=5.0, clock=lambda: now[0])
    finish(s)
    done_hash = s.sim.trajectory_hash
    for _ in range(3):
        s.tick()
    assert s.current.seed.root == 2 and s.sim.done  # the outcome is shown for loop_pause seconds
    now[0] += 5.0
    s.tick()
    assert s.current.seed.root == 3 and s.current.generation == 1 and s.settings.playing
    assert finish(s).run.trajectory_hash == reference_hash(QUICK, 3) != done_hash


def test_a_finished_run_says_why_step_and_play_do_nothing():
    s = session(QUICK)
    finish(s)
    t = s.sim.t
    for command in ("step", "play"):
        s.submit(command)
        frame = s.tick()
        assert s.sim.t == t and not s.settings.playing
        assert frame.notes["run"] == "the run has finished: press Replay or Next seed to run again"


def test_refused_values_are_noted_beside_their_control_and_put_back():
    s = session(QUICK, playing=False)
    s.tick()
    s.submit("select", 99)
    s.submit("layer", "<script>")
    frame = s.tick()
    assert frame.notes["robot"] == "robot 99 is outside 0..35"
    assert frame.notes["view"].startswith("layer: '<script>' is not one of")
    assert frame.controls["robot"] == 0 and frame.controls["layer"] == "true comm. quality"  # the default
    s.submit("select", 3)  # a valid value clears the note
    frame = s.tick()
    assert frame.notes["robot"] == "" and frame.settings.robot == 3 and frame.controls["robot"] == 3
    s.submit("launch_missiles", 1)
    assert "unknown command" in s.tick().notes["run"]
    assert s.stats.rejected == 3


@pytest.mark.parametrize(("key", "text"), [
    ("swarm.count", "lots"), ("swarm.count", "20000"), ("swarm.count", "2.5"), ("comms.denied_ratio", "1.5"),
    ("features.fill_ratio", "-0.1"), ("features.fill_ratio", "[1, 2]"), ("comms.denied_ratio", ""),
])
def test_scenario_edits_are_validated_as_set_validates(key, text):
    s = session(QUICK, playing=False)
    s.submit("edit", (key, text))
    note = s.tick().notes[f"edit:{key}"]
    with pytest.raises(ScenarioError) as info:
        load_scenario(SCENARIO, [*QUICK, f"{key}={text}"])
    expected = str(info.value).removeprefix(f"{SCENARIO} (with --set): ")
    assert note == expected
    s.submit("reset")
    frame = s.tick()
    assert frame.notes["reset"] == f"not reset: fix {EDITABLE[key]} first" and s.current.generation == 0


def test_a_swarm_too_big_to_watch_is_refused_beside_its_control_with_the_reason():
    """Valid for `swarmsim run` (an arena that holds them), but more robots than the viewer draws and runs."""
    s = session([*QUICK, "arena.size=128"], playing=False)
    too_many = MAX_ROBOTS + 1
    load_scenario(SCENARIO, [*QUICK, "arena.size=128", f"swarm.count={too_many}"])  # as --set: valid
    s.submit("edit", ("swarm.count", str(too_many)))
    note = s.tick().notes["edit:swarm.count"]
    assert note.startswith(f"swarm.count: {too_many} robots are more than the viewer draws and runs")
    assert f"at most {MAX_ROBOTS}" in note
    s.submit("reset")
    assert s.tick().notes["reset"] == f"not reset: fix {EDITABLE['swarm.count']} first"
    assert s.current.generation == 0 and s.sim.count == 36
    s.submit("edit", ("swarm.count", "40"))  # a count the viewer shows clears the note and resets
    s.submit("reset")
    frame = s.tick()
    assert frame.notes["edit:swarm.count"] == "" and s.current.generation == 1 and s.sim.count == 40


def test_every_editable_key_is_a_control_and_choices_come_from_the_model():
    fields = {f.key: f for f in editable_fields()}
    assert list(fields) == list(EDITABLE)  # the model has every key the viewer offers
    assert fields["comms.layout"].choices == ("continuous", "distributed", "uniform")
    assert set(fields["planner.explore_reward"].choices) == {"certainty", "uncertainty"}
    assert set(fields["radio.empty_observation"].choices) == {"zero", "skip"}
    assert set(fields["decision.strategy"].choices) >= {"dc", "dmmd", "mfdm"}
    assert fields["swarm.count"].choices is None and fields["features.fill_ratio"].choices is None
    s = session(QUICK, playing=False)
    s.submit("edit", ("comms.layout", "spiral"))  # not an option: refused and put back
    frame = s.tick()
    assert "'spiral' is not one of" in frame.notes["edit:comms.layout"]
    assert frame.controls["edit:comms.layout"] == "continuous"


def test_reset_applies_the_edits_and_the_command_line_reproduces_the_run():
    s = session(QUICK, seed=5, playing=False)
    edits = [("swarm.count", "12"), ("comms.layout", "uniform"), ("comms.denied_ratio", "0"),
             ("decision.strategy", "mfdm")]
    for key, text in edits:
        s.submit("edit", (key, text))
    s.submit("seed", 21)
    s.submit("replicate", "2")
    frame = s.tick()
    assert frame.notes["reset"] == "4 changes, applied on Reset" and s.sim.count == 36
    s.submit("reset")
    s.tick()
    expected = load_scenario(SCENARIO, [*QUICK, *(f"{k}={t}" for k, t in edits)])
    assert s.current.scenario == expected and s.sim.count == 12 and s.current.seed == SeedChoice(21, 2)
    command = s.run_info().command
    assert command.startswith(f"swarmsim run {SCENARIO} --set planner.movement=rb --set run.max_steps=40 --set ")
    assert command.endswith("--seed 21 --replicate 2")
    finished = finish(s)
    cli = subprocess.run([*swarmsim_command(*command.split()[1:]), "--json"], capture_output=True, text=True,
                         timeout=120, cwd=REPO)
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["trajectory_hash"] == finished.run.trajectory_hash
    s.submit("revert")
    frame = s.tick()
    assert frame.controls["edit:swarm.count"] == "36" and frame.controls["seed"] == 5
    s.submit("reset")
    s.tick()
    assert s.current.scenario == load_scenario(SCENARIO, QUICK) and s.current.seed == SeedChoice(5)


def test_simulation_clock_ignores_wall_time():
    """The wall clock decides how many of the steps per frame come before a frame, never the run."""
    frozen = session(QUICK, 1, fps=30, steps_per_frame=4, clock=lambda: 0.0, gallery_fraction=0.01)
    for _ in range(3):
        frozen.tick()
    assert frozen.sim.t == 12  # steps take no time: every batch is whole
    ticks = iter(range(10**6))
    racing = session(QUICK, 1, fps=30, steps_per_frame=4, clock=lambda: next(ticks) * 1000.0)
    for _ in range(3):
        racing.tick()
    assert racing.sim.t == 3  # each step takes "1000 s": a frame after every step (MIN_FPS)
    for _ in range(9):
        racing.tick()
    assert racing.sim.t == 12 and racing.sim.trajectory_hash == frozen.sim.trajectory_hash


def test_command_parsers():
    assert parse_int("12", 0, 20, "x") == 12 and parse_int(3.0, 0, 5, "x") == 3
    for bad in (True, 2.5, float("nan"), "ten", None, [1], 99):
        with pytest.raises(CommandError):
            parse_int(bad, 0, 20, "x")
    assert parse_bool(False, "x") is False
    with pytest.raises(CommandError):
        parse_bool("false", "x")
    assert parse_choice("b", ["a", "b"], "x") == "b"
    assert parse_choice("Bee", ["a", "b"], "x", {"a": "Ay", "b": "Bee"}) == "b"
    with pytest.raises(CommandError):
        parse_choice("c", ["a", "b"], "x")
