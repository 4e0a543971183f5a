"""What the benchmark scripts share (run them from the repository root as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import math


def paper_density_side(robots: int) -> int:
    """Arena side that keeps the paper's density (36 robots in 64 x 64) for ``robots`` robots."""
    return int(round(64 * math.sqrt(robots / 36)))
