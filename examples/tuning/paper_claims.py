"""A user's metric for ``swarmsim tune``: how many of the paper's speed claims hold in a trial.

The paper claims communication-aware movement is over 3x (300 %) faster than RB for
every strategy in both layouts, without losing accuracy. A cell (layout, strategy,
CA planner) counts when its median time to correct consensus is at most a third of
its RB cell's and its correct fraction is at least RB's. Use it in a study file as
``objective: {maximize: "paper_claims:claims_held"}`` (the study file's folder is on
the import path, so this file beside it is found).
"""

from __future__ import annotations

import pandas as pd

KEYS = ["comms.layout", "decision.strategy"]


def _median_steps(group: pd.DataFrame, max_steps: float) -> float:
    times = group.loc[group["outcome"] == "correct", "consensus_step"].dropna()
    return float(times.median()) if len(times) else max_steps


def claims_held(rows: pd.DataFrame) -> float:
    """The number of (layout, strategy, CA planner) cells >= 3x faster than RB and as reliable."""
    max_steps = float(rows["steps_run"].max())
    held = 0
    for _, pair in rows.groupby(KEYS):
        rb = pair[pair["planner.movement"] == "rb"]
        for planner in ("cag", "caco"):
            ca = pair[pair["planner.movement"] == planner]
            if rb.empty or ca.empty:
                continue
            faster = _median_steps(rb, max_steps) >= 3 * _median_steps(ca, max_steps)
            reliable = (ca["outcome"] == "correct").mean() >= (rb["outcome"] == "correct").mean()
            held += bool(faster and reliable)
    return float(held)
