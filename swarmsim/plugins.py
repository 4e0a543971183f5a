"""Plug-ins: a user's own strategies, planners, layouts, loss models, dynamics kinds and scenario sections.

A plug-in is an importable module whose import registers its classes with the ``register_*``
functions below (docs/plugins.md). Each registration checks the interface (a missing method
or attribute is a one-line :class:`~swarmsim.errors.PluginError` naming the module and what is
missing) and the name (one a built-in or another plug-in has already is an error naming both).
A module is loaded (:func:`load`) in one of three equivalent ways: it is named by an installed
package's entry point in the group ``swarmsim.plugins`` (:func:`load_installed`), by a scenario's
``plugins`` key, or by ``--plugin MODULE`` on the command line. :func:`loaded` lists the loaded
modules in loading order, which a batch hands to its workers and records in its manifest with
each module's package version (:func:`describe`).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import re
from collections.abc import Iterable
from typing import Any

from swarmsim.config import SECTIONS, Scenario, Section
from swarmsim.dynamics import DYNAMICS, MapDynamics
from swarmsim.errors import PluginError
from swarmsim.layouts import LAYOUTS, Layout
from swarmsim.loss_models import LOSS_MODELS, LossModel
from swarmsim.planners import PLANNERS, Planner
from swarmsim.strategies import STRATEGIES, Strategy

#: The entry-point group an installed plug-in package names its modules in.
ENTRY_POINT_GROUP = "swarmsim.plugins"

#: Per kind: the registry, the base class, the scenario key that names one, and the interface:
#: the attributes it must have and the methods it must define itself (the base's raise).
KINDS: dict[str, tuple[dict, type, str, tuple[str, ...], tuple[str, ...]]] = {
    "strategy": (STRATEGIES, Strategy, "decision.strategy",
                 ("name", "label", "hears_beliefs", "setup", "vote", "end_exploration", "end_dissemination",
                  "on_beliefs", "after_step"), ()),
    "planner": (PLANNERS, Planner, "planner.movement",
                ("name", "label", "colour", "needs_rewards", "hears_links", "setup", "on_links", "plan"),
                ("choose|plan",)),
    "layout": (LAYOUTS, Layout, "comms.layout", ("name", "label", "colour", "denies", "check"), ("draw",)),
    "loss_model": (LOSS_MODELS, LossModel, "radio.loss_model", ("name", "label"), ("delivery",)),
    "dynamics": (DYNAMICS, MapDynamics, "dynamics.kind", ("name", "keys", "check", "make", "change"),
                 ("_mask|change|make",)),
}

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_origins: dict[tuple[str, str], str] = {}  # (kind, name) -> the plug-in module that registered it
_loaded: list[str] = []
_loading: list[list[tuple[str, str]]] = []  # per module being loaded: what it registered so far
_installed_done = False


def _module_of(obj: Any) -> str:
    cls = obj if inspect.isclass(obj) else type(obj)
    return cls.__module__


def _who(obj: Any) -> str:
    return f"plug-in {_module_of(obj)}"


def _defines(cls: type, base: type, method: str) -> bool:
    return getattr(cls, method, None) is not getattr(base, method, None)


def _register(kind: str, obj: Any, name: str | None = None) -> Any:
    registry, base, key, members, own = KINDS[kind]
    instance = kind in ("layout", "loss_model")  # these registries hold instances
    if instance and inspect.isclass(obj):
        obj = obj()
    if not instance and not inspect.isclass(obj):
        raise PluginError(f"{_who(obj)}: a {kind} is registered as a class, got {type(obj).__name__}")
    cls = obj if inspect.isclass(obj) else type(obj)
    name = getattr(obj, "name", None) if name is None else name
    if not isinstance(name, str) or not _NAME.match(name) or name == "base":
        raise PluginError(f"{_who(obj)}: {kind} {cls.__name__} needs a name of lower-case letters, digits and "
                          f"'_' (its 'name' attribute), got {name!r}")
    missing = [m for m in members if not hasattr(cls, m)]
    missing += [alt.replace("|", " or ") for alt in own
                if not any(hasattr(cls, m) and _defines(cls, base, m) for m in alt.split("|"))]
    if kind == "layout" and getattr(obj, "denies", True):
        missing += [m for m in ("grow", "shrink") if not hasattr(cls, m) or not _defines(cls, base, m)]
    if missing:
        raise PluginError(f"{_who(obj)}: {kind} '{name}' ({cls.__name__}) does not implement the {kind} interface: "
                          f"missing {', '.join(missing)}")
    if name in registry:
        if (type(registry[name]) is cls) if instance else registry[name] is obj:
            return obj  # the same registration again
        first = _origins.get((kind, name))
        other = f"plug-in {first}" if first else "swarmsim (built in)"
        raise PluginError(f"{_who(obj)}: {kind} '{name}' ({key}) is already registered by {other}")
    registry[name] = obj
    _origins[(kind, name)] = _module_of(obj)
    if _loading:
        _loading[-1].append((kind, name))
    return obj


def register_strategy(cls: type[Strategy], name: str | None = None) -> type[Strategy]:
    """Register a decision strategy (a :class:`~swarmsim.strategies.base.Strategy` subclass) under
    ``name`` (default: its ``name``), for ``decision.strategy``. Returns ``cls`` (usable as a decorator)."""
    return _register("strategy", cls, name)


def register_planner(cls: type[Planner], name: str | None = None) -> type[Planner]:
    """Register a movement planner (a :class:`~swarmsim.planners.base.Planner` subclass), for
    ``planner.movement``."""
    return _register("planner", cls, name)


def register_layout(layout: Layout | type[Layout], name: str | None = None) -> Layout:
    """Register a communication layout (a :class:`~swarmsim.layouts.base.Layout`; a class is
    instantiated), for ``comms.layout``."""
    return _register("layout", layout, name)


def register_loss_model(model: LossModel | type[LossModel], name: str | None = None) -> LossModel:
    """Register a radio loss model (a :class:`~swarmsim.loss_models.base.LossModel`; a class is
    instantiated), for ``radio.loss_model``."""
    return _register("loss_model", model, name)


def register_dynamics(cls: type[MapDynamics], name: str | None = None) -> type[MapDynamics]:
    """Register a kind of dynamic map (a :class:`~swarmsim.dynamics.base.MapDynamics` subclass), for
    ``dynamics.kind``."""
    return _register("dynamics", cls, name)


def register_section(name: str, model: type[Section]) -> type[Section]:
    """Register a plug-in's own scenario section ``name``, a :class:`Section` subclass (strict, frozen,
    every key with a default): validated with the scenario, settable with ``--set NAME.KEY=VALUE``,
    read as ``scenario.NAME``."""
    who = f"plug-in {getattr(model, '__module__', '?')}"
    if not (inspect.isclass(model) and issubclass(model, Section)):
        raise PluginError(f"{who}: section '{name}' must be a subclass of swarmsim.plugins.Section, got {model!r}")
    if not isinstance(name, str) or not _NAME.match(name) or name == "plugins":
        raise PluginError(f"{who}: a section needs a name of lower-case letters, digits and '_', got {name!r}")
    if name in Scenario.model_fields:
        raise PluginError(f"{who}: section '{name}' is already a section of swarmsim (built in)")
    if name in SECTIONS:
        if SECTIONS[name] is model:
            return model
        raise PluginError(f"{who}: section '{name}' is already registered by plug-in {SECTIONS[name].__module__}")
    try:
        model()
    except Exception as exc:  # a section whose keys lack defaults would make every scenario invalid
        raise PluginError(f"{who}: section '{name}' needs a default for every key ({' '.join(str(exc).split())[:200]})") from None
    SECTIONS[name] = model
    _origins[("section", name)] = model.__module__
    if _loading:
        _loading[-1].append(("section", name))
    return model


def _unregister(kind: str, name: str) -> None:
    (SECTIONS if kind == "section" else KINDS[kind][0]).pop(name, None)
    _origins.pop((kind, name), None)


def load(modules: Iterable[str]) -> None:
    """Import each plug-in module once (registering what it defines), in order; a module that does not
    import, or whose registration fails, is a one-line :class:`PluginError` and registers nothing."""
    for module in modules:
        if not isinstance(module, str) or not module.strip():
            raise PluginError(f"plug-in {module!r}: expected the name of an importable module")
        if module in _loaded:
            continue
        _loading.append([])
        try:
            importlib.import_module(module)
        except PluginError:
            _undo()
            raise
        except Exception as exc:  # ImportError, SyntaxError, whatever the module's top level raises
            _undo()
            reason = " ".join(str(exc).split()) or "(no message)"
            what = "cannot import it" if isinstance(exc, ImportError) else "importing it failed"
            raise PluginError(f"plug-in {module}: {what} ({type(exc).__name__}: {reason})"[:400]) from None
        _loading.pop()
        _loaded.append(module)


def _undo() -> None:
    for kind, name in _loading.pop():
        _unregister(kind, name)


def load_installed() -> None:
    """Load the modules that installed packages name in the entry-point group ``swarmsim.plugins``
    (once per process; an entry point ``name = "package.module"`` names a module)."""
    global _installed_done
    if _installed_done:
        return
    _installed_done = True
    for entry in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        package = getattr(entry.dist, "name", None) or "an installed package"
        try:
            load([entry.module])
        except PluginError as exc:
            raise PluginError(f"{exc} (entry point '{entry.name}' of {package}; uninstall it or fix it)") from None


def loaded() -> tuple[str, ...]:
    """The plug-in modules loaded in this process, in loading order (what a worker must load)."""
    return tuple(_loaded)


def describe(modules: Iterable[str]) -> list[dict[str, str | None]]:
    """Each module with the installed package it comes from and that package's version (None for a
    module not from an installed package), as a batch manifest records them."""
    modules = list(modules)
    owners = importlib.metadata.packages_distributions() if modules else {}
    out = []
    for module in modules:
        dists = owners.get(module.partition(".")[0], [])
        dist = dists[0] if dists else None
        try:
            version = importlib.metadata.version(dist) if dist else None
        except importlib.metadata.PackageNotFoundError:
            version = None
        out.append({"module": module, "distribution": dist, "version": version})
    return out


__all__ = [
    "ENTRY_POINT_GROUP", "Section", "describe", "load", "load_installed", "loaded", "register_dynamics",
    "register_layout", "register_loss_model", "register_planner", "register_section", "register_strategy",
]
