"""Scenario loading and validation (docs/model.md): defaults, every error path, --set."""

from __future__ import annotations

from pathlib import Path

import pydantic
import pytest

from swarmsim.config import Scenario
from swarmsim.errors import ScenarioError
from swarmsim.overrides import merge_overrides, overridden_keys, parse_override
from swarmsim.scenario import load_scenario, scenario_from_dict


def write(tmp_path: Path, text: str | bytes, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def load_error(path, overrides=()) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, overrides)
    message = str(info.value)
    assert "\n" not in message, f"error message is not one line: {message!r}"
    return message


# -- defaults -------------------------------------------------------------------------------


def test_empty_file_is_the_spec_default(tmp_path):
    scenario = load_scenario(write(tmp_path, ""))
    assert scenario == Scenario()
    # docs/model.md, the named defaults
    assert scenario.arena.size == 64
    assert scenario.swarm.count == 36
    assert scenario.radio.range == 5.0
    assert scenario.radio.loss_model == "sender"
    assert scenario.run.max_steps == 9000
    assert scenario.run.stop_at_consensus is True
    assert scenario.features.fill_ratio == 0.65
    assert scenario.comms.denied_ratio == 0.5
    assert scenario.comms.layout == "continuous"
    assert scenario.comms.patch_size == 4
    assert scenario.comms.edge_quality == 0.3
    assert scenario.comms.falloff == 8.0
    assert scenario.robot.radius == 0.5
    assert scenario.robot.max_speed == 0.5
    assert scenario.robot.arrive_tolerance == 0.5
    assert scenario.robot.avoid_distance == 1.5
    assert scenario.decision.strategy == "dc"
    assert scenario.decision.explore_steps == 60
    assert scenario.decision.disseminate_steps == 120
    assert scenario.dmmd.tie == "keep"
    assert (scenario.mfdm.memory, scenario.mfdm.lock_steps, scenario.mfdm.lock_threshold) == (180, 30, 0.1)
    assert scenario.mfdm.concentration_init == 0.5
    assert scenario.gp.capacity == 100
    assert (scenario.gp.nu, scenario.gp.length_scale, scenario.gp.variance, scenario.gp.noise) == (1.5, 4.0, 1.0, 1e-4)
    assert scenario.gp.backend == "batched"
    assert scenario.planner.movement == "rb"
    assert (scenario.planner.window, scenario.planner.areas, scenario.planner.samples) == (10.0, 9, 4)
    assert scenario.planner.include_centre is False
    assert scenario.planner.explore_reward == "uncertainty"
    assert scenario.radio.empty_observation == "zero"
    assert scenario.mfdm.vote == "estimate"
    assert scenario.planner.replan_after == 40
    assert scenario.swarm.initial_belief == "random"
    assert scenario.swarm.initial_phase == "random"


def test_comment_only_file_and_none_are_defaults(tmp_path):
    assert load_scenario(write(tmp_path, "# nothing here\n")) == Scenario()
    assert scenario_from_dict(None) == Scenario()
    assert load_scenario(None) == Scenario()


def test_file_values_are_read(tmp_path):
    path = write(tmp_path, "arena:\n  size: 32\nswarm:\n  count: 10\ndecision:\n  strategy: mfdm\n")
    scenario = load_scenario(path)
    assert (scenario.arena.size, scenario.swarm.count, scenario.decision.strategy) == (32, 10, "mfdm")
    assert scenario.radio.range == 5.0  # untouched keys keep their default


def test_scenario_is_frozen():
    scenario = Scenario()
    with pytest.raises(pydantic.ValidationError):
        scenario.arena.size = 10  # type: ignore[misc]
    with pytest.raises(pydantic.ValidationError):
        scenario.arena = None  # type: ignore[misc]


def test_to_dict_round_trips():
    scenario = scenario_from_dict({"decision": {"strategy": "dmmd"}, "comms": {"layout": "uniform"}})
    again = scenario_from_dict(scenario.to_dict())
    assert again == scenario
    assert again.to_dict()["comms"]["denied_ratio"] == 0.0


def test_uniform_layout_defaults_denied_ratio_to_zero():
    assert scenario_from_dict({"comms": {"layout": "uniform"}}).comms.denied_ratio == 0.0
    assert scenario_from_dict({"comms": {"layout": "uniform", "denied_ratio": 0}}).comms.denied_ratio == 0.0


def test_int_is_accepted_for_float_keys():
    assert scenario_from_dict({"radio": {"range": 7}}).radio.range == 7.0


# -- errors: each names the file, the dotted key and the reason, on one line ---------------


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        ("arena:\n  sise: 32\n", "arena.sise", "did you mean 'arena.size'?"),
        ("arenna:\n  size: 32\n", "arenna", "did you mean 'arena'?"),
        ("radio:\n  rnage: 3\n", "radio.rnage", "did you mean 'radio.range'?"),
        ("planner:\n  include_center: true\n", "planner.include_center", "did you mean 'planner.include_centre'?"),
        ("decision:\n  strategy: dcc\n", "decision.strategy", "did you mean 'dc'?"),
        ("planner:\n  movement: cagg\n", "planner.movement", "did you mean 'cag'?"),
    ],
)
def test_misspelt_key_suggests_the_closest(tmp_path, text, key, reason):
    path = write(tmp_path, text)
    message = load_error(path)
    assert message.startswith(f"{path}: ")
    assert f"{key}:" in message
    assert reason in message


def test_unknown_key_without_a_close_match_is_still_an_error(tmp_path):
    path = write(tmp_path, "arena:\n  zzzqqq: 1\n")
    message = load_error(path)
    assert message == f"{path}: arena.zzzqqq: unknown key"


def test_unknown_top_level_section_is_an_error(tmp_path):
    message = load_error(write(tmp_path, "weather:\n  rain: 3\n"))
    assert "weather: unknown key" in message


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        ("arena:\n  size: big\n", "arena.size", "expected an integer, got 'big'"),
        ("arena:\n  size: 2.5\n", "arena.size", "expected an integer, got 2.5"),
        # strict types: a quoted number or a word is not silently converted
        ("radio:\n  range: \"5\"\n", "radio.range", "expected a number, got '5'"),
        ("run:\n  stop_at_consensus: \"yes\"\n", "run.stop_at_consensus", "expected true or false, got 'yes'"),
        ("swarm:\n  count: -3\n", "swarm.count", "must be greater than or equal to 1, got -3"),
        ("swarm:\n  count: 0\n", "swarm.count", "greater than or equal to 1"),
        ("comms:\n  denied_ratio: 1.5\n", "comms.denied_ratio", "less than or equal to 1"),
        ("comms:\n  denied_ratio: -0.1\n", "comms.denied_ratio", "greater than or equal to 0"),
        ("features:\n  fill_ratio: 1.01\n", "features.fill_ratio", "less than or equal to 1"),
        ("features:\n  fill_ratio: -0.5\n", "features.fill_ratio", "greater than or equal to 0"),
        ("features:\n  fill_ratio: .nan\n", "features.fill_ratio", "finite"),
        ("comms:\n  layout: spiral\n", "comms.layout", "expected 'continuous', 'distributed' or 'uniform', got 'spiral'"),
        ("radio:\n  range: 0\n", "radio.range", "greater than 0"),
        ("radio:\n  loss_model: receiver\n", "radio.loss_model", "'sender' or 'both'"),
        ("planner:\n  areas: 8\n", "planner.areas", "square number"),
        ("gp:\n  nu: 2.0\n", "gp.nu", "1.5"),
        ("run:\n  max_steps: [1, 2]\n", "run.max_steps", "expected an integer, got [1, 2]"),
        ("robot:\n  substeps: many\n", "robot.substeps", "expected 'auto' or an integer, got 'many'"),
        ("arena: 5\n", "arena", "expected a mapping of keys, got 5"),
        ("arena:\n", "arena", "empty section"),
    ],
)
def test_bad_values_name_key_and_reason(tmp_path, text, key, reason):
    path = write(tmp_path, text)
    message = load_error(path)
    assert message.startswith(f"{path}: {key}: ")
    assert reason in message


@pytest.mark.parametrize("key", ["swarm.count", "arena.size", "planner.samples", "radio.range", "comms.denied_ratio"])
def test_boolean_is_not_a_number(key):
    # YAML `true` is a bool; pydantic's lax mode would silently read it as 1.
    section, name = key.split(".")
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict({section: {name: True}}, "f.yaml")
    assert f"f.yaml: {key}: " in str(info.value)


def test_uniform_layout_with_explicit_nonzero_denied_ratio_is_an_error(tmp_path):
    path = write(tmp_path, "comms:\n  layout: uniform\n  denied_ratio: 0.2\n")
    message = load_error(path)
    assert message.startswith(f"{path}: comms")
    assert "uniform" in message and "denied_ratio" in message


def test_uniform_layout_with_boolean_denied_ratio_is_an_error():
    # `denied_ratio: true` must not slip through as 1.0 next to a uniform layout.
    with pytest.raises(ScenarioError, match="comms.denied_ratio"):
        scenario_from_dict({"comms": {"layout": "uniform", "denied_ratio": True}})


def test_too_many_robots_for_the_arena(tmp_path):
    # 200 robots of radius 0.5 cover 200*pi*0.25 = 157 of (8-1)^2 = 49 units^2: 321 % > 35 %
    path = write(tmp_path, "arena:\n  size: 8\nswarm:\n  count: 200\n")
    message = load_error(path)
    assert message.startswith(f"{path}: ")
    assert "swarm.count" in message and "do not fit" in message


def test_robot_wider_than_arena(tmp_path):
    message = load_error(write(tmp_path, "arena:\n  size: 4\nrobot:\n  radius: 2.5\n"))
    assert "robot.radius" in message


def test_patch_wider_than_the_arena_is_an_error():
    # Before this check a 80-cell patch in a 64-cell arena was clipped to 64 without a word.
    with pytest.raises(ScenarioError, match=r"comms.patch_size: 80 is larger than the arena \(arena.size 64\)"):
        scenario_from_dict({"comms": {"layout": "distributed", "patch_size": 80}})


@pytest.mark.parametrize(
    ("shape", "cells", "fits"),
    # 5 % of 64x64 = round(204.8) = 205 denied cells. A 16x16 square has 256 cells (14x14 = 196 fits);
    # a 16-cell disc keeps the cells whose centre lies within 8 of (7.5, 7.5): 208 of them (15: 177).
    [("square", 256, 14), ("disc", 208, 15)],
)
def test_a_patch_with_more_cells_than_the_denied_target_is_an_error(shape, cells, fits):
    comms = {"layout": "distributed", "patch_size": 16, "patch_shape": shape, "denied_ratio": 0.05}
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict({"comms": comms})
    message = str(info.value)
    assert f"comms.patch_size: one 16x16 {shape} patch has {cells} cells, more than the 205 denied cells" in message
    assert f"use comms.patch_size {fits} or less" in message
    # The largest patch the hint names is accepted.
    assert scenario_from_dict({"comms": {**comms, "patch_size": fits}}).comms.patch_size == fits


def test_a_patch_as_wide_as_the_arena_fits_but_can_exceed_the_target():
    # 64x64 = 4096 cells against round(0.5 * 4096) = 2048 denied cells.
    with pytest.raises(ScenarioError, match="4096 cells, more than the 2048 denied cells"):
        scenario_from_dict({"comms": {"layout": "distributed", "patch_size": 64}})


@pytest.mark.parametrize(
    "comms",
    [
        {"layout": "continuous", "patch_size": 80},  # the continuous layout draws no patches
        {"layout": "distributed", "patch_size": 16, "denied_ratio": 0.0},  # nothing to deny
    ],
)
def test_patch_checks_apply_only_where_patches_are_drawn(comms):
    assert scenario_from_dict({"comms": comms}).comms.patch_size == comms["patch_size"]


def test_the_default_swarm_fits():
    # 36 * pi * 0.25 / 63^2 = 0.71 %: far below the 35 % bound
    assert Scenario().swarm.count == 36


def test_two_errors_are_joined_on_one_line(tmp_path):
    message = load_error(write(tmp_path, "arena:\n  size: 2.5\nswarm:\n  count: x\n"))
    assert "arena.size" in message and "swarm.count" in message


def test_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    assert load_error(path).startswith(f"{path}: no such file, and no shipped scenario of that name (shipped: ")


def test_directory_is_not_a_scenario(tmp_path):
    assert "is a directory" in load_error(tmp_path)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("arena: [1, 2\n", "malformed YAML at line 2"),
        ("arena:\n\tsize: 3\n", "malformed YAML at line 2, column 1"),
        ("- 1\n- 2\n", "must be a mapping of sections, got list"),
        ("just a string\n", "must be a mapping of sections, got str"),
        (b"\xff\xfe\x00\x01", "not a text file"),
        (b"arena:\x00\n", "not a text file"),
    ],
)
def test_malformed_files(tmp_path, text, reason):
    path = write(tmp_path, text)
    message = load_error(path)
    assert message.startswith(f"{path}: ")
    assert reason in message


def test_map_file_is_resolved_against_the_scenario_folder(tmp_path):
    sub = tmp_path / "maps"
    sub.mkdir()
    path = write(sub, "comms:\n  map_file: q.npy\n")
    assert load_scenario(path).comms.map_file == str((sub / "q.npy").resolve())


# -- --set overrides ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "parts", "value"),
    [
        ("decision.strategy=dmmd", ["decision", "strategy"], "dmmd"),
        ("run.max_steps=100", ["run", "max_steps"], 100),
        ("radio.range=2.5", ["radio", "range"], 2.5),
        ("planner.include_centre=true", ["planner", "include_centre"], True),
        ("comms.map_file=a=b.npy", ["comms", "map_file"], "a=b.npy"),  # only the first '=' splits
        (" arena.size =12", ["arena", "size"], 12),
        ("arena.size=", ["arena", "size"], None),
        ("dynamics.velocity=[0.05, 0.0]", ["dynamics", "velocity"], [0.05, 0.0]),  # a list-valued key
        ("dynamics.schedule=[]", ["dynamics", "schedule"], []),
        ("dynamics.schedule=[[100, maps/a.npy]]", ["dynamics", "schedule"], [[100, "maps/a.npy"]]),
        ("arena.sise=[1, 2]", ["arena", "sise"], [1, 2]),  # an unknown key: the model's "unknown key"
    ],
)
def test_parse_override(text, parts, value):
    assert parse_override(text) == (parts, value)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("decision.strategy", "expected KEY=VALUE"),
        ("a.b.c=1", "KEY must be SECTION.NAME"),
        ("strategy=dc", "KEY must be SECTION.NAME"),
        (".x=1", "KEY must be SECTION.NAME"),
        ("arena.size=[1, 2]", "single scalar"),
        ("arena.size={a: 1}", "single scalar"),
    ],
)
def test_bad_override_syntax(text, reason):
    with pytest.raises(ScenarioError) as info:
        parse_override(text)
    assert reason in str(info.value) and "\n" not in str(info.value)


def test_overrides_apply_on_top_of_the_file(tmp_path):
    path = write(tmp_path, "decision:\n  strategy: dc\narena:\n  size: 32\n")
    scenario = load_scenario(path, ["decision.strategy=dmmd", "run.max_steps=77", "planner.include_centre=true"])
    assert scenario.decision.strategy == "dmmd"
    assert scenario.run.max_steps == 77
    assert scenario.planner.include_centre is True
    assert scenario.arena.size == 32  # the file's own value stays


def test_later_override_wins():
    assert load_scenario(None, ["run.seed=1", "run.seed=2"]).run.seed == 2


def test_overrides_are_validated_like_the_file(tmp_path):
    path = write(tmp_path, "")
    message = load_error(path, ["decision.stratgy=dmmd"])
    assert message.startswith(f"{path} (with --set): decision.stratgy: unknown key")
    assert "did you mean 'decision.strategy'?" in message
    assert "swarm.count" in load_error(path, ["swarm.count=-1"])
    assert "arena.size: expected an integer, got nothing" in load_error(path, ["arena.size="])
    assert "swarm.count: expected an integer, got 'lots'" in load_error(path, ["swarm.count=lots"])
    assert "swarm.count: expected an integer, got true" in load_error(path, ["swarm.count=true"])
    assert "comms" in load_error(path, ["comms.layout=uniform", "comms.denied_ratio=0.3"])


def test_override_into_a_scalar_section_is_an_error():
    with pytest.raises(ScenarioError, match="not a mapping"):
        merge_overrides({"arena": 5}, ["arena.size=3"])


def test_merge_does_not_mutate_the_input():
    data = {"arena": {"size": 10}}
    merged = merge_overrides(data, ["arena.size=20"])
    assert data == {"arena": {"size": 10}} and merged == {"arena": {"size": 20}}


def test_overridden_keys():
    assert overridden_keys(["decision.strategy=dmmd", "run.seed=4"]) == {"decision.strategy": "dmmd", "run.seed": 4}


# -- through the command line: exit 2, one line on stderr, no traceback ------------------


BAD_CLI_INPUTS = [
    ("misspelt", "arena:\n  sise: 32\n", [], "did you mean 'arena.size'?"),
    ("malformed", "arena: [1, 2\n", [], "malformed YAML"),
    ("uniform", "comms:\n  layout: uniform\n  denied_ratio: 0.5\n", [], "uniform"),
    ("crowded", "arena:\n  size: 8\nswarm:\n  count: 200\n", [], "do not fit"),
    ("badset", "", ["--set", "decision.strategy"], "expected KEY=VALUE"),
    ("badsetvalue", "", ["--set", "features.fill_ratio=2"], "features.fill_ratio"),
]


@pytest.mark.parametrize(("name", "text", "extra", "reason"), BAD_CLI_INPUTS, ids=[c[0] for c in BAD_CLI_INPUTS])
def test_cli_bad_scenario_exit_2_one_line(tmp_path, cli, name, text, extra, reason):
    path = write(tmp_path, text)
    proc = cli("run", str(path), *extra)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert reason in lines[0]
    assert proc.stdout == ""


def test_cli_missing_file_exit_2(tmp_path, cli):
    proc = cli("run", str(tmp_path / "absent.yaml"), "--json")
    assert proc.returncode == 2
    [line] = proc.stderr.splitlines()
    assert line.startswith(f"error: {tmp_path / 'absent.yaml'}: no such file, and no shipped scenario")
    assert proc.stdout == ""


def test_cli_bad_input_in_process(tmp_path, capsys):
    # The same contract through cli.main (fast): more cases than the subprocess tests.
    from swarmsim.cli import main

    cases = [
        ["run", str(write(tmp_path, "swarm:\n  count: -1\n", "a.yaml"))],
        ["run", str(write(tmp_path, "", "b.yaml")), "--seed", "-1"],
        ["run", str(write(tmp_path, "", "c.yaml")), "--set", "a.b.c=1"],
        ["run", str(write(tmp_path, "", "d.yaml")), "--trace", str(tmp_path / "no" / "such" / "t.csv")],
        ["run"],
        ["frobnicate"],
    ]
    for argv in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and err.startswith("error: "), (argv, err)


def test_a_section_named_root_is_an_unknown_key():
    with pytest.raises(ScenarioError, match=r"^<scenario>: __root__: unknown key"):
        scenario_from_dict({"__root__": {}})


def test_an_unknown_section_lists_the_sections(capsys):
    """`--set foo.bar=1`: no section is close to 'foo', so the message lists them all (issue 23)."""
    from swarmsim.cli import main

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "uniform.yaml"
    assert main(["run", str(scenario), "--set", "foo.bar=1"]) == 2
    err = capsys.readouterr().err
    assert err == (f"error: {scenario} (with --set): foo: unknown key "
                   f"(the sections are {', '.join([*Scenario.model_fields, 'plugins'])})\n")
    with pytest.raises(ScenarioError, match=r"comm: unknown key \(did you mean 'comms'\?\)$"):
        scenario_from_dict({"comm": {"x": 1}})
