"""What the session hands the display: the display settings and one frame (no viser).

A :class:`Frame` carries copies only (the core's read-only :class:`~swarmsim.Snapshot`
and new textures), so the display never reads simulation state.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from swarmsim.config import Scenario
from swarmsim.outcomes import Snapshot

#: Arena layers: key -> label shown in the layer selector.
LAYERS: dict[str, str] = {
    "features": "features",
    "quality": "true comm. quality",
    "gp_mean": "selected robot's GP mean",
    "gp_std": "selected robot's GP std",
}

MAX_STEPS_PER_FRAME = 1000


@dataclass
class Settings:
    """What the viewer shows and how fast it runs; owned by the session thread."""

    playing: bool = True
    steps_per_frame: int = 1  # the default pace: the default run lasts about a minute (docs/viewer.md)
    full_speed: bool = False
    robot: int = 0
    layer: str = "quality"  # the denied region first: what the paper is about (docs/viewer.md)
    links: bool = True
    gallery: bool = True
    page: int = 0  # the gallery page shown (swarmsim.viewer.gallery)


@dataclass(frozen=True)
class RunInfo:
    """The run a frame shows: its seed and, once finished, its outcome and hash."""

    seed_label: str
    command: str  # the `swarmsim run` command line of this run
    generation: int  # increases at every restart
    waiting: bool = False  # not started: no browser has connected yet
    finished: str = ""  # the outcome line, once the run is done
    trajectory_hash: str = ""  # once the run is done
    row_check: str = ""  # for a run opened from a results row: whether the hashes agree


@dataclass
class Frame:
    """Everything the display needs to draw one frame (arrays are copies or read-only)."""

    snapshot: Snapshot
    scenario: Scenario  # the run's (immutable) scenario
    settings: Settings
    run: RunInfo
    notes: dict[str, str]  # note place -> message shown there ("" clears it)
    layer_image: np.ndarray | None = None  # a new arena texture, when it changed
    tiles: dict[int, np.ndarray] = field(default_factory=dict)  # new gallery tiles
    history: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # t, fraction 1, fraction D
    restarted: bool = False  # first frame of a new run
    controls: dict[str, object] = field(default_factory=dict)  # control -> value the session set itself
