"""The planner interface and the geometry every planner shares (docs/model.md).

The window is the ``planner.window`` square centred on the robot, split into
``planner.areas`` equal squares (3 x 3 by default). An area's reward is summed
over a regular ``samples x samples`` lattice of points (the centres of a
subdivision of the area); points outside the arena are dropped, and an area
whose centroid lies outside the arena is never a candidate. The centre area
(the one containing the robot, which exists for an odd number of areas per side)
is not a candidate unless ``planner.include_centre``.

Rewards: in D, the sum of the GP mean (clipped to [0, 1]); in E, the sum of
``1 - sigma / sqrt(variance)`` (``certainty``) or ``sigma / sqrt(variance)``
(``uncertainty``), computed by :meth:`swarmsim.commsmap.GPBackend.window_rewards` over the
compiled :mod:`swarmsim.kernels.planning` for either GP backend. A planner only turns
rewards into a choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swarmsim.jit import arg
from swarmsim.kernels import choice as kchoice


class PlannerKeys(Protocol):
    """The keys of the ``planner`` section the geometry reads (:class:`swarmsim.config.PlannerConfig`;
    the scenario model imports this registry, so the planners do not import the model)."""

    window: float
    areas: int
    samples: int


TIE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class WindowGeometry:
    """Offsets, relative to the robot, of each area's centroid and of its lattice points."""

    centroids: np.ndarray  # (A, 2)
    points: np.ndarray  # (A, S*S, 2)
    centre: int  # index of the area that contains the robot; -1 for an even side count

    @classmethod
    def from_config(cls, cfg: PlannerKeys) -> WindowGeometry:
        side_n = math.isqrt(cfg.areas)
        side = cfg.window / side_n
        ticks = (np.arange(side_n) + 0.5) * side - cfg.window / 2
        cx, cy = np.meshgrid(ticks, ticks, indexing="ij")
        centroids = np.stack([cx.ravel(), cy.ravel()], axis=1)
        sub = (np.arange(cfg.samples) + 0.5) * (side / cfg.samples) - side / 2
        px, py = np.meshgrid(sub, sub, indexing="ij")
        lattice = np.stack([px.ravel(), py.ravel()], axis=1)
        points = centroids[:, None, :] + lattice[None, :, :]
        # With an odd number of areas per side one area contains the robot; with an even
        # number the robot sits on the corner shared by the middle four and none does.
        centre = (side_n * side_n) // 2 if side_n % 2 else -1
        return cls(centroids=centroids, points=points, centre=centre)

    def left_out(self, include_centre: bool) -> int:
        """The area a plan may not choose: :attr:`centre` unless ``planner.include_centre`` (-1: none)."""
        return -1 if include_centre else self.centre


def pick_among(mask: np.ndarray, u: np.ndarray) -> np.ndarray:
    """For each row, the ``floor(u * count)``-th True entry of ``mask`` (uniform among them)."""
    return kchoice.pick_among(arg(mask, bool), arg(u, np.float64))


class Planner:
    """Turns per-area rewards into one chosen area per robot.

    A planner is made from its ``planner`` section (``cfg``) and owns the window's
    geometry (``window_geometry``). ``needs_rewards = False`` lets the simulation skip the GP
    prediction entirely. Every planner draws exactly one uniform per planning robot.
    ``label`` and ``colour`` are how the plots show it.

    A planner with per-robot state (a plug-in's, docs/plugins.md) gets it from three hooks the
    built-in planners leave alone: :meth:`setup` once, :meth:`on_links` every step (only with
    ``hears_links = True``) and :meth:`plan`, which knows which robots plan and where they are.
    """

    name = "base"
    label = "base"
    colour = "tab:grey"
    needs_rewards = True
    #: ``planner`` keys it never reads: runs that differ only in them are the same run
    #: (``swarmsim tune`` reuses them; tests/test_reads.py checks every claim).
    ignores: tuple[str, ...] = ()
    hears_links = False
    #: The compiled choice that is this planner's :meth:`choose` (:data:`swarmsim.kernels.choice.UNIFORM`,
    #: ``GREATEST`` or ``PROPORTIONAL``; the built-ins set it), or None (a plug-in's): the step then
    #: chooses, draws and sets the waypoints in one compiled call (:meth:`compiled_rule`).
    rule: int | None = None

    def __init__(self, cfg: PlannerKeys):
        self.cfg = cfg
        self.window_geometry = WindowGeometry.from_config(cfg)

    def compiled_rule(self) -> int | None:
        """:attr:`rule` where it describes this planner's choice, else None: the class that sets it
        must define :meth:`choose`, and no class may override :meth:`plan` (a plug-in's state)."""
        for klass in type(self).__mro__:
            if klass is Planner:
                return None
            if "plan" in vars(klass):
                return None
            if "choose" in vars(klass):
                return vars(klass).get("rule")
        return None

    def setup(self, scenario, count: int) -> None:
        """Called once with the whole scenario (a plug-in's own section included) and the robot count."""

    def on_links(self, t: int, senders: np.ndarray, receivers: np.ndarray, positions: np.ndarray) -> None:
        """Called every step after the radio exchange with the heartbeats delivered (``senders[k]`` reached
        ``receivers[k]``) and every robot's position, shape (N, 2) (only if :attr:`hears_links`)."""

    def plan(self, robots: np.ndarray, here: np.ndarray, rewards: np.ndarray | None, valid: np.ndarray,
             rng: np.random.Generator) -> np.ndarray:
        """The chosen area of each planning robot ``robots`` (at ``here``, shape (R, 2)): an index into
        the window's areas (``window_geometry.centroids``, offsets from the robot), valid where ``valid``
        (R, A). The built-in planners need only the rewards: :meth:`choose`."""
        return self.choose(rewards, valid, rng)

    def choose(self, rewards: np.ndarray | None, valid: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The chosen area per row of ``rewards`` (R, A; None unless :attr:`needs_rewards`) among ``valid``."""
        raise NotImplementedError
