"""Loading communication-quality maps from files (`comms.map_file`, `dynamics.schedule`).

This is I/O and lives outside the simulation core: the CLI, the batch runner and
the viewer read them with :func:`load_maps` (through :func:`make_simulation`, which
the Python API exposes as ``swarmsim.make_simulation``) or check them up front with
:func:`check_map_files`, and ``Simulation`` gets the arrays.

- ``.npy``: a ``size x size`` float array in [0, 1], indexed ``[x, y]``.
- ``.png`` / ``.jpg`` / other images: greyscale brightness in [0, 1]; the image's
  top row is the arena's top (largest y), its left column x = 0.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from PIL import Image

from swarmsim.errors import ScenarioError
from swarmsim.simulation import Simulation


def make_simulation(scenario, seed=None, record_trace: bool = False) -> Simulation:
    """A :class:`~swarmsim.simulation.Simulation`, with ``comms.map_file`` and the maps of
    ``dynamics.schedule`` (if any) read from disk (``swarmsim.make_simulation``)."""
    quality, schedule = load_maps(scenario)
    return Simulation(scenario, seed=seed, quality_map=quality, record_trace=record_trace, schedule_maps=schedule)


def load_maps(scenario) -> tuple[np.ndarray | None, list[np.ndarray] | None]:
    """Every map file of a scenario: the q_c map of ``comms.map_file`` (None when unset) and the
    maps of ``dynamics.schedule`` (None when it has none), as ``Simulation`` takes them."""
    quality = None
    if scenario.comms.map_file:
        quality = load_quality_map(scenario.comms.map_file, scenario.arena.size)
    return quality, load_schedule_maps(scenario)


def check_map_files(scenario) -> None:
    """Read every map file of a scenario once up front (``comms.map_file``, ``dynamics.schedule``),
    so that a missing or bad one is bad input before the run starts."""
    load_maps(scenario)


def load_schedule_maps(scenario) -> list[np.ndarray] | None:
    """The q_c maps of ``dynamics.schedule`` in its order (None when the scenario has no
    schedule); a missing or bad file is a ScenarioError naming ``dynamics.schedule``."""
    if not scenario.dynamics.schedule:
        return None
    return [load_quality_map(name, scenario.arena.size, key=f"dynamics.schedule (step {step})")
            for step, name in scenario.dynamics.schedule]


def load_quality_map(path: str | Path, size: int, key: str = "comms.map_file") -> np.ndarray:
    """Read a q_c map and check its shape and range; raises ScenarioError, naming ``key``, on any problem."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{key}: {path}: no such file")
    try:
        if path.suffix.lower() == ".npy":
            # Memory-mapped: a header that declares a huge shape is rejected before anything is read.
            quality = np.load(path, mmap_mode="r", allow_pickle=False)
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("error", Image.DecompressionBombWarning)
                with Image.open(path) as image:
                    grey = np.asarray(image.convert("L"), dtype=np.float64) / 255.0
            quality = np.flipud(grey).T
    except Exception as exc:  # any decoder failure is bad input
        raise ScenarioError(f"{key}: {path}: cannot read map ({exc})") from None
    if quality.dtype.kind not in "biuf":  # strings, complex, datetimes, ...
        raise ScenarioError(f"{key}: {path}: values must be real numbers, got {quality.dtype}")
    if quality.shape != (size, size):
        raise ScenarioError(f"{key}: {path}: shape {quality.shape}, the arena needs ({size}, {size})")
    quality = np.array(quality, dtype=np.float64)  # a copy in memory, detached from the file
    if not np.all(np.isfinite(quality)) or quality.min() < 0 or quality.max() > 1:
        raise ScenarioError(f"{key}: {path}: values must lie in [0, 1]")
    return quality
