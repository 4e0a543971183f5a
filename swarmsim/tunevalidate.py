"""``swarmsim tune --validate DIR``: the best trial (or each Pareto point) against the defaults, on fresh seeds.

Searching and reporting on the same seeds overfits: the search picked the trial that
did best on *those* replicates. Validation reruns every cell of the study for the
study's defaults (its ``set`` alone) and for each chosen trial, on replicates of a
root seed the search never used (:func:`held_out_seed`), as one resumable batch in
``DIR/validation/`` (a sweep-like results folder: ``swarmsim plot`` draws it). The
report (``report.md``, ``report.csv``) gives per configuration and cell the outcome
counts, the median time, the speed-up over the baseline cell and the Mann-Whitney
(times) and Fisher (correct counts) p-values against it, and each objective's value
on the validation rows.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from swarmsim.batch import run_plan
from swarmsim.errors import ScenarioError, UsageError
from swarmsim.metrics import cell_stats
from swarmsim.overrides import get_dotted, override_text
from swarmsim.plan import Cell, Plan
from swarmsim.plugins import loaded
from swarmsim.process import package_version
from swarmsim.results import FORMAT, read_rows
from swarmsim.row import ROW_FIELDS
from swarmsim.scenario import load_scenario
from swarmsim.study import Study
from swarmsim.summary import compare_reliability, compare_speed, summary_csv, summary_markdown
from swarmsim.sweep import scenario_digest
from swarmsim.tuneio import (
    best_trials,
    cell_label,
    import_optuna,
    open_storage,
    read_study,
    study_name,
    trial_rows_frame,
)

VALIDATION = "validation"
DEFAULTS = "defaults"


def held_out_seed(seed: int) -> int:
    """The root seed of the validation replicates: derived from the study's, never the study's own."""
    return int(np.random.SeedSequence([int(seed), 0x5EED]).generate_state(1, dtype=np.uint64)[0] >> 1)


def configurations(spec: Study, study, trials: list[int] | None) -> list[tuple[str, dict[str, Any]]]:
    """(label, parameters): the defaults, then the chosen trials (default: the best or the Pareto set)."""
    states = import_optuna().trial.TrialState
    if trials:
        by_number = {t.number: t for t in study.get_trials(deepcopy=False)}
        chosen = []
        for n in trials:
            if n not in by_number or by_number[n].state != states.COMPLETE:
                raise UsageError(f"--trial {n}: no complete trial {n} in the study")
            chosen.append(by_number[n])
    else:
        chosen = best_trials(spec, study)
        if not chosen:
            raise UsageError("--validate: the study has no complete trial yet")
    return [(DEFAULTS, {})] + [(f"trial {t.number}", dict(t.params)) for t in chosen]


def validation_plan(spec: Study, configs: list[tuple[str, dict]], replicates: int) -> Plan:
    """Every configuration x cell, replicates of the held-out root seed."""
    root = held_out_seed(spec.seed)
    keys = list(spec.cells)
    searched = list(spec.search)
    columns = ["cell", *ROW_FIELDS, "variant", *keys, *searched]
    cells, described = [], []
    fixed = [override_text(k, v) for k, v in spec.fixed.items()]
    for label, params in configs:
        for point in spec.grid():
            over = fixed + [override_text(k, v) for k, v in {**params, **point}.items()]
            try:
                scenario = load_scenario(spec.scenario, over)
            except ScenarioError as exc:
                raise ScenarioError(f"{label}: {exc}") from None
            resolved = scenario.to_dict()
            cols = {"variant": label, **point, **{k: get_dotted(resolved, k) for k in searched}}
            index = len(cells)
            name = ", ".join([label, *(f"{k}={v}" for k, v in point.items())])
            cells.append(Cell(index, resolved, tuple(over), cols, name))
            described.append({"cell": index, "label": name, "overrides": over, "columns": cols,
                              "scenario_sha256": scenario_digest(resolved)})
    manifest = {"format": FORMAT, "kind": "tune-validation", "version": package_version(),
                "study_file": str(spec.path), "configurations": [{"label": name, "params": p} for name, p in configs],
                "root_seed": root, "replicates": replicates, "columns": columns, "cells": described}
    identity = {"kind": "tune-validation", "root_seed": root, "columns": columns,
                "cells": [{k: c[k] for k in ("overrides", "scenario_sha256")} for c in described]}
    return Plan("sweep", cells, root, replicates, columns, manifest, identity, f"{spec.path.stem} validation",
                loaded())


def _versus(here: list[dict], there: list[dict]) -> tuple[float, float]:
    """Mann-Whitney p on the correct times and Fisher p on the correct counts of two cells' rows."""
    group, mine = here + there, {id(r) for r in here}
    speed = compare_speed(group, lambda r: id(r) in mine, lambda r: id(r) not in mine)
    rel = compare_reliability(group, lambda r: id(r) in mine, lambda r: id(r) not in mine)
    return speed["p"], rel["p"]


def report(spec: Study, configs: list[tuple[str, dict]], plan: Plan, out: Path) -> tuple[list[dict], list[dict]]:
    """The validation rows as two tables: per configuration and cell, and the objectives per configuration.

    Each cell is compared with its baseline cell in the same configuration (``speedup``,
    ``p_mannwhitney``, ``p_fisher``) and, for a trial, with the same cell of the defaults
    (``vs_defaults``: the defaults' median time over this one; ``p_mw_defaults``,
    ``p_fisher_defaults``): a trial may be faster than the defaults in every cell and its
    planner still no faster than its baseline, when what it changed speeds both.
    """
    rows = read_rows(out)
    by_cell: dict[int, list[dict]] = {}
    for (cell, _), row in rows.items():
        by_cell.setdefault(cell, []).append(row)
    grid = spec.grid()
    ref = next((o for o in (*spec.objectives, *spec.constraints) if o.baseline), None)
    table, objectives, defaults = [], [], []
    for k, (label, _) in enumerate(configs):
        offset = k * len(grid)
        stats = [cell_stats(by_cell.get(offset + i, []), plan.cells[offset + i].scenario["run"]["max_steps"])
                 for i in range(len(grid))]
        if k == 0:  # the defaults come first
            defaults = stats
        for i, point in enumerate(grid):
            s, here = stats[i], by_cell.get(offset + i, [])
            entry: dict[str, Any] = {"configuration": label, "cell": cell_label(point), "n": s.n, **s.counts,
                                     "median_steps": s.median_steps, "speedup": math.nan, "p_mannwhitney": math.nan,
                                     "p_fisher": math.nan}
            if len(configs) > 1:
                entry.update(vs_defaults=math.nan, p_mw_defaults=math.nan, p_fisher_defaults=math.nan)
            b = ref.baseline_of(grid, i) if ref is not None and i in ref.selected(grid) else None
            if b is not None:
                p_mw, p_fisher = _versus(here, by_cell.get(offset + b, []))
                entry.update(speedup=stats[b].median_steps / max(s.median_steps, 1.0), p_mannwhitney=p_mw,
                             p_fisher=p_fisher)
            if k > 0:
                p_mw, p_fisher = _versus(here, by_cell.get(i, []))
                entry.update(vs_defaults=defaults[i].median_steps / max(s.median_steps, 1.0), p_mw_defaults=p_mw,
                             p_fisher_defaults=p_fisher)
            table.append(entry)
        rows_here = {(i, r): row for i in range(len(grid)) for r, row in enumerate(by_cell.get(offset + i, []))}
        used = {k: plan.cells[offset].columns.get(k) for k in spec.search}  # the defaults' values too
        objectives.append({"configuration": label, **{o.name: o.value(grid, stats, lambda rows=rows_here: trial_rows_frame(spec, rows))
                                                      for o in spec.objectives}, **used})
    return table, objectives


def run_validation(out_dir: str | Path, replicates: int = 20, trials: list[int] | None = None,
                   workers: int | None = None, storage: str | None = None, progress: bool = True) -> int:
    """``swarmsim tune --validate DIR``: run (or resume) the validation batch and write its report."""
    out_dir = Path(out_dir)
    spec, manifest = read_study(out_dir)
    store = open_storage(storage or manifest.get("storage"), out_dir)
    optuna = import_optuna()
    try:
        study = optuna.load_study(study_name=manifest.get("study_name") or study_name(spec), storage=store)
    except KeyError:
        raise UsageError(f"--validate {out_dir}: no study {study_name(spec)!r} in its storage") from None
    configs = configurations(spec, study, trials)
    plan = validation_plan(spec, configs, replicates)
    out = out_dir / (VALIDATION if not trials else f"{VALIDATION}-trial-" + "-".join(map(str, trials)))
    status = run_plan(plan, out, workers=workers, progress=progress)
    if status not in (0, 1):
        return status
    table, objectives = report(spec, configs, plan, out)
    from swarmsim.files import write_atomic

    write_atomic(out / "report.csv", summary_csv(table))
    write_atomic(out / "objectives.csv", summary_csv(objectives))
    text = (f"# Validation of {spec.path.name}\n\n{replicates} replicates per cell, root seed {plan.root_seed} "
            f"(held out: the search used seed {spec.seed}). Speed-up: the baseline cell's median time over the "
            f"cell's (a cell without a correct replicate counts as run.max_steps); p-values against the baseline "
            f"cell (Mann-Whitney on the correct replicates' times, Fisher on correct counts); vs_defaults: the "
            f"defaults' median time in the same cell over the trial's, with the same two p-values against it.\n\n"
            + summary_markdown(table) + "\n## Objectives on the validation rows\n\n" + summary_markdown(objectives))
    write_atomic(out / "report.md", text)
    print(text)
    return status


__all__ = ["held_out_seed", "report", "run_validation", "validation_plan"]
