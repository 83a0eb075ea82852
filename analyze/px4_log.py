"""PX4 ULog specifics for the readers: the simulation truth in the estimator's frame, and the grasp event.

* **Simulation truth.** PX4's simulators log the true state (SIH, Gazebo; the logger adds these topics in
  SITL and with ``SYS_HITL``): ``vehicle_local_position_groundtruth`` (NED, relative to the simulator's
  origin ``SIH_LAT0/LON0/H0``), ``vehicle_attitude_groundtruth`` and ``vehicle_global_position_groundtruth``
  (lat, lon, alt). EKF2's ``vehicle_local_position`` is relative to its own origin (set at the first GPS
  fix, with its height on the ground not zero). Both topics log their reference (``ref_lat``, ``ref_lon``,
  ``ref_alt``), so the truth is moved into the EKF's local frame here: estimate - truth is then the
  estimator's error, and the truth can be compared with the setpoints (which PX4 gives in the EKF frame).
  The origins are a few metres apart at most, so a local tangent plane (PX4's own ``MapProjection`` is
  azimuthal equidistant) is exact to well under a millimetre.
* **Grasp event.** A gripper commanded through PX4 leaves a ``gripper`` message (``command`` =
  ``COMMAND_GRAB`` 0; PX4 ``Gripper.msg``) or a ``vehicle_command`` with ``MAV_CMD_DO_GRIPPER`` (211)
  and ``param2`` = ``GRIPPER_ACTION_GRAB`` (1). The first one *in the air* becomes a ``grasp_close``
  event: PX4 itself sends a grab at boot (seen in real SIH logs, 0.15 s after boot, before the log
  starts), so commands are counted only while ``vehicle_land_detected`` says airborne (else while
  ``vehicle_status`` says armed; else after the first arm command; else after the log start).
"""

from __future__ import annotations

import numpy as np

EARTH_RADIUS_M = 6371000.0  # PX4 CONSTANTS_RADIUS_OF_EARTH
GRIPPER_COMMAND_GRAB = 0  # PX4 msg/Gripper.msg COMMAND_GRAB
MAV_CMD_DO_GRIPPER = 211  # MAVLink common.xml
GRIPPER_ACTION_GRAB = 1  # MAVLink GRIPPER_ACTIONS

TRUTH_TOPICS = (
    "vehicle_local_position_groundtruth",
    "vehicle_attitude_groundtruth",
    "vehicle_global_position_groundtruth",
)
EVENT_TOPICS = ("gripper", "vehicle_command", "vehicle_land_detected", "vehicle_status")
ARMING_STATE_ARMED = 2  # PX4 vehicle_status.arming_state
MAV_CMD_COMPONENT_ARM_DISARM = 400


def _last_ref(d: dict | None) -> tuple[float, float, float] | None:
    """(ref_lat deg, ref_lon deg, ref_alt m) of a local-position dataset, its last valid one; None if absent."""
    if not d or not all(k in d for k in ("ref_lat", "ref_lon", "ref_alt")):
        return None
    lat, lon, alt = (np.asarray(d[k], dtype=float) for k in ("ref_lat", "ref_lon", "ref_alt"))
    ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt) & ((lat != 0.0) | (lon != 0.0))
    if "xy_global" in d:
        ok &= np.asarray(d["xy_global"]).astype(bool)
    if not ok.any():
        return None
    k = int(np.flatnonzero(ok)[-1])
    return float(lat[k]), float(lon[k]), float(alt[k])


def ned_of_lla(lat_deg, lon_deg, alt_m, ref: tuple[float, float, float]) -> np.ndarray:
    """(N, 3) NED positions (m) of geodetic points in the local tangent plane at ``ref`` (lat, lon, alt)."""
    lat0, lon0, alt0 = ref
    lat, lon, alt = (np.asarray(x, dtype=float).reshape(-1) for x in (lat_deg, lon_deg, alt_m))
    north = np.radians(lat - lat0) * EARTH_RADIUS_M
    east = np.radians(lon - lon0) * EARTH_RADIUS_M * np.cos(np.radians(lat0))
    return np.column_stack([north, east, -(alt - alt0)])


def truth_to_ekf_offset_ned(truth: dict | None, ekf: dict | None) -> np.ndarray | None:
    """What to add to the simulator's local NED truth to express it in EKF2's local frame (m), or None
    when either topic lacks its reference."""
    r_truth, r_ekf = _last_ref(truth), _last_ref(ekf)
    if r_truth is None or r_ekf is None:
        return None
    return ned_of_lla([r_truth[0]], [r_truth[1]], [r_truth[2]], r_ekf)[0]


def global_truth_ned(glob: dict | None, ekf: dict | None) -> np.ndarray | None:
    """``vehicle_global_position_groundtruth`` (lat, lon, alt) as NED in EKF2's local frame, or None."""
    r_ekf = _last_ref(ekf)
    if not glob or r_ekf is None or not all(k in glob for k in ("lat", "lon", "alt")):
        return None
    return ned_of_lla(glob["lat"], glob["lon"], glob["alt"], r_ekf)


def _has(d: dict | None, *fields: str) -> bool:
    return d is not None and len(d.get("timestamp", ())) > 0 and all(f in d for f in fields)


def _state_at(d: dict, field: str, t_us: np.ndarray) -> np.ndarray:
    """The last logged value of ``field`` at or before each ``t_us`` (the first one before it starts)."""
    ts = np.asarray(d["timestamp"], dtype=np.int64)
    k = np.clip(np.searchsorted(ts, t_us, side="right") - 1, 0, len(ts) - 1)
    return np.asarray(d[field])[k]


def in_the_air(data: dict, t_us: np.ndarray, start_us: int) -> tuple[np.ndarray, str]:
    """Which of the instants ``t_us`` are in flight, and by which evidence."""
    t_us = np.asarray(t_us, dtype=np.int64)
    land = data.get("vehicle_land_detected")
    if _has(land, "landed"):
        return ~_state_at(land, "landed", t_us).astype(bool), "vehicle_land_detected"
    status = data.get("vehicle_status")
    if _has(status, "arming_state"):
        return _state_at(status, "arming_state", t_us) == ARMING_STATE_ARMED, "vehicle_status (armed)"
    cmd = data.get("vehicle_command")
    if _has(cmd, "command", "param1"):
        arm = np.flatnonzero(
            (np.asarray(cmd["command"]) == MAV_CMD_COMPONENT_ARM_DISARM)
            & (np.asarray(cmd["param1"], dtype=float) == 1.0)
        )
        if len(arm):
            return t_us >= int(cmd["timestamp"][arm[0]]), "the first arm command"
    return t_us >= start_us, "the log start"


def _grab_commands(data: dict) -> list[tuple[int, str]]:
    """(timestamp us, source) of every gripper grab command in the ULog's datasets."""
    cands: list[tuple[int, str]] = []
    g = data.get("gripper")
    if _has(g, "command"):
        for k in np.flatnonzero(np.asarray(g["command"]) == GRIPPER_COMMAND_GRAB):
            cands.append((int(g["timestamp"][k]), "ULog gripper command (COMMAND_GRAB)"))
    c = data.get("vehicle_command")
    if _has(c, "command", "param2"):
        action = np.round(np.nan_to_num(np.asarray(c["param2"], dtype=float), nan=-1.0))
        for k in np.flatnonzero((np.asarray(c["command"]) == MAV_CMD_DO_GRIPPER) & (action == GRIPPER_ACTION_GRAB)):
            cands.append((int(c["timestamp"][k]), "ULog vehicle_command MAV_CMD_DO_GRIPPER (grab)"))
    return sorted(cands)


def grasp_event_time_us(data: dict, start_us: int = 0) -> tuple[int, str] | None:
    """(timestamp us, source) of the first gripper grab command in the air, or None."""
    cands = _grab_commands(data)
    if not cands:
        return None
    airborne, how = in_the_air(data, np.array([t for t, _ in cands]), start_us)
    ok = [c for c, a in zip(cands, airborne) if a]
    if not ok:
        return None
    ignored = len(cands) - len(ok)
    t, source = ok[0]
    return t, source + (f"; {ignored} on the ground ignored, by {how}" if ignored else "")


def grab_commands_on_the_ground(data: dict, start_us: int = 0) -> int:
    """How many gripper grab commands were sent on the ground (PX4 sends one at boot)."""
    cands = _grab_commands(data)
    if not cands:
        return 0
    return int(np.sum(~in_the_air(data, np.array([t for t, _ in cands]), start_us)[0]))


def roll_pitch_deg(q0, q1, q2, q3) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (deg) of PX4 attitude quaternions (w, x, y, z; FRD body in NED)."""
    roll = np.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2))
    return np.degrees(roll), np.degrees(np.arcsin(np.clip(2 * (q0 * q2 - q3 * q1), -1.0, 1.0)))


def tilt_estimate_error_deg(att: dict, att_truth: dict, keep: np.ndarray, below_hz: float = 0.5) -> dict:
    """EKF2's roll and pitch (``vehicle_attitude``) against a true attitude (SIH's ``vehicle_attitude_groundtruth``)
    over the samples of ``att`` where ``keep``: the std of each error (deg) and of its part below ``below_hz``
    (a zero-phase 2nd-order Butterworth), which a position loop feels as a slow lateral disturbance g * error.
    Empty when fewer than 200 samples are kept."""
    from scipy.signal import butter, filtfilt

    t = att["timestamp"].astype(float)
    keep = np.asarray(keep, dtype=bool)
    if keep.sum() < 200:
        return {}
    tg = att_truth["timestamp"].astype(float)
    r_e, p_e = roll_pitch_deg(*(att[f"q[{i}]"][keep] for i in range(4)))
    r_g, p_g = roll_pitch_deg(*(np.interp(t[keep], tg, att_truth[f"q[{i}]"]) for i in range(4)))
    fs = 1e6 / float(np.median(np.diff(t[keep])))
    b, a = butter(2, below_hz / (fs / 2))
    out = {}
    for name, err in (("roll", r_e - r_g), ("pitch", p_e - p_g)):
        out[f"ekf_{name}_err_deg_std"] = float(np.std(err))
        out[f"ekf_{name}_err_below_{below_hz:g}hz_deg_std"] = float(np.std(filtfilt(b, a, err - err.mean())))
    return out
