"""``homing``: a robot that has lost contact, but heard a neighbour in the last ``homing.memory``
steps, moves to the window area nearest the place where it last heard one (back towards
communication); any other robot moves at random, as RB. No GP is consulted."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from swarmsim.planners import Planner
from swarmsim.planners.base import pick_among
from swarmsim.plugins import Section, register_planner, register_section


class HomingKeys(Section):
    """The ``homing`` section of a scenario."""

    memory: int = Field(200, ge=1, le=1_000_000)


register_section("homing", HomingKeys)


@register_planner
class Homing(Planner):
    """Return to the last place a heartbeat arrived; explore at random otherwise."""

    name = "homing"
    label = "Homing"
    colour = "tab:purple"
    needs_rewards = False
    hears_links = True

    def setup(self, scenario, count):
        self.memory = scenario.homing.memory
        self.now = 0
        self.heard_at = np.full(count, -np.inf)  # the step of the last heartbeat received
        self.heard_where = np.zeros((count, 2))  # where the robot was then

    def on_links(self, t, senders, receivers, positions):  # every step, links or not
        self.now = t
        self.heard_at[receivers] = t
        self.heard_where[receivers] = positions[receivers]

    def plan(self, robots, here, rewards, valid, rng):
        u = rng.random(len(robots))  # one draw per planning robot, as every planner
        choice = pick_among(valid, u)
        silent = self.now - self.heard_at[robots]  # steps since the robot last heard anyone
        homing = np.flatnonzero((silent > 0) & (silent <= self.memory) & valid.any(axis=1))
        if len(homing):
            goal = self.heard_where[robots[homing]] - here[homing]  # (H, 2) offsets
            gaps = np.linalg.norm(self.window_geometry.centroids[None] - goal[:, None], axis=2)
            choice[homing] = np.where(valid[homing], gaps, np.inf).argmin(axis=1)
        return choice
