"""An example swarmsim plug-in: importing it registers its strategy, planner and sections."""

from swarmsim_example import homing, voter

__all__ = ["homing", "voter"]
