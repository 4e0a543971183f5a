"""The results folder of a batch or sweep: row files, ``results.csv``, manifest, lock, traces.

Every finished replicate is one small JSON file under ``DIR/rows/``, written
atomically (temp file, fsync, rename, directory fsync) by the parent process only.
With ``--trace-every N`` its trace goes to ``DIR/traces/`` (same name, ``.csv``) just
before its row, so a replicate has a trace once it has a row; a trace without a row (a
kill between the two) is removed when the folder is next opened.
``DIR/results.csv`` is regenerated atomically from the rows, sorted by (cell,
replicate). Resuming = the set of row files present (:func:`pending`).
``DIR/manifest.json`` records what was asked, and the plug-ins loaded with their versions; a
folder that holds something else, or was made with other plug-ins, is refused
(:func:`check_out_dir`) before anything is written.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock
    fcntl = None

from swarmsim.errors import UsageError
from swarmsim.files import write_atomic, write_trace_csv
from swarmsim.plan import Plan, Task
from swarmsim.plugins import describe
from swarmsim.row import TRACE_KEY

FORMAT = "swarmsim-results/1"
MANIFEST = "manifest.json"
RESULTS = "results.csv"
ROWS = "rows"
TRACES = "traces"
LOCK = ".lock"


def _flatten(data: Mapping, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


# ------------------------------------------------------------------- row files and CSV


def row_name(cell: int, replicate: int) -> str:
    """File name of a finished replicate under ``DIR/rows/``."""
    return f"c{cell:05d}-r{replicate:06d}.json"


def trace_name(cell: int, replicate: int) -> str:
    """File name of a replicate's trace under ``DIR/traces/`` (``--trace-every``)."""
    return row_name(cell, replicate).removesuffix(".json") + ".csv"


def fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (best effort where directories cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. Windows
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def read_rows(out_dir: str | Path) -> dict[tuple[int, int], dict]:
    """The finished rows of a results folder, keyed by (cell, replicate). Unreadable files are skipped."""
    rows_dir = Path(out_dir) / ROWS
    rows: dict[tuple[int, int], dict] = {}
    if not rows_dir.is_dir():
        return rows
    for path in sorted(rows_dir.glob("c*-r*.json")):
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            key = (int(doc["cell"]), int(doc["replicate"]))
            row = doc["row"]
            if path.name != row_name(*key) or not isinstance(row, dict):
                raise ValueError("name mismatch")
        except (OSError, ValueError, KeyError, TypeError):
            print(f"warning: ignoring unreadable row file {path}", file=sys.stderr)
            continue
        rows[key] = row
    return rows


def _csv_value(value: Any) -> Any:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return value


def results_csv(rows: Mapping[tuple[int, int], dict], columns: Sequence[str]) -> str:
    """The CSV text of ``rows`` (sorted by cell, replicate) with a header of ``columns``."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for key in sorted(rows):
        row = rows[key]
        writer.writerow([_csv_value(row.get(c)) for c in columns])
    return buf.getvalue()


def read_results_csv(path: str | Path) -> list[dict[str, str]]:
    """The rows of a ``results.csv`` as dicts of strings."""
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


# ------------------------------------------------------------------- manifest checks


def _describe_difference(old: Any, new: Any) -> str:
    if isinstance(old, Mapping) and isinstance(new, Mapping):
        a, b = _flatten(old), _flatten(new)
        diffs = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        if diffs:
            shown = ", ".join(f"{k} is {a.get(k)!r} there, {b.get(k)!r} here" for k in diffs[:3])
            more = f" and {len(diffs) - 3} more" if len(diffs) > 3 else ""
            return shown + more
    return f"{old!r} there, {new!r} here"


def _check_identity(out_dir: Path, manifest: Mapping, plan: Plan) -> None:
    what = plan.identity["kind"]
    hint = "resume only with the same command, or choose another --out folder"
    if manifest.get("kind") != what:
        raise UsageError(f"{out_dir} holds the results of a {manifest.get('kind', 'unknown')}, "
                         f"not a {what}; {hint}")
    old = manifest.get("identity", {})
    if old.get("trace_every") != plan.identity.get("trace_every"):  # either side may lack it

        was, asked = old.get("trace_every"), plan.identity.get("trace_every")
        raise UsageError(f"{out_dir} holds a {what} run {f'with --trace-every {was}' if was else 'without traces'}"
                         f", this command asks for {f'--trace-every {asked}' if asked else 'none'}; {hint}")
    for key, new_value in plan.identity.items():
        if old.get(key) != new_value:
            name = {"scenario": "scenario", "root_seed": "seed", "cells": "sweep grid",
                    "columns": "overridden keys", "base": "base scenario",
                    "command_line_overrides": "set of --set options"}.get(key, key)
            raise UsageError(f"{out_dir} holds a {what} with a different {name} "
                             f"({_describe_difference(old.get(key), new_value)}); {hint}")
    if int(manifest.get("replicates", 0)) > plan.replicates:
        raise UsageError(f"{out_dir} already holds a {what} of {manifest['replicates']} replicates; "
                         f"ask for at least that many to resume it")


def _read_manifest(out_dir: Path) -> dict | None:
    path = out_dir / MANIFEST
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UsageError(f"{path}: unreadable manifest ({exc}); choose another --out folder") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise UsageError(f"{path}: not a swarmsim results manifest; choose another --out folder")
    return doc


def check_out_dir(out_dir: Path, plan: Plan) -> dict | None:
    """Refuse an output folder that cannot take this plan; return its manifest if it has one.

    Read-only: nothing is written, whatever the verdict.
    """
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out_dir}: exists and is not a folder")
    manifest = _read_manifest(out_dir) if out_dir.is_dir() else None
    if manifest is None:
        leftovers = [p for p in out_dir.iterdir() if p.name != LOCK and not
                     (p.name.startswith(".") and p.name.endswith(".tmp"))] if out_dir.is_dir() else []
        if leftovers:
            raise UsageError(f"--out {out_dir}: folder is not empty and holds no swarmsim results "
                             f"({MANIFEST}); choose a new or empty folder")
        parent = out_dir.resolve().parent
        while not parent.exists():
            parent = parent.parent
        if not os.access(parent, os.W_OK):
            raise UsageError(f"--out {out_dir}: cannot create it ({parent} is not writable)")
        return None
    _check_plugins(out_dir, manifest, plan)  # first: other plug-ins' sections make another scenario too
    _check_identity(out_dir, manifest, plan)
    if manifest.get("version") != plan.manifest.get("version"):
        print(f"warning: {out_dir} was written by swarmsim {manifest.get('version')}, "
              f"this is {plan.manifest.get('version')}", file=sys.stderr)
    return manifest


def plugin_records(manifest: Mapping) -> list[dict]:
    """The plug-ins a results manifest records (module, distribution, version); none for a folder
    made without plug-ins (whose manifest has no ``plugins`` key)."""
    records = manifest.get("plugins") or []
    return [r for r in records if isinstance(r, Mapping) and isinstance(r.get("module"), str)]


def _check_plugins(out_dir: Path, manifest: Mapping, plan: Plan) -> None:
    """Refuse a resume with another set of plug-in modules; warn about another version of one."""
    before = {r["module"]: r.get("version") for r in plugin_records(manifest)}
    if set(before) != set(plan.plugins):
        def shown(modules):
            return ", ".join(sorted(modules)) or "none"

        raise UsageError(f"{out_dir} holds a {plan.kind} made with plug-ins {shown(before)}, this one has "
                         f"{shown(plan.plugins)}; resume with the same --plugin options, plugins key and "
                         f"installed plug-ins, or choose another --out folder")
    for record in describe(plan.plugins):
        if before[record["module"]] != record["version"]:
            print(f"warning: {out_dir} was written with plug-in {record['module']} {before[record['module']]}, "
                  f"this is {record['version']}", file=sys.stderr)


@contextlib.contextmanager
def locked(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on the results folder (released by the OS even on kill -9)."""
    if fcntl is None:  # pragma: no cover - Windows: no lock
        yield
        return
    fd = os.open(out_dir / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UsageError(f"--out {out_dir}: another swarmsim process is writing to this folder") from None
        yield
    finally:
        os.close(fd)


def pending(out_dir: Path, plan: Plan, retry_errors: bool) -> tuple[dict, list[Task]]:
    """The finished rows to keep and the tasks still to run (read-only)."""
    valid = {(c.index, i) for c in plan.cells for i in range(plan.replicates)}
    rows = {k: v for k, v in read_rows(out_dir).items() if k in valid}
    if retry_errors:
        rows = {k: r for k, r in rows.items() if r.get("outcome") != "error"}
    return rows, [t for t in plan.tasks() if (t.cell, t.replicate) not in rows]


# ------------------------------------------------------------------------ the store


class ResultStore:
    """An open results folder, held under its lock by one process: the only writer of its files.

    :meth:`open` prepares the folder (manifest, stale temp files, rows to retry) and
    holds the rows to keep (:func:`pending`, read once per batch before the executor
    starts); each finished replicate is then :meth:`record`-ed (its row file made
    durable, ``results.csv`` kept in step).
    """

    def __init__(self, out_dir: Path, plan: Plan, on_row: Callable[[dict], None] | None = None):
        self.out_dir, self.plan, self.on_row = Path(out_dir), plan, on_row
        self.rows_dir = self.out_dir / ROWS
        self.traces_dir = self.out_dir / TRACES
        self.rows: dict[tuple[int, int], dict] = {}
        self._next_csv = 0.0
        self._csv_cost = 0.0

    def open(self, rows: dict[tuple[int, int], dict], retry_errors: bool) -> None:
        """Under the lock: write the manifest if new or extended, tidy up, hold ``rows`` (the
        finished rows to keep, from :func:`pending`)."""
        out_dir, plan = self.out_dir, self.plan
        manifest = check_out_dir(out_dir, plan)  # again, under the lock
        for folder in (out_dir, self.rows_dir, self.traces_dir):
            for tmp in folder.glob(".*.tmp"):
                with contextlib.suppress(OSError):
                    tmp.unlink()
        if manifest is None or manifest.get("replicates") != plan.replicates:
            doc = dict(plan.manifest)
            if plan.plugins:  # absent without plug-ins: such a folder's manifest is as it always was
                doc["plugins"] = describe(plan.plugins)
            doc["identity"] = plan.identity
            doc["created"] = (manifest or {}).get("created") or time.strftime("%Y-%m-%dT%H:%M:%S%z")
            write_atomic(out_dir / MANIFEST, json.dumps(doc, indent=2, allow_nan=False) + "\n")
            fsync_dir(out_dir)
        self.rows_dir.mkdir(exist_ok=True)
        self.rows = dict(rows)
        if retry_errors:
            for key, row in read_rows(out_dir).items():
                if row.get("outcome") == "error" and key not in self.rows:
                    (self.rows_dir / row_name(*key)).unlink(missing_ok=True)
        if plan.trace_every:
            self.traces_dir.mkdir(exist_ok=True)
            kept = {trace_name(*key) for key in self.rows}
            for path in self.traces_dir.glob("c*-r*.csv"):
                if path.name not in kept:  # its row was never written (or is to be retried)
                    path.unlink(missing_ok=True)

    def record(self, task: Task, result: dict) -> None:
        """Make one finished replicate durable (the ``on_result`` of every executor)."""
        cell = self.plan.cells[task.cell]
        row = dict(result)
        trace = row.pop(TRACE_KEY, None)
        if trace is not None:  # first: a replicate with a row has its trace
            write_trace_csv(self.traces_dir / trace_name(task.cell, task.replicate), trace)
            fsync_dir(self.traces_dir)
        if self.plan.kind != "batch":
            row["cell"] = task.cell
        row.update(cell.columns)
        doc = {"format": FORMAT, "cell": task.cell, "replicate": task.replicate, "row": row}
        write_atomic(self.rows_dir / row_name(task.cell, task.replicate),
                     json.dumps(doc, sort_keys=True, allow_nan=False) + "\n")
        fsync_dir(self.rows_dir)
        self.rows[(task.cell, task.replicate)] = row
        if self.on_row is not None:
            self.on_row(row)
        self.write_csv(force=False)

    def write_csv(self, force: bool = True) -> None:
        """Regenerate results.csv; when not forced, keep its cost under ~5% of the wall time."""
        now = time.monotonic()
        if not force and now < self._next_csv:
            return
        start = time.monotonic()
        write_atomic(self.out_dir / RESULTS, results_csv(self.rows, self.plan.columns))
        self._csv_cost = time.monotonic() - start
        self._next_csv = time.monotonic() + 20 * self._csv_cost
