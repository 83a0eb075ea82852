"""Target-pose error at planning time: the smoothed target estimate against the target's ground truth.

Planning time = the ``plan`` mission event (the instant the grasp trajectory was
computed from the estimate). Translation error = estimate - truth in the grasp frame (m);
rotation error = geodesic angle of ``R_truth^T R_est`` (rad); yaw error = wrapped
difference of the headings about world z (rad). For a symmetric object (the med-kit and the box look the same
after half a turn, :mod:`softdrone_core.symmetry`) both are taken to the nearest equivalent of the truth: a
detector labels the canonical pose, and the grasp is the same in either.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softdrone_core.errors import AnalyzeInputError
from softdrone_core.frames import wrap_angle
from softdrone_core.objects import ObjectModel, builtin_object_names, load_object
from softdrone_core.symmetry import symmetric_rotation_error
from softdrone_core.transforms import rotation_angle

from .readers import TARGET_ESTIMATE, TARGET_GROUND_TRUTH, LogData
from .trajectory import Trajectory

PLAN_EVENT = "plan"


@dataclass(frozen=True)
class PoseErrorResult:
    t_plan_s: float
    translation_error_grasp_m: np.ndarray  # (3,) longitudinal, lateral, vertical
    rotation_error_rad: float
    yaw_error_rad: float

    @property
    def translation_error_norm_m(self) -> float:
        return float(np.linalg.norm(self.translation_error_grasp_m))

    def summary(self) -> dict:
        return {
            "t_plan_s": self.t_plan_s,
            "translation_error_m": dict(
                zip(("longitudinal", "lateral", "vertical"), map(float, self.translation_error_grasp_m))
            ),
            "translation_error_norm_m": self.translation_error_norm_m,
            "rotation_error_deg": float(np.degrees(self.rotation_error_rad)),
            "yaw_error_deg": float(np.degrees(self.yaw_error_rad)),
        }


def planning_time(log: LogData, given_s: float | None = None) -> float:
    if given_s is not None:
        return float(given_s)
    ev = next((e for e in log.events if e.name == PLAN_EVENT), None)
    if ev is None:
        raise AnalyzeInputError(f"{log.path}: no '{PLAN_EVENT}' event; give the planning time with --plan-time SECONDS")
    return float(ev.t_s)


def _pose_at(tr: Trajectory, t_s: float, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Pose at ``t_s``: interpolated inside the span; a static target logged once is held."""
    from scipy.spatial.transform import Rotation

    if len(tr) == 0:
        raise AnalyzeInputError(f"target pose: no {what}")
    if tr.t_s[0] <= t_s <= tr.t_s[-1]:
        p, q = tr.position_at(t_s), tr.quat_at(t_s)
    elif t_s > tr.t_s[-1] and (t_s - tr.t_s[-1]) < 0.5 or len(tr) == 1:
        k = int(np.argmin(np.abs(tr.t_s - t_s)))  # last sample held (a message stream ends slightly early)
        p, q = tr.positions_xyz[k], tr.orientations_quat_wxyz[k]
    else:
        raise AnalyzeInputError(
            f"target pose: no {what} at the planning time {t_s:.3f} s (it spans [{tr.t_s[0]:.3f}, {tr.t_s[-1]:.3f}] s)"
        )
    return p, Rotation.from_quat(np.asarray(q)[[1, 2, 3, 0]]).as_matrix()


def compute_pose_error(
    estimate: Trajectory,
    truth: Trajectory,
    t_plan_s: float,
    R_world_grasp: np.ndarray,
    object_model: ObjectModel | None = None,
) -> PoseErrorResult:
    """Errors at ``t_plan_s``; with ``object_model``, rotation and yaw up to its declared symmetries."""
    p_e, R_e = _pose_at(estimate, t_plan_s, "target estimate")
    p_t, R_t = _pose_at(truth, t_plan_s, "target ground truth")
    e = (p_e - p_t) @ R_world_grasp
    if object_model is not None and object_model.symmetries:
        rot, yaw = symmetric_rotation_error(object_model, R_e, R_t)
    else:
        rot = rotation_angle(R_t.T @ R_e)
        yaw = float(wrap_angle(np.arctan2(R_e[1, 0], R_e[0, 0]) - np.arctan2(R_t[1, 0], R_t[0, 0])))
    return PoseErrorResult(float(t_plan_s), e, float(rot), float(yaw))


def _flight_object(log: LogData) -> ObjectModel | None:
    """The built-in object the flight's metadata names (for its symmetries), else None."""
    name = str((log.metadata or {}).get("object") or "")
    return load_object(name) if name in builtin_object_names() else None


def pose_error_of_log(log: LogData, R_world_grasp: np.ndarray, t_plan_s: float | None = None) -> PoseErrorResult:
    return compute_pose_error(
        log.trajectory(TARGET_ESTIMATE),
        log.trajectory(TARGET_GROUND_TRUTH),
        planning_time(log, t_plan_s),
        R_world_grasp,
        _flight_object(log),
    )
