"""Value types passed between the perception steps and to the mission.

Frames and conventions: see :mod:`softdrone_core.frames`. Covariances are 6x6 in
GTSAM's tangent order (**rotation first**, ``[omega, v]``) for a right
perturbation ``T = T_hat * Exp(delta)``, as ``gtsam.Pose3``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from softdrone_core.camera import PinholeCamera
from softdrone_core.transforms import SE3


@dataclass(frozen=True)
class CameraFrame:
    """One camera frame as the estimator sees it.

    ``rgb``: uint8 (H, W, 3) or None (oracle without rendering); ``depth_m``:
    float (H, W) metres aligned to the colour image, NaN/0 invalid, or None;
    ``truth``: the true ``T_cam_object`` (only the oracle keypoint source reads it).
    """

    stamp_s: float
    camera: PinholeCamera
    rgb: np.ndarray | None = None
    depth_m: np.ndarray | None = None
    truth: SE3 | None = None


@dataclass(frozen=True)
class Keypoints:
    """Detections of one frame: ``uv_px`` (K, 2) NaN where missing, ``confidence`` (K,).

    ``depth_m`` (K,) is an optional per-keypoint depth measurement (the oracle's,
    when there is no depth image); ``is_outlier`` (K,) is known only to the oracle
    (for logging and tests, never read by the estimator).
    """

    uv_px: np.ndarray
    confidence: np.ndarray
    depth_m: np.ndarray | None = None
    is_outlier: np.ndarray | None = None

    def __post_init__(self) -> None:
        uv = np.asarray(self.uv_px, dtype=float).reshape(-1, 2)
        conf = np.asarray(self.confidence, dtype=float).reshape(-1)
        if len(conf) != len(uv):
            raise ValueError(f"confidence has {len(conf)} entries for {len(uv)} keypoints")
        object.__setattr__(self, "uv_px", uv)
        object.__setattr__(self, "confidence", conf)
        if self.depth_m is not None:
            d = np.asarray(self.depth_m, dtype=float).reshape(-1)
            if len(d) != len(uv):
                raise ValueError(f"depth_m has {len(d)} entries for {len(uv)} keypoints")
            object.__setattr__(self, "depth_m", d)

    @property
    def num_detected(self) -> int:
        return int(np.isfinite(self.uv_px).all(axis=1).sum())


@dataclass(frozen=True)
class TargetEstimate:
    """The smoothed target state at ``stamp_s``.

    ``v_world`` (m/s) is the velocity of the object origin in world axes;
    ``omega_world`` (rad/s) the angular velocity in world axes; ``covariance`` the
    6x6 pose covariance (rotation first, right perturbation as gtsam.Pose3);
    ``twist_covariance`` the 6x6 covariance of the body twist ``[omega_obj, v_obj]``.
    ``age_s`` is the time since the last accepted measurement; ``valid`` is False
    when the estimate is older than the configured limit (never steer on it then).
    """

    stamp_s: float
    T_world_object: SE3
    v_world: np.ndarray
    omega_world: np.ndarray
    covariance: np.ndarray
    twist_covariance: np.ndarray
    num_inliers: int
    valid: bool
    age_s: float

    @property
    def n_inliers(self) -> int:
        """Alias of ``num_inliers``."""
        return self.num_inliers


@dataclass(frozen=True)
class MeasurementRecord:
    """What one frame produced, for logs and plots (also when it was rejected).

    ``status`` is one of ``ok``, ``no_keypoints``, ``registration_invalid``,
    ``gated`` (the smoother's Mahalanobis gate rejected it), ``reset`` (accepted
    after the smoother re-initialised), ``stale`` (stamp not after the last one).
    """

    stamp_s: float
    status: str
    num_detected: int
    num_with_depth: int
    num_inliers: int
    T_cam_object: SE3 | None = None
    T_world_object: SE3 | None = None
    covariance: np.ndarray | None = None
    inlier_mask: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    mahalanobis_sq: float = float("nan")
    timings_ms: dict[str, float] = field(default_factory=dict)
