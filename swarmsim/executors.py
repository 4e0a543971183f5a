"""Executors: where the replicates of a batch run. Each takes tasks and hands back rows.

Every executor has ``run(tasks, on_result)`` and ``close()``; ``on_result(task, row)``
is always called in the calling process, which alone writes the result files, so
durability and resume do not depend on the executor.

- :class:`InlineExecutor` (``--workers 1``): one task after the other, here.
- :class:`PoolExecutor` (``--backend local``, the default): a pool of ``spawn``-ed
  worker processes, one per core, with the BLAS thread pools pinned to one thread; a
  pool whose worker dies is restarted and the unfinished tasks resubmitted.
- :class:`RayExecutor` (``--backend ray``): the tasks as Ray tasks, on a local Ray
  started with ``num_cpus = workers`` and shut down afterwards, or on the cluster at
  ``--ray-address`` (``auto``, ``ray://head:10001``, ``head:6379``), whose nodes need
  the same swarmsim installed and any ``comms.map_file`` at the same path. Ray is an
  optional extra (``pip install 'swarmsim[ray]'``), imported only here. A task whose
  worker dies is retried by Ray.
"""

from __future__ import annotations

import ast
import contextlib
import logging
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Protocol

from swarmsim.errors import UsageError
from swarmsim.plan import Task
from swarmsim.plugins import load as load_plugins
from swarmsim.process import blas_env_for_children, one_blas_thread
from swarmsim.rng import replicate_seed
from swarmsim.row import ROW_FIELDS, TRACE_KEY, jsonable, run_once
from swarmsim.scenario import scenario_from_dict

OnResult = Callable[[Task, dict], None]


def execute_task(task: Task) -> dict:
    """Run one replicate and return its result row; a replicate that raises becomes an error row.

    With ``task.trace_every`` the row also carries the replicate's trace under
    :data:`~swarmsim.row.TRACE_KEY` (an error row has none).

    This is the function every executor runs (here, in a worker process or as a Ray task).
    """
    trace = None
    try:
        load_plugins(task.plugins)  # a spawned process or Ray worker starts with the built-ins only
        scenario = scenario_from_dict(task.scenario, f"cell {task.cell}")
        row, trace = run_once(scenario, replicate_seed(task.root_seed, task.replicate), replicate=task.replicate,
                              record_trace=task.trace_every > 0)
        row["seed"] = task.root_seed
        row["error"] = None
    except Exception as exc:  # recorded, never fatal to the batch
        message = " ".join(str(exc).split()) or "(no message)"
        row = {k: None for k in ROW_FIELDS}
        row.update(seed=task.root_seed, replicate=task.replicate, outcome="error",
                   error=f"{type(exc).__name__}: {message}"[:2000])
    result = {k: jsonable(v) for k, v in row.items()}
    if trace is not None:  # back to the parent with the row: it alone writes result files
        result[TRACE_KEY] = trace.every(task.trace_every)
    return result


class WorkersDied(RuntimeError):
    """Worker processes kept dying; the finished rows are kept."""


class Executor(Protocol):
    """Runs tasks and hands each row back to ``on_result`` in the calling process."""

    def run(self, tasks: Sequence[Task], on_result: OnResult) -> None:
        """Run every task; ``on_result(task, row)`` as each finishes, in any order."""

    def close(self) -> None:
        """Release what the executor holds (idempotent)."""


# ------------------------------------------------------------------------ inline


class InlineExecutor:
    """Tasks one after the other in this process (``--workers 1``)."""

    def __init__(self, execute: Callable[[Task], dict] | None = None):
        self.execute = execute

    def run(self, tasks: Iterable[Task], on_result: OnResult) -> None:
        """Run the tasks in order, here."""
        execute = self.execute or execute_task
        for task in tasks:  # on the caller's BLAS threads (the command line's one: swarmsim/process.py)
            on_result(task, execute(task))

    def close(self) -> None:
        """Nothing to release."""


# -------------------------------------------------------------------- process pool


_WORKER_LIMITS = None


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:  # the batch process died (kill -9): do not linger
            os._exit(3)


def _init_worker(parent: int) -> None:
    """Pool worker start-up: ignore Ctrl-C (the parent stops us), pin BLAS, exit with the parent.

    The BLAS variables already say one thread: the worker inherits them from
    :func:`blas_env_for_children`, around which the pool spawns its workers."""
    global _WORKER_LIMITS
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _WORKER_LIMITS = one_blas_thread()
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="parent-watch").start()


def _terminate(executor) -> None:
    for proc in list(getattr(executor, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in list(getattr(executor, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            proc.join(timeout=5)


def _is_main_guard(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    if not (isinstance(node, ast.If) and isinstance(test, ast.Compare) and len(test.comparators) == 1):
        return False
    sides = [test.left, test.comparators[0]]
    return (isinstance(test.ops[0], ast.Eq) and any(isinstance(x, ast.Name) and x.id == "__name__" for x in sides)
            and any(isinstance(x, ast.Constant) and x.value == "__main__" for x in sides))


def unguarded_main() -> str | None:
    """Where the main script starts this batch outside ``if __name__ == "__main__":``, or None.

    A spawned worker imports the main script again (as ``__mp_main__``), which runs its top
    level: a batch started there would start again in every worker, which multiprocessing
    refuses, and the pool would only see its workers die.
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    spec_name = getattr(getattr(main, "__spec__", None), "name", "") or ""
    if spec_name == "__main__" or spec_name.endswith(".__main__"):
        return None  # python -m package: multiprocessing does not run a package's __main__ again
    frame = sys._getframe(1)
    while frame is not None and frame.f_globals is not getattr(main, "__dict__", None):
        frame = frame.f_back
    if not path or frame is None or frame.f_code.co_name != "<module>":
        return None  # not started from a script's top level (a function, the console script, -c)
    try:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):
        return None
    line = frame.f_lineno
    if any(_is_main_guard(node) and node.lineno <= line <= (node.end_lineno or line) for node in ast.walk(tree)):
        return None
    return (f"{path}, line {line}, starts a batch of worker processes outside `if __name__ == \"__main__\":`; "
            f"each spawned worker runs the script's top level again, so put the batch under that guard "
            f"(or run it with one worker)")


class PoolExecutor:
    """A pool of ``workers`` spawned processes (``--backend local``).

    A worker that dies (killed, out of memory) breaks the pool: it is restarted and the
    unfinished tasks are resubmitted, at most ``max_restarts`` times, then
    :class:`WorkersDied` is raised.
    """

    def __init__(self, workers: int, max_restarts: int = 2, execute: Callable[[Task], dict] | None = None):
        unguarded = unguarded_main()  # here: before a results folder is written
        if unguarded:
            raise UsageError(unguarded)
        self.workers, self.max_restarts, self.execute = workers, max_restarts, execute

    def run(self, tasks: Iterable[Task], on_result: OnResult) -> None:
        """Run the tasks on the pool; at most two per worker are in flight."""
        execute, workers = self.execute or execute_task, self.workers
        pending = list(tasks)
        pending.reverse()  # pop() from the end keeps submission in order
        restarts = 0
        ctx = multiprocessing.get_context("spawn")
        while pending:
            with blas_env_for_children():  # before the workers import numpy
                executor = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                               initializer=_init_worker, initargs=(os.getpid(),))
                in_flight: dict = {}
                broken = False
                try:
                    while pending or in_flight:
                        while pending and len(in_flight) < 2 * workers:
                            task = pending.pop()
                            in_flight[executor.submit(execute, task)] = task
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
                    if restarts > self.max_restarts:
                        raise WorkersDied("worker processes keep dying (killed or out of memory?); "
                                          "finished rows are kept, re-run the command to resume")
                    pending.sort(key=lambda t: (t.cell, t.replicate), reverse=True)
                    print(f"warning: a worker process died; restarting the pool ({restarts}/{self.max_restarts})",
                          file=sys.stderr)
                else:
                    executor.shutdown(wait=True)

    def close(self) -> None:
        """Nothing to release: each :meth:`run` shuts its pool down."""


def run_local(tasks: Iterable[Task], workers: int, on_result: OnResult, max_restarts: int = 2) -> None:
    """Run tasks on a pool of ``workers`` spawned processes (:class:`PoolExecutor`)."""
    PoolExecutor(workers, max_restarts).run(tasks, on_result)


# ----------------------------------------------------------------------------- Ray


def import_ray():
    """The ``ray`` module, or a one-line :class:`UsageError` saying how to install it."""
    try:
        import ray  # the optional extra: imported only when --backend ray asks for it
    except ImportError:
        raise UsageError("--backend ray needs Ray: pip install 'swarmsim[ray]'") from None
    return ray


def _ray_execute(task: Task, execute: Callable[[Task], dict] | None = None) -> dict:
    """A Ray task: one replicate with single-threaded BLAS."""
    with one_blas_thread():
        return (execute or execute_task)(task)


def _check_reachable(address: str) -> None:
    """Fail fast (one line) when a ``host:port`` / ``ray://host:port`` address does not answer."""
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not host or not port.isdigit():
        return  # "auto", "local" and other forms are left to Ray
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=5):
            pass
    except OSError as exc:
        raise UsageError(f"--ray-address {address}: cannot reach a Ray head there ({exc.strerror or exc})") from None


class RayExecutor:
    """Tasks as Ray tasks: Ray is started (or joined) up front and shut down if this started it.

    An unreachable cluster is a :class:`UsageError` from the constructor. A task whose
    worker process dies is retried by Ray (``max_retries``); its row comes back once.
    """

    def __init__(self, workers: int, address: str | None = None, execute: Callable[[Task], dict] | None = None,
                 max_retries: int = 3):
        self.ray = import_ray()
        self.execute, self.max_retries = execute, max_retries
        self.started = False
        if self.ray.is_initialized():
            return
        options = {"include_dashboard": False, "logging_level": logging.WARNING, "log_to_driver": False}
        if address:
            _check_reachable(address)
        try:
            if address:
                self.ray.init(address=address, **options)
            else:
                self.ray.init(num_cpus=workers, **options)
        except (ConnectionError, ValueError, RuntimeError, TimeoutError) as exc:
            where = f"at {address}" if address else "locally"
            raise UsageError(f"cannot start or reach Ray {where}: {' '.join(str(exc).split())[:300]}") from None
        self.started = True

    def close(self) -> None:
        """Shut Ray down if this executor started it."""
        if self.started:
            self.started = False
            self.ray.shutdown()

    def run(self, tasks: Sequence[Task], on_result: OnResult) -> None:
        """Run ``tasks`` as Ray tasks, calling ``on_result(task, row)`` here as each one finishes."""
        ray = self.ray
        remote = ray.remote(num_cpus=1, max_retries=self.max_retries)(_ray_execute)
        pending = {}
        try:
            for task in tasks:
                pending[remote.remote(task, self.execute)] = task
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    task = pending.pop(ref)
                    on_result(task, ray.get(ref))
        except BaseException:
            for ref in pending:
                with contextlib.suppress(Exception):  # best effort on the way out
                    ray.cancel(ref, force=True)
            raise


def make_executor(backend: str, workers: int, ray_address: str | None = None) -> Executor:
    """The executor of ``--backend`` with ``workers`` workers (inline for one local worker)."""
    if backend == "ray":
        return RayExecutor(workers, ray_address)
    if workers == 1:
        return InlineExecutor()
    return PoolExecutor(workers)
