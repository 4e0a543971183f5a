"""One complete headless run: the function behind ``swarmsim run`` and every batch replicate."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from swarmsim import make_simulation
from swarmsim.outcomes import Trace
from swarmsim.results import RESULT_FIELDS
from swarmsim.scenario import Scenario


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
