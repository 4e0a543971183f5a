"""``swarmsim tune``: a parameter search over a study file, on Optuna, resumable (docs/tuning.md).

A trial samples the study's ``search`` keys, runs every cell of the study's grid on
the same replicate seeds as every other trial (common random numbers: replicate
``i`` of root seed ``seed``), and tells the sampler its objectives. Samplers: TPE for
one objective, NSGA-II for several, both seeded per trial from the study seed and
the number of trials finished, so a sequential study is reproducible.

Racing: replicates run in blocks; after each block a trial's objectives on the rows
so far are compared with every finished trial's on the same seeds, and a trial
that one of them clearly dominates (no objective better, one worse by more than
the margin) is pruned (:func:`dominated`).

Durability: the study lives in its storage (``DIR/study.db`` by default, or any
Optuna storage URL, shared by processes on several machines); runs are cached
exactly in ``DIR/runs.db`` (:mod:`swarmsim.runcache`). A process killed at any
moment leaves its trial RUNNING; the next process fails it (its pid is gone, or its
heartbeat is older than :data:`GRACE_S` on another host) and asks its parameters again,
so no trial is lost or counted twice and its finished runs come from the cache.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmsim.batch import progress_wanted
from swarmsim.errors import ScenarioError, UsageError
from swarmsim.executors import make_executor
from swarmsim.metrics import CellStats, cell_stats, finite
from swarmsim.overrides import override_text
from swarmsim.plan import Task
from swarmsim.plugins import loaded
from swarmsim.process import default_workers, sigterm_as_interrupt
from swarmsim.runcache import RunCache, run_key
from swarmsim.scenario import load_scenario
from swarmsim.study import Param, Study, load_study
from swarmsim.tuneio import (
    import_optuna,
    open_storage,
    study_name,
    trial_rows_frame,
    write_manifest,
    write_outputs,
)

RUNS_DB = "runs.db"
GRACE_S = 900  # a trial of another host whose heartbeat is older than this is stale
ORPHAN_S = 60  # a trial that never recorded its owner, asked longer ago than this, is stale
HEARTBEAT_S = 30


def _seed(root: int, n: int) -> int:
    return int(np.random.SeedSequence([root, n]).generate_state(1)[0])


def make_sampler(study: Study, finished: int):
    """TPE (one objective) or NSGA-II (several), seeded from the study seed and the trials finished."""
    optuna = import_optuna()
    seed = _seed(study.seed, finished)
    if len(study.objectives) == 1:
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(10, max(2, study.trials // 5)))
    population = max(4, min(50, study.trials // 6))
    return optuna.samplers.NSGAIISampler(seed=seed, population_size=population)


def set_constraints(trial, values: Sequence[float] | None) -> None:
    """Give the samplers a trial's constraint values (<= 0 is feasible); ``None``: unknown, so infeasible.

    A pruned trial's constraints are not measured; it counts as one violated constraint
    (as Optuna's former ``constraints_func`` default did), so a sampler never learns
    from it as feasible.
    """
    if values is None:
        trial.set_constraint("0", 1.0)
        return
    trial.set_user_attr("constraints", list(values))
    for i, value in enumerate(values):
        trial.set_constraint(str(i), value)


def suggest(trial, p: Param) -> Any:
    """Ask the trial for one searched key."""
    if p.kind == "categorical":
        return trial.suggest_categorical(p.key, list(p.choices))
    if p.kind == "int":
        return trial.suggest_int(p.key, int(p.low), int(p.high), step=int(p.step or 1), log=p.log)
    return trial.suggest_float(p.key, float(p.low), float(p.high), step=p.step, log=p.log)


def dominated(values: Sequence[float], others: Sequence[Sequence[float]], signs: Sequence[float],
              margin: float) -> bool:
    """Whether some vector of ``others`` is no worse in every objective and better by more than
    ``margin`` (relative) in one: the racing rule."""
    for other in others:
        better = [s * (o - v) for o, v, s in zip(other, values, signs, strict=True)]
        if all(b >= 0 for b in better) and any(
                b > margin * max(abs(o), abs(v), 1e-9) for b, o, v in zip(better, other, values, strict=True)):
            return True
    return False


def trial_cells(spec: Study, params: dict[str, Any]) -> list[tuple[dict, int]]:
    """Each cell's resolved scenario and ``run.max_steps`` under a trial's ``params``."""
    base = [override_text(k, v) for k, v in {**spec.fixed, **params}.items()]
    out = []
    for cell in spec.grid():
        scenario = load_scenario(spec.scenario, base + [override_text(k, v) for k, v in cell.items()])
        out.append((scenario.to_dict(), scenario.run.max_steps))
    return out


class Pruned(Exception):
    """The trial lost the race (or its parameters make no valid scenario)."""


class Tuner:
    """Runs one study into ``out_dir`` until it has ``study.trials`` finished trials."""

    def __init__(self, study: Study, out_dir: Path, storage=None, workers: int | None = None,
                 backend: str = "local", ray_address: str | None = None, progress: bool = True, stream=None):
        self.optuna = import_optuna()
        self.spec, self.out_dir = study, out_dir
        self.storage = storage if storage is not None else open_storage(None, out_dir)
        self.workers = workers or default_workers()
        self.backend, self.ray_address = backend, ray_address
        self.progress, self.stream = progress, stream or sys.stdout
        self.directions = [o.direction for o in study.objectives]
        self.host, self.pid = socket.gethostname(), os.getpid()
        self.executor = None
        self.cache = RunCache(out_dir / RUNS_DB)
        self.ran = 0
        self._beat = 0.0

    # ----------------------------------------------------------------- the study
    def load(self, finished: int = 0):
        """The Optuna study with a sampler for the next trial; created on first use."""
        study = self.optuna.create_study(study_name=study_name(self.spec), storage=self.storage,
                                         directions=self.directions, load_if_exists=True,
                                         sampler=make_sampler(self.spec, finished))
        recorded = study.user_attrs.get("swarmsim_study")
        if recorded is None:
            study.set_user_attr("swarmsim_study", self.spec.digest())
            study.set_user_attr("study_file", str(self.spec.path))
        elif recorded != self.spec.digest():
            raise UsageError(f"{self.out_dir}: the study {study_name(self.spec)!r} there was started from another "
                             "study file or --set; resume only with the same ones, or choose another --out/--storage")
        return study

    def counts(self, study) -> tuple[int, int]:
        """(finished trials: complete or pruned, trials running elsewhere)."""
        states = self.optuna.trial.TrialState
        trials = study.get_trials(deepcopy=False, states=(states.COMPLETE, states.PRUNED, states.RUNNING))
        finished = sum(t.state != states.RUNNING for t in trials)
        return finished, len(trials) - finished

    def fail_stale(self, study) -> int:
        """Fail the RUNNING trials whose process is gone, and ask their parameters again."""
        states = self.optuna.trial.TrialState
        failed = 0
        for t in study.get_trials(deepcopy=False, states=(states.RUNNING,)):
            owner = t.user_attrs.get("owner") or {}
            beat = float(t.user_attrs.get("heartbeat", t.datetime_start.timestamp() if t.datetime_start else 0))
            if not owner:  # killed between ask and its first write: the owner comes right after ask
                stale = time.time() - beat > ORPHAN_S
            elif owner.get("host") == self.host:
                stale = owner.get("pid") != self.pid and not _alive(owner.get("pid"))
            else:
                stale = time.time() - beat > GRACE_S
            if stale:
                study.tell(t.number, state=states.FAIL, skip_if_finished=True)
                if t.params:  # a trial killed before it sampled has nothing to ask again
                    study.enqueue_trial(t.params, user_attrs={"retry_of": t.number}, skip_if_exists=False)
                failed += 1
        return failed

    # ------------------------------------------------------------------ a trial
    def _heartbeat(self, trial, force: bool = False) -> None:
        now = time.time()
        if force or now - self._beat > HEARTBEAT_S:
            trial.set_user_attr("heartbeat", now)
            self._beat = now

    def cells_of(self, params: dict[str, Any]) -> list[tuple[dict, int]]:
        """Each cell's resolved scenario and ``run.max_steps`` under ``params``; invalid: :class:`Pruned`."""
        try:
            return trial_cells(self.spec, params)
        except ScenarioError as exc:
            raise Pruned(f"invalid: {exc}") from None

    def run_block(self, trial, cells, replicates: range, rows: dict) -> None:
        """Every cell's replicates of one block: from the cache, or run (and cached)."""
        todo, keys = [], {}
        for index, (resolved, _) in enumerate(cells):
            for r in replicates:
                key = run_key(resolved, self.spec.seed, r)
                row = self.cache.get(key)
                if row is None:
                    task = Task(index, r, self.spec.seed, resolved, loaded())
                    todo.append(task)
                    keys[(index, r)] = key
                else:
                    rows[(index, r)] = row
        if not todo:
            return
        if self.executor is None:
            self.executor = make_executor(self.backend, min(self.workers, len(todo)), self.ray_address)

        def on_result(task: Task, row: dict) -> None:
            self.cache.put(keys[(task.cell, task.replicate)], row)
            rows[(task.cell, task.replicate)] = row
            self.ran += 1
            self._heartbeat(trial)

        self.executor.run(todo, on_result)

    def stats(self, cells, rows: dict) -> list[CellStats]:
        """Per-cell statistics over the rows so far."""
        return [cell_stats([rows[k] for k in sorted(rows) if k[0] == i], max_steps)
                for i, (_, max_steps) in enumerate(cells)]

    def values(self, cells, rows: dict, objectives) -> list[float]:
        """The objectives' values on the rows so far."""
        grid, stats = self.spec.grid(), self.stats(cells, rows)
        return [o.value(grid, stats, lambda: trial_rows_frame(self.spec, rows)) for o in objectives]

    def race_front(self, study, block: int) -> list[list[float]]:
        """The finished (complete) trials' objectives after ``block`` blocks."""
        states = self.optuna.trial.TrialState
        out = []
        for t in study.get_trials(deepcopy=False, states=(states.COMPLETE,)):
            race = t.user_attrs.get("race") or []
            if len(race) > block and race[block] is not None:
                out.append(race[block])
        return out

    def evaluate(self, study, trial) -> list[float]:
        """Run one trial; its objective values, or :class:`Pruned`."""
        spec = self.spec
        trial.set_user_attr("owner", {"host": self.host, "pid": self.pid})
        self._heartbeat(trial, force=True)
        params = {k: suggest(trial, p) for k, p in spec.search.items()}
        cells = self.cells_of(params)
        rows: dict = {}
        block = spec.race.block if spec.race else spec.replicates
        starts = list(range(0, spec.replicates, block))
        race: list = []
        signs = [o.sign for o in spec.objectives]
        for b, start in enumerate(starts):
            self.run_block(trial, cells, range(start, min(start + block, spec.replicates)), rows)
            values = self.values(cells, rows, spec.objectives)
            race.append(values if all(finite(v) for v in values) else None)
            trial.set_user_attr("race", race)
            if len(spec.objectives) == 1 and race[-1] is not None:
                trial.report(values[0], b)
            last = b == len(starts) - 1
            if spec.race and not last and race[-1] is not None:
                front = self.race_front(study, b)
                if len(front) >= spec.race.warmup and dominated(values, front, signs, spec.race.margin):
                    self._record(trial, cells, rows)
                    raise Pruned(f"dominated after {min(start + block, spec.replicates)} replicates")
        self._record(trial, cells, rows)
        if spec.constraints:
            grid, stats = spec.grid(), self.stats(cells, rows)
            set_constraints(trial, [c.value(grid, stats, lambda: trial_rows_frame(spec, rows))
                                    for c in spec.constraints])
        values = self.values(cells, rows, spec.objectives)
        if not all(finite(v) for v in values):
            raise Pruned(f"an objective is not a number: {values}")
        return values

    def _record(self, trial, cells, rows: dict) -> None:
        trial.set_user_attr("cells", [s.as_dict() for s in self.stats(cells, rows)])

    # ------------------------------------------------------------------- the loop
    def run(self) -> int:
        """Ask, run and tell trials until the study has enough; the exit status."""
        states = self.optuna.trial.TrialState
        study = self.load()
        self.fail_stale(study)
        finished, _ = self.counts(study)
        bar = _bar(self.progress, self.spec.trials, finished, study_name(self.spec))
        trial = None
        try:
            with sigterm_as_interrupt():
                while True:
                    finished, running = self.counts(study)
                    if finished + running >= self.spec.trials:
                        break
                    study = self.load(finished)
                    trial = study.ask()
                    try:
                        values = self.evaluate(study, trial)
                    except Pruned as why:
                        trial.set_user_attr("pruned", str(why))
                        if self.spec.constraints and "constraints" not in trial.user_attrs:
                            set_constraints(trial, None)
                        study.tell(trial, state=states.PRUNED)
                    else:
                        study.tell(trial, values)
                    trial = None
                    write_outputs(self.spec, study, self.out_dir)
                    if bar is not None:
                        bar.update(1)
                        bar.set_postfix_str(_best(study, self.spec), refresh=False)
        except KeyboardInterrupt:
            if trial is not None:  # asked again by the next run
                study.tell(trial, state=states.FAIL)
                study.enqueue_trial(trial.params, user_attrs={"retry_of": trial.number})
            _close(bar)
            write_outputs(self.spec, study, self.out_dir)
            finished, _ = self.counts(study)
            print(f"interrupted: {finished}/{self.spec.trials} trials done; re-run the same command to resume",
                  file=sys.stderr)
            return 130
        finally:
            _close(bar)
            if self.executor is not None:
                self.executor.close()
            self.cache.close()
        write_outputs(self.spec, study, self.out_dir)
        finished, _ = self.counts(study)
        print(f"{study_name(self.spec)}: {finished}/{self.spec.trials} trials; ran {self.ran} runs "
              f"({self.cache.hits} from the cache); {_best(study, self.spec)}; results in {self.out_dir}",
              file=self.stream)
        return 0


def _alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _best(study, spec: Study) -> str:
    try:
        best = study.best_trials
    except ValueError:
        return "no finished trial yet"
    if not best:
        return "no finished trial yet"
    if len(spec.objectives) == 1:
        t = best[0]
        return f"best {spec.objectives[0].name} {t.values[0]:.3g} (trial {t.number})"
    return f"Pareto front {len(best)} trials"


def _bar(enabled: bool, total: int, initial: int, label: str):
    if not progress_wanted(enabled):
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, file=sys.stderr, unit="trial", desc=label, dynamic_ncols=True)


def _close(bar) -> None:
    if bar is not None:
        bar.close()


def run_tune(study_file: str | Path, out_dir: str | Path, trials: int | None = None, workers: int | None = None,
             storage: str | None = None, overrides: Sequence[str] = (), backend: str = "local",
             ray_address: str | None = None, progress: bool = True) -> int:
    """``swarmsim tune``: validate everything, then run the study into ``out_dir`` (resumable)."""
    if trials is not None and trials < 1:
        raise UsageError(f"argument --trials: expected a positive integer, got {trials}")
    spec = load_study(study_file, overrides, trials)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out {out_dir}: is a file, expected a folder")
    store = open_storage(storage, out_dir) if storage is not None else None
    out_dir.mkdir(parents=True, exist_ok=True)
    write_manifest(spec, out_dir, storage, overrides)
    from swarmsim import jit

    jit.load()
    return Tuner(spec, out_dir, store, workers, backend, ray_address, progress).run()


__all__ = ["GRACE_S", "RUNS_DB", "Tuner", "dominated", "make_sampler", "run_tune", "trial_cells"]
