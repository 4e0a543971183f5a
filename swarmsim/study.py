"""Study files: what ``swarmsim tune`` searches, over which cells, for which objectives (docs/tuning.md).

A study file is YAML, validated strictly before anything runs::

    description: free text                      # optional
    scenario: ../continuous.yaml                # base scenario, relative to this file
    set: {comms.denied_ratio: 0.5}              # optional fixed keys
    cells:                                      # optional grid: every trial runs every cell
      planner.movement: [rb, cag, caco]
    search:                                     # required: the parameters the sampler picks
      robot.max_speed: {low: 0.2, high: 1.0}    # float key: a float range (log: true, step: x)
      comms.patch_size: {low: 2, high: 12}      # int key: an int range
      dmmd.tie: {choices: [keep, one]}
    objectives:                                 # or objective: {...} alone
      - {maximize: speedup, baseline: {planner.movement: rb}, aggregate: min}
      - {maximize: correct_fraction, aggregate: mean}
    constraints:                                # optional: "faster without sacrificing accuracy"
      - {metric: correct_fraction, at_least: baseline, margin: 0.1, baseline: {planner.movement: rb}}
    replicates: 6                               # per cell and trial
    trials: 100                                 # the total the study reaches (a rerun continues)
    seed: 1                                     # root seed of the replicates and of the sampler
    race: {block: 2, margin: 0.25, warmup: 10}  # optional; race: false turns racing off

Every cell's scenario, every search bound and every choice is validated against the
scenario model; a bad one is a one-line :class:`ScenarioError` naming it.
"""

from __future__ import annotations

import difflib
import itertools
import json
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarmsim.config import section_models
from swarmsim.errors import ScenarioError
from swarmsim.metrics import Objective, check_baseline
from swarmsim.overrides import override_text, parse_override
from swarmsim.scenario import load_scenario, read_yaml
from swarmsim.shipped import locate

STUDY_KEYS = ("description", "scenario", "set", "cells", "search", "objective", "objectives", "constraints",
              "replicates", "trials", "seed", "race")
SEARCH_KEYS = ("low", "high", "log", "step", "choices")
RACE_KEYS = ("block", "margin", "warmup")
#: Validation replicates start here: the search's replicates are 0..replicates-1 (< this).
HELD_OUT = 1000


@dataclass(frozen=True)
class Param:
    """One searched key: a float or int range, or categorical choices."""

    key: str
    kind: str  # "float" | "int" | "categorical"
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple = ()

    def describe(self) -> str:
        if self.kind == "categorical":
            return f"{self.key} in {list(self.choices)}"
        return f"{self.key} in [{self.low}, {self.high}]" + (" (log)" if self.log else "")


@dataclass(frozen=True)
class Race:
    """Racing: after each block of replicates, drop a trial that a finished one clearly dominates."""

    block: int = 2
    margin: float = 0.25
    warmup: int = 10


@dataclass(frozen=True)
class Study:
    """A validated study file."""

    path: Path
    scenario: Path
    fixed: dict[str, Any]
    cells: dict[str, list]
    search: dict[str, Param]
    objectives: tuple[Objective, ...]
    constraints: tuple[Objective, ...]
    replicates: int
    trials: int
    seed: int
    race: Race | None
    description: str
    raw: dict = field(repr=False)

    def grid(self) -> list[dict[str, Any]]:
        """The cells as key -> value mappings, first key outermost (as sweep axes)."""
        keys = list(self.cells)
        return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*self.cells.values())]

    def digest(self) -> str:
        """What a resumed study must match: the file's content (not its location)."""
        return json.dumps({k: v for k, v in self.raw.items() if k not in ("trials", "description")},
                          sort_keys=True, default=str)


def _fields() -> dict[str, Any]:
    """Every dotted scenario key -> its pydantic field."""
    out = {}
    for section, model in section_models().items():  # plug-ins' sections too
        for name, sub in model.model_fields.items():
            out[f"{section}.{name}"] = sub
    return out


def _types(annotation) -> set[type]:
    args = typing.get_args(annotation)
    if not args:
        return {annotation}
    if typing.get_origin(annotation) is typing.Literal:
        return {typing.Literal}
    return set().union(*(_types(a) for a in args))


def _check_key(where: str, key: Any, fields: Mapping[str, Any]) -> str:
    if not isinstance(key, str) or key not in fields:
        close = difflib.get_close_matches(str(key), list(fields), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ScenarioError(f"{where}: {key}: unknown scenario key{hint}")
    if key == "run.seed":
        raise ScenarioError(f"{where}: run.seed cannot be searched or set; use the study's top-level 'seed'")
    return key


def _number(where: str, value: Any, integer: bool) -> float | int:
    ok = isinstance(value, int) if integer else isinstance(value, int | float)
    if isinstance(value, bool) or not ok:
        raise ScenarioError(f"{where}: expected {'an integer' if integer else 'a number'}, got {value!r}")
    return value


def _param(where: str, key: str, spec: Any, fields: Mapping[str, Any]) -> Param:
    if not isinstance(spec, Mapping):
        raise ScenarioError(f"{where}: expected {{low: A, high: B}} or {{choices: [...]}}, got {spec!r}")
    for k in spec:
        if k not in SEARCH_KEYS:
            raise ScenarioError(f"{where}: {k}: unknown key; a search entry takes {', '.join(SEARCH_KEYS)}")
    if "choices" in spec:
        if set(spec) - {"choices"}:
            raise ScenarioError(f"{where}: choices cannot be combined with low, high, log or step")
        choices = spec["choices"]
        if not isinstance(choices, list) or len(choices) < 2:
            raise ScenarioError(f"{where}: choices: expected a list of at least two values, got {choices!r}")
        if len({json.dumps(c) for c in choices}) != len(choices):
            raise ScenarioError(f"{where}: choices: a value is listed twice in {choices!r}")
        return Param(key, "categorical", choices=tuple(choices))
    if "low" not in spec or "high" not in spec:
        raise ScenarioError(f"{where}: a range needs both low and high (or give choices)")
    types = _types(fields[key].annotation)
    if float in types:
        kind = "float"
    elif int in types:
        kind = "int"
    else:
        raise ScenarioError(f"{where}: {key} is not a number; search it with choices: [...]")
    integer = kind == "int"
    low, high = _number(f"{where}.low", spec["low"], integer), _number(f"{where}.high", spec["high"], integer)
    if low >= high:
        raise ScenarioError(f"{where}: low must be less than high, got low {low} and high {high}")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ScenarioError(f"{where}.log: expected true or false, got {log!r}")
    if log and low <= 0:
        raise ScenarioError(f"{where}: log: true needs low > 0, got {low}")
    step = spec.get("step")
    if step is not None:
        step = _number(f"{where}.step", step, integer)
        if step <= 0:
            raise ScenarioError(f"{where}.step: must be positive, got {step}")
        if log:
            raise ScenarioError(f"{where}: step cannot be combined with log: true")
    return Param(key, kind, low, high, log, step)


def _int(where: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum or (maximum and value > maximum):
        bound = f">= {minimum}" + (f" and <= {maximum}" if maximum else "")
        raise ScenarioError(f"{where}: expected an integer {bound}, got {value!r}")
    return value


def _race(where: str, spec: Any) -> Race | None:
    if spec is False:
        return None
    if spec is None or spec is True:
        return Race()
    if not isinstance(spec, Mapping):
        raise ScenarioError(f"{where}: expected false or a mapping of {', '.join(RACE_KEYS)}")
    for k in spec:
        if k not in RACE_KEYS:
            raise ScenarioError(f"{where}: {k}: unknown key; race takes {', '.join(RACE_KEYS)}")
    margin = spec.get("margin", Race.margin)
    if isinstance(margin, bool) or not isinstance(margin, int | float) or margin < 0:
        raise ScenarioError(f"{where}.margin: expected a number >= 0, got {margin!r}")
    return Race(_int(f"{where}.block", spec.get("block", Race.block), 1),
                float(margin), _int(f"{where}.warmup", spec.get("warmup", Race.warmup), 1))


def _values(where: str, values: Any) -> list:
    if not isinstance(values, list) or not values:
        raise ScenarioError(f"{where}: expected a non-empty list of values, got {values!r}")
    if len({json.dumps(v) for v in values}) != len(values):
        raise ScenarioError(f"{where}: a value is listed twice in {values!r}")
    return list(values)


def _mapping(where: str, value: Any) -> Mapping:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ScenarioError(f"{where}: expected a mapping of dotted keys")
    return value


def _validate(study: Study) -> None:
    """Load every cell with the search's bounds and choices: a value the model refuses is an error now."""
    fixed = [override_text(k, v) for k, v in study.fixed.items()]
    source = f"{study.scenario or '<defaults>'} (with --set): "

    def load(over: list[str], what: str) -> None:
        try:
            load_scenario(study.scenario, over)
        except ScenarioError as exc:
            raise ScenarioError(f"{study.path}: {what}: {str(exc).removeprefix(source)}") from None

    load(fixed, "set")
    for cell in study.grid():
        label = ", ".join(f"{k}={v}" for k, v in cell.items())
        load(fixed + [override_text(k, v) for k, v in cell.items()], f"cell ({label})" if label else "cells")
    for p in study.search.values():
        values = p.choices if p.kind == "categorical" else (p.low, p.high)
        for v in values:
            load(fixed + [override_text(p.key, v)], f"search.{p.key}: {v!r}")


def load_study(path: str | Path, overrides: list[str] | tuple = (), trials: int | None = None) -> Study:
    """Read and validate a study file or shipped study (``"tune/caco"``); ``overrides`` (``--set``)
    are added to its ``set``."""
    path = locate(path, "study")
    data = read_yaml(path)
    if not isinstance(data, Mapping) or "search" not in data:
        hint = " (a sweep file? use swarmsim sweep)" if isinstance(data, Mapping) and "axes" in data else ""
        raise ScenarioError(f"{path}: not a study file: a study needs a 'search' mapping{hint}")
    for key in data:
        if key not in STUDY_KEYS:
            close = difflib.get_close_matches(str(key), STUDY_KEYS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ScenarioError(f"{path}: {key}: unknown key{hint}; study keys are {', '.join(STUDY_KEYS)}")
    fields = _fields()
    base = data.get("scenario")
    if base is None:
        scenario = None
    elif not isinstance(base, str) or not base.strip():
        raise ScenarioError(f"{path}: scenario: expected the path of a scenario file")
    else:
        scenario = (path.parent / base).resolve()
        if not scenario.is_file():
            raise ScenarioError(f"{path}: scenario: {base}: no such file (relative to {path.parent})")
    fixed = {_check_key(f"{path}: set", k, fields): v for k, v in _mapping(f"{path}: set", data.get("set")).items()}
    for text in overrides:
        parts, value = parse_override(text)
        fixed[_check_key("--set", ".".join(parts), fields)] = value
    cells = {_check_key(f"{path}: cells", k, fields): _values(f"{path}: cells.{k}", v)
             for k, v in _mapping(f"{path}: cells", data.get("cells")).items()}
    raw_search = _mapping(f"{path}: search", data.get("search"))
    if not raw_search:
        raise ScenarioError(f"{path}: search: give at least one key to search")
    search = {}
    for key, spec in raw_search.items():
        key = _check_key(f"{path}: search", key, fields)
        search[key] = _param(f"{path}: search.{key}", key, spec, fields)
    for other, what in ((fixed, "set"), (cells, "cells")):
        both = sorted(set(search) & set(other))
        if both:
            raise ScenarioError(f"{path}: {both[0]} is both in search and in {what}")
    if set(fixed) & set(cells):
        raise ScenarioError(f"{path}: {sorted(set(fixed) & set(cells))[0]} is both in set and in cells")
    if "objective" in data and "objectives" in data:
        raise ScenarioError(f"{path}: give objective or objectives, not both")
    raw = data.get("objectives", [data["objective"]] if "objective" in data else [{"minimize": "median_steps"}])
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f"{path}: objectives: expected a non-empty list")
    grid_keys = list(cells)
    folder = str(path.parent.resolve())
    objectives = tuple(Objective.parse(f"{path}: objectives[{i}]", o, grid_keys, folder=folder)
                       for i, o in enumerate(raw))
    raw_constraints = data.get("constraints") or []
    if not isinstance(raw_constraints, list):
        raise ScenarioError(f"{path}: constraints: expected a list")
    constraints = tuple(Objective.parse(f"{path}: constraints[{i}]", c, grid_keys, constraint=True, folder=folder)
                        for i, c in enumerate(raw_constraints))
    replicates = _int(f"{path}: replicates", data.get("replicates", 6), 1, HELD_OUT - 1)
    total = _int(f"{path}: trials", data.get("trials", 50), 1) if trials is None else trials
    seed = _int(f"{path}: seed", data.get("seed", 0), 0)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{path}: description: expected text")
    study = Study(path, scenario, fixed, cells, search, objectives, constraints, replicates, total, seed,
                  _race(f"{path}: race", data.get("race")), description,
                  {**dict(data), "set": {k: v for k, v in fixed.items()}})
    grid = study.grid()
    for o in (*objectives, *constraints):
        check_baseline(f"{path}: {o.name}", o, grid)
    _validate(study)
    return study


__all__ = ["HELD_OUT", "Param", "Race", "STUDY_KEYS", "Study", "load_study"]
