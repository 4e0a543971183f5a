"""Seeded, parallel, resumable batches of replicates: ``swarmsim batch``, and the engine sweeps share.

Seeding. Replicate ``i`` of a batch with root seed ``ROOT`` runs with
``SeedSequence(ROOT).spawn(N)[i]`` (:func:`swarmsim.rng.replicate_seed`), so it
reproduces alone with ``swarmsim run SCENARIO --seed ROOT --replicate i``. In a
sweep every cell uses the same replicate seeds (common random numbers): replicate
``i`` of every cell starts from the same maps and placement.

Durability (:mod:`swarmsim.results`). Every finished replicate is one small JSON
file under ``DIR/rows/``, written atomically (temp file, fsync, rename, directory
fsync) by the parent process only. ``DIR/results.csv`` is regenerated atomically
from the rows, sorted by (cell, replicate), after completions and at the end.
Resuming = the set of row files present, so a batch interrupted at any instant (Ctrl-C, ``kill -9``, power
loss after the fsync) never has torn, duplicated or missing rows, and a re-run of
the same command runs only the missing replicates. ``DIR/manifest.json`` records
what was asked (the full resolved scenario, overrides, root seed, replicates, the
package version); a re-run that asks for something else is refused (exit 2)
before anything is written.

Backends (:mod:`swarmsim.executors`). ``local`` (default): a process pool of
``spawn``-ed workers, one per core, with the BLAS thread pools pinned to one
thread; ``--workers 1`` runs in the calling process. ``ray``: the same replicate
function as Ray tasks. Each is an executor that takes tasks and hands back rows;
this module connects the plan, an executor and the results store.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

from swarmsim import jit
from swarmsim.errors import UsageError
from swarmsim.executors import Executor, WorkersDied, import_ray, make_executor
from swarmsim.mapfile import check_map_files
from swarmsim.outcomes import OUTCOMES, count_outcomes
from swarmsim.overrides import get_dotted, overridden_keys
from swarmsim.plan import Cell, Plan, traced
from swarmsim.plugins import loaded
from swarmsim.process import default_workers, package_version, sigterm_as_interrupt
from swarmsim.results import FORMAT, RESULTS, ResultStore, check_out_dir, locked, pending
from swarmsim.row import ROW_FIELDS
from swarmsim.scenario import defaults_note, load_scenario

# --------------------------------------------------------------------------- plan


def batch_plan(scenario_path: str | Path, overrides: Sequence[str], replicates: int,
               root_seed: int | None) -> Plan:
    """Validate a batch request (scenario, overrides, map file) and describe it as a :class:`Plan`."""
    overrides = list(overrides)
    scenario = load_scenario(scenario_path, overrides)
    check_map_files(scenario)  # once up front: a bad map is bad input, not N error rows
    root = scenario.run.seed if root_seed is None else int(root_seed)
    resolved = scenario.to_dict()
    keys = sorted(overridden_keys(overrides))  # sorted: the order of --set options does not matter
    columns = {k: get_dotted(resolved, k) for k in keys}
    extra = [k for k in keys if k not in ROW_FIELDS]
    manifest = {
        "format": FORMAT, "kind": "batch", "version": package_version(),
        "scenario_path": str(scenario_path), "scenario": resolved, "overrides": overrides,
        "overridden": columns, "root_seed": root, "replicates": replicates,
        "columns": [*ROW_FIELDS, *extra],
    }
    identity = {"kind": "batch", "scenario": resolved, "root_seed": root, "columns": manifest["columns"]}
    cell = Cell(0, resolved, tuple(overrides), {k: columns[k] for k in extra}, "")
    notes = tuple(n for n in [defaults_note(scenario_path, scenario)] if n)
    return Plan("batch", [cell], root, replicates, manifest["columns"], manifest, identity, "batch", loaded(),
                notes=notes)


# ------------------------------------------------------------------------ progress


def progress_wanted(enabled: bool) -> bool:
    """Whether to draw a progress bar: asked for, and on a terminal unless SWARMSIM_PROGRESS forces it."""
    setting = os.environ.get("SWARMSIM_PROGRESS", "").lower()
    if not enabled or setting in ("0", "never", "no", "false"):
        return False
    return setting in ("1", "always", "yes", "true") or sys.stderr.isatty()


class _Progress:
    """Progress bar on stderr (tqdm) with finished/total, outcomes so far and an ETA."""

    def __init__(self, enabled: bool, total: int, done_rows: Iterable[dict], label: str):
        self.counts = count_outcomes(done_rows)
        self.bar = None
        if progress_wanted(enabled):
            from tqdm import tqdm  # only with a bar to show: a batch on a terminal

            initial = sum(self.counts.values())
            self.bar = tqdm(total=total, initial=initial, file=sys.stderr, unit="run", desc=label,
                            dynamic_ncols=True, smoothing=0.05)
            self._postfix()

    def _postfix(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(" ".join(f"{k} {self.counts[k]}" for k in OUTCOMES), refresh=False)

    def update(self, row: dict) -> None:
        self.counts[row.get("outcome")] += 1
        if self.bar is not None:
            self._postfix()
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ------------------------------------------------------------------------- runner


def run_plan(plan: Plan, out_dir: str | Path, workers: int | None = None, backend: str = "local",
             ray_address: str | None = None, progress: bool = True, retry_errors: bool = False,
             stream=None, executor: Executor | None = None) -> int:
    """Run the missing replicates of ``plan`` into ``out_dir``; the exit status of the command.

    0: every replicate has a row and none failed; 1: some replicates are error rows (or
    workers kept dying); 130: interrupted (the finished rows are kept; re-run to resume).
    Bad input raises :class:`UsageError` before anything is written. ``executor``, if
    given, runs the tasks instead of the one ``backend`` and ``workers`` describe (it is
    closed at the end).
    """
    stream = sys.stdout if stream is None else stream
    out_dir = Path(out_dir)
    if backend not in ("local", "ray"):
        raise UsageError(f"--backend {backend!r}: choose local or ray")
    if workers is not None and workers < 1:
        raise UsageError(f"argument --workers: expected a positive integer, got {workers}")
    if backend == "ray" and executor is None:
        import_ray()  # a missing extra is bad input: refuse before writing anything
    check_out_dir(out_dir, plan)
    rows, todo = pending(out_dir, plan, retry_errors)  # once per batch, read-only
    if todo:
        jit.load()  # compiled (or from the cache) once here, not in every worker; fails in one line
        if executor is None:  # an unreachable Ray cluster is bad input too
            executor = make_executor(backend, min(workers or default_workers(), len(todo)), ray_address)
    try:
        return _run_locked(plan, out_dir, executor, rows, todo, progress, retry_errors, stream)
    finally:
        if executor is not None:
            executor.close()


def _run_locked(plan: Plan, out_dir: Path, executor: Executor | None, rows: dict, todo: list,
                progress: bool, retry_errors: bool, stream) -> int:
    out_dir.mkdir(parents=True, exist_ok=True)
    with locked(out_dir):
        store = ResultStore(out_dir, plan)
        store.open(rows, retry_errors)
        for note in plan.notes:  # now that the request is accepted: bad input stays one line
            print(note, file=sys.stderr)
        rows = store.rows
        total = plan.replicates * len(plan.cells)
        bar = _Progress(progress, total, rows.values(), plan.label)
        store.on_row = bar.update
        store.write_csv()
        start = time.monotonic()
        interrupted = False
        try:
            with sigterm_as_interrupt():
                if todo and executor is not None:
                    executor.run(todo, store.record)
        except KeyboardInterrupt:
            interrupted = True
        except WorkersDied as exc:
            bar.close()
            store.write_csv()
            print(f"error: {exc}", file=sys.stderr)
            return 1
        finally:
            bar.close()
            store.write_csv()
        counts = count_outcomes(rows.values())
        summary = ", ".join(f"{k} {counts[k]}" for k in OUTCOMES)
        before = total - len(todo)
        ran = len(rows) - before
        if interrupted:
            print(f"interrupted: {len(rows)}/{total} replicates done ({summary}); "
                  f"re-run the same command to resume", file=sys.stderr)
            return 130
        resumed = f"resumed: {before} done before, " if before else ""
        print(f"{plan.label}: {len(rows)}/{total} replicates ({summary}); {resumed}ran {ran} in "
              f"{time.monotonic() - start:.1f} s; results in {out_dir / RESULTS}", file=stream)
        if counts.get("error"):
            print(f"error: {counts['error']} replicates failed (outcome 'error', message in the "
                  f"'error' column); re-run with --retry-errors to run them again", file=sys.stderr)
            return 1
        return 0


def run_batch(scenario_path: str | Path, overrides: Sequence[str] = (), replicates: int = 1,
              workers: int | None = None, root_seed: int | None = None, out_dir: str | Path = "results",
              backend: str = "local", ray_address: str | None = None, progress: bool = True,
              retry_errors: bool = False, trace_every: int = 0) -> int:
    """``swarmsim batch``: run ``replicates`` seeded replicates of a scenario into ``out_dir``, resumably.

    ``trace_every`` > 0 also writes every ``trace_every``-th step of each replicate's trace
    to ``out_dir/traces/`` (``--trace-every``; :func:`swarmsim.load_traces` reads them). Raises :class:`ScenarioError` / :class:`UsageError` (exit 2) for bad input, before
    anything is written. Returns the exit status (see :func:`run_plan`).
    """
    if replicates < 1:
        raise UsageError(f"argument --replicates: expected a positive integer, got {replicates}")
    plan = traced(batch_plan(scenario_path, overrides, replicates, root_seed), trace_every)
    return run_plan(plan, out_dir, workers=workers, backend=backend, ray_address=ray_address,
                    progress=progress, retry_errors=retry_errors)


__all__ = ["batch_plan", "run_batch", "run_plan"]
