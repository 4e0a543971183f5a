"""A tuning study's storage, and what it leaves beside it: ``trials.csv``, ``best.yaml`` and ``pareto/``.

The storage is ``DIR/study.db`` (SQLite) unless ``--storage`` names another Optuna
storage: an RDB URL or a journal file (:func:`open_storage`).

- ``trials.csv``: one row per trial: ``number``, ``state``, the searched keys, the
  objective values, each cell's median time (``median:CELL``) and outcome counts
  (``correct:CELL``, ...), the runs it cost, and why it was pruned.
- ``best.yaml``: a sweep file (``swarmsim sweep best.yaml --out ...``) of the best
  trial: the study's base scenario and ``set`` plus the trial's parameters, its cells
  as axes. With several objectives it is the Pareto point best in the first one,
  and ``pareto/trial-N.yaml`` holds one such file per Pareto point.

Every file is written atomically (temp file, then rename).
"""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from swarmsim.analysis import TUNE_STUDY
from swarmsim.errors import UsageError
from swarmsim.files import write_atomic
from swarmsim.outcomes import OUTCOMES
from swarmsim.process import package_version
from swarmsim.study import Study, load_study

STUDY_DB = "study.db"


def import_optuna():
    """The ``optuna`` module, quiet."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def open_storage(url: str | None, out_dir: Path):
    """The Optuna storage of ``--storage`` (default: SQLite in ``DIR``); a bad URL is one line, exit 2."""
    optuna = import_optuna()
    if url is None:
        out_dir.mkdir(parents=True, exist_ok=True)
        url = f"sqlite:///{(out_dir / STUDY_DB).resolve()}"
    try:
        if url.startswith("journal:") or url.endswith((".log", ".journal")):
            from optuna.storages.journal import JournalFileBackend

            path = url.removeprefix("journal:").removeprefix("//")
            return optuna.storages.JournalStorage(JournalFileBackend(path))
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 60}}
                                          if url.startswith("sqlite") else None)
    except Exception as exc:
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise UsageError(f"--storage {url}: cannot open it ({reason})") from None


def write_manifest(spec: Study, out_dir: Path, storage: str | None, overrides) -> None:
    """Write ``out_dir/study.json``; the study file's path is kept relative to the folder, so that a
    folder moved together with its study file (a repository, another machine) still finds it."""
    where = os.path.relpath(spec.path.resolve(), Path(out_dir).resolve())
    write_atomic(Path(out_dir) / TUNE_STUDY, json.dumps(
        {"kind": "tune", "version": package_version(), "study_file": where, "overrides": list(overrides),
         "storage": storage, "study_name": study_name(spec), "study": spec.raw}, indent=2, default=str) + "\n")


def read_study(out_dir: Path) -> tuple[Study, dict]:
    """The study of a tune folder, from its ``study.json`` (one line if there is none)."""
    out_dir = Path(out_dir)
    manifest_path = out_dir / TUNE_STUDY
    if not out_dir.is_dir():
        raise UsageError(f"--validate {out_dir}: no such folder")
    if not manifest_path.is_file():
        raise UsageError(f"--validate {out_dir}: not a tune folder (no {TUNE_STUDY})")
    manifest = json.loads(manifest_path.read_text())
    where = Path(manifest["study_file"])
    # relative to the folder; a folder written before that was relative to the working folder
    if not where.is_absolute() and ((out_dir / where).is_file() or not where.is_file()):
        where = out_dir / where
    spec = load_study(where, manifest.get("overrides") or ())
    return spec, manifest


def study_name(study: Study) -> str:
    """The Optuna study's name: the study file's stem."""
    return study.path.stem


def cell_label(cell: Mapping[str, Any]) -> str:
    """A cell's short name in column headers: its values joined by '/' (``continuous/dc/cag``)."""
    return "/".join(str(v) for v in cell.values()) or "all"


def trial_rows_frame(spec: Study, rows: Mapping[tuple[int, int], dict]):
    """A trial's rows as a pandas DataFrame (one row per replicate, the cell keys as columns)."""
    import pandas as pd

    grid = spec.grid()
    records = [{"cell": c, **grid[c], **row} for (c, _), row in sorted(rows.items())]
    return pd.DataFrame.from_records(records)


def trials_table(spec: Study, study) -> tuple[list[str], list[dict]]:
    """The columns and rows of ``trials.csv``."""
    grid = spec.grid()
    labels = [cell_label(c) for c in grid]
    columns = ["number", "state", *spec.search, *(o.name for o in spec.objectives),
               *(f"constraint:{c.name}" for c in spec.constraints)]
    columns += [f"{what}:{label}" for label in labels for what in ("median", *OUTCOMES)]
    columns += ["retry_of", "pruned"]
    out = []
    for t in study.get_trials(deepcopy=False):
        row: dict[str, Any] = {"number": t.number, "state": t.state.name}
        row.update({k: t.params.get(k) for k in spec.search})
        values = t.values or []
        row.update({o.name: values[i] if i < len(values) else None for i, o in enumerate(spec.objectives)})
        for i, c in enumerate(spec.constraints):
            cons = t.user_attrs.get("constraints") or []
            row[f"constraint:{c.name}"] = cons[i] if i < len(cons) else None
        for label, stats in zip(labels, t.user_attrs.get("cells") or [], strict=False):
            row[f"median:{label}"] = stats.get("median_steps")
            row.update({f"{o}:{label}": stats.get(o) for o in OUTCOMES})
        row["retry_of"] = t.user_attrs.get("retry_of")
        row["pruned"] = t.user_attrs.get("pruned")
        out.append(row)
    return columns, out


def best_trials(spec: Study, study) -> list:
    """The best trial (one objective) or the Pareto set (several, best first objective first)."""
    try:
        best = list(study.best_trials)
    except ValueError:
        return []
    sign = spec.objectives[0].sign
    return sorted(best, key=lambda t: (-sign * t.values[0], t.number))


def sweep_text(spec: Study, params: Mapping[str, Any], top: Path, where: Path, title: str) -> str:
    """A sweep file in folder ``where`` that reruns the study's cells with ``params``.

    A study without a base scenario gets ``top/defaults.yaml`` (an empty scenario) as its base.
    """
    data: dict[str, Any] = {"description": title}
    base = spec.scenario if spec.scenario is not None else top.resolve() / "defaults.yaml"
    data["scenario"] = os.path.relpath(base, where.resolve())
    data.update({"replicates": spec.replicates, "seed": spec.seed, "set": {**spec.fixed, **params}})
    if spec.cells:
        data["axes"] = spec.cells
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def write_outputs(spec: Study, study, out_dir: Path) -> None:
    """Rewrite ``trials.csv``, ``best.yaml`` and ``pareto/`` from the storage."""
    columns, rows = trials_table(spec, study)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(out_dir / "trials.csv", buf.getvalue())
    if spec.scenario is None:
        write_atomic(out_dir / "defaults.yaml", "{}\n")
    best = best_trials(spec, study)
    if not best:
        return
    values = ", ".join(f"{o.name} {v:.3g}" for o, v in zip(spec.objectives, best[0].values, strict=True))
    write_atomic(out_dir / "best.yaml", sweep_text(spec, best[0].params, out_dir, out_dir,
                                                  f"{spec.path.stem}: best trial {best[0].number} ({values})"))
    if len(spec.objectives) > 1:
        folder = out_dir / "pareto"
        folder.mkdir(exist_ok=True)
        keep = set()
        for t in best:
            name = f"trial-{t.number}.yaml"
            keep.add(name)
            shown = ", ".join(f"{o.name} {v:.3g}" for o, v in zip(spec.objectives, t.values, strict=True))
            write_atomic(folder / name, sweep_text(spec, t.params, out_dir, folder,
                                                   f"{spec.path.stem}: Pareto trial {t.number} ({shown})"))
        for old in folder.glob("trial-*.yaml"):
            if old.name not in keep:
                old.unlink()


__all__ = ["STUDY_DB", "best_trials", "read_study", "write_manifest", "import_optuna", "open_storage", "study_name", "cell_label", "sweep_text", "trial_rows_frame", "trials_table", "write_outputs"]
