"""The one error message of every registry: an unknown name, the registered ones, the closest.

Strategies (:data:`swarmsim.strategies.STRATEGIES`), planners
(:data:`swarmsim.planners.PLANNERS`), communication layouts and radio loss models are
each a mapping from the name a scenario gives to what implements it; the scenario
model checks a name with :func:`check_registered`.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Any


def check_registered(value: str, registry: Mapping[str, Any], what: str) -> str:
    """``value`` if it is a key of ``registry``; else a ValueError listing the keys, with the closest one.

    >>> check_registered("dc", {"dc": 1, "dmmd": 2}, "strategy")
    'dc'
    """
    if value in registry:
        return value
    names = sorted(registry)
    close = difflib.get_close_matches(value, names, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise ValueError(f"unknown {what} '{value}'; choose one of {', '.join(names)}{hint}")
