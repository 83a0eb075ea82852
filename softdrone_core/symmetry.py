"""Symmetric objects: keypoint labels and poses defined up to the object's symmetry.

A plain box (the med-kit, the cardboard box) looks the same after half a turn about its vertical axis:
keypoint ``bottom_front_left`` of one pose sits exactly where ``bottom_back_right`` of the turned pose
does. A detector trained with labels tied to the true pose must then guess which end it sees; the shipped
detector before this module put 37 % of its held-out keypoints more than 30 px off at the 912 px scale;
84 % of those sat on another keypoint of the object, most often (594 of 1,114) on the one the half turn
maps them to (``benchmarks/RESULTS.md``, issue 13).

So the labels follow the *canonical* equivalent pose: of the poses ``T S`` (S a declared symmetry, the
object's ``symmetry_yaw_deg``), the one that has the camera on the object's +x side, the front, where the
unpaired keypoints are (the med-kit's handle, the box's label): they keep their labels whenever the camera
can see them, and lose them only in views from behind, where their face is turned away. The flight resolves the
registration's pose to the equivalent nearest its running estimate, and every pose error is taken to the
nearest equivalent of the truth. For the grasp this loses nothing: the gripper's bounds depend only on the
footprint's extents, and the mission flies the grasp axis from whichever end the drone is on.

``perm[i] = j`` means ``S p_i = p_j``: under the turned pose ``T S``, channel i is where keypoint j of ``T``
is; ``-1`` marks an unpaired keypoint (the med-kit's handle), which has no label in a turned view.
"""

from __future__ import annotations

import math

import numpy as np

from .transforms import SE3, rotation_angle

PAIR_TOL_M = 1e-3  # keypoints this close after the turn are the same point (CAD coordinates are given to 1 mm)


def _rz(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def keypoint_permutation(points_m: np.ndarray, angle_rad: float, tol_m: float = PAIR_TOL_M) -> tuple[int, ...]:
    """``perm[i] = j`` with ``Rz(angle) p_i = p_j`` (within ``tol_m``), ``-1`` where no keypoint lands."""
    p = np.asarray(points_m, dtype=float).reshape(-1, 3)
    q = p @ _rz(angle_rad).T
    d = np.linalg.norm(q[:, None, :] - p[None, :, :], axis=-1)
    return tuple(int(np.argmin(row)) if float(np.min(row)) <= tol_m else -1 for row in d)


def symmetry_transforms(obj) -> list[SE3]:
    """The object-frame transforms S of the declared symmetries (identity first)."""
    return [SE3.identity()] + [SE3(_rz(a), np.zeros(3)) for a, _ in obj.symmetries]


def equivalent_poses(obj, T_x_object: SE3) -> list[SE3]:
    """``[T, T S_1, ...]``: every pose the object is indistinguishable in (``T`` first)."""
    return [T_x_object @ S for S in symmetry_transforms(obj)]


def canonical_choice(obj, T_cam_object: SE3) -> int:
    """Index into :func:`equivalent_poses` of the canonical pose: the camera nearest the object's +x axis."""
    c = T_cam_object.inverse().t  # camera in the object frame
    scores = [(S.R.T @ c)[0] for S in symmetry_transforms(obj)]
    return int(np.argmax(scores))


def relabel(obj, k: int, uv_px: np.ndarray, visibility: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Labels (K, 2) / (K,) of the true pose rewritten for equivalent pose ``k`` (0: unchanged)."""
    uv, vis = np.asarray(uv_px, dtype=float), np.asarray(visibility, dtype=int)
    if k == 0:
        return uv.copy(), vis.copy()
    perm = obj.symmetries[k - 1][1]
    out_uv, out_vis = np.full_like(uv, np.nan), np.zeros_like(vis)
    for i, j in enumerate(perm):
        if j >= 0:
            out_uv[i], out_vis[i] = uv[j], vis[j]
    return out_uv, out_vis


def canonical_annotation(obj, ann: dict) -> dict:
    """A COCO keypoint annotation of ``obj`` with its labels and ``T_cam_object`` in the canonical pose.

    Adds ``symmetry_yaw_deg`` (the half turn applied, 0 when none), so the true pose stays recoverable and an
    annotation is never turned twice. Unchanged when the object declares no symmetry, when the annotation has
    no ``T_cam_object`` (nothing says which end the camera saw) or when it is canonical already.
    """
    if not obj.symmetries or "symmetry_yaw_deg" in ann or ann.get("T_cam_object") is None:
        return ann
    T = SE3.from_matrix(np.asarray(ann["T_cam_object"], dtype=float))
    k = canonical_choice(obj, T)
    if k == 0:
        return dict(ann, symmetry_yaw_deg=0.0)
    kps = np.asarray(ann["keypoints"], dtype=float).reshape(-1, 3)
    uv, vis = relabel(obj, k, kps[:, :2], kps[:, 2].astype(int))
    flat = np.column_stack([np.where(vis[:, None] > 0, uv, 0.0), vis]).reshape(-1)
    T_new = equivalent_poses(obj, T)[k]
    return dict(
        ann,
        keypoints=[float(x) if (i % 3) != 2 else int(x) for i, x in enumerate(flat)],
        num_keypoints=int((vis > 0).sum()),
        T_cam_object=np.round(T_new.matrix(), 8).tolist(),
        symmetry_yaw_deg=round(math.degrees(obj.symmetries[k - 1][0]), 6),
    )


def nearest_equivalent(obj, T: SE3, T_ref: SE3) -> tuple[SE3, int]:
    """(the equivalent of ``T`` whose rotation is nearest ``T_ref``'s, its index in :func:`equivalent_poses`)."""
    poses = equivalent_poses(obj, T)
    k = int(np.argmin([rotation_angle(T_ref.R.T @ P.R) for P in poses]))
    return poses[k], k


def symmetric_rotation_error(obj, R_est: np.ndarray, R_true: np.ndarray) -> tuple[float, float]:
    """(geodesic rotation error, wrapped yaw error) in rad of ``R_est`` to the nearest equivalent of ``R_true``."""
    best = None
    for S in symmetry_transforms(obj):
        R = R_true @ S.R
        rot = rotation_angle(R.T @ R_est)
        if best is None or rot < best[0]:
            dyaw = math.atan2(R_est[1, 0], R_est[0, 0]) - math.atan2(R[1, 0], R[0, 0])
            best = (rot, math.atan2(math.sin(dyaw), math.cos(dyaw)))
    assert best is not None
    return best


__all__ = [
    "applied_turn",
    "canonical_annotation",
    "canonical_choice",
    "equivalent_poses",
    "keypoint_permutation",
    "nearest_equivalent",
    "relabel",
    "symmetric_rotation_error",
    "symmetry_transforms",
]


def applied_turn(obj, ann: dict) -> int:
    """Index into :func:`equivalent_poses` of the turn ``canonical_annotation`` applied to ``ann`` (0: none)."""
    deg = float(ann.get("symmetry_yaw_deg") or 0.0)
    if deg == 0.0:
        return 0
    for k, (angle, _) in enumerate(obj.symmetries, start=1):
        if abs(math.degrees(angle) - deg) < 1e-6:
            return k
    raise ValueError(f"annotation turned by {deg} deg, which is not a symmetry of '{obj.name}'")
