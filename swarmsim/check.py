"""Determinism checker behind ``swarmsim check``, in the manner of Gymnasium's env checker.

The same scenario and seed must give the same run, bit for bit, whatever else
happens in the interpreter. :func:`check_determinism` runs the scenario

- twice in separate Python processes (``python -m swarmsim.check``), each with
  its own ``PYTHONHASHSEED``, so anything that depends on process state (set or
  dict-of-object iteration order, ``id()``, unseeded global generators, the
  wall clock) shows up as a difference;
- once in this process with the global ``random`` and ``numpy.random`` states
  re-seeded and drawn from between every two steps, so any hidden consumer of
  the global generators shows up as a difference;
- optionally (``gp_oracle=True``) once more in this process with
  ``gp.backend: sklearn``, the reference GP, instead of the batched one.

Every run records one digest per timestep: for ``t = 0`` (the state after
initialisation, maps included) and after each step, a sha256 per state field
(positions, waypoints, states, beliefs, counters, estimates, obs_c, stores,
links, random-stream states, ...) and a sha256 over those. The lists are
compared and the first timestep whose digest differs is reported together with
the fields that differ there. Steps run until ``steps`` or until the run is
done (``run.max_steps``, or consensus when ``run.stop_at_consensus``).

Only the I/O of this module (the child processes and their JSON on stdout)
lives outside the simulation core; the core itself is used unchanged.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import random  # noqa: TID251 - disturbed_global_random disturbs the global state on purpose
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from swarmsim import make_simulation
from swarmsim.mapfile import check_map_files
from swarmsim.plugins import load as load_plugins
from swarmsim.plugins import loaded
from swarmsim.scenario import load_scenario

#: PYTHONHASHSEED of the two child processes: fixed (so the checker is itself
#: reproducible) and different (so hash-order dependence is caught).
CHILD_HASH_SEEDS = ("1", "2718")


@dataclass(frozen=True)
class RunDigests:
    """The per-timestep digests of one run of a check.

    ``steps[t]`` is the digest of the state after ``t`` steps (``t = 0``: after
    initialisation) and ``fields[t]`` maps each state field to its own digest.
    """

    label: str
    steps: tuple[str, ...]
    fields: tuple[dict[str, str], ...]
    trajectory_hash: str
    error: str | None = None

    @property
    def steps_run(self) -> int:
        """Timesteps this run completed."""
        return max(len(self.steps) - 1, 0)

    def to_json(self) -> dict:
        """A plain dict for the child process's stdout."""
        return {"label": self.label, "steps": list(self.steps), "fields": list(self.fields),
                "trajectory_hash": self.trajectory_hash, "error": self.error}

    @classmethod
    def from_json(cls, data: dict) -> RunDigests:
        """Inverse of :meth:`to_json`."""
        return cls(label=str(data["label"]), steps=tuple(data["steps"]), fields=tuple(data["fields"]),
                   trajectory_hash=str(data["trajectory_hash"]), error=data.get("error"))


@dataclass(frozen=True)
class Divergence:
    """Where a run first differs from the reference run."""

    label: str
    step: int
    fields: tuple[str, ...]


@dataclass(frozen=True)
class CheckReport:
    """The verdict of :func:`check_determinism`: ``ok``, a printable ``message`` and the details."""

    ok: bool
    message: str
    runs: tuple[RunDigests, ...] = ()
    divergences: tuple[Divergence, ...] = ()
    errors: tuple[str, ...] = field(default_factory=tuple)

    @property
    def first_divergence(self) -> Divergence | None:
        """The earliest divergence of any run from the reference, or None."""
        return min(self.divergences, key=lambda d: d.step) if self.divergences else None


# -- recording a run --------------------------------------------------------------------------


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _stream_states(sim) -> str:
    """Digest of the bit-generator states of every random stream the run has created so far."""
    cache = getattr(sim.streams, "_cache", {})
    states = {name: gen.bit_generator.state for name, gen in sorted(cache.items())}
    return hashlib.sha256(json.dumps(states, sort_keys=True, default=str).encode()).hexdigest()


def _received(b) -> tuple[np.ndarray, ...]:
    """Every robot's B as (receiver, sender, opinion, rho) arrays, sorted by receiver and sender
    (the order senders were first heard in does not change a run)."""
    held = np.arange(b.sender.shape[1]) < b.size[:, None]
    receivers = np.broadcast_to(np.arange(b.count)[:, None], held.shape)[held]
    senders = b.sender[held]
    order = np.lexsort((senders, receivers))
    return receivers[order], senders[order], b.opinion[held][order], b.rho[held][order]


def state_digests(sim, include_maps: bool = False) -> dict[str, str]:
    """One sha256 per field of a simulation's state (reads only; the run is not changed)."""
    d = sim.decisions
    store = sim.store
    out = {
        "positions": _digest(sim.positions),
        "waypoints": _digest(sim.waypoints, sim.has_waypoint, sim.since_plan),
        "state": _digest(d.state, d.phase_t, d.phase_len),
        "belief": _digest(d.belief),
        "samples": _digest(d.samples_one, d.samples_total),
        "estimate": _digest(d.estimate, d.g),
        "received": _digest(*_received(d.beliefs)),
        "concentration": _digest(d.concentration, d.locked),
        "obs_c": _digest(sim.obs_c),
        "store": _digest(store.count, store.pos, store.value, store.time),
        "links": _digest(sim.links, np.int64(sim.messages_delivered)),
        "consensus": _digest(np.array([-1 if sim.consensus_step is None else sim.consensus_step,
                                       -1 if sim.consensus_value is None else sim.consensus_value])),
        "rng": _stream_states(sim),
    }
    if include_maps or sim.dynamics is not None:  # a dynamic map can change at every step
        out["maps"] = _digest(sim.maps.features, sim.maps.quality)
    return out


def _combine(fields: dict[str, str]) -> str:
    h = hashlib.sha256()
    for name in sorted(fields):
        h.update(f"{name}={fields[name]};".encode())
    return h.hexdigest()


@contextlib.contextmanager
def disturbed_global_random():
    """Yield ``disturb(t)``, which re-seeds and draws from the global ``random`` and ``numpy.random``.

    A run that is independent of the global generators is unaffected by ``disturb``
    between its steps; one that draws from them (even after seeding them itself) is
    not. Their states are restored on exit, so the caller's process is left as it was.
    """
    saved = random.getstate(), np.random.get_state()  # noqa: NPY002 - restored below

    def disturb(t: int) -> None:
        random.seed(0x5EED + 7919 * t)
        for _ in range(1 + t % 5):
            random.random()
        np.random.seed((0xC0FFEE + 104729 * t) % 2**32)  # noqa: NPY002 - disturbing it is the point
        np.random.random(1 + t % 7)  # noqa: NPY002

    try:
        yield disturb
    finally:
        random.setstate(saved[0])
        np.random.set_state(saved[1])  # noqa: NPY002


def record_run(
    scenario,
    seed: int,
    steps: int,
    label: str,
    between_steps: Callable[[int], None] | None = None,
) -> RunDigests:
    """Run a validated scenario for up to ``steps`` steps, recording a digest per timestep.

    ``between_steps(t)`` is called before each step with the number of steps done.
    """
    sim = make_simulation(scenario, seed=seed)
    fields = [state_digests(sim, include_maps=True)]
    while sim.t < steps and not sim.done:
        if between_steps is not None:
            between_steps(sim.t)
        sim.step()
        fields.append(state_digests(sim))
    return RunDigests(label=label, steps=tuple(_combine(f) for f in fields), fields=tuple(fields),
                      trajectory_hash=sim.trajectory_hash)


# -- the child process ----------------------------------------------------------------------


def _child_main(argv: Sequence[str]) -> int:
    """Entry of ``python -m swarmsim.check JSON``: one recorded run, its digests as JSON on stdout."""
    job = json.loads(argv[0])
    load_plugins(job.get("plugins", []))  # the parent's, however it loaded them
    scenario = load_scenario(job["scenario"], job["overrides"])
    run = record_run(scenario, int(job["seed"]), int(job["steps"]), job["label"])
    sys.stdout.write(json.dumps(run.to_json()))
    sys.stdout.flush()
    return 0


def _start_child(scenario_path, overrides, seed, steps, label, hash_seed) -> subprocess.Popen:
    job = json.dumps({"scenario": str(scenario_path), "overrides": list(overrides), "seed": int(seed),
                      "steps": int(steps), "label": label, "plugins": list(loaded())})
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    return subprocess.Popen(
        [sys.executable, "-m", "swarmsim.check", job],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, cwd=os.getcwd(),
    )


def _finish_child(proc: subprocess.Popen, label: str) -> RunDigests:
    out, err = proc.communicate()
    if proc.returncode == 0:
        try:
            return RunDigests.from_json(json.loads(out))
        except (ValueError, KeyError, TypeError) as exc:
            reason = f"unreadable output ({exc})"
    else:
        lines = [ln for ln in err.decode("utf-8", "replace").splitlines() if ln.strip()]
        reason = f"exit status {proc.returncode}" + (f": {lines[-1].strip()}" if lines else "")
    return RunDigests(label=label, steps=(), fields=(), trajectory_hash="", error=reason)


def _record_in_process(scenario_path, overrides, seed, steps, label, between_steps=None) -> RunDigests:
    scenario = load_scenario(scenario_path, overrides)
    try:
        return record_run(scenario, seed, steps, label, between_steps)
    except Exception as exc:  # a crash is a finding of the check, reported, not a traceback
        return RunDigests(label=label, steps=(), fields=(), trajectory_hash="",
                          error=f"{type(exc).__name__}: {exc}")


# -- comparing --------------------------------------------------------------------------------


def first_divergence(reference: RunDigests, other: RunDigests) -> Divergence | None:
    """The first timestep at which ``other``'s digest differs from ``reference``'s, or None."""
    n = min(len(reference.steps), len(other.steps))
    for t in range(n):
        if reference.steps[t] != other.steps[t]:
            a, b = reference.fields[t], other.fields[t]
            names = tuple(sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k)))
            return Divergence(other.label, t, names)
    if len(reference.steps) != len(other.steps):
        return Divergence(other.label, n, ("steps_run",))
    return None


def _describe(label: str) -> str:
    return {
        "A": f"process A (PYTHONHASHSEED={CHILD_HASH_SEEDS[0]})",
        "B": f"process B (PYTHONHASHSEED={CHILD_HASH_SEEDS[1]})",
        "disturbed": "in-process run with global random/np.random disturbed between steps",
        "sklearn": "in-process run with gp.backend=sklearn",
    }.get(label, label)


def check_determinism(
    scenario_path,
    overrides: Sequence[str] = (),
    seed: int | None = None,
    steps: int = 300,
    *,
    gp_oracle: bool = False,
    isolation: str = "process",
) -> CheckReport:
    """Check that a scenario and seed give bit-identical runs; see the module docstring.

    ``seed=None`` takes ``run.seed``. ``isolation="inprocess"`` records the two
    reference runs in this process instead of in child processes (for tests that
    patch the engine; it cannot catch per-process nondeterminism). Raises
    :class:`~swarmsim.errors.ScenarioError` for a bad scenario, override or map
    file before anything runs.
    """
    if isolation not in ("process", "inprocess"):
        raise ValueError(f"isolation must be 'process' or 'inprocess', got {isolation!r}")
    overrides = list(overrides)
    scenario = load_scenario(scenario_path, overrides)
    check_map_files(scenario)
    seed = scenario.run.seed if seed is None else int(seed)
    steps = int(steps)

    children = []
    if isolation == "process":
        children = [(label, _start_child(scenario_path, overrides, seed, steps, label, hs))
                    for label, hs in zip(("A", "B"), CHILD_HASH_SEEDS, strict=True)]
    try:
        with disturbed_global_random() as disturb:
            disturbed = _record_in_process(scenario_path, overrides, seed, steps, "disturbed", disturb)
        extra = []
        if gp_oracle:
            extra.append(_record_in_process(scenario_path, [*overrides, "gp.backend=sklearn"], seed, steps, "sklearn"))
    except BaseException:
        for _, proc in children:
            proc.kill()
            proc.communicate()
        raise
    if isolation == "process":
        runs_ab = [_finish_child(proc, label) for label, proc in children]
    else:
        runs_ab = [_record_in_process(scenario_path, overrides, seed, steps, label) for label in ("A", "B")]
    runs = (*runs_ab, disturbed, *extra)
    return _report(scenario_path, seed, steps, runs)


def _report(scenario_path, seed: int, steps: int, runs: Sequence[RunDigests]) -> CheckReport:
    head = f"swarmsim check {scenario_path} (seed {seed}, up to {steps} steps)"
    errors = tuple(f"{_describe(r.label)} failed: {r.error}" for r in runs if r.error)
    if errors:
        return CheckReport(False, "\n".join([f"{head}: ERROR", *(f"  {e}" for e in errors)]), tuple(runs),
                           errors=errors)
    reference, others = runs[0], runs[1:]
    divergences = tuple(d for d in (first_divergence(reference, r) for r in others) if d is not None)
    lines = [f"  {_describe(r.label)}: {r.steps_run} steps, trajectory hash {r.trajectory_hash[:16]}" for r in runs]
    if not divergences:
        message = "\n".join([
            f"{head}: OK, deterministic",
            f"  {len(runs)} runs identical at every one of {reference.steps_run} steps (+ initial state):",
            *lines,
        ])
        return CheckReport(True, message, tuple(runs))
    first = min(divergences, key=lambda d: d.step)
    detail = [
        f"  {_describe(d.label)} first differs from {_describe(reference.label)} "
        f"{'in the initial state' if d.step == 0 else f'after step {d.step}'}, in: {', '.join(d.fields)}"
        for d in divergences
    ]
    message = "\n".join([f"{head}: NOT DETERMINISTIC, first divergence at step {first.step}", *detail, *lines])
    return CheckReport(False, message, tuple(runs), divergences)


if __name__ == "__main__":
    sys.exit(_child_main(sys.argv[1:]))
