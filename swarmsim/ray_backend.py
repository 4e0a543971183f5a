"""The Ray backend of ``swarmsim batch`` / ``sweep``: the same replicate function as Ray tasks.

Ray is an optional extra (``pip install 'swarmsim[ray]'``), imported only here and
only when ``--backend ray`` is asked for. Without ``--ray-address`` a local Ray is
started with ``num_cpus = workers`` and shut down afterwards; with an address
(``auto``, ``ray://head:10001``, ``head:6379``) the tasks go to that cluster, whose
nodes need the same swarmsim installed and any ``comms.map_file`` at the same path.
Results come back to this process, which alone writes the result files, so
durability and resume are exactly those of the local backend.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

from swarmsim.errors import UsageError


def import_ray():
    """The ``ray`` module, or a one-line :class:`UsageError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise UsageError("--backend ray needs Ray: pip install 'swarmsim[ray]'") from None
    return ray


def _ray_execute(task):
    """A Ray task: one replicate with single-threaded BLAS."""
    from swarmsim.batch import blas_single_thread, execute_task

    with blas_single_thread():
        return execute_task(task)


def _check_reachable(address: str) -> None:
    """Fail fast (one line) when a ``host:port`` / ``ray://host:port`` address does not answer."""
    import socket

    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not host or not port.isdigit():
        return  # "auto", "local" and other forms are left to Ray
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=5):
            pass
    except OSError as exc:
        raise UsageError(f"--ray-address {address}: cannot reach a Ray head there ({exc.strerror or exc})") from None


class RaySession:
    """A connection to Ray for one batch: started (or joined) up front, shut down if we started it."""

    def __init__(self, workers: int, address: str | None):
        self.ray = import_ray()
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
        """Shut Ray down if this session started it."""
        if self.started:
            self.started = False
            self.ray.shutdown()

    def run(self, tasks: Sequence, on_result) -> None:
        """Run ``tasks`` as Ray tasks, calling ``on_result(task, row)`` here as each one finishes."""
        ray = self.ray
        remote = ray.remote(num_cpus=1)(_ray_execute)
        pending = {}
        try:
            for task in tasks:
                pending[remote.remote(task)] = task
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    task = pending.pop(ref)
                    on_result(task, ray.get(ref))
        except BaseException:
            for ref in pending:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - best effort on the way out
                    pass
            raise


def run_ray(tasks: Sequence, workers: int, address: str | None, on_result) -> None:
    """Run ``tasks`` on Ray (local with ``num_cpus=workers``, or the cluster at ``address``)."""
    session = RaySession(workers, address)
    try:
        session.run(tasks, on_result)
    finally:
        session.close()
