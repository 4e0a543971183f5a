"""What a batch or sweep runs, as plain data: its cells, the plan and the tasks of its replicates.

:mod:`swarmsim.batch` and :mod:`swarmsim.sweep` make a :class:`Plan`; the results
folder (:mod:`swarmsim.results`) stores its rows and the executors
(:mod:`swarmsim.executors`) run its :class:`Task` objects. Nothing here runs or reads
anything.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace

from swarmsim.errors import UsageError


@dataclass(frozen=True)
class Task:
    """One replicate of one cell: everything a worker needs (plain data, picklable)."""

    cell: int
    replicate: int
    root_seed: int
    scenario: dict
    plugins: tuple[str, ...] = ()  # the plug-in modules the worker loads first (swarmsim.plugins.load)
    trace_every: int = 0  # > 0: also hand back the trace of every n-th step (outcomes.Trace.every)


@dataclass(frozen=True)
class Cell:
    """One scenario of a batch or sweep: its resolved scenario and the columns its rows carry."""

    index: int
    scenario: dict
    overrides: tuple[str, ...] = ()
    columns: dict = field(default_factory=dict)
    label: str = ""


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
    plugins: tuple[str, ...] = ()  # the plug-in modules loaded when the plan was made, in order
    trace_every: int = 0
    notes: tuple[str, ...] = ()  # for stderr once the plan is accepted (an empty scenario file's)

    def tasks(self, replicates: int | None = None) -> Iterator[Task]:
        """Every (cell, replicate) task, cell-major."""
        n = self.replicates if replicates is None else replicates
        for cell in self.cells:
            for i in range(n):
                yield Task(cell.index, i, self.root_seed, cell.scenario, self.plugins, self.trace_every)


def traced(plan: Plan, every: int) -> Plan:
    """``plan`` recording every ``every``-th step's trace of each replicate (``--trace-every``).

    ``every`` is part of what was asked: the manifest records it and a resume with another
    value is refused. 0 (no traces) leaves the plan, its manifest and identity as they are.
    """
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise UsageError(f"argument --trace-every: expected a positive integer, got {every!r}")
    if not every:
        return plan
    return replace(plan, trace_every=every, manifest={**plan.manifest, "trace_every": every},
                   identity={**plan.identity, "trace_every": every})
