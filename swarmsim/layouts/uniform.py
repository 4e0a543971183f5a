"""The uniform layout: no denied cells, q_c = 1 everywhere (``comms.denied_ratio`` is 0)."""

from __future__ import annotations

import numpy as np

from swarmsim.layouts.base import Layout


class Uniform(Layout):
    """No denied cells; dynamics that move denied cells refuse it."""

    name = "uniform"
    label = "uniform"
    colour = "tab:green"
    denies = False
    ignores = ("patch_size", "patch_shape", "edge_quality", "falloff")

    def draw(self, comms, size, target, rng):
        return np.zeros((size, size), dtype=bool)
