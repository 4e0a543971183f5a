"""Seeded, parallel, resumable batches of replicates: ``swarmsim batch``, and the engine sweeps share.

Seeding. Replicate ``i`` of a batch with root seed ``ROOT`` runs with
``SeedSequence(ROOT).spawn(N)[i]`` (:func:`swarmsim.rng.replicate_seed`), so it
reproduces alone with ``swarmsim run SCENARIO --seed ROOT --replicate i``. In a
sweep every cell uses the same replicate seeds (common random numbers): replicate
``i`` of every cell starts from the same maps and placement.

Durability. Every finished replicate is one small JSON file under ``DIR/rows/``,
written atomically (temp file, fsync, rename, directory fsync) by the parent
process only. ``DIR/results.csv`` is regenerated atomically from the rows, sorted
by (cell, replicate), after completions and at the end. Resuming = the set of row
files present, so a batch interrupted at any instant (Ctrl-C, ``kill -9``, power
loss after the fsync) never has torn, duplicated or missing rows, and a re-run of
the same command runs only the missing replicates. ``DIR/manifest.json`` records
what was asked (the full resolved scenario, overrides, root seed, replicates, the
package version); a re-run that asks for something else is refused (exit 2)
before anything is written.

Backends. ``local`` (default): a process pool of ``spawn``-ed workers, one per
core, with the BLAS thread pools pinned to one thread; ``--workers 1`` runs in the
calling process. ``ray``: the same replicate function as Ray tasks
(:mod:`swarmsim.ray_backend`).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarmsim.errors import ScenarioError, UsageError
from swarmsim.io import write_atomic
from swarmsim.runner import RESULT_FIELDS

FORMAT = "swarmsim-results/1"
MANIFEST = "manifest.json"
RESULTS = "results.csv"
ROWS = "rows"
LOCK = ".lock"
OUTCOMES = ("correct", "incorrect", "none", "error")
BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
            "NUMEXPR_NUM_THREADS")
#: Columns of every row: the ``run --json`` fields, then ``error`` (the message of a failed replicate).
ROW_FIELDS = (*RESULT_FIELDS, "error")


# --------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class Cell:
    """One scenario of a batch or sweep: its resolved scenario and the columns its rows carry."""

    index: int
    scenario: dict
    overrides: tuple[str, ...] = ()
    columns: dict = field(default_factory=dict)
    label: str = ""


@dataclass(frozen=True)
class Task:
    """One replicate of one cell: everything a worker needs (plain data, picklable)."""

    cell: int
    replicate: int
    root_seed: int
    scenario: dict


@dataclass
class Plan:
    """What a batch or sweep runs: cells x replicates, the output columns and the manifest."""

    kind: str
    cells: list[Cell]
    root_seed: int
    replicates: int
    columns: list[str]
    manifest: dict
    identity: dict
    label: str = "batch"

    def tasks(self, replicates: int | None = None) -> Iterator[Task]:
        """Every (cell, replicate) task, cell-major."""
        n = self.replicates if replicates is None else replicates
        for cell in self.cells:
            for i in range(n):
                yield Task(cell.index, i, self.root_seed, cell.scenario)


def _version() -> str:
    from swarmsim import __version__

    return __version__


def get_dotted(data: Mapping, key: str) -> Any:
    """``data['a']['b']`` for ``key='a.b'`` (None when absent)."""
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _flatten(data: Mapping, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def check_map_file(scenario) -> None:
    """Read ``comms.map_file`` and the maps of ``dynamics.schedule`` once up front so a bad map
    is bad input, not N error rows."""
    from swarmsim.mapfile import check_map_files

    check_map_files(scenario)


def batch_plan(scenario_path: str | Path, overrides: Sequence[str], replicates: int,
               root_seed: int | None) -> Plan:
    """Validate a batch request (scenario, overrides, map file) and describe it as a :class:`Plan`."""
    from swarmsim.scenario import load_scenario, overridden_keys

    overrides = list(overrides)
    scenario = load_scenario(scenario_path, overrides)
    check_map_file(scenario)
    root = scenario.run.seed if root_seed is None else int(root_seed)
    resolved = scenario.to_dict()
    keys = sorted(overridden_keys(overrides))  # sorted: the order of --set options does not matter
    columns = {k: get_dotted(resolved, k) for k in keys}
    extra = [k for k in keys if k not in ROW_FIELDS]
    manifest = {
        "format": FORMAT, "kind": "batch", "version": _version(),
        "scenario_path": str(scenario_path), "scenario": resolved, "overrides": overrides,
        "overridden": columns, "root_seed": root, "replicates": replicates,
        "columns": [*ROW_FIELDS, *extra],
    }
    identity = {"kind": "batch", "scenario": resolved, "root_seed": root, "columns": manifest["columns"]}
    cell = Cell(0, resolved, tuple(overrides), {k: columns[k] for k in extra}, "")
    return Plan("batch", [cell], root, replicates, manifest["columns"], manifest, identity, "batch")


# ------------------------------------------------------------------ the replicate


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and not isinstance(value, str | bytes):  # numpy scalars
        return _jsonable(value.item())
    return value


def execute_task(task: Task) -> dict:
    """Run one replicate and return its result row; a replicate that raises becomes an error row.

    This is the function both backends run (in a worker process or a Ray task).
    """
    from swarmsim.rng import replicate_seed

    try:
        from swarmsim.runner import run_once
        from swarmsim.scenario import scenario_from_dict

        scenario = scenario_from_dict(task.scenario, f"cell {task.cell}")
        row, _ = run_once(scenario, replicate_seed(task.root_seed, task.replicate), replicate=task.replicate)
        row["seed"] = task.root_seed
        row["error"] = None
    except Exception as exc:  # recorded, never fatal to the batch
        message = " ".join(str(exc).split()) or "(no message)"
        row = {k: None for k in ROW_FIELDS}
        row.update(seed=task.root_seed, replicate=task.replicate, outcome="error",
                   error=f"{type(exc).__name__}: {message}"[:2000])
    return {k: _jsonable(v) for k, v in row.items()}


# ------------------------------------------------------------------- worker side


def blas_single_thread():
    """A context that limits the BLAS/OpenMP thread pools of this process to one thread."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        return contextlib.nullcontext()
    return threadpool_limits(limits=1)


_WORKER_LIMITS = None


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:  # the batch process died (kill -9): do not linger
            os._exit(3)


def _init_worker(parent: int) -> None:
    """Pool worker start-up: ignore Ctrl-C (the parent stops us), pin BLAS, exit with the parent."""
    global _WORKER_LIMITS
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in BLAS_ENV:
        os.environ[name] = "1"
    _WORKER_LIMITS = blas_single_thread()
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="parent-watch").start()


@contextlib.contextmanager
def _blas_env() -> Iterator[None]:
    """Set the BLAS thread variables while worker processes are spawned (before their numpy import)."""
    saved = {k: os.environ.get(k) for k in BLAS_ENV}
    for k in BLAS_ENV:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def default_workers() -> int:
    """One worker per core available to this process."""
    if hasattr(os, "process_cpu_count"):
        return os.process_cpu_count() or 1
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


OnResult = Callable[[Task, dict], None]


class WorkersDied(RuntimeError):
    """Worker processes kept dying; the finished rows are kept."""


def run_inline(tasks: Iterable[Task], on_result: OnResult) -> None:
    """Run tasks one after the other in this process (``--workers 1``)."""
    with blas_single_thread():
        for task in tasks:
            on_result(task, execute_task(task))


def _terminate(executor) -> None:
    for proc in list(getattr(executor, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in list(getattr(executor, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.join(timeout=5)


def run_local(tasks: Iterable[Task], workers: int, on_result: OnResult, max_restarts: int = 2) -> None:
    """Run tasks on a pool of ``workers`` spawned processes; ``on_result`` runs in this process.

    A worker that dies (killed, out of memory) breaks the pool: it is restarted and the
    unfinished tasks are resubmitted, at most ``max_restarts`` times.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pending = list(tasks)
    pending.reverse()  # pop() from the end keeps submission in order
    restarts = 0
    ctx = multiprocessing.get_context("spawn")
    while pending:
        with _blas_env():
            executor = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                           initializer=_init_worker, initargs=(os.getpid(),))
            in_flight: dict = {}
            broken = False
            try:
                while pending or in_flight:
                    while pending and len(in_flight) < 2 * workers:
                        task = pending.pop()
                        in_flight[executor.submit(execute_task, task)] = task
                    done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                    for fut in done:
                        task = in_flight.pop(fut)
                        try:
                            row = fut.result()
                        except BrokenProcessPool:
                            pending.append(task)
                            broken = True
                            continue
                        on_result(task, row)
                    if broken:
                        pending.extend(in_flight.values())
                        in_flight.clear()
                        break
            except BaseException:
                _terminate(executor)
                executor.shutdown(wait=False, cancel_futures=True)
                raise
            if broken:
                _terminate(executor)
                executor.shutdown(wait=False, cancel_futures=True)
                restarts += 1
                if restarts > max_restarts:
                    raise WorkersDied("worker processes keep dying (killed or out of memory?); "
                                       "finished rows are kept, re-run the command to resume")
                pending.sort(key=lambda t: (t.cell, t.replicate), reverse=True)
                print(f"warning: a worker process died; restarting the pool ({restarts}/{max_restarts})",
                      file=sys.stderr)
            else:
                executor.shutdown(wait=True)


# ------------------------------------------------------------------- result files


def row_name(cell: int, replicate: int) -> str:
    """File name of a finished replicate under ``DIR/rows/``."""
    return f"c{cell:05d}-r{replicate:06d}.json"


def _fsync_dir(path: Path) -> None:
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
    _check_identity(out_dir, manifest, plan)
    if manifest.get("version") != plan.manifest.get("version"):
        print(f"warning: {out_dir} was written by swarmsim {manifest.get('version')}, "
              f"this is {plan.manifest.get('version')}", file=sys.stderr)
    return manifest


@contextlib.contextmanager
def _locked(out_dir: Path) -> Iterator[None]:
    """Hold an exclusive lock on the results folder (released by the OS even on kill -9)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no lock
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


def _clean_temp_files(out_dir: Path) -> None:
    for folder in (out_dir, out_dir / ROWS):
        for tmp in folder.glob(".*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()


# ------------------------------------------------------------------------ progress


class _Progress:
    """Progress bar on stderr (tqdm) with finished/total, outcomes so far and an ETA."""

    def __init__(self, enabled: bool, total: int, done_rows: Iterable[dict], label: str):
        self.counts = Counter(r.get("outcome") for r in done_rows)
        self.bar = None
        forced = os.environ.get("SWARMSIM_PROGRESS", "").lower() in ("1", "always", "yes", "true")
        never = os.environ.get("SWARMSIM_PROGRESS", "").lower() in ("0", "never", "no", "false")
        if enabled and not never and (forced or sys.stderr.isatty()):
            from tqdm import tqdm

            initial = sum(self.counts.values())
            self.bar = tqdm(total=total, initial=initial, file=sys.stderr, unit="run", desc=label,
                            dynamic_ncols=True, smoothing=0.05)
            self._postfix()

    def _postfix(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(" ".join(f"{k} {self.counts.get(k, 0)}" for k in OUTCOMES), refresh=False)

    def update(self, row: dict) -> None:
        self.counts[row.get("outcome")] += 1
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ------------------------------------------------------------------------- runner


class _Recorder:
    """Makes each finished replicate durable and keeps results.csv in step with the rows."""

    def __init__(self, out_dir: Path, plan: Plan, rows: dict, progress: _Progress):
        self.out_dir, self.plan, self.rows, self.progress = out_dir, plan, rows, progress
        self.rows_dir = out_dir / ROWS
        self._next_csv = 0.0
        self._csv_cost = 0.0

    def __call__(self, task: Task, result: dict) -> None:
        cell = self.plan.cells[task.cell]
        row = dict(result)
        if self.plan.kind != "batch":
            row["cell"] = task.cell
        row.update(cell.columns)
        doc = {"format": FORMAT, "cell": task.cell, "replicate": task.replicate, "row": row}
        path = self.rows_dir / row_name(task.cell, task.replicate)
        write_atomic(path, json.dumps(doc, sort_keys=True, allow_nan=False) + "\n")
        _fsync_dir(self.rows_dir)
        self.rows[(task.cell, task.replicate)] = row
        self.progress.update(row)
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


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _pending(out_dir: Path, plan: Plan, retry_errors: bool) -> tuple[dict, list[Task]]:
    """The finished rows to keep and the tasks still to run (read-only)."""
    valid = {(c.index, i) for c in plan.cells for i in range(plan.replicates)}
    rows = {k: v for k, v in read_rows(out_dir).items() if k in valid}
    if retry_errors:
        rows = {k: r for k, r in rows.items() if r.get("outcome") != "error"}
    return rows, [t for t in plan.tasks() if (t.cell, t.replicate) not in rows]


def run_plan(plan: Plan, out_dir: str | Path, workers: int | None = None, backend: str = "local",
             ray_address: str | None = None, progress: bool = True, retry_errors: bool = False,
             stream=None) -> int:
    """Run the missing replicates of ``plan`` into ``out_dir``; the exit status of the command.

    0: every replicate has a row and none failed; 1: some replicates are error rows (or
    workers kept dying); 130: interrupted (the finished rows are kept; re-run to resume).
    Bad input raises :class:`UsageError` before anything is written.
    """
    stream = sys.stdout if stream is None else stream
    out_dir = Path(out_dir)
    if backend not in ("local", "ray"):
        raise UsageError(f"--backend {backend!r}: choose local or ray")
    if workers is not None and workers < 1:
        raise UsageError(f"argument --workers: expected a positive integer, got {workers}")
    if backend == "ray":
        from swarmsim.ray_backend import import_ray

        import_ray()  # a missing extra is bad input: refuse before writing anything
    check_out_dir(out_dir, plan)
    _, todo = _pending(out_dir, plan, retry_errors)
    if todo:
        from swarmsim import jit

        jit.load()  # compiled (or from the cache) once here, not in every worker; fails in one line
    n_workers = min(workers or default_workers(), max(1, len(todo)))
    session = None
    if backend == "ray" and todo:
        from swarmsim.ray_backend import RaySession

        session = RaySession(n_workers, ray_address)  # an unreachable cluster is bad input too
    try:
        return _run_locked(plan, out_dir, n_workers, session, progress, retry_errors, stream)
    finally:
        if session is not None:
            session.close()


def _run_locked(plan: Plan, out_dir: Path, n_workers: int, session, progress: bool, retry_errors: bool,
                stream) -> int:
    out_dir.mkdir(parents=True, exist_ok=True)
    with _locked(out_dir):
        manifest = check_out_dir(out_dir, plan)  # again, under the lock
        _clean_temp_files(out_dir)
        if manifest is None or manifest.get("replicates") != plan.replicates:
            doc = dict(plan.manifest)
            doc["identity"] = plan.identity
            doc["created"] = (manifest or {}).get("created") or time.strftime("%Y-%m-%dT%H:%M:%S%z")
            write_atomic(out_dir / MANIFEST, json.dumps(doc, indent=2, allow_nan=False) + "\n")
            _fsync_dir(out_dir)
        (out_dir / ROWS).mkdir(exist_ok=True)
        rows, todo = _pending(out_dir, plan, retry_errors)
        if retry_errors:
            for key, row in read_rows(out_dir).items():
                if row.get("outcome") == "error" and key not in rows:
                    (out_dir / ROWS / row_name(*key)).unlink(missing_ok=True)
        total = plan.replicates * len(plan.cells)
        bar = _Progress(progress, total, rows.values(), plan.label)
        record = _Recorder(out_dir, plan, rows, bar)
        record.write_csv()
        start = time.monotonic()
        interrupted = False
        try:
            with _sigterm_as_interrupt():
                if not todo:
                    pass
                elif session is not None:
                    session.run(todo, record)
                elif n_workers == 1:
                    run_inline(todo, record)
                else:
                    run_local(todo, n_workers, record)
        except KeyboardInterrupt:
            interrupted = True
        except WorkersDied as exc:
            bar.close()
            record.write_csv()
            print(f"error: {exc}", file=sys.stderr)
            return 1
        finally:
            bar.close()
            record.write_csv()
        counts = Counter(r.get("outcome") for r in rows.values())
        summary = ", ".join(f"{k} {counts.get(k, 0)}" for k in OUTCOMES)
        ran = len(rows) - (total - len(todo))
        if interrupted:
            print(f"interrupted: {len(rows)}/{total} replicates done ({summary}); "
                  f"re-run the same command to resume", file=sys.stderr)
            return 130
        print(f"{plan.label}: {len(rows)}/{total} replicates ({summary}); ran {ran} in "
              f"{time.monotonic() - start:.1f} s; results in {out_dir / RESULTS}", file=stream)
        if counts.get("error"):
            print(f"error: {counts['error']} replicates failed (outcome 'error', message in the "
                  f"'error' column); re-run with --retry-errors to run them again", file=sys.stderr)
            return 1
        return 0


def run_batch(scenario_path: str | Path, overrides: Sequence[str] = (), replicates: int = 1,
              workers: int | None = None, root_seed: int | None = None, out_dir: str | Path = "results",
              backend: str = "local", ray_address: str | None = None, progress: bool = True,
              retry_errors: bool = False) -> int:
    """``swarmsim batch``: run ``replicates`` seeded replicates of a scenario into ``out_dir``, resumably.

    Raises :class:`ScenarioError` / :class:`UsageError` (exit 2) for bad input, before
    anything is written. Returns the exit status (see :func:`run_plan`).
    """
    if replicates < 1:
        raise UsageError(f"argument --replicates: expected a positive integer, got {replicates}")
    plan = batch_plan(scenario_path, overrides, replicates, root_seed)
    return run_plan(plan, out_dir, workers=workers, backend=backend, ray_address=ray_address,
                    progress=progress, retry_errors=retry_errors)


__all__ = [
    "Cell", "Plan", "ROW_FIELDS", "ScenarioError", "Task", "UsageError", "batch_plan", "check_out_dir",
    "default_workers", "execute_task", "read_results_csv", "read_rows", "results_csv", "run_batch",
    "run_inline", "run_local", "run_plan",
]
