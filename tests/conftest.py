"""Shared helpers for the engine-core tests, and the suite's check that it writes nothing into the clone.

Fixtures here are not autouse. Two hooks: :func:`pytest_configure` records the git
working tree's state before any test runs, and :func:`pytest_collection_modifyitems`
moves ``tests/test_worktree.py::test_suite_leaves_the_working_tree_unchanged`` to the
end of the run, where it compares the tree with that record.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmsim.config import Scenario
from swarmsim.decision import DecisionState
from swarmsim.scenario import scenario_from_dict

REPO = Path(__file__).resolve().parents[1]
WORKTREE_BEFORE = pytest.StashKey[dict | None]()
LAST_TEST = "test_suite_leaves_the_working_tree_unchanged"


def pytest_configure(config):
    """Record the working tree before the first test (see tests/test_worktree.py)."""
    from worktree import worktree_state

    config.stash[WORKTREE_BEFORE] = worktree_state(REPO)


def pytest_collection_modifyitems(session, config, items):
    """Run the working-tree check after every other test, whatever the collection order."""
    last = [item for item in items if item.name == LAST_TEST]
    items[:] = [item for item in items if item.name != LAST_TEST] + last


def nest(flat: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"decision.strategy": "dc"}`` -> ``{"decision": {"strategy": "dc"}}``."""
    out: dict[str, dict[str, Any]] = {}
    for key, value in flat.items():
        section, name = key.split(".")
        out.setdefault(section, {})[name] = value
    return out


@pytest.fixture
def make_scenario():
    """Factory: a validated Scenario from dotted keys, e.g. ``make_scenario({"arena.size": 16})``."""

    def factory(flat: dict[str, Any] | None = None) -> Scenario:
        return scenario_from_dict(nest(flat or {}), "<test>")

    return factory


@pytest.fixture
def rng() -> np.random.Generator:
    """A fixed-seed generator (never the numpy global state)."""
    return np.random.default_rng(20240611)


class FixedDraws:
    """A stand-in for ``numpy.random.Generator`` whose ``random`` returns chosen numbers.

    Lets a test fix every uniform that a function draws, so its expectation can be
    computed by hand. ``random(shape)`` consumes the next ``prod(shape)`` values.
    """

    def __init__(self, values):
        self.values = np.asarray(values, dtype=float).ravel()
        self.used = 0

    def random(self, size=None):
        n = 1 if size is None else int(np.prod(size))
        out = self.values[self.used : self.used + n]
        assert len(out) == n, "test supplied too few draws"
        self.used += n
        return float(out[0]) if size is None else out.reshape(size)


@pytest.fixture
def fixed_draws():
    """Factory for :class:`FixedDraws`."""
    return FixedDraws


@pytest.fixture
def decision_state():
    """Factory: a DecisionState of ``len(beliefs)`` robots, all in E at phase 0 unless told otherwise."""

    def factory(beliefs, estimate=None, state=None, explore_steps: int = 60) -> DecisionState:
        beliefs = np.asarray(beliefs, dtype=np.int8)
        n = len(beliefs)
        d = DecisionState.initial(n, beliefs, np.zeros(n, dtype=np.int64), explore_steps)
        if estimate is not None:
            d.estimate[:] = estimate
        if state is not None:
            d.state[:] = state
        return d

    return factory


def run_cli(*args: str | bytes, cwd: Path = REPO, timeout: float = 120, text: bool = True,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """``python -m swarmsim ARGS`` in a subprocess (no terminal, so no progress bar).

    ``env`` adds to this process's environment; ``text=False`` gives stdout and stderr as bytes.
    """
    env = dict(os.environ, PYTHONHASHSEED="0", **(env or {}))
    return subprocess.run(
        [sys.executable, "-m", "swarmsim", *args],
        cwd=cwd, capture_output=True, text=text, timeout=timeout, env=env, check=False,
    )


@pytest.fixture
def one_blas_thread():
    """Single-threaded BLAS, as every entry point uses (swarmsim/process.py)."""
    from swarmsim.process import one_blas_thread

    with one_blas_thread():
        yield


@pytest.fixture
def cli():
    """The :func:`run_cli` helper as a fixture."""
    return run_cli


#: A scenario small enough to run in a fraction of a second (6 robots in a 16 m arena).
TINY = """\
arena: {size: 16}
swarm: {count: 6}
run: {max_steps: %d}
planner: {movement: rb}
"""


def _write_tiny(folder: Path, max_steps: int = 300, name: str = "tiny.yaml") -> Path:
    path = Path(folder) / name
    path.write_text(TINY % max_steps)
    return path


@pytest.fixture(scope="session")
def write_tiny():
    """Factory: ``write_tiny(folder, max_steps=300, name="tiny.yaml")`` writes the tiny scenario there.

    Session-scoped, so module-scoped fixtures can use it too.
    """
    return _write_tiny


@pytest.fixture
def tiny(tmp_path) -> Path:
    """The tiny scenario (300 steps) as ``tmp_path/tiny.yaml``."""
    return _write_tiny(tmp_path)


@pytest.fixture
def worktree_before(pytestconfig) -> dict | None:
    """The state of the git working tree before the first test (None without git)."""
    return pytestconfig.stash.get(WORKTREE_BEFORE, None)
