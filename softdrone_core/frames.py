"""Frame conventions, written down once.

* **world**: ENU (x east, y north, z up), origin at the take-off point (or the
  motion-capture origin). Gravity is ``-9.81`` along world z.
* **body**: FLU (x forward, y left, z up), origin at the vehicle's centre of mass.
* **camera**: optical (x right, y down, z forward along the optical axis).
* **object**: the object model's CAD frame (see :mod:`softdrone_core.objects`);
  z up when the object rests on a table.
* **board**: the checkerboard frame of OpenCV (origin at the first inner corner,
  x along the columns, y along the rows, z into the board).
* **grasp**: longitudinal (along the grasp axis, direction of flight), lateral
  (left of it), vertical (up) - the axes in which the paper reports errors.

NED (north, east, down) and FRD (forward, right, down) exist only inside the
PX4/MAVLink adapter; the conversions live here so that they are tested once.

Transforms are named ``T_a_b``: the pose of frame *b* expressed in frame *a*, so
``p_a = T_a_b @ p_b``. Points are named ``p_<frame>``.
"""

from __future__ import annotations

import numpy as np

GRAVITY_M_S2 = 9.81

# Rotation taking ENU vectors to NED vectors (and back: it is its own inverse).
R_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
# Rotation taking FLU vectors to FRD vectors (its own inverse).
R_FRD_FLU = np.diag([1.0, -1.0, -1.0])
# Rotation of the camera optical frame in a forward-looking camera body frame (FLU):
# optical z = body x, optical x = -body y, optical y = -body z.
R_FLU_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def enu_to_ned(v_enu: np.ndarray) -> np.ndarray:
    """Convert vectors (..., 3) from ENU to NED."""
    return np.asarray(v_enu, dtype=float) @ R_NED_ENU.T


def ned_to_enu(v_ned: np.ndarray) -> np.ndarray:
    """Convert vectors (..., 3) from NED to ENU."""
    return np.asarray(v_ned, dtype=float) @ R_NED_ENU.T


def R_enu_flu_to_ned_frd(R_enu_flu: np.ndarray) -> np.ndarray:
    """Attitude of a body in ENU/FLU -> the same attitude in NED/FRD."""
    return R_NED_ENU @ np.asarray(R_enu_flu, dtype=float) @ R_FRD_FLU


def R_ned_frd_to_enu_flu(R_ned_frd: np.ndarray) -> np.ndarray:
    """Attitude of a body in NED/FRD -> the same attitude in ENU/FLU."""
    return R_NED_ENU @ np.asarray(R_ned_frd, dtype=float) @ R_FRD_FLU


def yaw_enu_to_ned(yaw_enu_rad: float) -> float:
    """Heading about ENU z (0 = east, CCW) -> PX4 yaw about NED z (0 = north, CW)."""
    return float(np.arctan2(np.cos(yaw_enu_rad), np.sin(yaw_enu_rad)))


def yaw_ned_to_enu(yaw_ned_rad: float) -> float:
    """PX4 yaw (0 = north, CW) -> heading about ENU z (0 = east, CCW)."""
    return float(np.arctan2(np.cos(yaw_ned_rad), np.sin(yaw_ned_rad)))


def wrap_angle(a_rad):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a_rad) + np.pi) % (2.0 * np.pi) - np.pi
