"""Decision strategies, one module each, registered here and nowhere else.

To add a strategy: write ``swarmsim/strategies/NAME.py`` with a subclass of
:class:`~swarmsim.strategies.base.Strategy` and add it to :data:`STRATEGIES`.
``decision.strategy: NAME`` then selects it.
"""

from swarmsim.strategies.base import Strategy
from swarmsim.strategies.dc import DirectComparison
from swarmsim.strategies.dmmd import DirectModulationMajority
from swarmsim.strategies.dmvd import DirectModulationVoter
from swarmsim.strategies.mfdm import MultiFeature

STRATEGIES: dict[str, type[Strategy]] = {
    "dc": DirectComparison,
    "dmmd": DirectModulationMajority,
    "mfdm": MultiFeature,
    "dmvd": DirectModulationVoter,
}

__all__ = ["STRATEGIES", "Strategy"]
