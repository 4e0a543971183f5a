"""Scenario loading: YAML files, ``--set KEY=VALUE`` overrides and one-line errors.

A scenario is a YAML file whose sections and keys are the parameter names of
docs/model.md (the typed model is :mod:`swarmsim.config`). Every key has a default, so
an empty file is a valid scenario. Unknown keys, wrong types and out-of-range values are
errors that name the file, the dotted key and the reason, and suggest the closest valid
key for a misspelling.

`load_scenario` reads a file and applies ``--set KEY=VALUE`` strings on top (parsed by
:mod:`swarmsim.overrides`); `scenario_from_dict` validates a mapping, after loading the installed
plug-ins and those of its ``plugins`` key (:mod:`swarmsim.plugins`). Both raise
:class:`ScenarioError`, whose message is a single line.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from swarmsim.config import Scenario, section_models
from swarmsim.errors import PluginError, ScenarioError
from swarmsim.overrides import get_dotted, is_study_file, is_sweep_file, merge_overrides
from swarmsim.plugins import load, load_installed
from swarmsim.shipped import locate

__all__ = ["defaults_note", "load_scenario", "read_yaml", "scenario_from_dict"]


def _section_fields(loc: tuple[Any, ...]) -> list[str]:
    """The keys beside the last one of ``loc``: the sections (plug-ins' too), or one section's keys."""
    if len(loc) == 1:
        return [*section_models(), "plugins"]
    model = section_models().get(str(loc[0]))
    for part in loc[1:-1]:
        field = model.model_fields.get(str(part)) if model is not None else None
        model = field.annotation if field is not None else None
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return []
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
            hint = f" (did you mean '{'.'.join([*map(str, loc[:-1]), close[0]])}'?)" if close else ""
            if len(loc) == 1 and not close:
                hint = f" (the sections are {', '.join(_section_fields(loc))})"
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
                    if got == got_too:  # (the same expectation twice: a pair's two entries, one message)
                        if this != first:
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
    load_installed()  # before validating: the names and sections plug-ins register
    modules = data.get("plugins", ())
    if isinstance(modules, list | tuple):  # anything else: the model's one-line "plugins:" error
        try:
            load(m for m in modules if isinstance(m, str) and m.strip())
        except PluginError as exc:
            raise ScenarioError(f"{source}: plugins: {exc}") from None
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


def load_scenario(path: str | Path | None = None, overrides: Iterable[str] = ()) -> Scenario:
    """Load and validate a scenario file, with ``--set`` style overrides applied on top.

    ``path`` is a file or the name of a shipped scenario (``"continuous"``:
    :mod:`swarmsim.shipped`); ``None`` starts from the defaults. A relative
    ``comms.map_file`` or map file of ``dynamics.schedule`` is resolved against the
    scenario file's folder.
    """
    overrides = list(overrides)
    source = str(path) if path is not None else "<defaults>"
    path = locate(path) if path is not None else None
    data = read_yaml(path) if path is not None else {}
    if data is not None and not isinstance(data, Mapping):
        raise ScenarioError(f"{source}: a scenario must be a mapping of sections, got {type(data).__name__}")
    if is_study_file(data):
        raise ScenarioError(f"{source}: this is a study file, not a scenario: use swarmsim tune {source} --out DIR")
    if is_sweep_file(data):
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


def defaults_note(path: str | Path, scenario: Scenario) -> str | None:
    """The note for a scenario file that sets no key: the defaults it runs (``scenario``: as loaded).

    An empty file is valid and runs the model's defaults, which are not the shipped
    scenarios' choices; the command line prints this on stderr once the input is
    accepted, so that nobody mistakes one for the other. None for a file that sets something.
    """
    if read_yaml(locate(path)):  # a shipped name is never empty
        return None
    besides = "" if scenario == Scenario() else " and its overrides"
    shown = ", ".join(f"{key}={get_dotted(scenario.to_dict(), key)}" for key in
                      ("decision.strategy", "planner.movement", "comms.layout", "swarm.count"))
    return (f"note: {path} sets no keys, so it runs the model's defaults{besides} ({shown}), "
            f"unlike the shipped scenarios, which set their own")
