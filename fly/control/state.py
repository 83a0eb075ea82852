"""Rigid-body state of the vehicle (true or estimated)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softdrone_core.transforms import SE3


@dataclass(frozen=True)
class RigidBodyState:
    """Position and velocity in world ENU, attitude ``R_world_body`` (body FLU), body rates (rad/s)."""

    p_world: np.ndarray
    v_world: np.ndarray
    R_world_body: np.ndarray
    omega_body: np.ndarray
    t_s: float = 0.0

    @property
    def T_world_body(self) -> SE3:
        return SE3(self.R_world_body, self.p_world)

    @property
    def yaw_rad(self) -> float:
        return float(np.arctan2(self.R_world_body[1, 0], self.R_world_body[0, 0]))

    @property
    def tilt_rad(self) -> float:
        """Angle between body z and world z."""
        return float(np.arccos(np.clip(self.R_world_body[2, 2], -1.0, 1.0)))
