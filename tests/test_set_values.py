"""``--set KEY=VALUE`` takes every value of every key of the scenario model, as a scenario file does.

The keys come from the model itself (``Scenario.model_fields`` and each section's
fields), and so does one non-default valid value of each: from the field's type, its
bounds and its ``Literal`` choices, with :data:`EXPLICIT` only for the keys whose valid
values the type cannot give. A key added to the model is covered, or fails here.
"""

from __future__ import annotations

import json
import types
import typing
from pathlib import Path

import annotated_types
import pytest
import yaml

from swarmsim.cli import main
from swarmsim.config import Scenario
from swarmsim.dynamics import DYNAMICS
from swarmsim.errors import ScenarioError
from swarmsim.overrides import override_text, parse_override
from swarmsim.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
SECTIONS = {name: field.annotation for name, field in Scenario.model_fields.items()}
KEYS = [f"{section}.{name}" for section, model in SECTIONS.items() for name in model.model_fields]
DEFAULTS = Scenario().model_dump(mode="json")  # every key (to_dict leaves out LISTED_WHEN_SET's defaults)

#: Keys whose valid values the type cannot give: a registered name (checked by a validator,
#: typed ``str``), a map path, a list of [step, map path] pairs.
EXPLICIT = {
    "decision.strategy": "dmmd",
    "planner.movement": "cag",
    "comms.layout": "distributed",
    "radio.loss_model": "both",
    "dynamics.kind": "drift",
    "comms.map_file": "maps/q.npy",
    "dynamics.schedule": [[100, "maps/a.npy"], [200, "maps/b.npy"]],
}


def _field(key: str):
    section, name = key.split(".")
    return SECTIONS[section].model_fields[name]


def _bounds(field) -> tuple[float | None, float | None]:
    lo = hi = None
    for m in field.metadata:
        if isinstance(m, annotated_types.Ge | annotated_types.Gt):
            lo = m.ge if isinstance(m, annotated_types.Ge) else m.gt
        if isinstance(m, annotated_types.Le | annotated_types.Lt):
            hi = m.le if isinstance(m, annotated_types.Le) else m.lt
    return lo, hi


def _candidates(annotation, default, lo, hi) -> list:
    """Values of ``annotation`` other than ``default`` within ``[lo, hi]`` (strict bounds are
    left to the model: an invalid candidate is skipped), as YAML would hold them."""
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return [c for c in typing.get_args(annotation) if c != default]
    if origin in (typing.Union, types.UnionType):
        return [c for a in typing.get_args(annotation) for c in _candidates(a, default, lo, hi)]
    if annotation is type(None):
        return [] if default is None else [None]
    if annotation is bool:
        return [not default]
    if annotation in (int, float):
        number = isinstance(default, int | float) and not isinstance(default, bool)
        base = default if number else (lo if lo is not None else 1)
        steps = [base + 1, base - 1, base * 4, base] if annotation is int else [
            *([(base + hi) / 2] if hi is not None else []), *([(lo + base) / 2] if lo is not None else []),
            base * 2, base + 0.5, base / 2]
        inside = [annotation(v) for v in steps if (lo is None or v >= lo) and (hi is None or v <= hi)]
        return list(dict.fromkeys(v for v in inside if v != default))
    if origin is tuple and Ellipsis not in typing.get_args(annotation):
        args = typing.get_args(annotation)
        parts = [_candidates(a, d, None, None) or [d] for a, d in zip(args, default, strict=True)]
        return [[p[min(i, len(p) - 1)] for p in parts] for i in range(max(map(len, parts)))]
    return []  # text, a list of any length: EXPLICIT


def derived(key: str) -> list:
    field = _field(key)
    return _candidates(field.annotation, field.default, *_bounds(field))


def context(key: str) -> dict[str, str]:
    """Other keys a value of ``key`` needs: a dynamics key, a kind that uses it (from the registry)."""
    section, name = key.split(".")
    if section != "dynamics" or name == "kind":
        return {}
    return {"dynamics.kind": next(kind for kind, dynamics in DYNAMICS.items() if name in dynamics.keys)}


def as_file(values: dict[str, object]) -> str:
    """Dotted keys and values as a scenario file."""
    doc: dict[str, dict] = {}
    for key, value in values.items():
        section, name = key.split(".")
        doc.setdefault(section, {})[name] = value
    return yaml.safe_dump(doc)


def non_default_value(key: str) -> object:
    candidates = [EXPLICIT[key]] if key in EXPLICIT else derived(key)
    assert candidates, f"{key}: no value derived from its type; add a valid one to EXPLICIT"
    sets = [override_text(k, v) for k, v in context(key).items()]
    for value in candidates:
        try:
            load_scenario(None, [*sets, override_text(key, value)])
        except ScenarioError:
            continue
        return value
    raise AssertionError(f"{key}: none of {candidates} is valid; add a valid value to EXPLICIT")


def test_the_keys_come_from_the_model():
    assert len(KEYS) == sum(len(model.model_fields) for model in SECTIONS.values()) > 50
    assert {"dynamics.velocity", "dynamics.schedule", "arena.size"} <= set(KEYS)


def test_the_explicit_table_holds_only_keys_the_type_cannot_give():
    for key in EXPLICIT:
        assert key in KEYS, f"{key}: not a key of the model"
        assert derived(key) == [], f"{key}: its type gives values; drop it from EXPLICIT"


@pytest.mark.parametrize("key", KEYS)
def test_default_round_trips_through_set(key):
    section, name = key.split(".")
    default = DEFAULTS[section][name]
    text = override_text(key, default)
    parts, parsed = parse_override(text)
    assert parts == [section, name] and json.dumps(parsed) == json.dumps(default)  # types too: 1 is not 1.0
    assert load_scenario(None, [text]) == Scenario()


@pytest.mark.parametrize("key", KEYS)
def test_a_non_default_value_round_trips_as_in_a_file(key, tmp_path):
    section, name = key.split(".")
    value = non_default_value(key)
    text = override_text(key, value)
    assert "\n" not in text
    assert json.dumps(parse_override(text)[1]) == json.dumps(value)
    sets = [override_text(k, v) for k, v in context(key).items()]
    from_defaults = load_scenario(None, [*sets, text]).to_dict()[section][name]
    assert from_defaults == value != DEFAULTS[section][name]
    # validated exactly as the file: the same scenario, map paths resolved against its folder alike
    (tmp_path / "sub").mkdir()
    empty = tmp_path / "sub" / "empty.yaml"
    empty.write_text("")
    in_file = tmp_path / "sub" / "full.yaml"
    in_file.write_text(as_file({**context(key), key: value}))
    assert load_scenario(empty, [*sets, text]) == load_scenario(in_file)


def test_relative_map_paths_in_set_resolve_against_the_scenario_folder(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("")
    loaded = load_scenario(scenario, ["dynamics.kind=schedule", "dynamics.schedule=[[100, maps/a.npy], [200, /b.npy]]"])
    assert loaded.dynamics.schedule == ((100, str((tmp_path / "maps" / "a.npy").resolve())), (200, "/b.npy"))


@pytest.mark.parametrize(("override", "message"), [
    ("dynamics.velocity=[0.05]", "dynamics.velocity: expected [vx, vy] (cells per step), got [0.05]"),
    ("dynamics.velocity={x: 1}", "dynamics.velocity: expected [vx, vy] (cells per step), got {'x': 1}"),
    ("dynamics.velocity=[x, x]", "dynamics.velocity: expected a number, got 'x'"),
    ("dynamics.velocity=[2, 0]", "dynamics.velocity: at most one cell per step along each axis, got [2.0, 0.0]"),
    ("dynamics.schedule=[[0, a.npy]]", "dynamics.schedule: entry 0: the step must be an integer >= 1, got 0"),
    ("dynamics.schedule=[]", "dynamics.schedule: kind 'schedule' needs at least one [step, map_file] pair"),
    ("radio.rnage=[1, 2]", "radio.rnage: unknown key (did you mean 'radio.range'?)"),
])
def test_a_bad_list_value_is_the_file_error(override, message):
    sets = ["dynamics.kind=schedule"] if "schedule" in override else ["dynamics.kind=drift"]
    with pytest.raises(ScenarioError) as info:
        load_scenario(None, [*sets, override])
    assert str(info.value) == f"<defaults> (with --set): {message}"


# -- through the command line ---------------------------------------------------------------


@pytest.mark.parametrize(("override", "shown"), [
    ("arena.size=[1, 2]", "'[1, 2]'"), ("arena.size={a: 1}", "'{a: 1}'"), ("robot.substeps=[auto]", "'[auto]'"),
    ("comms.map_file=[a.npy]", "'[a.npy]'"), ("decision.strategy={dc: 1}", "'{dc: 1}'"),
])
def test_a_list_or_mapping_for_a_single_value_key_exits_2(override, shown, capsys):
    key = override.partition("=")[0]
    assert main(["run", str(REPO / "scenarios" / "continuous.yaml"), "--set", override]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"error: --set {key}: value must be a single scalar, got {shown}\n"


def test_run_with_a_list_value(capsys):
    argv = ["run", str(REPO / "scenarios" / "continuous.yaml"), "--set", "dynamics.kind=drift",
            "--set", "dynamics.velocity=[0.05, 0.0]", "--set", "run.max_steps=3", "--json"]
    assert main(argv) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["steps_run"] == 3
