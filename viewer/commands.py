"""Command values from the GUI: parsing and the error that names the control to show it beside.

No viser here. A browser may send anything for any control (text for a number, an
option that does not exist, a robot that is out of range), so every value a command
carries is parsed by one of these functions before the session acts on it; what
cannot be parsed raises :class:`CommandError`, which the session turns into a message
shown next to the control it came from.
"""

from __future__ import annotations

import math

import numpy as np


class CommandError(ValueError):
    """A command's value is malformed or out of range, or the command cannot apply now.

    ``control`` names the place beside which the message is shown (see
    :data:`swarmsim.viewer.session.NOTE_OF`); None means the command's own place.
    """

    def __init__(self, message: str, control: str | None = None):
        super().__init__(message)
        self.control = control


def parse_int(value, lo: int, hi: int, what: str) -> int:
    """An integer in ``lo..hi`` from an int, an integral float or a numeric string."""
    if isinstance(value, bool):
        raise CommandError(f"{what}: expected an integer, got {value!r}")
    if isinstance(value, float):
        if not math.isfinite(value) or not value.is_integer():
            raise CommandError(f"{what}: expected an integer, got {value!r}")
        value = int(value)
    elif isinstance(value, str):
        try:
            value = int(value.strip())
        except ValueError:
            raise CommandError(f"{what}: expected an integer, got {value!r}") from None
    elif isinstance(value, (int, np.integer)):
        value = int(value)
    else:
        raise CommandError(f"{what}: expected an integer, got {type(value).__name__}")
    if not lo <= value <= hi:
        raise CommandError(f"{what} {value} is outside {lo}..{hi}")
    return value


def parse_bool(value, what: str) -> bool:
    """A strict boolean (no truthiness of strings)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise CommandError(f"{what}: expected true or false, got {value!r}")


def parse_choice(value, choices, what: str, labels: dict[str, str] | None = None) -> str:
    """One of ``choices`` (or the key whose label is ``value``)."""
    if isinstance(value, str):
        if value in choices:
            return value
        for key, label in (labels or {}).items():
            if label == value:
                return key
    raise CommandError(f"{what}: {value!r} is not one of {', '.join(map(str, choices))}")


def short(text: object, limit: int = 160) -> str:
    """``text`` on one line, cut to ``limit`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
