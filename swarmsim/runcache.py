"""The exact cache of runs behind ``swarmsim tune``: a run is its effective scenario and its seed.

Runs are deterministic, so a run whose *effective* scenario and seed were run before
is not run again: its row is read back. The effective scenario is the validated
scenario less the keys its components never read (each layout, strategy and planner
declares them: ``Layout.ignores``, ``Strategy.reads_sections``, ``Planner.ignores``;
tests/test_reads.py checks each claim). So an RB cell is run once while a study
searches only keys RB does not read, and a continuous cell does not rerun for a new
patch size.

The cache is one SQLite file (``DIR/runs.db``): every row is committed as it arrives,
so a process killed at any instant loses at most the runs still in flight.
"""

from __future__ import annotations

import copy
import hashlib
import json
import sqlite3
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from swarmsim.layouts import LAYOUTS
from swarmsim.planners import PLANNERS
from swarmsim.strategies import STRATEGIES

#: The sections that only some strategies read.
STRATEGY_SECTIONS = ("dmmd", "mfdm")


def effective_scenario(resolved: Mapping[str, Any]) -> dict[str, Any]:
    """``Scenario.to_dict()`` less the keys no component of this run reads."""
    out = copy.deepcopy(dict(resolved))
    layout = LAYOUTS.get(out["comms"]["layout"])
    for key in getattr(layout, "ignores", ()):
        out["comms"].pop(key, None)
    planner = PLANNERS.get(out["planner"]["movement"])
    for key in getattr(planner, "ignores", ()):
        out["planner"].pop(key, None)
    strategy = STRATEGIES.get(out["decision"]["strategy"])
    reads = getattr(strategy, "reads_sections", STRATEGY_SECTIONS)
    for section in STRATEGY_SECTIONS:
        if section not in reads:
            out.pop(section, None)
    out.get("run", {}).pop("seed", None)  # a run's seed is the task's, never run.seed
    return out


def run_key(resolved: Mapping[str, Any], root_seed: int, replicate: int) -> str:
    """The cache key of replicate ``replicate`` of root seed ``root_seed`` of a scenario."""
    text = json.dumps({"scenario": effective_scenario(resolved), "root_seed": int(root_seed),
                       "replicate": int(replicate)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


class RunCache:
    """Rows of finished runs by :func:`run_key`, in one SQLite file; counts its hits."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        self.db.execute("CREATE TABLE IF NOT EXISTS runs (key TEXT PRIMARY KEY, row TEXT NOT NULL)")
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> dict | None:
        """The row of a finished run, or None (counted as a hit or a miss)."""
        found = self.db.execute("SELECT row FROM runs WHERE key = ?", (key,)).fetchone()
        if found is None:
            self.misses += 1
            return None
        self.hits += 1
        return json.loads(found[0])

    def put(self, key: str, row: Mapping[str, Any]) -> None:
        """Store a finished run's row (committed before this returns); an error row is not kept."""
        if row.get("outcome") == "error":
            return
        self.db.execute("INSERT OR REPLACE INTO runs (key, row) VALUES (?, ?)", (key, json.dumps(row)))

    def __len__(self) -> int:
        return self.db.execute("SELECT COUNT(*) FROM runs").fetchone()[0]

    def close(self) -> None:
        """Close the file (checkpointing the write-ahead log into it)."""
        self.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        self.db.close()


__all__ = ["RunCache", "STRATEGY_SECTIONS", "effective_scenario", "run_key"]
