"""The interface of a communication layout: how its denied cells are drawn, grown and shrunk.

A layout is the shape of the denied region ``comms.layout`` names (docs/model.md,
"Communication map"). :func:`swarmsim.world.denied_mask` asks it for a mask of exactly
``target`` denied cells; the ``grow`` dynamics asks it to add or free cells in place
(:mod:`swarmsim.dynamics`). Every draw comes from the generator passed in. A layout also
carries what the plots show of it: a label and a colour.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class CommsKeys(Protocol):
    """The keys of the ``comms`` section a layout reads (:class:`swarmsim.config.CommsConfig`;
    the scenario model imports this registry, so the layouts do not import the model)."""

    denied_ratio: float
    layout: str
    patch_size: int
    patch_shape: str


class Layout:
    """One communication layout; subclasses draw, grow and shrink its denied cells.

    ``denies = False`` (the uniform layout) means the layout has no denied cells:
    ``comms.denied_ratio`` must be 0, and dynamics that move denied cells are refused.
    """

    name = "base"
    label = "base"
    colour = "tab:grey"
    denies = True
    #: ``comms`` keys this layout never reads: runs that differ only in them are the same
    #: run (``swarmsim tune`` reuses them; tests/test_reads.py checks every claim).
    ignores: tuple[str, ...] = ()

    def draw(self, comms: CommsKeys, size: int, target: int, rng: np.random.Generator) -> np.ndarray:
        """A ``size x size`` bool mask of exactly ``target`` (> 0) denied cells."""
        raise NotImplementedError

    def grow(self, mask: np.ndarray, add: int, comms: CommsKeys, rng: np.random.Generator) -> None:
        """Deny ``add`` more cells of ``mask`` in place."""
        raise NotImplementedError

    def shrink(self, mask: np.ndarray, remove: int, comms: CommsKeys, rng: np.random.Generator) -> None:
        """Free ``remove`` denied cells of ``mask`` in place."""
        raise NotImplementedError

    def check(self, comms: CommsKeys, size: int) -> None:
        """Raise ValueError (``SECTION.NAME: reason``) when the keys do not make a map of this layout."""
