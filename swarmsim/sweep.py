"""Sweep files: grids of scenario overrides times replicates (``swarmsim sweep``).

A sweep file is YAML (read with :func:`swarmsim.scenario.read_yaml`; its keys are
:data:`swarmsim.overrides.SWEEP_KEYS`) and validated strictly::

    description: Figure 2 of the paper          # optional, free text
    scenario: ../continuous.yaml                # base scenario, relative to this file
    replicates: 20
    seed: 1                                     # optional; default: the base's run.seed
    set:                                        # optional fixed overrides (dotted keys)
      features.fill_ratio: 0.65
      dynamics.kind: drift
      dynamics.velocity: [0.05, 0.0]            # a list-valued key: one list (in axes: a list of them)
    axes:                                       # optional: the full factorial grid
      comms.layout: [continuous, distributed]
      planner.movement: [rb, cag, caco]
    variants:                                   # optional: one-at-a-time alternatives
      planner.explore_reward: [uncertainty]
      robot.max_speed: [0.25, 1.0]
    baseline: true                              # with variants: also run the unmodified cell

The cells are the variants (``baseline`` first, then every ``key=value`` of
``variants`` in file order) crossed with the grid of ``axes`` (first axis
outermost). Every cell's overrides are validated before anything runs. The whole
grid is one resumable batch (:func:`swarmsim.batch.run_plan`): rows carry a
``cell`` id, a ``variant`` label (when there are variants) and the effective value
of every key the sweep mentions. Replicate ``i`` of every cell is seeded from
``SeedSequence(seed).spawn(replicates)[i]``, so a row reproduces with
``swarmsim run BASE --set KEY=VALUE... --seed SEED --replicate i``.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarmsim.batch import run_plan
from swarmsim.config import section_models
from swarmsim.errors import ScenarioError, UsageError
from swarmsim.mapfile import check_map_files
from swarmsim.overrides import (
    SWEEP_KEYS,
    get_dotted,
    is_study_file,
    override_text,
    parse_override,
    takes_list,
)
from swarmsim.plan import Cell, Plan, traced
from swarmsim.plugins import loaded
from swarmsim.process import package_version
from swarmsim.results import FORMAT
from swarmsim.row import ROW_FIELDS
from swarmsim.scenario import defaults_note, load_scenario, read_yaml
from swarmsim.shipped import locate

BASELINE = "baseline"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    path: Path
    scenario: Path
    replicates: int
    seed: int | None
    fixed: dict[str, Any]
    axes: dict[str, list]
    variants: dict[str, list]
    baseline: bool
    description: str
    raw: dict


def _is_value(key: str, value: Any) -> bool:
    """A single value, or a list or mapping for a key that is not one holding a single value
    (``dynamics.velocity: [0.05, 0.0]``; the model validates it, as ``--set`` does)."""
    if isinstance(value, list | Mapping):
        return takes_list(key) is not False
    return value is None or isinstance(value, str | int | float | bool)


def _check_key(where: str, key: Any) -> str:
    if not isinstance(key, str):
        raise ScenarioError(f"{where}: keys must be dotted scenario keys like planner.movement, got {key!r}")
    parts = key.split(".")
    if len(parts) != 2 or not all(parts):
        raise ScenarioError(f"{where}: {key!r}: a key must be SECTION.NAME, e.g. planner.movement")
    if key == "run.seed":
        raise ScenarioError(f"{where}: run.seed cannot be swept or set; use the sweep's top-level 'seed'")
    return key


def _values(where: str, key: str, values: Any) -> list:
    if not isinstance(values, list) or not values:
        raise ScenarioError(f"{where}.{key}: expected a non-empty list of values, got {values!r}")
    for v in values:
        if not _is_value(key, v):
            raise ScenarioError(f"{where}.{key}: values must be scalars, got {v!r}")
    seen = [json.dumps(v) for v in values]
    if len(set(seen)) != len(seen):
        raise ScenarioError(f"{where}.{key}: a value is listed twice in {values!r}")
    return list(values)


def _int(where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ScenarioError(f"{where}: expected an integer >= {minimum}, got {value!r}")
    return value


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file or shipped sweep (``"paper/fig2"``; not yet its cells);
    raises a one-line :class:`ScenarioError`."""
    path = locate(path, "sweep")
    data = read_yaml(path)
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{path}: a sweep file must be a mapping with at least 'scenario' and 'replicates'")
    if is_study_file(data):
        raise ScenarioError(f"{path}: this is a study file, not a sweep: use swarmsim tune {path} --out DIR")
    if "scenario" not in data and any(key in section_models() for key in data):
        raise ScenarioError(f"{path}: this is a scenario, not a sweep file: use swarmsim run {path}, "
                            f"or swarmsim batch {path} --replicates N --out DIR")
    for key in data:
        if key not in SWEEP_KEYS:
            close = difflib.get_close_matches(str(key), SWEEP_KEYS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ScenarioError(f"{path}: {key}: unknown key{hint}; sweep keys are {', '.join(SWEEP_KEYS)}")
    for key in ("scenario", "replicates"):
        if key not in data:
            raise ScenarioError(f"{path}: missing required key '{key}'")
    if not isinstance(data["scenario"], str) or not data["scenario"].strip():
        raise ScenarioError(f"{path}: scenario: expected the path of a scenario file")
    scenario = (path.parent / data["scenario"]).resolve()
    if not scenario.is_file():
        raise ScenarioError(f"{path}: scenario: {data['scenario']}: no such file (relative to {path.parent})")
    replicates = _int(f"{path}: replicates", data["replicates"], 1)
    seed = None if data.get("seed") is None else _int(f"{path}: seed", data["seed"], 0)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"{path}: description: expected text")
    baseline = data.get("baseline", True)
    if not isinstance(baseline, bool):
        raise ScenarioError(f"{path}: baseline: expected true or false, got {baseline!r}")
    sections = {}
    for name in ("set", "axes", "variants"):
        section = data.get(name) or {}
        if not isinstance(section, Mapping):
            raise ScenarioError(f"{path}: {name}: expected a mapping of dotted keys")
        sections[name] = {_check_key(f"{path}: {name}", k): v for k, v in section.items()}
    fixed = sections["set"]
    for key, value in fixed.items():
        if not _is_value(key, value):
            raise ScenarioError(f"{path}: set.{key}: expected a single value, got {value!r}")
    axes = {k: _values(f"{path}: axes", k, v) for k, v in sections["axes"].items()}
    variants = {k: _values(f"{path}: variants", k, v) for k, v in sections["variants"].items()}
    for a, b, what in ((fixed, axes, "both set and axes"), (axes, variants, "both an axis and a variant")):
        both = sorted(set(a) & set(b))
        if both:
            raise ScenarioError(f"{path}: {both[0]} is {what}")
    if not variants and not baseline:
        raise ScenarioError(f"{path}: baseline: false needs some variants")
    return Sweep(path, scenario, replicates, seed, dict(fixed), axes, variants, baseline, description, dict(data))


def sweep_cells(sweep: Sweep) -> list[tuple[str | None, dict[str, Any]]]:
    """The cells as (variant label or None, overrides beyond ``set``), in cell-id order."""
    variants: list[tuple[str | None, dict]] = []
    if sweep.variants:
        if sweep.baseline:
            variants.append((BASELINE, {}))
        for key, values in sweep.variants.items():
            for v in values:
                variants.append((override_text(key, v), {key: v}))
    else:
        variants.append((None, {}))
    keys = list(sweep.axes)
    grid = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*sweep.axes.values())]
    return [(label, {**over, **point}) for label, over in variants for point in grid]


def _command_line_sets(sweep: Sweep, overrides: list[str]) -> dict[str, Any]:
    """Parse ``sweep --set KEY=VALUE`` options: dotted keys that are not an axis or variant."""
    out: dict[str, Any] = {}
    for text in overrides:
        parts, value = parse_override(text)
        key = _check_key("--set", ".".join(parts))
        for section, what in ((sweep.axes, "an axis"), (sweep.variants, "a variant")):
            if key in section:
                raise ScenarioError(f"--set {key}: is {what} of {sweep.path.name}; "
                                    "--set may only fix keys the sweep does not vary")
        out[key] = value
    return out


def scenario_digest(resolved: Mapping[str, Any]) -> str:
    """The ``scenario_sha256`` a sweep manifest records for a cell's resolved scenario (``Scenario.to_dict()``)."""
    return hashlib.sha256(json.dumps(resolved, sort_keys=True).encode()).hexdigest()


def sweep_plan(sweep: Sweep, replicates: int | None = None, overrides: list[str] | tuple = ()) -> Plan:
    """Validate every cell of ``sweep`` (bad value: :class:`ScenarioError`) and describe it as a Plan.

    ``overrides`` are ``--set KEY=VALUE`` options applied on top of the file's ``set``
    (so one sweep file serves every reading of the model); they are recorded in the
    manifest, their keys become columns, and a resume with other overrides is refused.
    """
    n = sweep.replicates if replicates is None else replicates
    if n < 1:
        raise UsageError(f"argument --replicates: expected a positive integer, got {n}")
    command_line = dict(sorted(_command_line_sets(sweep, list(overrides)).items()))  # order-free
    fixed_values = {**sweep.fixed, **command_line}
    fixed = [override_text(k, v) for k, v in fixed_values.items()]
    source = f"{sweep.scenario} (with --set): "
    try:
        base = load_scenario(sweep.scenario, fixed)
    except ScenarioError as exc:
        where = "--set" if command_line else "set"
        raise ScenarioError(f"{sweep.path}: {where}: {str(exc).removeprefix(source)}") from None
    root = base.run.seed if sweep.seed is None else sweep.seed
    recorded = list(dict.fromkeys([*sweep.axes, *sweep.variants, *sweep.fixed, *command_line]))
    has_variants = bool(sweep.variants)
    columns = ["cell", *ROW_FIELDS, *(["variant"] if has_variants else []), *recorded]
    cells, described = [], []
    checked_maps: set[tuple] = set()
    for index, (label, over) in enumerate(sweep_cells(sweep)):
        cell_overrides = fixed + [override_text(k, v) for k, v in over.items()]
        name = label if not sweep.axes else ", ".join(
            ([label] if label else []) + [f"{k}={over[k]}" for k in sweep.axes])
        try:
            scenario = load_scenario(sweep.scenario, cell_overrides)
            maps = (scenario.comms.map_file, scenario.dynamics.schedule, scenario.arena.size)
            if (scenario.comms.map_file or scenario.dynamics.schedule) and maps not in checked_maps:
                check_map_files(scenario)
                checked_maps.add(maps)
        except ScenarioError as exc:
            raise ScenarioError(f"{sweep.path}: cell {index} ({name}): {str(exc).removeprefix(source)}") from None
        resolved = scenario.to_dict()
        cols = {k: get_dotted(resolved, k) for k in recorded}
        if has_variants:
            cols = {"variant": label, **cols}
        cells.append(Cell(index, resolved, tuple(cell_overrides), cols, name or ""))
        described.append({"cell": index, "label": name or "", "overrides": cell_overrides, "columns": cols,
                          "scenario_sha256": scenario_digest(resolved)})
    manifest = {
        "format": FORMAT, "kind": "sweep", "version": package_version(), "sweep_file": str(sweep.path),
        "sweep": sweep.raw, "description": sweep.description, "base_scenario": str(sweep.scenario),
        "scenario": base.to_dict(), "overrides": fixed, "command_line_overrides": list(overrides),
        "root_seed": root, "replicates": n,
        "axes": sweep.axes, "variants": sweep.variants, "columns": columns, "cells": described,
    }
    identity = {
        "kind": "sweep", "root_seed": root,
        "command_line_overrides": sorted(override_text(k, v) for k, v in command_line.items()),
        "columns": columns,
        "cells": [{k: c[k] for k in ("overrides", "scenario_sha256")} for c in described],
    }
    label = sweep.path.stem
    notes = tuple(n for n in [defaults_note(sweep.scenario, base)] if n)
    return Plan("sweep", cells, root, n, columns, manifest, identity, label, loaded(), notes=notes)


def run_sweep(sweep_file: str | Path, out_dir: str | Path, workers: int | None = None,
              replicates: int | None = None, backend: str = "local", ray_address: str | None = None,
              progress: bool = True, retry_errors: bool = False, overrides: list[str] | tuple = (),
              trace_every: int = 0) -> int:
    """``swarmsim sweep``: run every cell x replicate of a sweep file into ``out_dir``, resumably.

    ``overrides`` are the ``--set KEY=VALUE`` options (see :func:`sweep_plan`);
    ``trace_every`` as :func:`swarmsim.batch.run_batch`'s. Bad input
    (the file, any cell's overrides, a mismatched resume) raises a one-line
    :class:`ScenarioError` / :class:`UsageError` before anything is written.
    """
    sweep = load_sweep(sweep_file)
    plan = traced(sweep_plan(sweep, replicates, overrides), trace_every)
    return run_plan(plan, out_dir, workers=workers, backend=backend, ray_address=ray_address,
                    progress=progress, retry_errors=retry_errors)


__all__ = ["Sweep", "load_sweep", "run_sweep", "scenario_digest", "sweep_cells", "sweep_plan"]
