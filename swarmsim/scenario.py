"""Scenario: the typed, frozen model of every parameter of docs/model.md, and its loading.

A scenario is a YAML file whose sections and keys are the parameter names of
docs/model.md. Every key has a default, so an empty file is a valid scenario. Unknown
keys, wrong types and out-of-range values are errors that name the file, the
dotted key and the reason, and suggest the closest valid key for a misspelling.

`load_scenario` reads a file; `scenario_from_dict` validates a mapping;
`apply_overrides` applies ``--set KEY=VALUE`` strings. All of them raise
:class:`ScenarioError`, whose message is a single line.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from swarmsim.errors import ScenarioError

# Strict: YAML `true` is not a number and "5" is not 5; an int is still accepted for a float.
_STRICT = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class _Section(BaseModel):
    model_config = _STRICT


class ArenaConfig(_Section):
    """The square arena, ``size x size`` units, one grid cell per unit."""

    size: int = Field(64, ge=4, le=4096)


class SwarmConfig(_Section):
    """The robots as a group: how many, and how they start."""

    count: int = Field(36, ge=1, le=20000)
    initial_belief: Literal["random", "balanced"] = "random"
    initial_phase: Literal["random", "zero"] = "random"


class RobotConfig(_Section):
    """One robot's body and motion."""

    radius: float = Field(0.5, gt=0, le=10)
    max_speed: float = Field(0.5, gt=0, le=10)
    arrive_tolerance: float = Field(0.5, gt=0, le=100)
    avoid_distance: float = Field(1.5, ge=0, le=100)
    # "auto": enough sub-steps that a closing pair at max_speed moves at most the collision
    # slop per sub-step (20 at the default speed); an int fixes the number.
    substeps: Literal["auto"] | int = "auto"

    @field_validator("substeps")
    @classmethod
    def _substeps_range(cls, value):
        if value != "auto" and not 1 <= value <= 1000:
            raise ValueError(f"must be 'auto' or an integer in 1..1000, got {value}")
        return value


class RadioConfig(_Section):
    """Heartbeats and acknowledgements within a fixed range."""

    range: float = Field(5.0, gt=0, le=1000)
    loss_model: Literal["sender", "both"] = "sender"
    # What a robot records in a step in which it heard nobody and nobody answered it:
    # "zero" stores obs_c = 0 (its broadcast went unanswered); "skip" stores nothing.
    empty_observation: Literal["zero", "skip"] = "zero"


class FeaturesConfig(_Section):
    """The floor features the swarm must judge."""

    fill_ratio: float = Field(0.65, ge=0, le=1)


class CommsConfig(_Section):
    """The communication-quality map q_c."""

    denied_ratio: float = Field(0.5, ge=0, le=1)
    layout: Literal["continuous", "distributed", "uniform"] = "continuous"
    patch_size: int = Field(4, ge=1, le=4096)
    patch_shape: Literal["square", "disc"] = "square"
    edge_quality: float = Field(0.3, ge=0, le=1)
    falloff: float = Field(8.0, gt=0, le=10000)
    map_file: str | None = None

    @model_validator(mode="before")
    @classmethod
    def _uniform_has_no_denied_cells(cls, data: Any) -> Any:
        if isinstance(data, Mapping) and data.get("layout") == "uniform":
            data = dict(data)
            ratio = data.get("denied_ratio", 0)
            if not isinstance(ratio, bool) and isinstance(ratio, int | float) and ratio != 0:
                raise ValueError("layout 'uniform' has no denied cells; denied_ratio must be 0 or unset")
            data["denied_ratio"] = 0.0 if ratio in (0, None) else ratio
        return data


class DecisionConfig(_Section):
    """The exploration/dissemination loop and the decision strategy."""

    strategy: str = "dc"
    explore_steps: int = Field(60, ge=1, le=1_000_000)
    disseminate_steps: int = Field(120, ge=1, le=1_000_000)

    @field_validator("strategy")
    @classmethod
    def _known_strategy(cls, value: str) -> str:
        from swarmsim.strategies import STRATEGIES

        return _check_registered(value, STRATEGIES, "strategy")


class DmmdConfig(_Section):
    """DMMD's majority rule."""

    tie: Literal["keep", "one"] = "keep"


class MfdmConfig(_Section):
    """MFDM's concentration, contact memory and lock-in."""

    memory: int = Field(180, ge=0, le=1_000_000)
    lock_steps: int = Field(30, ge=1, le=1_000_000)
    lock_threshold: float = Field(0.1, gt=0, lt=0.5)
    concentration_init: float = Field(0.5, ge=0, le=1)
    concentration_rate: float = Field(0.1, gt=0, le=1)
    # What an MFDM heartbeat carries and what the robot itself votes with at the end of D:
    # "estimate" = the feature its cumulative estimate favours; "belief" = its belief.
    vote: Literal["estimate", "belief"] = "estimate"


class GpConfig(_Section):
    """Each robot's Gaussian-process map of communication quality."""

    capacity: int = Field(100, ge=1, le=2000)
    nu: Literal[0.5, 1.5, 2.5] = 1.5
    length_scale: float = Field(4.0, gt=0, le=1e6)
    variance: float = Field(1.0, gt=0, le=1e6)
    noise: float = Field(1e-4, gt=0, le=1e3)
    backend: Literal["batched", "sklearn"] = "batched"
    # Forgetting, off by default: an observation older than max_age steps is replaced first
    # and left out of every fit; time_scale multiplies the kernel by exp(-|t - t'| / time_scale).
    max_age: int | None = Field(None, ge=1, le=100_000_000)
    time_scale: float | None = Field(None, gt=0, le=1e9)


class DynamicsConfig(_Section):
    """How the communication map changes during a run (docs/model.md, "Dynamic maps")."""

    kind: Literal["static", "drift", "grow", "redraw", "schedule"] = "static"
    velocity: tuple[float, float] = (0.01, 0.0)  # drift: cells per step along x and y
    edges: Literal["wrap", "reflect"] = "wrap"  # drift: what the walls do to the region
    ratio_min: float = Field(0.25, ge=0, le=1)  # grow: the denied ratio's lower bound
    ratio_max: float = Field(0.75, ge=0, le=1)  # grow: its upper bound
    period: int = Field(6000, ge=1, le=100_000_000)  # grow: steps of one min -> max -> min cycle
    every: int = Field(1000, ge=1, le=100_000_000)  # redraw: steps between fresh maps
    update_every: int = Field(1, ge=1, le=100_000_000)  # drift, grow: steps between map updates
    schedule: tuple[tuple[int, str], ...] = ()  # schedule: [step, map_file] pairs

    @field_validator("velocity", mode="before")
    @classmethod
    def _velocity_pair(cls, value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) == 2:
            return tuple(value)
        raise ValueError(f"expected [vx, vy] (cells per step), got {value!r}")

    @field_validator("velocity")
    @classmethod
    def _at_most_one_cell(cls, value: tuple[float, float]) -> tuple[float, float]:
        if max(abs(value[0]), abs(value[1])) > 1:
            raise ValueError(f"at most one cell per step along each axis, got {list(value)}")
        return value

    @field_validator("schedule", mode="before")
    @classmethod
    def _schedule_pairs(cls, value: Any) -> Any:
        if not isinstance(value, list | tuple):
            raise ValueError(f"expected a list of [step, map_file] pairs, got {value!r}")
        pairs, last = [], 0
        for k, pair in enumerate(value):
            if not (isinstance(pair, list | tuple) and len(pair) == 2):
                raise ValueError(f"entry {k}: expected [step, map_file], got {pair!r}")
            step, name = pair
            if isinstance(step, bool) or not isinstance(step, int) or step < 1:
                raise ValueError(f"entry {k}: the step must be an integer >= 1, got {step!r}")
            if step <= last:
                raise ValueError(f"entry {k}: steps must increase strictly, got {step} after {last}")
            if not isinstance(name, str) or not name.strip():
                raise ValueError(f"entry {k}: expected the path of a map file, got {name!r}")
            pairs.append((step, name))
            last = step
        return tuple(pairs)


class PlannerConfig(_Section):
    """Where a robot moves next: the window, its areas and the choice rule."""

    movement: str = "rb"
    window: float = Field(10.0, gt=0, le=10000)
    areas: int = Field(9, ge=1, le=10000)
    samples: int = Field(4, ge=1, le=64)
    include_centre: bool = False
    explore_reward: Literal["uncertainty", "certainty"] = "uncertainty"
    replan_after: int = Field(40, ge=1, le=1_000_000)

    @field_validator("movement")
    @classmethod
    def _known_planner(cls, value: str) -> str:
        from swarmsim.planners import PLANNERS

        return _check_registered(value, PLANNERS, "movement")

    @field_validator("areas")
    @classmethod
    def _square_number(cls, value: int) -> int:
        side = math.isqrt(value)
        if side * side != value:
            raise ValueError(f"must be a square number (1, 4, 9, 16, ...), got {value}")
        return value


class RunConfig(_Section):
    """How long a run lasts and how it is seeded."""

    max_steps: int = Field(9000, ge=1, le=100_000_000)
    stop_at_consensus: bool = True
    seed: int = Field(0, ge=0, le=2**63 - 1)


class Scenario(_Section):
    """A complete, validated, immutable scenario. ``Scenario()`` is the default scenario."""

    arena: ArenaConfig = ArenaConfig()
    swarm: SwarmConfig = SwarmConfig()
    robot: RobotConfig = RobotConfig()
    radio: RadioConfig = RadioConfig()
    features: FeaturesConfig = FeaturesConfig()
    comms: CommsConfig = CommsConfig()
    decision: DecisionConfig = DecisionConfig()
    dmmd: DmmdConfig = DmmdConfig()
    mfdm: MfdmConfig = MfdmConfig()
    gp: GpConfig = GpConfig()
    planner: PlannerConfig = PlannerConfig()
    dynamics: DynamicsConfig = DynamicsConfig()
    run: RunConfig = RunConfig()

    @model_validator(mode="after")
    def _robots_fit(self) -> Scenario:
        size, r, n = self.arena.size, self.robot.radius, self.swarm.count
        if 2 * r >= size:
            raise ValueError(f"robot.radius: {r} does not fit in a {size}x{size} arena")
        covered = n * math.pi * r * r / ((size - 2 * r) ** 2)
        if covered > 0.35:
            raise ValueError(
                f"swarm.count: {n} robots of radius {r} do not fit in a {size}x{size} arena "
                f"(they would cover {covered:.0%} of it; at most 35% is allowed)"
            )
        return self

    @model_validator(mode="after")
    def _patches_fit(self) -> Scenario:
        check_patches(self)
        return self

    @model_validator(mode="after")
    def _dynamics_fit(self) -> Scenario:
        check_dynamics(self)
        return self

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a plain nested dict (every key, defaults included)."""
        return self.model_dump(mode="json")


def check_patches(scenario: Scenario) -> None:
    """A generated distributed layout needs patches that fit the arena and at least one whole patch.

    A patch wider than the arena would be clipped silently, and a patch with more cells
    than the ``round(denied_ratio * size**2)`` denied cells asked for would be trimmed
    to less than one patch: neither is the "many, small" areas the layout stands for.
    """
    comms, size = scenario.comms, scenario.arena.size
    if comms.layout != "distributed" or comms.map_file:
        return
    patch = comms.patch_size
    if patch > size:
        raise ValueError(f"comms.patch_size: {patch} is larger than the arena (arena.size {size})")
    target = int(round(comms.denied_ratio * size * size))
    from swarmsim.world import patch_offsets  # world imports this module

    cells = len(patch_offsets(patch, comms.patch_shape))
    if 0 < target < cells:
        fits = max((p for p in range(1, patch) if len(patch_offsets(p, comms.patch_shape)) <= target), default=None)
        hint = f"; use comms.patch_size {fits} or less" if fits else ""
        raise ValueError(
            f"comms.patch_size: one {patch}x{patch} {comms.patch_shape} patch has {cells} cells, more than the "
            f"{target} denied cells comms.denied_ratio {comms.denied_ratio:g} asks for in a {size}x{size} "
            f"arena{hint}"
        )


#: The dynamics keys each kind uses; giving another one a value other than its default is an error.
DYNAMICS_KEYS = {
    "static": (),
    "drift": ("velocity", "edges", "update_every"),
    "grow": ("ratio_min", "ratio_max", "period", "update_every"),
    "redraw": ("every",),
    "schedule": ("schedule",),
}


def check_dynamics(scenario: Scenario) -> None:
    """The checks of the ``dynamics`` section that need other keys; messages name their key."""
    dyn, comms = scenario.dynamics, scenario.comms
    kind = dyn.kind
    defaults = DynamicsConfig()
    for key in DynamicsConfig.model_fields:
        # A key at its default is harmless, and must be: a resolved scenario (to_dict) lists every key.
        if key != "kind" and key not in DYNAMICS_KEYS[kind] and getattr(dyn, key) != getattr(defaults, key):
            users = [k for k, keys in DYNAMICS_KEYS.items() if key in keys]
            raise ValueError(f"dynamics.{key}: not used by kind '{kind}' (only by {', '.join(users)})")
    if kind in ("drift", "grow", "redraw"):
        if comms.map_file:
            raise ValueError(f"dynamics.kind: '{kind}' changes a generated layout, but comms.map_file is set "
                             "(a changing map from files is kind 'schedule')")
        if comms.layout == "uniform":
            raise ValueError(f"dynamics.kind: '{kind}' needs denied cells; layout 'uniform' has none")
    if kind == "grow":
        if dyn.ratio_min > dyn.ratio_max:
            raise ValueError(f"dynamics.ratio_min: {dyn.ratio_min} is greater than dynamics.ratio_max "
                             f"{dyn.ratio_max}")
        if not dyn.ratio_min <= comms.denied_ratio <= dyn.ratio_max:
            raise ValueError(f"comms.denied_ratio: {comms.denied_ratio} lies outside [dynamics.ratio_min, "
                             f"dynamics.ratio_max] = [{dyn.ratio_min}, {dyn.ratio_max}]; the grow schedule "
                             "starts from it")
    if kind == "schedule" and not dyn.schedule:
        raise ValueError("dynamics.schedule: kind 'schedule' needs at least one [step, map_file] pair")


def _check_registered(value: str, registry: Mapping[str, Any], what: str) -> str:
    if value in registry:
        return value
    names = sorted(registry)
    close = difflib.get_close_matches(value, names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise ValueError(f"unknown {what} '{value}'; choose one of {', '.join(names)}{hint}")


def _section_fields(loc: tuple[Any, ...]) -> list[str]:
    model: type[BaseModel] = Scenario
    for part in loc[:-1]:
        field = model.model_fields.get(str(part))
        if field is None or not (isinstance(field.annotation, type) and issubclass(field.annotation, BaseModel)):
            return []
        model = field.annotation
    return list(model.model_fields)


#: Keys that existed once, and the key that replaced each: a scenario that still uses one
#: gets the usual unknown-key error, with the replacement as its hint.
RETIRED_KEYS = {"mfdm.own_vote": "mfdm.vote"}

_KEYED_MESSAGE = re.compile(r"^([a-z_]+\.[a-z_]+): (.*)$", re.S)

#: pydantic's type errors, as what the key expects.
_EXPECTED = {
    "int_type": "an integer", "int_parsing": "an integer", "int_from_float": "an integer",
    "float_type": "a number", "float_parsing": "a number", "bool_type": "true or false",
    "bool_parsing": "true or false", "string_type": "text", "finite_number": "a finite number",
    "model_type": "a mapping of keys", "dict_type": "a mapping of keys",
}


def _shown(value: Any) -> str:
    """A rejected value as it was written (YAML spelling), shortened to one short phrase."""
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, Mapping):
        return "a mapping"
    text = " ".join(repr(value).split())
    return text if len(text) <= 60 else text[:57] + "..."


def _reason(err: Mapping[str, Any]) -> str:
    """One error's reason, echoing the rejected value: ``expected an integer, got 'lots'``."""
    kind, msg = err["type"], err["msg"]
    if kind in _EXPECTED:
        return f"expected {_EXPECTED[kind]}, got {_shown(err.get('input'))}"
    if msg.startswith("Input should be "):
        rest = msg.removeprefix("Input should be ")
        lead = "expected" if kind == "literal_error" else "must be"
        return f"{lead} {rest}, got {_shown(err.get('input'))}"
    return msg.removeprefix("Value error, ")


def _format_errors(error: ValidationError) -> str:
    parts = []
    for err in error.errors():
        # A section literally named __root__ is an unknown key like any other, not the model's root.
        loc = tuple(err["loc"]) if err["type"] == "extra_forbidden" else tuple(p for p in err["loc"] if p != "__root__")
        key = ".".join(str(p) for p in loc) or "(top level)"
        if err["type"] == "extra_forbidden":
            close = difflib.get_close_matches(str(loc[-1]), _section_fields(loc), n=1)
            if len(loc) == 1:
                close = close or difflib.get_close_matches(str(loc[-1]), list(Scenario.model_fields), n=1)
            hint = f" (did you mean '{'.'.join([*map(str, loc[:-1]), close[0]])}'?)" if close else ""
            if key in RETIRED_KEYS:
                hint = f" (replaced by '{RETIRED_KEYS[key]}')"
            parts.append(f"{key}: unknown key{hint}")
        else:
            msg = _reason(err)
            named = _KEYED_MESSAGE.match(msg) if not loc else None
            if named:  # a check across sections names its own key
                key, msg = named.group(1), named.group(2)
            if len(loc) > 2:  # a union's branch (robot.substeps.int): the key is SECTION.NAME
                key = ".".join(str(p) for p in loc[:2])
                if parts and parts[-1].startswith(f"{key}: expected ") and msg.startswith("expected "):
                    # the branches of one union: "expected 'auto' or an integer, got 'x'"
                    first, _, got = parts[-1].removeprefix(f"{key}: expected ").rpartition(", got ")
                    this, _, got_too = msg.removeprefix("expected ").rpartition(", got ")
                    if got == got_too:
                        parts[-1] = f"{key}: expected {first} or {this}, got {got}"
                        continue
            parts.append(f"{key}: {msg}")
    return "; ".join(parts)


def scenario_from_dict(data: Any, source: str = "<scenario>") -> Scenario:
    """Validate a mapping (as read from YAML) into a :class:`Scenario`."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario must be a mapping of sections, got {type(data).__name__}")
    for name, section in data.items():
        if not isinstance(name, str):
            raise ScenarioError(f"{source}: section names must be strings, got {name!r}")
        if section is None:
            raise ScenarioError(f"{source}: {name}: empty section (remove it or give it keys)")
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(f"{source}: {_format_errors(exc)}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: document is nested too deeply") from None
    except UnicodeError:  # lone surrogates from a non-UTF-8 command line
        raise ScenarioError(f"{source}: a key or value is not valid Unicode text") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects a key given twice in one mapping (plain PyYAML keeps the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
                if key_node.value in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key_node.value!r}", key_node.start_mark)
                seen.add(key_node.value)
        return super().construct_mapping(node, deep=deep)


def _safe_load_unique(text: str) -> Any:
    loader = _UniqueKeyLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def read_yaml(path: str | Path) -> Any:
    """Read a YAML document safely, turning every failure into a one-line ScenarioError."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None
    if len(raw) > 10_000_000:
        raise ScenarioError(f"{path}: file is too large to be a scenario ({len(raw)} bytes)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (invalid UTF-8)") from None
    if "\x00" in text:
        raise ScenarioError(f"{path}: not a text file (contains NUL bytes)")
    try:
        return _safe_load_unique(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioError(f"{path}: malformed YAML{where}: {problem}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: document is nested too deeply") from None
    except Exception as exc:  # a safe constructor's own failure (bad !!timestamp, 5000-digit int, ...)
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError(f"{path}: malformed YAML: {reason}") from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` into a dotted key path and a YAML-parsed value."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected KEY=VALUE, e.g. decision.strategy=dmmd")
    key, _, value_text = text.partition("=")
    key = key.strip()
    parts = key.split(".")
    if len(parts) != 2 or not all(parts):
        raise ScenarioError(f"--set {text!r}: KEY must be SECTION.NAME, e.g. decision.strategy")
    try:
        value = yaml.safe_load(value_text) if value_text.strip() else None
    except Exception:  # not YAML (or a constructor failed): validate the raw text as given
        value = value_text
    if isinstance(value, Mapping | list):
        raise ScenarioError(f"--set {key}: value must be a single scalar, got {value_text!r}")
    return parts, value


def merge_overrides(data: Any, overrides: Iterable[str]) -> dict[str, Any]:
    """Apply ``KEY=VALUE`` strings to a raw scenario mapping (not yet validated)."""
    merged: dict[str, Any] = {k: dict(v) if isinstance(v, Mapping) else v for k, v in (data or {}).items()}
    for text in overrides:
        (section, name), value = parse_override(text)
        target = merged.setdefault(section, {})
        if not isinstance(target, dict):
            raise ScenarioError(f"--set {section}.{name}: section '{section}' is not a mapping")
        target[name] = value
    return merged


def _is_sweep_file(data: Any) -> bool:
    """Whether a mapping read as a scenario is a sweep file instead (``swarmsim.sweep``'s keys only)."""
    from swarmsim.sweep import SWEEP_KEYS

    return isinstance(data, Mapping) and "scenario" in data and all(key in SWEEP_KEYS for key in data)


def load_scenario(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Scenario:
    """Load and validate a scenario file, with ``--set`` style overrides applied on top.

    ``path=None`` starts from the defaults. A relative ``comms.map_file`` or map file of
    ``dynamics.schedule`` is resolved against the scenario file's folder.
    """
    overrides = list(overrides)
    source = str(path) if path is not None else "<defaults>"
    data = read_yaml(path) if path is not None else {}
    if data is not None and not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario must be a mapping of sections, got {type(data).__name__}")
    if _is_sweep_file(data):
        raise ScenarioError(f"{source}: this is a sweep file, not a scenario: use swarmsim sweep {source} --out DIR")
    if overrides:
        merged = merge_overrides(data, overrides)
        source = f"{source} (with --set)"
    else:
        merged = data
    scenario = scenario_from_dict(merged, source)
    if path is None:
        return scenario

    def resolve(name: str) -> str:
        return name if Path(name).is_absolute() else str((Path(path).parent / name).resolve())

    if scenario.comms.map_file:
        comms = scenario.comms.model_copy(update={"map_file": resolve(scenario.comms.map_file)})
        scenario = scenario.model_copy(update={"comms": comms})
    if scenario.dynamics.schedule:
        schedule = tuple((step, resolve(name)) for step, name in scenario.dynamics.schedule)
        dynamics = scenario.dynamics.model_copy(update={"schedule": schedule})
        scenario = scenario.model_copy(update={"dynamics": dynamics})
    return scenario


def overridden_keys(overrides: Iterable[str]) -> dict[str, Any]:
    """The dotted keys and parsed values of ``--set`` strings, for recording in results."""
    out = {}
    for text in overrides:
        parts, value = parse_override(text)
        out[".".join(parts)] = value
    return out
