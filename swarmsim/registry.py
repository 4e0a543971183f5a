"""The error messages of every registry: an unknown name, the registered ones (the closest).

Strategies (:data:`swarmsim.strategies.STRATEGIES`), planners
(:data:`swarmsim.planners.PLANNERS`), communication layouts, radio loss models and dynamics
kinds are each a mapping from the name a scenario gives to what implements it; the scenario
model checks a name with :func:`check_registered` (strategies, planners) or :func:`check_choice`
(the others, whose names read as a choice), against the registry as it is at validation, so
that names plug-ins register (:mod:`swarmsim.plugins`) are accepted.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from typing import Any

from pydantic_core import PydanticCustomError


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


def check_choice(value: Any, registry: Mapping[str, Any]) -> str:
    """``value`` if it names an entry of ``registry`` (read now: plug-ins add entries); else the error of a
    ``Literal`` of its names in registry order ("expected 'continuous', 'distributed' or 'uniform', got ...")."""
    if isinstance(value, str) and value in registry:
        return value
    names = [f"'{name}'" for name in registry]
    expected = names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"
    raise PydanticCustomError("literal_error", "Input should be {expected}", {"expected": expected})
