"""Every "never reads" claim of a layout, strategy or planner holds: changing those keys changes nothing.

``swarmsim tune``'s run cache (swarmsim/runcache.py) treats two runs that differ only in
keys their components never read as the same run, so each claim is checked here on a
real run: the result row (trajectory hash, map error, diagnostics) must be identical.
"""

from __future__ import annotations

import pytest

from swarmsim.executors import execute_task
from swarmsim.layouts import LAYOUTS
from swarmsim.overrides import override_text
from swarmsim.plan import Task
from swarmsim.planners import PLANNERS
from swarmsim.runcache import STRATEGY_SECTIONS, effective_scenario, run_key
from swarmsim.scenario import load_scenario
from swarmsim.strategies import STRATEGIES

#: A value other than the default for every key a component may claim not to read.
OTHER = {
    "comms.patch_size": 3, "comms.patch_shape": "disc", "comms.edge_quality": 0.6, "comms.falloff": 3.0,
    "planner.samples": 2, "planner.explore_reward": "certainty",
    "dmmd.tie": "one", "mfdm.memory": 60, "mfdm.lock_steps": 10, "mfdm.lock_threshold": 0.3,
    "mfdm.concentration_init": 0.8, "mfdm.concentration_rate": 0.3, "mfdm.vote": "belief",
}
BASE = ["arena.size=24", "swarm.count=10", "run.max_steps=400", "run.stop_at_consensus=false"]


def _row(overrides):
    scenario = load_scenario(None, BASE + overrides)
    row = execute_task(Task(0, 0, 3, scenario.to_dict()))
    assert row["outcome"] != "error", row["error"]
    return {k: v for k, v in row.items() if k != "wall_s"}, scenario.to_dict()


def _claims():
    for name, layout in LAYOUTS.items():
        ratio = [] if layout.denies else ["comms.denied_ratio=0"]
        yield f"layout {name}", [f"comms.layout={name}", *ratio], [f"comms.{k}" for k in layout.ignores]
    for name, planner in PLANNERS.items():
        yield f"planner {name}", [f"planner.movement={name}"], [f"planner.{k}" for k in planner.ignores]
    for name, strategy in STRATEGIES.items():
        unread = [s for s in STRATEGY_SECTIONS if s not in strategy.reads_sections]
        keys = [k for k in OTHER if k.split(".")[0] in unread]
        yield f"strategy {name}", [f"decision.strategy={name}", "planner.movement=cag"], keys


CLAIMS = [c for c in _claims() if c[2]]


def test_some_component_claims_keys_it_never_reads():
    names = {c[0] for c in CLAIMS}
    assert {"layout continuous", "planner rb", "strategy dc"} <= names


@pytest.mark.parametrize("claim", CLAIMS, ids=[c[0] for c in CLAIMS])
def test_keys_a_component_never_reads_change_nothing(claim):
    _, setting, keys = claim
    assert all(k in OTHER for k in keys), f"add a non-default value of {keys} to OTHER"
    before, resolved_a = _row(setting)
    after, resolved_b = _row(setting + [override_text(k, OTHER[k]) for k in keys])
    assert resolved_a != resolved_b  # the keys did change the scenario ...
    assert after == before  # ... but not the run
    assert run_key(resolved_a, 3, 0) == run_key(resolved_b, 3, 0)  # so the cache treats them as one


def test_a_key_a_component_reads_changes_the_cache_key():
    a = load_scenario(None, BASE + ["planner.movement=cag"]).to_dict()
    b = load_scenario(None, BASE + ["planner.movement=cag", "planner.samples=2"]).to_dict()
    assert effective_scenario(a) != effective_scenario(b)
    assert run_key(a, 3, 0) != run_key(a, 3, 1) != run_key(a, 4, 1)
