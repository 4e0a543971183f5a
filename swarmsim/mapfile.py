"""Loading a communication-quality map from a file (`comms.map_file`).

This is I/O and lives outside the simulation core: the CLI, the batch runner and
the viewer call :func:`load_quality_map` and hand the array to ``Simulation``.

- ``.npy``: a ``size x size`` float array in [0, 1], indexed ``[x, y]``.
- ``.png`` / ``.jpg`` / other images: greyscale brightness in [0, 1]; the image's
  top row is the arena's top (largest y), its left column x = 0.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from swarmsim.errors import ScenarioError


def load_quality_map(path: str | Path, size: int) -> np.ndarray:
    """Read a q_c map and check its shape and range; raises ScenarioError on any problem."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"comms.map_file: {path}: no such file")
    try:
        if path.suffix.lower() == ".npy":
            # Memory-mapped: a header that declares a huge shape is rejected before anything is read.
            quality = np.load(path, mmap_mode="r", allow_pickle=False)
        else:
            from PIL import Image

            with warnings.catch_warnings():
                warnings.simplefilter("error", Image.DecompressionBombWarning)
                with Image.open(path) as image:
                    grey = np.asarray(image.convert("L"), dtype=np.float64) / 255.0
            quality = np.flipud(grey).T
    except Exception as exc:  # any decoder failure is bad input
        raise ScenarioError(f"comms.map_file: {path}: cannot read map ({exc})") from None
    if quality.dtype.kind not in "biuf":  # strings, complex, datetimes, ...
        raise ScenarioError(f"comms.map_file: {path}: values must be real numbers, got {quality.dtype}")
    if quality.shape != (size, size):
        raise ScenarioError(f"comms.map_file: {path}: shape {quality.shape}, the arena needs ({size}, {size})")
    quality = np.array(quality, dtype=np.float64)  # a copy in memory, detached from the file
    if not np.all(np.isfinite(quality)) or quality.min() < 0 or quality.max() > 1:
        raise ScenarioError(f"comms.map_file: {path}: values must lie in [0, 1]")
    return quality
