"""What the viewer runs: a scenario and a seed, from a scenario file or from a row of a results folder.

:class:`Run` is one such run while it is watched: the simulation and the series the
plot draws.

No viser here. :class:`SeedChoice` is a seed as the command line spells it
(``--seed S`` or ``--seed S --replicate I``) and the ``numpy.random.SeedSequence``
the run gets from it (:func:`swarmsim.rng.replicate_seed` for a replicate, as
``swarmsim run --replicate`` and every batch replicate use). :func:`from_results`
turns row K of a batch or sweep folder (``results.csv`` plus ``manifest.json``, see
``docs/batch.md``) into the :class:`RunSpec` of that very replicate: the plug-ins the
manifest records, the cell's resolved scenario from the manifest and the replicate's seed,
so the viewer's run has the row's ``trajectory_hash``.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NoReturn

import numpy as np

from swarmsim import make_simulation
from swarmsim.config import Scenario
from swarmsim.errors import PluginError, ScenarioError, UsageError
from swarmsim.mapfile import check_map_files
from swarmsim.overrides import merge_overrides
from swarmsim.plugins import load as load_plugins
from swarmsim.process import package_version
from swarmsim.results import FORMAT, MANIFEST, RESULTS, plugin_records, read_results_csv
from swarmsim.rng import replicate_seed
from swarmsim.scenario import load_scenario, scenario_from_dict
from swarmsim.sweep import scenario_digest

MAX_SEED = 2**63 - 1
#: The largest swarm the viewer draws and runs: the most the default 64 x 64 arena holds (1768
#: robots) runs at about 8 steps a second beside the browser; ``swarmsim run`` takes the model's
#: limit (``swarm.count`` up to 20000 on an arena that holds them), far beyond what a browser shows.
MAX_ROBOTS = 2000


def viewer_problem(scenario: Scenario) -> str | None:
    """Why the viewer cannot draw or run ``scenario``, worded as a ``--set`` error after its source; or None."""
    count = scenario.swarm.count
    if count > MAX_ROBOTS:
        return (f"swarm.count: {count} robots are more than the viewer draws and runs (at most {MAX_ROBOTS}; "
                f"swarmsim run and batch take more)")
    return None


def check_viewable(spec: RunSpec) -> None:
    """Raise :class:`ScenarioError` (one line, naming the spec's source) unless the viewer can show ``spec``."""
    problem = viewer_problem(spec.scenario)
    if problem is not None:
        raise ScenarioError(f"{spec.source}: {problem}")


@dataclass(frozen=True)
class SeedChoice:
    """A run's seed: ``root`` alone (``--seed root``) or replicate ``replicate`` of a batch seeded ``root``."""

    root: int
    replicate: int | None = None

    def sequence(self) -> np.random.SeedSequence:
        """The SeedSequence the run is made with (what ``swarmsim run`` would use)."""
        if self.replicate is None:
            return np.random.SeedSequence(self.root)
        return replicate_seed(self.root, self.replicate)

    def next(self) -> SeedChoice:
        """The next seed: the next replicate of the same batch, or ``root + 1``."""
        if self.replicate is not None:
            return replace(self, replicate=self.replicate + 1)
        return replace(self, root=self.root + 1 if self.root < MAX_SEED else 0)

    @property
    def label(self) -> str:
        """``seed 7`` or ``seed 1, replicate 3``."""
        return f"seed {self.root}" + ("" if self.replicate is None else f", replicate {self.replicate}")

    @property
    def options(self) -> str:
        """The ``swarmsim run`` options that reproduce this seed."""
        return f"--seed {self.root}" + ("" if self.replicate is None else f" --replicate {self.replicate}")


@dataclass(frozen=True)
class RowRef:
    """The results row a run was opened from, and the hash that row recorded."""

    folder: str
    row: int
    trajectory_hash: str | None


@dataclass(frozen=True)
class RunSpec:
    """The scenario and seed the viewer starts with, where they came from, and how to rerun them."""

    scenario: Scenario
    seed: SeedChoice
    source: str  # for messages: the scenario file and --set options, or the results row
    base_command: str  # `swarmsim run SCENARIO [--set ...]`: the command line of this scenario, without a seed
    row: RowRef | None = None
    warnings: tuple[str, ...] = ()

    def command(self, seed: SeedChoice, sets=()) -> str:
        """The ``swarmsim run`` command line of this scenario with ``--set`` ``sets`` on top, run with ``seed``."""
        return self.base_command + "".join(f" --set {s}" for s in sets) + f" {seed.options}"


class Run:
    """One run the session shows: its simulation, seed and scenario, and the series the plot draws."""

    def __init__(self, scenario: Scenario, seed: SeedChoice, generation: int, sets: tuple[str, ...] = ()):
        self.sim = make_simulation(scenario, seed=seed.sequence())
        self.scenario, self.seed, self.generation, self.sets = scenario, seed, generation, sets
        # t, fraction believing 1, fraction in D, denied ratio, and the denied ratio again at the
        # steps where the map changed (NaN elsewhere: the plot's map-change markers)
        self.history: tuple[list, list, list, list, list] = ([], [], [], [], [])
        self._map_version = 0
        self.finished_at: float | None = None  # wall time the run finished (for --loop)
        self.shown = False  # a frame of this run has been made

    def record(self, snap) -> None:
        """Add a snapshot's fractions and denied ratio to the plotted series (once per timestep),
        marking the steps at which the map changed."""
        t, one, d, denied, change = self.history
        if not t or t[-1] != snap.t:
            t.append(snap.t)
            one.append(snap.fraction_one)
            d.append(snap.fraction_d)
            denied.append(snap.denied_ratio)
            change.append(snap.denied_ratio if snap.map_version != self._map_version else math.nan)
            self._map_version = snap.map_version

    def history_arrays(self, points: int) -> tuple[np.ndarray, ...]:
        """The series, thinned to about ``points`` points (every map change is kept)."""
        series = tuple(np.asarray(a, dtype=np.float64) for a in self.history)
        t, change = series[0], series[-1]
        if len(t) > points:
            keep = np.union1d(np.linspace(0, len(t) - 1, points).round().astype(np.intp),
                              np.flatnonzero(np.isfinite(change)))
            series = tuple(a[keep] for a in series)
        return series

    def outcome_line(self) -> str:
        """``correct consensus on 1 at step 2679``, or ``no consensus after 9000 steps`` (the run must be done)."""
        r = self.sim.result()
        if r.consensus_step is None:
            return f"no consensus after {r.steps_run} steps"
        return f"{r.outcome} consensus on {r.consensus_belief} at step {r.consensus_step}"

    def row_check(self, spec: RunSpec) -> str:
        """For the run of a results row (same scenario and seed): whether its hash is the row's."""
        row = spec.row
        if row is None or self.seed != spec.seed or self.scenario != spec.scenario:
            return ""
        where = f"row {row.row} of {row.folder}"
        if row.trajectory_hash is None:
            return f"{where} recorded no hash"
        if row.trajectory_hash == self.sim.trajectory_hash:
            return f"same trajectory hash as {where}"
        return f"differs from {where} ({row.trajectory_hash[:16]})"


def from_scenario(scenario: Scenario, scenario_path: str | None, overrides=(), seed: int | None = None,
                  replicate: int | None = None) -> RunSpec:
    """The spec of ``swarmsim serve SCENARIO [--set ...] [--seed S] [--replicate I]``."""
    source = str(scenario_path) if scenario_path else "<scenario>"
    sets = "".join(f" --set {o}" for o in overrides)
    choice = SeedChoice(scenario.run.seed if seed is None else int(seed), replicate)
    return RunSpec(scenario, choice, source + sets, f"swarmsim run {source}{sets}")


def _fail(folder: Path, problem: str) -> NoReturn:
    raise UsageError(f"--from {folder}: {problem}")


def _read_manifest(folder: Path) -> dict:
    path = folder / MANIFEST
    if not path.is_file():
        _fail(folder, f"no {MANIFEST}: not a swarmsim batch or sweep results folder")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        _fail(folder, f"{MANIFEST} is unreadable ({' '.join(str(exc).split())[:120]})")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or doc.get("kind") not in ("batch", "sweep"):
        _fail(folder, f"{MANIFEST} is not a swarmsim results manifest")
    return doc


def _read_row(folder: Path, row: int) -> dict[str, str]:
    path = folder / RESULTS
    if not path.is_file():
        _fail(folder, f"no {RESULTS} yet (no replicate has finished)")
    try:
        rows = read_results_csv(path)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        _fail(folder, f"{RESULTS} is unreadable ({' '.join(str(exc).split())[:120]})")
    if not rows:
        raise UsageError(f"--row {row}: {path} has no rows yet")
    if not 0 <= row < len(rows):
        raise UsageError(f"--row {row}: {path} has {len(rows)} rows, numbered 0..{len(rows) - 1}")
    return rows[row]


def _int_field(folder: Path, row: int, record: dict[str, str], name: str) -> int:
    try:
        return int(record[name])
    except (KeyError, TypeError, ValueError):
        _fail(folder, f"row {row} of results.csv has no valid '{name}' column")


def _cell_scenario(folder: Path, manifest: dict, cell: int) -> tuple[Scenario, list[str], str]:
    """A sweep cell's resolved scenario (checked against the digest the manifest recorded), overrides, base."""
    cells = manifest.get("cells")
    if not isinstance(cells, list) or not 0 <= cell < len(cells) or not isinstance(cells[cell], dict):
        _fail(folder, f"manifest.json has no cell {cell}")
    overrides = [str(o) for o in cells[cell].get("overrides", [])]
    base = str(manifest.get("base_scenario", ""))
    source = f"{folder}/manifest.json cell {cell}"
    candidates = [lambda: scenario_from_dict(merge_overrides(manifest.get("scenario") or {}, overrides), source)]
    if base and Path(base).is_file():  # a cell that sets a relative comms.map_file resolves against the base file
        candidates.append(lambda: load_scenario(base, overrides))
    for make in candidates:
        scenario = make()
        if scenario_digest(scenario.to_dict()) == cells[cell].get("scenario_sha256"):
            return scenario, overrides, base
    _fail(folder, f"cell {cell}'s scenario does not match the digest in manifest.json "
                  f"(made by another swarmsim version?)")


def from_results(folder: str | Path, row: int) -> RunSpec:
    """The spec of row ``row`` (0-based, as the ``replicate`` and ``cell`` columns) of a results folder.

    Bad input (no such folder, no manifest or results, a row out of range, a manifest
    whose scenario does not validate) raises a one-line :class:`UsageError` or
    :class:`ScenarioError`.
    """
    folder = Path(folder)
    if not folder.is_dir():
        _fail(folder, "no such folder" if not folder.exists() else "not a folder")
    manifest = _read_manifest(folder)
    record = _read_row(folder, row)
    replicate = _int_field(folder, row, record, "replicate")
    try:
        root = int(manifest["root_seed"])
    except (KeyError, TypeError, ValueError):
        _fail(folder, "manifest.json has no root_seed")
    modules = [r["module"] for r in plugin_records(manifest)]
    try:
        load_plugins(modules)  # what the row's workers loaded, before its scenario is read
    except PluginError as exc:
        _fail(folder, f"its plug-ins do not load: {exc}")
    try:
        if manifest["kind"] == "batch":
            scenario = scenario_from_dict(manifest.get("scenario"), f"{folder}/manifest.json")
            overrides = [str(o) for o in manifest.get("overrides", [])]
            base, where = str(manifest.get("scenario_path", "SCENARIO")), ""
        else:
            cell = _int_field(folder, row, record, "cell")
            scenario, overrides, base = _cell_scenario(folder, manifest, cell)
            where = f"cell {cell}, "
    except ScenarioError as exc:
        _fail(folder, f"its scenario does not validate: {exc}")
    choice = SeedChoice(root, replicate)
    warnings = []
    version = package_version()
    if manifest.get("version") != version:
        warnings.append(f"{folder} was written by swarmsim {manifest.get('version')}, this is {version}: "
                        f"the trajectory may differ from the row's")
    if record.get("outcome") == "error":
        warnings.append(f"row {row} of {folder} is a failed replicate ({record.get('error') or 'no message'})")
    sets = "".join(f" --plugin {m}" for m in modules) + "".join(f" --set {o}" for o in overrides)
    return RunSpec(
        scenario, choice, f"{folder} row {row} ({where}replicate {replicate})", f"swarmsim run {base}{sets}",
        RowRef(str(folder), row, record.get("trajectory_hash") or None), tuple(warnings),
    )


def from_arguments(command: str, scenario_path: str | None, overrides=(), seed: int | None = None,
                   replicate: int | None = None, from_dir: Path | None = None, row: int | None = None) -> RunSpec:
    """The spec of ``swarmsim COMMAND`` (``serve``, ``record``): ``--from DIR --row K``, or a SCENARIO
    with ``--set``, ``--seed``, ``--replicate``; a one-line :class:`UsageError` for a mix of both."""
    if from_dir is not None:
        given = [name for name, value in (("SCENARIO", scenario_path), ("--set", list(overrides) or None),
                                          ("--seed", seed), ("--replicate", replicate)) if value is not None]
        if given:
            raise UsageError(f"--from takes the scenario and seed from the results row; drop {', '.join(given)}")
        if row is None:
            raise UsageError("--from DIR needs --row K (the K-th data row of DIR/results.csv, from 0)")
        return from_results(from_dir, row)
    if scenario_path is None:
        raise UsageError(f"swarmsim {command}: give a SCENARIO file, or --from DIR --row K")
    if row is not None:
        raise UsageError("--row needs --from DIR")
    scenario = load_scenario(scenario_path, overrides)
    if scenario.comms.map_file:
        check_map_files(scenario)
    return from_scenario(scenario, scenario_path, overrides, seed, replicate)


def print_warnings(spec: RunSpec) -> None:
    """Each warning of ``spec`` as one line on stderr."""
    for warning in spec.warnings:
        print(f"warning: {warning}", file=sys.stderr, flush=True)
