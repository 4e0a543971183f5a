"""The typed, frozen model of every parameter of docs/model.md, and its checks across keys.

A :class:`Scenario` holds one section object per docs/model.md section, each key with a default, so ``Scenario()``
is the default scenario. Single keys are checked by their fields and validators; :func:`check_patches` and
:func:`check_dynamics` check keys that depend on others, with messages that name the key (``SECTION.NAME: reason``).

Names that pick an extension (a strategy, a planner, a layout, a loss model, a dynamics kind) are checked against
their registries, which import nothing of this module, when a scenario is validated (not when this module is
imported), so that a name a plug-in registers later is accepted (:mod:`swarmsim.plugins`). A plug-in's own section
(:data:`SECTIONS`) is validated with the scenario, as strictly as a built-in one, and read as ``scenario.NAME``; the
``plugins`` key lists the plug-in modules a scenario needs (the loader imports them). Reading YAML, ``--set`` and
the one-line error messages live in :mod:`swarmsim.scenario`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from swarmsim.dynamics import DYNAMICS
from swarmsim.layouts import LAYOUTS
from swarmsim.loss_models import LOSS_MODELS
from swarmsim.planners import PLANNERS
from swarmsim.registry import check_choice, check_registered
from swarmsim.strategies import STRATEGIES

# Strict: YAML `true` is not a number and "5" is not 5; an int is still accepted for a float.
_STRICT = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class Section(BaseModel):
    """Base of every scenario section, built-in or a plug-in's: strict, frozen, no unknown keys."""

    model_config = _STRICT


class ArenaConfig(Section):
    """The square arena, ``size x size`` units, one grid cell per unit."""

    size: int = Field(64, ge=4, le=4096)


class SwarmConfig(Section):
    """The robots as a group: how many, and how they start."""

    count: int = Field(36, ge=1, le=20000)
    initial_belief: Literal["random", "balanced"] = "random"
    initial_phase: Literal["random", "zero"] = "random"


class RobotConfig(Section):
    """One robot's body and motion."""

    radius: float = Field(0.5, gt=0, le=10)
    max_speed: float = Field(0.5, gt=0, le=10)
    arrive_tolerance: float = Field(0.5, gt=0, le=100)
    avoid_distance: float = Field(1.5, ge=0, le=100)
    # "auto": the fewest sub-steps that move a closing pair at most the collision slop each (20 by default)
    substeps: Literal["auto"] | int = "auto"

    @field_validator("substeps")
    @classmethod
    def _substeps_range(cls, value):
        if value != "auto" and not 1 <= value <= 1000:
            raise ValueError(f"must be 'auto' or an integer in 1..1000, got {value}")
        return value


class RadioConfig(Section):
    """Heartbeats and acknowledgements within a fixed range."""

    range: float = Field(5.0, gt=0, le=1000)
    loss_model: str = "sender"
    # What a robot records in a step in which it heard nobody and nobody answered it:
    # "zero" stores obs_c = 0 (its broadcast went unanswered); "skip" stores nothing.
    empty_observation: Literal["zero", "skip"] = "zero"

    @field_validator("loss_model", mode="before")
    @classmethod
    def _known_loss_model(cls, value: Any) -> str:
        return check_choice(value, LOSS_MODELS)


class FeaturesConfig(Section):
    """The floor features the swarm must judge."""

    fill_ratio: float = Field(0.65, ge=0, le=1)


class CommsConfig(Section):
    """The communication-quality map q_c."""

    denied_ratio: float = Field(0.5, ge=0, le=1)
    layout: str = "continuous"
    patch_size: int = Field(4, ge=1, le=4096)
    patch_shape: Literal["square", "disc"] = "square"
    edge_quality: float = Field(0.3, ge=0, le=1)
    falloff: float = Field(8.0, gt=0, le=10000)
    map_file: str | None = None

    @field_validator("layout", mode="before")
    @classmethod
    def _known_layout(cls, value: Any) -> str:
        return check_choice(value, LAYOUTS)

    @model_validator(mode="before")
    @classmethod
    def _uniform_has_no_denied_cells(cls, data: Any) -> Any:
        layout = data.get("layout") if isinstance(data, Mapping) else None
        if isinstance(layout, str) and layout in LAYOUTS and not LAYOUTS[layout].denies:
            data = dict(data)
            ratio = data.get("denied_ratio", 0)
            if not isinstance(ratio, bool) and isinstance(ratio, int | float) and ratio != 0:
                raise ValueError(f"layout '{layout}' has no denied cells; denied_ratio must be 0 or unset")
            data["denied_ratio"] = 0.0 if ratio in (0, None) else ratio
        return data


class DecisionConfig(Section):
    """The exploration/dissemination loop and the decision strategy."""

    strategy: str = "dc"
    explore_steps: int = Field(60, ge=1, le=1_000_000)
    disseminate_steps: int = Field(120, ge=1, le=1_000_000)

    @field_validator("strategy")
    @classmethod
    def _known_strategy(cls, value: str) -> str:
        return check_registered(value, STRATEGIES, "strategy")


class DmmdConfig(Section):
    """DMMD's majority rule."""

    tie: Literal["keep", "one"] = "keep"


class MfdmConfig(Section):
    """MFDM's concentration, contact memory and lock-in."""

    memory: int = Field(180, ge=0, le=1_000_000)
    lock_steps: int = Field(30, ge=1, le=1_000_000)
    lock_threshold: float = Field(0.1, gt=0, lt=0.5)
    concentration_init: float = Field(0.5, ge=0, le=1)
    concentration_rate: float = Field(0.1, gt=0, le=1)
    # What an MFDM heartbeat carries and what the robot itself votes with at the end of D:
    # "estimate" = the feature its cumulative estimate favours; "belief" = its belief.
    vote: Literal["estimate", "belief"] = "estimate"


class GpConfig(Section):
    """Each robot's Gaussian-process map of communication quality."""

    capacity: int = Field(100, ge=1, le=2000)
    nu: Literal[0.5, 1.5, 2.5] = 1.5
    length_scale: float = Field(4.0, gt=0, le=1e6)
    variance: float = Field(1.0, gt=0, le=1e6)
    noise: float = Field(1e-4, gt=0, le=1e3)
    backend: Literal["batched", "sklearn"] = "batched"
    # Forgetting, off by default: an observation older than max_age steps is replaced first
    # and left out of every fit; time_scale multiplies the kernel by exp(-|t - t'| / time_scale).
    max_age: int | None = Field(None, ge=1, le=100_000_000)
    time_scale: float | None = Field(None, gt=0, le=1e9)


class DynamicsConfig(Section):
    """How the communication map changes during a run (docs/model.md, "Dynamic maps")."""

    kind: str = "static"
    velocity: tuple[float, float] = (0.01, 0.0)  # drift: cells per step along x and y
    edges: Literal["wrap", "reflect"] = "wrap"  # drift: what the walls do to the region
    ratio_min: float = Field(0.25, ge=0, le=1)  # grow: the denied ratio's lower bound
    ratio_max: float = Field(0.75, ge=0, le=1)  # grow: its upper bound
    period: int = Field(6000, ge=1, le=100_000_000)  # grow: steps of one min -> max -> min cycle
    every: int = Field(1000, ge=1, le=100_000_000)  # redraw: steps between fresh maps
    update_every: int = Field(1, ge=1, le=100_000_000)  # drift, grow: steps between map updates
    schedule: tuple[tuple[int, str], ...] = ()  # schedule: [step, map_file] pairs

    @field_validator("kind", mode="before")
    @classmethod
    def _known_kind(cls, value: Any) -> str:
        return check_choice(value, DYNAMICS)

    @field_validator("velocity", mode="before")
    @classmethod
    def _velocity_pair(cls, value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) == 2:
            return tuple(value)
        raise ValueError(f"expected [vx, vy] (cells per step), got {value!r}")

    @field_validator("velocity")
    @classmethod
    def _at_most_one_cell(cls, value: tuple[float, float]) -> tuple[float, float]:
        if max(abs(value[0]), abs(value[1])) > 1:
            raise ValueError(f"at most one cell per step along each axis, got {list(value)}")
        return value

    @field_validator("schedule", mode="before")
    @classmethod
    def _schedule_pairs(cls, value: Any) -> Any:
        if not isinstance(value, list | tuple):
            raise ValueError(f"expected a list of [step, map_file] pairs, got {value!r}")
        pairs, last = [], 0
        for k, pair in enumerate(value):
            if not (isinstance(pair, list | tuple) and len(pair) == 2):
                raise ValueError(f"entry {k}: expected [step, map_file], got {pair!r}")
            step, name = pair
            if isinstance(step, bool) or not isinstance(step, int) or step < 1:
                raise ValueError(f"entry {k}: the step must be an integer >= 1, got {step!r}")
            if step <= last:
                raise ValueError(f"entry {k}: steps must increase strictly, got {step} after {last}")
            if not isinstance(name, str) or not name.strip():
                raise ValueError(f"entry {k}: expected the path of a map file, got {name!r}")
            pairs.append((step, name))
            last = step
        return tuple(pairs)


class PlannerConfig(Section):
    """Where a robot moves next: the window, its areas and the choice rule."""

    movement: str = "rb"
    window: float = Field(10.0, gt=0, le=10000)
    areas: int = Field(9, ge=1, le=10000)
    samples: int = Field(4, ge=1, le=64)
    include_centre: bool = False
    explore_reward: Literal["uncertainty", "certainty"] = "uncertainty"
    replan_after: int = Field(40, ge=1, le=1_000_000)

    @field_validator("movement")
    @classmethod
    def _known_planner(cls, value: str) -> str:
        return check_registered(value, PLANNERS, "movement")

    @field_validator("areas")
    @classmethod
    def _square_number(cls, value: int) -> int:
        side = math.isqrt(value)
        if side * side != value:
            raise ValueError(f"must be a square number (1, 4, 9, 16, ...), got {value}")
        return value


class RunConfig(Section):
    """How long a run lasts, how it is seeded, and how often and on how many robots it samples the map error."""

    max_steps: int = Field(9000, ge=1, le=100_000_000)
    stop_at_consensus: bool = True
    seed: int = Field(0, ge=0, le=2**63 - 1)
    map_error_every: int = Field(10, ge=0, le=100_000_000)  # steps between samples; 0: never (docs/model.md)
    map_error_robots: int = Field(36, ge=1, le=100_000_000)  # at most this many robots per sample, evenly spread


#: Keys to_dict lists only off their defaults: added after stored scenarios (results, run caches) lacked them.
LISTED_WHEN_SET = ("run.map_error_every", "run.map_error_robots")


class Scenario(Section):
    """A complete, validated, immutable scenario. ``Scenario()`` is the default scenario."""

    arena: ArenaConfig = ArenaConfig()
    swarm: SwarmConfig = SwarmConfig()
    robot: RobotConfig = RobotConfig()
    radio: RadioConfig = RadioConfig()
    features: FeaturesConfig = FeaturesConfig()
    comms: CommsConfig = CommsConfig()
    decision: DecisionConfig = DecisionConfig()
    dmmd: DmmdConfig = DmmdConfig()
    mfdm: MfdmConfig = MfdmConfig()
    gp: GpConfig = GpConfig()
    planner: PlannerConfig = PlannerConfig()
    dynamics: DynamicsConfig = DynamicsConfig()
    run: RunConfig = RunConfig()

    @model_validator(mode="after")
    def _robots_fit(self) -> Scenario:
        size, r, n = self.arena.size, self.robot.radius, self.swarm.count
        if 2 * r >= size:
            raise ValueError(f"robot.radius: {r} does not fit in a {size}x{size} arena")
        covered = n * math.pi * r * r / ((size - 2 * r) ** 2)
        if covered > 0.35:
            raise ValueError(f"swarm.count: {n} robots of radius {r} do not fit in a {size}x{size} arena "
                             f"(they would cover {covered:.0%} of it; at most 35% is allowed)")
        return self

    @model_validator(mode="after")
    def _patches_fit(self) -> Scenario:
        check_patches(self)
        return self

    @model_validator(mode="after")
    def _dynamics_fit(self) -> Scenario:
        check_dynamics(self)
        return self

    # The plug-ins' part: the modules of the ``plugins`` key and every registered plug-in
    # section (defaults included), outside the fields so that a built-in scenario is unchanged.
    _plugins: tuple[str, ...] = PrivateAttr(default=())
    _sections: dict[str, Section] = PrivateAttr(default_factory=dict)

    @model_validator(mode="wrap")
    @classmethod
    def _plugin_parts(cls, data: Any, handler) -> Scenario:
        if not isinstance(data, Mapping) or not (set(data) & {"plugins", *SECTIONS}) and not SECTIONS:
            return handler(data)
        errors: list[InitErrorDetails] = []
        plugins = data.get("plugins", ())
        if not (isinstance(plugins, list | tuple) and all(isinstance(m, str) and m.strip() for m in plugins)):
            errors.append(_error(("plugins",), plugins, "value_error",
                                 f"expected a list of module names, got {plugins!r}"[:200]))
            plugins = ()
        sections = {}
        for name, model in SECTIONS.items():
            try:
                sections[name] = model.model_validate(data.get(name, {}))
            except ValidationError as exc:
                errors += [_error((name, *e["loc"]), e.get("input"), e["type"], e["msg"]) for e in exc.errors()]
        try:
            scenario = handler({k: v for k, v in data.items() if k != "plugins" and k not in SECTIONS})
        except ValidationError as exc:
            if not errors:
                raise
            errors = [_error(tuple(e["loc"]), e.get("input"), e["type"], e["msg"]) for e in exc.errors()] + errors
        if errors:
            raise ValidationError.from_exception_data(cls.__name__, errors)
        scenario._plugins, scenario._sections = tuple(plugins), sections
        return scenario

    def __getattr__(self, name: str) -> Any:
        # A plug-in's section reads like a built-in one (scenario.NAME), with its defaults
        # in a scenario made before the plug-in registered it.
        if not name.startswith("_"):
            sections = self.__pydantic_private__ or {}
            if name in sections.get("_sections", {}):
                return sections["_sections"][name]
            if name in SECTIONS:
                return SECTIONS[name]()
        return super().__getattr__(name)

    @property
    def plugins(self) -> tuple[str, ...]:
        """The plug-in modules the scenario's ``plugins`` key names (the loader imports them)."""
        return self._plugins

    def to_dict(self) -> dict[str, Any]:
        """The scenario as a plain nested dict (every key, defaults included, but those of
        :data:`LISTED_WHEN_SET`; plug-in sections and the ``plugins`` key only where there are some)."""
        out = self.model_dump(mode="json")
        for section, name in (key.split(".") for key in LISTED_WHEN_SET):
            if out[section][name] == type(getattr(self, section)).model_fields[name].default:
                del out[section][name]
        if self._plugins:
            out["plugins"] = list(self._plugins)
        for name in SECTIONS:
            out[name] = getattr(self, name).model_dump(mode="json")
        return out


#: The plug-ins' scenario sections by name (:func:`swarmsim.plugins.register_section` fills it).
SECTIONS: dict[str, type[Section]] = {}


def section_models() -> dict[str, type[BaseModel]]:
    """Every section a scenario may have, built-in and registered, with its model."""
    return {**{name: field.annotation for name, field in Scenario.model_fields.items()}, **SECTIONS}


def _error(loc: tuple, value: Any, kind: str, message: str) -> InitErrorDetails:
    """One error of a section validated apart, as the scenario's own (same type, message and key)."""
    return InitErrorDetails(type=PydanticCustomError(kind, "{message}", {"message": message}), loc=loc, input=value)


def check_patches(scenario: Scenario) -> None:
    """A generated layout's own checks (:meth:`swarmsim.layouts.base.Layout.check`); none for a map file."""
    if not scenario.comms.map_file:
        LAYOUTS[scenario.comms.layout].check(scenario.comms, scenario.arena.size)


def check_dynamics(scenario: Scenario) -> None:
    """The ``dynamics`` checks that need other keys (:meth:`swarmsim.dynamics.base.MapDynamics.check`), by key."""
    dyn, defaults = scenario.dynamics, DynamicsConfig()
    kind = DYNAMICS[dyn.kind]
    for key in DynamicsConfig.model_fields:
        # A key at its default is harmless, and must be: a resolved scenario (to_dict) lists every key.
        if key != "kind" and key not in kind.keys and getattr(dyn, key) != getattr(defaults, key):
            users = [name for name, other in DYNAMICS.items() if key in other.keys]
            raise ValueError(f"dynamics.{key}: not used by kind '{dyn.kind}' (only by {', '.join(users)})")
    kind.check(scenario)
