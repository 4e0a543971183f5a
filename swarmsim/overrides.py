"""``--set KEY=VALUE`` overrides and the dotted keys they name: parsing, applying, formatting.

Pure data, no file is read here. A value is YAML flow syntax and may be anything the key
takes in a scenario file (``dynamics.velocity=[0.05, 0.0]``, ``dynamics.schedule=[]``); a
list or mapping given to a key that holds a single value is refused here, anything else
is validated by the scenario model. :mod:`swarmsim.scenario` applies overrides to a
scenario file, :mod:`swarmsim.batch` and :mod:`swarmsim.sweep` record them in their
results, the viewer validates its edits with them. The keys of a sweep file
(:data:`SWEEP_KEYS`) live here too, so that the loader can tell a sweep file from a
scenario without knowing how a sweep runs.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any

import yaml
from pydantic.fields import FieldInfo

from swarmsim.config import LISTED_WHEN_SET, Scenario
from swarmsim.errors import ScenarioError

#: The top-level keys of a sweep file (:func:`swarmsim.sweep.load_sweep`).
SWEEP_KEYS = ("description", "scenario", "replicates", "seed", "set", "axes", "variants", "baseline")


def is_sweep_file(data: Any) -> bool:
    """Whether a mapping read as a scenario is a sweep file instead (:data:`SWEEP_KEYS` only)."""
    return isinstance(data, Mapping) and "scenario" in data and all(key in SWEEP_KEYS for key in data)


def key_field(key: str) -> FieldInfo | None:
    """The model's field of the dotted key ``SECTION.NAME`` (None when the model has no such key)."""
    section, _, name = key.partition(".")
    outer = Scenario.model_fields.get(section)
    return None if outer is None else outer.annotation.model_fields.get(name)


def takes_list(key: str) -> bool | None:
    """Whether the key ``SECTION.NAME`` holds a list (``dynamics.velocity``, ``dynamics.schedule``)
    rather than a single value; None when the model has no such key."""
    field = key_field(key)
    if field is None:
        return None
    annotation = field.annotation
    union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
    return any(typing.get_origin(a) in (tuple, list) for a in (typing.get_args(annotation) if union else [annotation]))


def is_study_file(data: Any) -> bool:
    """Whether a mapping read as a scenario or sweep is a ``swarmsim tune`` study file (it has a ``search``)."""
    return isinstance(data, Mapping) and isinstance(data.get("search"), Mapping)


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``KEY=VALUE`` into a dotted key path and a YAML-parsed value.

    A list or mapping is refused for a key of the model that holds a single value; for a
    key that holds a list, and for a key the model lacks (its error is "unknown key"), it
    is left to the model's validation, as in a scenario file.
    """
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
    if isinstance(value, Mapping | list) and takes_list(key) is False:
        raise ScenarioError(f"--set {key}: value must be a single scalar, got {value_text!r}")
    return parts, value


def override_text(key: str, value: Any) -> str:
    """``KEY=VALUE`` such that :func:`parse_override` gives back ``value`` exactly (a tuple as a list)."""
    text = yaml.safe_dump(_plain(value), default_flow_style=True, width=float("inf")).strip()
    if text.endswith("\n..."):
        text = text[: -len("\n...")].strip()
    elif text == "...":
        text = ""
    return f"{key}={text}"


def _plain(value: Any) -> Any:
    """Tuples (a model's list values, such as a default ``(0.01, 0.0)``) as lists, for safe YAML."""
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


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


def overridden_keys(overrides: Iterable[str]) -> dict[str, Any]:
    """The dotted keys and parsed values of ``--set`` strings, for recording in results."""
    out = {}
    for text in overrides:
        parts, value = parse_override(text)
        out[".".join(parts)] = value
    return out


def get_dotted(data: Mapping, key: str) -> Any:
    """``data['a']['b']`` for ``key='a.b'`` (None when absent), from a resolved scenario
    (:meth:`Scenario.to_dict`) or its parts; a key of :data:`~swarmsim.config.LISTED_WHEN_SET`
    that such a dict leaves out reads as its default."""
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return key_field(key).default if key in LISTED_WHEN_SET and node is not data else None
        node = node[part]
    return node
