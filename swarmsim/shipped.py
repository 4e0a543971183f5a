"""The scenarios, sweep and study files shipped with swarmsim, found by name from any folder.

The repository's ``scenarios/`` folder installs as the package data of ``swarmsim.scenarios``
(pyproject.toml's ``package-dir``, as ``viewer/`` installs as ``swarmsim.viewer``), in a
wheel and in an editable install alike. A shipped file's name is its path in that folder
without ``.yaml``: ``continuous``, ``dynamic/drift``, ``paper/fig2``, ``tune/caco``. :func:`locate`
is what every command and :func:`swarmsim.load_scenario` pass a scenario, sweep or study argument through:
a path that exists is used as it is (as before names existed), else a shipped name, else a
one-line error that lists the shipped names. A sweep or study file's relative ``scenario:``
(such as ``../continuous.yaml``) resolves inside the installed folder as inside the clone.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import yaml

from swarmsim.errors import ScenarioError
from swarmsim.overrides import is_study_file, is_sweep_file

__all__ = ["PACKAGE", "ShippedFile", "locate", "shipped_files", "shipped_listing"]

#: The package whose data the shipped files are.
PACKAGE = "swarmsim.scenarios"

#: The end of a description's first sentence: a full stop before a capital letter or the end.
_SENTENCE_END = re.compile(r"\.(?=\s+[A-Z]|\s*$)")


@dataclass(frozen=True)
class ShippedFile:
    """One shipped file: its name, where it is installed, ``scenario``, ``sweep`` or ``study``, one line about it."""

    name: str
    path: Path
    kind: str
    description: str


def _root() -> Path:
    try:
        # A regular package on disk (a wheel's or an editable install's): a real folder.
        return Path(str(files(PACKAGE)))
    except ModuleNotFoundError:
        raise ScenarioError(f"{PACKAGE} is not installed: the shipped scenarios are missing "
                            "(reinstall swarmsim, e.g. pip install -e . in a clone)") from None


@functools.cache
def _names() -> dict[str, Path]:
    root = _root()
    return {p.relative_to(root).with_suffix("").as_posix(): p for p in sorted(root.rglob("*.yaml"))}


def _leading_sentence(text: str) -> str:
    """The first sentence of a file's leading comment (its indented example lines left out)."""
    words = []
    for line in text.splitlines():
        if not line.startswith("#") or line.startswith("#  "):
            break
        words.append(line.lstrip("#").strip())
    joined = " ".join(w for w in words if w)
    end = _SENTENCE_END.search(joined)
    return joined[: end.start() + 1] if end else joined


def _describe(name: str, path: Path) -> ShippedFile:
    text = path.read_text(encoding="utf-8")
    data = yaml.safe_load(text)
    kind = "study" if is_study_file(data) else "sweep" if is_sweep_file(data) else "scenario"
    described = data.get("description") if kind != "scenario" else None
    return ShippedFile(name, path, kind, str(described or _leading_sentence(text)))


@functools.cache
def shipped_files() -> tuple[ShippedFile, ...]:
    """Every shipped file, scenarios, sweeps and studies, sorted by name (``swarmsim scenarios`` lists them)."""
    return tuple(_describe(name, path) for name, path in _names().items())


def locate(given: str | Path, kind: str = "scenario") -> Path:
    """The file a scenario (or, with ``kind="sweep"`` or ``"study"``, a sweep or study) argument names.

    A path that exists is returned as it is; otherwise a shipped name (``.yaml`` may be
    added). Neither: a one-line :class:`ScenarioError` listing the shipped names of ``kind``.
    """
    path = Path(given)
    try:
        if path.exists():
            return path
    except (OSError, ValueError):  # a name too long or with a NUL byte: the reader's one-line error
        return path
    found = _names().get(str(given).removesuffix(".yaml"))
    if found is not None:
        return found
    names = ", ".join(f.name for f in shipped_files() if f.kind == kind)
    raise ScenarioError(f"{given}: no such file, and no shipped {kind} of that name "
                        f"(shipped: {names}; swarmsim scenarios describes them)")


def _shortened(text: str, limit: int = 90) -> str:
    return text if len(text) <= limit else text[: limit - 3].rsplit(" ", 1)[0].rstrip(",;:.") + "..."


def shipped_listing() -> str:
    """``swarmsim scenarios``: the shipped names with one line each, scenarios, sweeps, studies."""
    listed = shipped_files()
    width = max(len(f.name) for f in listed)
    lines = []
    for kind, heading in (("scenario", "scenarios (swarmsim run / batch / serve / check NAME)"),
                          ("sweep", "sweeps (swarmsim sweep NAME --out DIR)"),
                          ("study", "studies (swarmsim tune NAME --out DIR)")):
        lines.append(f"{heading}:")
        lines += [f"  {f.name:<{width}}  {_shortened(f.description)}" for f in listed if f.kind == kind]
    lines.append(f"(installed in {_root()}; copy one to change it)")
    return "\n".join(lines)
