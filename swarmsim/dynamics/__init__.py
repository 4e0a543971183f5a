"""Dynamic communication maps, one module per ``dynamics.kind``, registered here and nowhere else.

The denied mask changes between steps (docs/model.md, "Dynamic maps"): :func:`make_dynamics`
builds the dynamics of a scenario's kind from the run's initial denied mask (``None`` for
``static``, so a static run does no work per step). After ``t`` completed steps the
simulation calls :meth:`~swarmsim.dynamics.base.MapDynamics.change`, which returns the new
``(denied, quality)`` maps, or ``None`` when nothing changed:

- ``static`` (:mod:`.static`): the paper's fixed map;
- ``drift`` (:mod:`.drift`): the initial mask translated by whole cells, wrapping or reflecting;
- ``grow`` (:mod:`.grow`): the denied count follows a triangle wave; regions grow and shrink;
- ``redraw`` (:mod:`.redraw`): a fresh mask of the same layout every ``every`` steps;
- ``schedule`` (:mod:`.schedule`): given q_c maps at given steps.

To add a kind: write ``swarmsim/dynamics/NAME.py`` with a subclass of
:class:`~swarmsim.dynamics.base.MapDynamics` (its ``keys``, an optional ``check``) and add
it to :data:`DYNAMICS`; ``dynamics.kind: NAME`` then selects it. Every random draw comes
from the generator passed in (the run's ``maps`` stream); the feature map never changes.
Nothing here does I/O: scheduled maps arrive as arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarmsim.dynamics.base import DynamicsScenario, MapDynamics
from swarmsim.dynamics.drift import Drift
from swarmsim.dynamics.grow import Grow
from swarmsim.dynamics.redraw import Redraw
from swarmsim.dynamics.schedule import Schedule
from swarmsim.dynamics.static import Static

#: The kinds of ``dynamics.kind``, in the order the error messages list them.
DYNAMICS: dict[str, type[MapDynamics]] = {
    "static": Static,
    "drift": Drift,
    "grow": Grow,
    "redraw": Redraw,
    "schedule": Schedule,
}


def make_dynamics(scenario: DynamicsScenario, denied: np.ndarray,
                  schedule_maps: Sequence[np.ndarray] | None = None) -> MapDynamics | None:
    """The dynamics of ``scenario`` starting from the run's initial denied mask; None if static.

    ``schedule_maps`` are the q_c arrays of ``dynamics.schedule`` in its order
    (see :func:`swarmsim.mapfile.load_schedule_maps`).
    """
    return DYNAMICS[scenario.dynamics.kind].make(scenario, denied, schedule_maps)


__all__ = ["DYNAMICS", "MapDynamics", "make_dynamics"]
