"""``swarmsim check``: every shipped scenario is deterministic, and the checker really catches
nondeterminism (a hidden global-random consumer, a per-process hash dependence) at the right step.

The tests here are the only place that touches the global ``random``/``np.random``
state, and only to disturb it or to emulate product code that (wrongly) uses it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import swarmsim.check as check
from swarmsim.check import CheckReport, RunDigests, check_determinism, first_divergence
from swarmsim.cli import main
from swarmsim.decision import DecisionLoop
from swarmsim.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
CHECK_STEPS = 12  # three scenarios x three runs x 12 steps, plus process start-up: well under 60 s

# A small, fast scenario for the in-process tests.
SMALL = ["arena.size=16", "swarm.count=8", "decision.explore_steps=4", "decision.disseminate_steps=4",
         "planner.movement=caco", "gp.capacity=10"]


@pytest.fixture
def small_scenario(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text("comms:\n  layout: distributed\n  denied_ratio: 0.3\n  patch_size: 2\n")
    return path


def test_shipped_scenarios_exist():
    assert SCENARIOS, "scenarios/*.yaml is empty"


@pytest.mark.parametrize("scenario", SCENARIOS, ids=lambda p: p.name)
@pytest.mark.slow
def test_every_scenario_is_deterministic(scenario, cli):
    """What CI runs: ``swarmsim check`` on every file in scenarios/ exits 0 and says OK."""
    proc = cli("check", str(scenario), "--steps", str(CHECK_STEPS), cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "OK, deterministic" in proc.stdout
    assert f"at every one of {CHECK_STEPS} steps" in proc.stdout
    hashes = {line.rsplit(" ", 1)[-1] for line in proc.stdout.splitlines() if "trajectory hash" in line}
    assert len(hashes) == 1


def test_clean_scenario_passes_in_process(small_scenario):
    before = np.random.get_state()[1].copy()  # noqa: NPY002 - checking the checker restores it
    report = check_determinism(small_scenario, SMALL, seed=3, steps=15, isolation="inprocess")
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    assert isinstance(report, CheckReport)
    assert report.ok, report.message
    assert report.divergences == ()
    assert [len(r.steps) for r in report.runs] == [16, 16, 16]
    assert len({r.trajectory_hash for r in report.runs}) == 1


def test_detects_hidden_global_random_consumer(small_scenario, monkeypatch):
    """Emulate product code that seeds ``np.random`` itself and then draws from it at step K.

    Two clean runs agree (each re-seeds the global generator), so only the run with
    the global state disturbed between steps can catch it, at exactly step K.
    """
    k = 7
    original_init, original_step = Simulation.__init__, DecisionLoop.step

    def seeding_init(self, scenario, seed=None, *args, **kwargs):
        original_init(self, scenario, seed, *args, **kwargs)
        np.random.seed(self.seed % 2**32)  # noqa: NPY002 - the bug being emulated

    def leaky_step(self, d, t, *args, **kwargs):
        original_step(self, d, t, *args, **kwargs)
        if t == k - 1:  # the K-th step
            d.estimate[0] = np.random.random()  # noqa: NPY002 - the bug being emulated

    monkeypatch.setattr(Simulation, "__init__", seeding_init)
    monkeypatch.setattr(DecisionLoop, "step", leaky_step)
    report = check_determinism(small_scenario, SMALL, seed=1, steps=12, isolation="inprocess")
    assert not report.ok
    assert [(d.label, d.step) for d in report.divergences] == [("disturbed", k)]
    assert "estimate" in report.divergences[0].fields
    assert report.first_divergence.step == k
    assert f"first divergence at step {k}" in report.message
    assert "NOT DETERMINISTIC" in report.message


def _hash_dependent_string() -> str:
    """A string whose ``hash() % 2`` differs between the two child hash seeds."""
    code = "print(' '.join(str(hash(f'swarmsim-{i}') % 2) for i in range(32)))"
    bits = [
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env=dict(os.environ, PYTHONHASHSEED=seed)).stdout.split()
        for seed in check.CHILD_HASH_SEEDS
    ]
    i = next(i for i, (a, b) in enumerate(zip(*bits, strict=True)) if a != b)
    return f"swarmsim-{i}"


@pytest.mark.slow
def test_detects_per_process_nondeterminism(small_scenario, tmp_path, monkeypatch):
    """A random-stream shift that depends on the process's string hashing, at step K.

    A ``sitecustomize`` module on PYTHONPATH patches the engine in the child processes
    only: at step K it draws ``hash(s) % 2`` extra numbers from the radio stream, so
    the two children (different PYTHONHASHSEED) and the unpatched parent disagree
    from step K on, and the stream states are named as the first difference.
    """
    k = 5
    word = _hash_dependent_string()
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(textwrap.dedent(f"""
        from swarmsim.simulation import Simulation

        _step = Simulation.step

        def step(self):
            if self.t == {k - 1}:
                self.streams.radio.random(1 + hash({word!r}) % 2)
            _step(self)

        Simulation.step = step
    """))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    report = check_determinism(small_scenario, SMALL, seed=2, steps=8)
    assert not report.ok, report.message
    assert {d.label for d in report.divergences} == {"B", "disturbed"}
    assert {d.step for d in report.divergences} == {k}
    assert all("rng" in d.fields for d in report.divergences)
    assert f"after step {k}" in report.message


def test_crashing_run_is_reported_not_raised(small_scenario, monkeypatch):
    original = Simulation.step

    def boom(self):
        if self.t == 3:
            raise FloatingPointError("injected")
        original(self)

    monkeypatch.setattr(Simulation, "step", boom)
    report = check_determinism(small_scenario, SMALL, seed=0, steps=6, isolation="inprocess")
    assert not report.ok
    assert "ERROR" in report.message and "FloatingPointError: injected" in report.message


def test_first_divergence_of_digest_lists():
    a = RunDigests("A", ("x", "y", "z"), ({"p": "1"}, {"p": "2"}, {"p": "3"}), "h")
    same = RunDigests("B", ("x", "y", "z"), ({"p": "1"}, {"p": "2"}, {"p": "3"}), "h")
    late = RunDigests("C", ("x", "y", "w"), ({"p": "1"}, {"p": "2"}, {"p": "4", "q": "0"}), "h")
    short = RunDigests("D", ("x", "y"), ({"p": "1"}, {"p": "2"}), "h")
    assert first_divergence(a, same) is None
    d = first_divergence(a, late)
    assert (d.label, d.step, d.fields) == ("C", 2, ("p", "q"))
    assert first_divergence(a, short).step == 2
    assert first_divergence(a, short).fields == ("steps_run",)


def test_digests_do_not_change_the_run(small_scenario):
    """Recording digests only reads the simulation: same trajectory hash as a bare run."""
    from swarmsim.scenario import load_scenario

    scenario = load_scenario(small_scenario, SMALL)
    recorded = check.record_run(scenario, 4, 10, "A")
    sim = Simulation(scenario, seed=4)
    for _ in range(10):
        sim.step()
    assert recorded.trajectory_hash == sim.trajectory_hash


def test_cli_exit_status_nondeterministic_is_1(small_scenario, monkeypatch, capsys):
    def always_diverges(*args, **kwargs):
        return CheckReport(False, "swarmsim check x: NOT DETERMINISTIC, first divergence at step 3")

    monkeypatch.setattr("swarmsim.cli.check_determinism", always_diverges)
    assert main(["check", str(small_scenario), "--steps", "3"]) == 1
    assert "first divergence at step 3" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["check", "does-not-exist.yaml"],
    ["check", "{scenario}", "--steps", "0"],
    ["check", "{scenario}", "--steps", "many"],
    ["check", "{scenario}", "--seed", "-1"],
    ["check", "{scenario}", "--set", "arena.size=-3"],
    ["check", "{scenario}", "--set", "planner.movment=cag"],
    ["check", "{scenario}", "--set", "comms.map_file=missing.npy"],
])
def test_cli_bad_input_exits_2(argv, small_scenario, capsys):
    argv = [a.format(scenario=small_scenario) for a in argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:")
    assert "Traceback" not in captured.err
