"""When the viewer's frames are due: at most ``fps`` a second on a fixed grid (no viser, no simulation).

The session asks :class:`Pacing` when to make a frame, when a frame carries the plot's
series, and when a batch of steps must stop for a frame (:data:`BATCH_SECONDS`); wall
time decides only that, never the run.
"""

from __future__ import annotations

import math

#: The least frame rate the arena keeps while steps allow it: a batch of *steps per frame*
#: stops early, after at least one step, when one more step (at the batch's mean step time)
#: would end it past :data:`BATCH_SECONDS` (the rest of 1 / MIN_FPS is the frame's own
#: time), so a large swarm is shown at 10 frames a second rather than every 5 slow steps.
MIN_FPS = 10.0
BATCH_SECONDS = 0.8 / MIN_FPS


class Pacing:
    """When frames are due: at most ``fps`` a second on a fixed grid, the plot's series at most every 0.2 s."""

    PLOT_INTERVAL = 0.2

    def __init__(self, fps: float):
        self.interval = 0.0 if math.isinf(fps) else 1.0 / float(fps)
        self.next_frame = -math.inf
        self.next_plot = -math.inf

    def frame_made(self, now: float) -> None:
        """A frame was made at ``now``: the next is due one interval after the last due time (or after now)."""
        due = self.next_frame
        self.next_frame = due + self.interval if now - due < self.interval else now + self.interval

    def plot_due(self, now: float, force: bool) -> bool:
        """Whether a frame made at ``now`` carries the plot's series (always when ``force``)."""
        if force or now >= self.next_plot:
            self.next_plot = now + self.PLOT_INTERVAL
            return True
        return False
