"""What the mission needs from a grasp planner (the seam to :mod:`fly.planner`).

The mission plans once, at the aligned start, and then samples the trajectory
every control tick with the current target state: a static target's state is
frozen at planning; a moving target's state is the tracker's prediction, and the
trajectory, planned in the target frame, follows it (issue 7's moving-frame
equations live in the planner).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from softdrone_core.errors import FlightError

from ..interfaces import Setpoint
from ..planner.types import FlatState, TargetState


class PlanningError(FlightError):
    """The planner refused the grasp (infeasible at this speed, bad input)."""


@runtime_checkable
class GraspTrajectory(Protocol):
    """A planned grasp on the flight clock: start ``t0_s``, grasp ``t_grasp_s``, end ``t_end_s``."""

    t0_s: float
    t_grasp_s: float
    t_end_s: float

    def setpoint(self, t_s: float, target: TargetState) -> Setpoint:
        """World setpoint at ``t_s`` for the target state ``target``."""

    def grasp_point_world(self, target: TargetState) -> np.ndarray:
        """The grasp point (world, m) for the target state ``target``."""


@runtime_checkable
class GraspPlanner(Protocol):
    def plan(self, t0_s: float, start: FlatState, target: TargetState, speed_m_s: float) -> GraspTrajectory:
        """Plan from ``start`` (world) through the grasp point of ``target`` at ``speed_m_s``
        along the grasp axis; raise :class:`PlanningError` when it cannot."""
