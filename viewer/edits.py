"""Scenario keys the viewer lets the user change, validated exactly as ``--set`` validates them.

No viser here. :data:`EDITABLE` lists the keys; :func:`editable_fields` describes
each from the scenario model itself (a ``Literal`` key or a registry, plug-ins' names included, is a choice, any
other key is text written as after ``--set KEY=``), and leaves out keys the model does
not have. :class:`ScenarioEdits` holds the pending values as ``KEY=VALUE`` strings and
validates them the way ``swarmsim run --set`` does: :func:`swarmsim.overrides.merge_overrides`
onto the loaded scenario, then :func:`swarmsim.scenario.scenario_from_dict`, and then against
what the viewer can draw and run (:func:`swarmsim.viewer.runspec.viewer_problem`: a scenario
``swarmsim run`` takes may still be too big to watch). Edits take effect on Reset; their
errors are reported per key, to be shown next to the control, and Reset refuses while one is.
"""

from __future__ import annotations

import re
import typing
from dataclasses import dataclass

from swarmsim.config import Scenario
from swarmsim.errors import ScenarioError
from swarmsim.layouts import LAYOUTS
from swarmsim.overrides import key_field, merge_overrides, override_text
from swarmsim.planners import PLANNERS
from swarmsim.scenario import scenario_from_dict
from swarmsim.strategies import STRATEGIES
from swarmsim.viewer.commands import CommandError, short
from swarmsim.viewer.runspec import viewer_problem

#: The keys the viewer can change (applied on Reset), with their labels in the panel.
EDITABLE: dict[str, str] = {
    "decision.strategy": "Strategy",
    "planner.movement": "Movement",
    "comms.layout": "Layout",
    "comms.denied_ratio": "r_c denied",
    "features.fill_ratio": "r_f feature 1",
    "swarm.count": "Robots",
    "radio.empty_observation": "Empty obs.",
    "planner.explore_reward": "E reward",
    "mfdm.vote": "MFDM vote",
}

_PART = re.compile(r"; (?=[a-z_]+(?:\.[a-z_]+)?: )")


@dataclass(frozen=True)
class EditableField:
    """One editable key: a choice among ``choices``, or free text when ``choices`` is None."""

    key: str
    label: str
    choices: tuple[str, ...] | None


def editable_fields() -> list[EditableField]:
    """The fields of :data:`EDITABLE` that the scenario model has, in order."""
    registries = {"decision.strategy": STRATEGIES, "planner.movement": PLANNERS, "comms.layout": LAYOUTS}
    fields = []
    for key, label in EDITABLE.items():
        field = key_field(key)
        if field is None:
            continue
        if key in registries:
            choices = tuple(sorted(registries[key]))
        elif typing.get_origin(field.annotation) is typing.Literal:
            choices = tuple(str(a) for a in typing.get_args(field.annotation))
        else:
            choices = None
        fields.append(EditableField(key, label, choices))
    return fields


def value_text(scenario: Scenario, key: str) -> str:
    """A key's value in ``scenario`` as it would be written after ``--set KEY=``."""
    section, name = key.split(".")
    return override_text(key, scenario.to_dict()[section][name]).partition("=")[2]


class ScenarioEdits:
    """Pending changes to a loaded scenario: ``--set`` strings, validated together."""

    def __init__(self, base: Scenario, source: str):
        self.base = base
        self.source = f"{source} (viewer)"
        self.fields = {f.key: f for f in editable_fields()}
        self.texts: dict[str, str] = {}  # key -> text after "KEY="
        self.errors: dict[str, str] = {}
        self.edited: Scenario | None = base  # the scenario the edits make, None while one is invalid

    def set(self, key: str, text) -> None:
        """Record ``KEY=text`` and validate every pending edit; errors land in :attr:`errors`."""
        field = self.fields.get(key) if isinstance(key, str) else None
        if field is None:
            raise CommandError(f"{key!r} is not an editable scenario key")
        if not isinstance(text, str):
            raise CommandError(f"{key}: expected text, got {type(text).__name__}", f"edit:{key}")
        if field.choices is not None:
            if text not in field.choices:
                raise CommandError(f"{key}: {text!r} is not one of {', '.join(field.choices)}", f"edit:{key}")
            text = override_text(key, text).partition("=")[2]
        self.texts[key] = text
        self.edited = self.validate(changed=key)

    def clear(self) -> None:
        """Forget every edit (the controls go back to the loaded scenario)."""
        self.texts.clear()
        self.errors.clear()
        self.edited = self.base

    def validate(self, changed: str | None = None) -> Scenario | None:
        """The edited scenario, or None with :attr:`errors` filled (key -> message).

        An error that names no editable key (a check across a section) goes to
        ``changed``, the key just edited.
        """
        self.errors = {}
        overrides = [f"{key}={text}" for key, text in self.texts.items()]
        try:
            edited = scenario_from_dict(merge_overrides(self.base.to_dict(), overrides), self.source)
        except ScenarioError as exc:
            self._assign(str(exc).removeprefix(f"{self.source}: "), changed)
            return None
        problem = viewer_problem(edited)  # valid for `swarmsim run`, but more than the viewer can show
        if problem is not None:
            self._assign(problem, changed)
            return None
        return edited

    def _assign(self, message: str, changed: str | None) -> None:
        for part in _PART.split(message):
            key = part.split(":", 1)[0].removeprefix("--set ").strip()
            if key not in self.fields:  # a section-wide check or another key: the control just changed
                same_section = [k for k in self.texts if k.split(".")[0] == key]
                key = changed if changed in self.texts and (not same_section or changed in same_section) else (
                    same_section[0] if same_section else next(iter(self.texts), None))
            if key is not None:
                self.errors[key] = short(f"{self.errors[key]}; {part}" if key in self.errors else part)

    def scenario(self) -> Scenario:
        """The edited scenario for a reset; :class:`CommandError` (at Reset) while an edit is invalid."""
        if self.edited is None:
            keys = ", ".join(EDITABLE[k] for k in sorted(self.errors))
            raise CommandError(f"not reset: fix {keys} first", "reset")
        return self.edited

    def sets(self) -> tuple[str, ...]:
        """The ``KEY=VALUE`` strings of the edits that change the loaded scenario (valid edits only)."""
        if self.edited is None:
            return ()
        return tuple(f"{k}={t}" for k, t in self.texts.items() if value_text(self.edited, k) != value_text(self.base, k))

    def pending(self, running: Scenario) -> list[str]:
        """The edited keys whose value differs from the ``running`` scenario's."""
        if self.edited is None:
            return sorted(self.texts)
        return [k for k in self.texts if value_text(self.edited, k) != value_text(running, k)]
