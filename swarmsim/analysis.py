"""Results folders as pandas DataFrames: :func:`load_results` (one row per replicate) and
:func:`load_traces` (one row per replicate and recorded step).

Both read the durable files of a batch or sweep folder (:mod:`swarmsim.results`): the
row files under ``DIR/rows/`` (``results.csv`` may lag them while a batch runs) and the
traces that ``--trace-every N`` writes beside them, never a replicate's trace without its
row. The columns are typed from what the folder's manifest names and the model says:

- the row fields (:data:`swarmsim.row.ROW_FIELDS`): ``seed``, ``replicate`` and
  ``cell`` as ``int64``; the other integers as ``Int64`` and ``correct`` as ``boolean``
  (pandas' nullable types: an error row has no values, ``<NA>``); floats as ``float64``
  (NaN where missing); ``trajectory_hash`` and ``error`` as ``string``; ``outcome`` as a
  categorical over :data:`swarmsim.outcomes.OUTCOMES`;
- the keys a batch overrides or a sweep mentions, as their type in the scenario model
  (:class:`swarmsim.config.Scenario` and the sections of the plug-ins loaded in this
  process: a folder's plug-ins are not imported to read it): ``int64`` / ``float64`` /
  ``bool`` (nullable where the key may be null), text and ``variant`` as categoricals
  whose categories are in cell order (the sweep file's), anything else (a key of no
  known section too) as Python objects.

A tune folder (``study.json``) holds no rows of its own: both functions read its
validation folder (``DIR/validation``), and say so when it has none.

pandas is imported here only: ``swarmsim.load_results`` loads this module at first use.
"""

from __future__ import annotations

import json
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from swarmsim.config import section_models
from swarmsim.errors import UsageError
from swarmsim.outcomes import OUTCOMES, TRACE_COLUMNS, TRACE_INTEGERS
from swarmsim.results import FORMAT, MANIFEST, TRACES, read_rows, trace_name
from swarmsim.row import ROW_FIELDS, ROW_TYPES

#: What a tune folder holds instead of a manifest, and the results folder of its validation.
TUNE_STUDY, TUNE_VALIDATION = "study.json", "validation"
#: The columns that every row of a folder has (never null).
KEYS = ("cell", "seed", "replicate")

__all__ = ["load_results", "load_traces"]


# --------------------------------------------------------------------------- folder


def _open(results_dir: str | Path) -> tuple[Path, dict]:
    """The results folder to read (a tune folder's validation) and its manifest."""
    folder = Path(results_dir)
    if not folder.is_dir():
        raise UsageError(f"{folder}: no such results folder")
    if not (folder / MANIFEST).is_file() and (folder / TUNE_STUDY).is_file():
        validation = folder / TUNE_VALIDATION
        if not (validation / MANIFEST).is_file():
            raise UsageError(f"{folder}: a tune folder without validation results ({validation}); "
                             f"its trials are in {folder / 'trials.csv'} (pandas.read_csv)")
        folder = validation
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UsageError(f"{folder}: no {MANIFEST} (not a swarmsim batch or sweep folder?)") from None
    except (OSError, ValueError) as exc:
        raise UsageError(f"{path}: unreadable manifest ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT or "columns" not in manifest:
        raise UsageError(f"{path}: not a swarmsim results manifest")
    return folder, manifest


# ---------------------------------------------------------------------------- types


def _optional(annotation: Any) -> tuple[Any, bool]:
    """``int | None`` -> (int, True); a union of other types is left as it is."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return args[0], len(args) < len(typing.get_args(annotation))
    return annotation, False


def _scenario_type(key: str) -> Any:
    """The annotation of a dotted scenario key in the model, a loaded plug-in's section's too (None
    if no section has such a key)."""
    section, _, name = key.partition(".")
    fields = getattr(section_models().get(section), "model_fields", {})
    return fields[name].annotation if name in fields else None


def _dtype(annotation: Any, nullable: bool, categories: list) -> Any:
    """The pandas dtype of a column of Python type ``annotation``; text becomes a categorical."""
    annotation, optional = _optional(annotation)
    nullable = nullable or optional
    if typing.get_origin(annotation) is typing.Literal:
        kinds = {type(v) for v in typing.get_args(annotation)}
        annotation = kinds.pop() if len(kinds) == 1 else object
    if annotation is bool:
        return "boolean" if nullable else "bool"
    if annotation is int:
        return "Int64" if nullable else "int64"
    if annotation is float:
        return "float64"
    if annotation is str:
        return pd.CategoricalDtype(categories)
    return object


def _categories(manifest: Mapping, key: str, values: list) -> list:
    """The values of a text column in cell order: the manifest's cells, then any others seen."""
    cells = manifest.get("cells") or [{"columns": manifest.get("overridden") or {}}]
    known = [c.get("columns", {}).get(key) for c in cells if isinstance(c, Mapping)]
    return list(dict.fromkeys(v for v in [*known, *values] if isinstance(v, str)))


def _column_dtype(manifest: Mapping, name: str, values: list) -> Any:
    if name == "outcome":
        return pd.CategoricalDtype(OUTCOMES)
    if name in KEYS:
        return "int64"
    if name in ROW_TYPES:  # nullable: an error row has none of the values
        return "string" if ROW_TYPES[name] is str else _dtype(ROW_TYPES[name], nullable=True, categories=[])
    annotation = str if name == "variant" else _scenario_type(name)
    return _dtype(annotation, nullable=False, categories=_categories(manifest, name, values))


def _frame(manifest: Mapping, columns: list[str], records: list[dict]) -> pd.DataFrame:
    data = {}
    for name in columns:
        values = [r.get(name) for r in records]
        dtype = _column_dtype(manifest, name, values)
        if dtype == "bool" and None in values or dtype == "int64" and None in values:
            dtype = "boolean" if dtype == "bool" else "Int64"  # a key that is null in some cell
        if dtype == "float64":
            values = [float("nan") if v is None else v for v in values]
        data[name] = pd.Series(values, dtype=dtype)
    return pd.DataFrame(data, columns=columns)


# -------------------------------------------------------------------------- public


def load_results(results_dir: str | Path) -> pd.DataFrame:
    """The finished replicates of a batch or sweep folder as a DataFrame, one row each.

    The columns are ``results.csv``'s (the manifest's ``columns``), in its order and sorted
    as it is (by cell, then replicate), typed as the module docstring says; a folder
    without finished replicates gives an empty frame of the same columns. A tune folder
    gives its validation rows. Not a results folder: :class:`~swarmsim.errors.UsageError`.
    """
    folder, manifest = _open(results_dir)
    rows = read_rows(folder)
    return _frame(manifest, list(manifest["columns"]), [rows[key] for key in sorted(rows)])


def load_traces(results_dir: str | Path) -> pd.DataFrame:
    """The traces of a folder run with ``--trace-every N`` as one long DataFrame.

    One row per replicate and recorded step (``t`` = N, 2N, ... up to where the run
    stopped; a run that stops at consensus stops its trace there too): the columns
    that identify the replicate (``cell`` in a sweep, ``replicate``), the cell's own
    columns (``variant`` and the swept or overridden keys, typed as in
    :func:`load_results`), then :data:`swarmsim.outcomes.TRACE_COLUMNS` (``t`` and
    ``messages_delivered`` as ``int64``, the rest ``float64``). So a time series across
    replicates is one groupby away, e.g. ``traces.groupby("t").fraction_one.mean()``.
    Error rows have no trace. A folder run without ``--trace-every``: UsageError.
    """
    folder, manifest = _open(results_dir)
    if not manifest.get("trace_every"):
        raise UsageError(f"{folder}: holds no traces (run the batch or sweep with --trace-every N)")
    columns = list(manifest["columns"])
    keys = [c for c in ("cell", "replicate") if c in columns]
    own = [c for c in columns if c not in ROW_FIELDS and c != "cell"]
    rows = read_rows(folder)
    dtypes = {c: "int64" if c in TRACE_INTEGERS else "float64" for c in TRACE_COLUMNS}
    parts, records = [], []
    for cell, replicate in sorted(rows):
        path = folder / TRACES / trace_name(cell, replicate)
        if rows[(cell, replicate)].get("outcome") == "error" or not path.is_file():
            continue
        trace = pd.read_csv(path, dtype=dtypes)
        records.append(rows[(cell, replicate)] | {"cell": cell, "replicate": replicate, "_length": len(trace)})
        parts.append(trace[list(TRACE_COLUMNS)])
    ids = _frame(manifest, keys + own, records)
    ids = ids.loc[ids.index.repeat([r["_length"] for r in records])].reset_index(drop=True)
    body = (pd.concat(parts, ignore_index=True) if parts
            else pd.DataFrame({c: pd.Series(dtype=t) for c, t in dtypes.items()}))
    return pd.concat([ids, body], axis=1)
