"""Movement planners, one module each, registered here and nowhere else.

To add a planner: write ``swarmsim/planners/NAME.py`` with a subclass of
:class:`~swarmsim.planners.base.Planner` and add it to :data:`PLANNERS`.
``planner.movement: NAME`` then selects it.
"""

from swarmsim.planners.base import Planner
from swarmsim.planners.caco import CoordinatedCommsAware
from swarmsim.planners.cag import GreedyCommsAware
from swarmsim.planners.rb import RandomBaseline

PLANNERS: dict[str, type[Planner]] = {
    "rb": RandomBaseline,
    "cag": GreedyCommsAware,
    "caco": CoordinatedCommsAware,
}

__all__ = ["PLANNERS", "Planner"]
