"""What a batch or sweep runs, as plain data: its cells, the plan and the tasks of its replicates.

:mod:`swarmsim.batch` and :mod:`swarmsim.sweep` make a :class:`Plan`; the results
folder (:mod:`swarmsim.results`) stores its rows and the executors
(:mod:`swarmsim.executors`) run its :class:`Task` objects. Nothing here runs or reads
anything.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Task:
    """One replicate of one cell: everything a worker needs (plain data, picklable)."""

    cell: int
    replicate: int
    root_seed: int
    scenario: dict
    plugins: tuple[str, ...] = ()  # the plug-in modules the worker loads first (swarmsim.plugins.load)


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

    def tasks(self, replicates: int | None = None) -> Iterator[Task]:
        """Every (cell, replicate) task, cell-major."""
        n = self.replicates if replicates is None else replicates
        for cell in self.cells:
            for i in range(n):
                yield Task(cell.index, i, self.root_seed, cell.scenario, self.plugins)
