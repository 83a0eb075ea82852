"""The one place a setpoint is checked before it reaches the vehicle.

A setpoint that is not finite, leaves the geofence, asks for an absurd speed or
acceleration, or lies too far from the vehicle's estimate is *refused*: the
mission never sends it and aborts with the returned reason.
"""

from __future__ import annotations

import math

import numpy as np

from ..interfaces import Setpoint
from .config import GeofenceConfig


def outside_fence(p_world: np.ndarray, fence: GeofenceConfig) -> str | None:
    """Which geofence face ``p_world`` crosses (``"x > 8.0 m"``), or None when inside."""
    for i, axis in enumerate("xyz"):
        if p_world[i] < fence.min_m[i]:
            return f"{axis} = {p_world[i]:.2f} m < {fence.min_m[i]:.2f} m"
        if p_world[i] > fence.max_m[i]:
            return f"{axis} = {p_world[i]:.2f} m > {fence.max_m[i]:.2f} m"
    return None


def check_setpoint(sp: Setpoint, p_est_world: np.ndarray, fence: GeofenceConfig) -> str | None:
    """Why ``sp`` must not be sent (one line), or None when it is safe to send.

    ``p_est_world`` is the vehicle's current position estimate (world ENU, m).
    """
    if not sp.is_finite():
        return "setpoint not finite (NaN/inf)"
    face = outside_fence(sp.p_world, fence)
    if face is not None:
        return f"setpoint outside the geofence ({face})"
    speed = float(np.linalg.norm(sp.v_world))
    if speed > fence.max_speed_m_s:
        return f"setpoint speed {speed:.2f} m/s above the limit {fence.max_speed_m_s:.2f} m/s"
    accel = float(np.linalg.norm(sp.a_world))
    if accel > fence.max_accel_m_s2:
        return f"setpoint acceleration {accel:.2f} m/s^2 above the limit {fence.max_accel_m_s2:.2f} m/s^2"
    jump = float(np.linalg.norm(sp.p_world - np.asarray(p_est_world, dtype=float)))
    if not math.isfinite(jump) or jump > fence.max_setpoint_jump_m:
        return f"setpoint {jump:.2f} m from the vehicle estimate (limit {fence.max_setpoint_jump_m:.2f} m)"
    return None
