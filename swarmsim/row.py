"""One run's result row: its fields, its values as JSON holds them, and the headless run that makes it.

:func:`run_once` is the function behind ``swarmsim run`` and every batch replicate;
its row has the fields of :data:`RESULT_FIELDS` (``swarmsim run --json``), and a
row of a results folder those of :data:`ROW_FIELDS`.
"""

from __future__ import annotations

import math
import time
import typing
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmsim.config import Scenario
from swarmsim.diagnostics import DIAGNOSTIC_FIELDS
from swarmsim.mapfile import make_simulation
from swarmsim.outcomes import RunResult, Trace

#: The columns of every result row, in order: the fields of ``swarmsim run --json``, then
#: ``error`` (the message of a failed replicate).
ROW_FIELDS = (
    "seed", "replicate", "outcome", "consensus_step", "consensus_belief", "correct", "steps_run",
    "estimate_error", "wall_s", "trajectory_hash", "true_fill_ratio", "mean_estimate",
    "locked_fraction", "messages_delivered", *DIAGNOSTIC_FIELDS, "map_error", "error",
)
#: The fields of ``swarmsim run --json``: a row without its ``error`` column.
RESULT_FIELDS = ROW_FIELDS[:-1]
#: The Python type of each field of :data:`ROW_FIELDS` (a :class:`RunResult` field's own, and the
#: three a row adds); every field but ``seed`` and ``replicate`` is None in an error row.
_TYPES = {**typing.get_type_hints(RunResult), "replicate": int, "wall_s": float, "error": str}
ROW_TYPES: dict[str, Any] = {name: _TYPES[name] for name in ROW_FIELDS}
#: The key under which a traced replicate's result carries its :class:`Trace` from the worker to
#: the results folder (not a row field: the folder writes it beside the row).
TRACE_KEY = "trace"


def jsonable(value: Any) -> Any:
    """A row's value as JSON holds it: NaN and infinities become None, numpy scalars Python ones."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and not isinstance(value, str | bytes):  # numpy scalars
        return jsonable(value.item())
    return value


def run_once(
    scenario: Scenario,
    seed: int | np.random.SeedSequence | None = None,
    replicate: int | None = None,
    record_trace: bool = False,
    on_step: Callable[[int], None] | None = None,
) -> tuple[dict, Trace | None]:
    """Run to the end; return the result row (``run --json`` fields) and the trace if asked."""
    start = time.perf_counter()
    sim = make_simulation(scenario, seed=seed, record_trace=record_trace)
    while not sim.done:
        sim.step()
        if on_step is not None:
            on_step(sim.t)
    row = sim.result().as_dict()
    row["replicate"] = replicate
    row["wall_s"] = round(time.perf_counter() - start, 4)
    ordered = {k: row[k] for k in RESULT_FIELDS}
    return ordered, sim.trace
