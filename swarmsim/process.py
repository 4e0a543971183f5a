"""What every entry point does to its process the same way: one BLAS thread, SIGTERM as Ctrl-C,
the package version, the cores it may use.

One BLAS thread. The GP's matrices are small (``gp.capacity`` squared): threaded
BLAS only adds overhead, and OpenBLAS's idle threads spin after every call and take
the CPU that the simulation (and, in the viewer, viser's event loop) needs. So the
command line (:func:`swarmsim.cli.main`: ``run``, ``batch``/``sweep`` with one worker,
``serve``, ``check``) and every worker process (a pool worker, a Ray task) run on one
BLAS thread, through :func:`one_blas_thread`; worker processes are also spawned with the
thread variables of :data:`BLAS_ENV` set (:func:`blas_env_for_children`), so that no
thread pool starts before the limit. The Python API (:class:`swarmsim.Simulation`, a
batch run inline, ``ViewerApp``) leaves the caller's thread limits as it finds them: a
caller gets its BLAS's own threads (``with one_blas_thread():`` gives the command line's).
The trajectory does not depend on them: the batched GP backend's kernels call no BLAS,
and the sklearn oracle fits and predicts under one thread (:class:`OneThread`, cheap
enough to enter at every prediction; a limit around every step would cost more than 2 %
of a 36-robot step, so there is none).

SIGTERM. ``swarmsim batch`` / ``sweep`` and ``swarmsim serve`` treat SIGTERM as
Ctrl-C (:func:`sigterm_as_interrupt`), so a ``kill`` stops them as cleanly.

Version. ``swarmsim.__version__``, ``--version`` and every results manifest give
:func:`package_version`: pyproject.toml's, as installed.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import threading
from collections.abc import Iterator
from importlib.metadata import PackageNotFoundError, version

from threadpoolctl import ThreadpoolController, threadpool_limits

#: The environment variables that size the BLAS/OpenMP thread pools when a process starts.
BLAS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
            "NUMEXPR_NUM_THREADS")


def one_blas_thread() -> threadpool_limits:
    """Limit this process's BLAS/OpenMP thread pools to one thread, now; the limiter.

    Use it as a context manager (the limits are restored on exit), call its
    ``restore_original_limits()``, or drop it to keep the limit for the process.
    """
    return threadpool_limits(limits=1)


class OneThread:
    """One BLAS thread within a ``with`` block, limits restored after it; cheap to enter often.

    It inspects the loaded libraries once (when made; make it after importing what loads
    them), not at every entry as :func:`one_blas_thread` does (about 1 ms).
    """

    def __init__(self):
        self._controller = ThreadpoolController()

    def __enter__(self) -> OneThread:
        self._limiter = self._controller.limit(limits=1)
        return self

    def __exit__(self, *exc) -> None:
        self._limiter.restore_original_limits()


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`KeyboardInterrupt` (main thread only)."""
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


@contextlib.contextmanager
def blas_env_for_children() -> Iterator[None]:
    """Within the block, the :data:`BLAS_ENV` variables say one thread (for processes spawned there)."""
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
    """One worker per core available to this process (the default of ``--workers``)."""
    if hasattr(os, "process_cpu_count"):
        return os.process_cpu_count() or 1
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


@functools.cache
def package_version() -> str:
    """The version of the installed swarmsim package (``0+unknown`` for a tree never installed)."""
    try:
        return version("swarmsim")
    except PackageNotFoundError:
        return "0+unknown"
