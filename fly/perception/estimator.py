"""``TargetEstimator``: camera frames + odometry -> smoothed target estimate.

One frame goes through: keypoint source (trained model or oracle) -> back-projection
with the aligned depth (or the source's per-keypoint depth) -> robust registration
to the CAD keypoints -> ``T_world_object = T_world_body T_body_camera T_camera_object``
with the covariance propagated -> fixed-lag smoother. It implements
:class:`fly.interfaces.TargetTracker` (``update``/``predict``); every frame also
leaves a :class:`~fly.perception.types.MeasurementRecord` in :attr:`last_record`.
"""

from __future__ import annotations

import collections
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from softdrone_core.objects import ObjectModel, load_object
from softdrone_core.symmetry import nearest_equivalent, symmetry_transforms
from softdrone_core.transforms import SE3

from .backproject import backproject_keypoints
from .global_pose import world_object_pose
from .keypoint_error import REFERENCE_WIDTH_PX
from .keypoint_sources import KeypointSource, ModelSource, ModelSourceConfig, OracleConfig, OracleKeypointSource
from .registration import RegistrationConfig, register
from .smoother import SmootherConfig, TargetSmoother
from .types import CameraFrame, Keypoints, MeasurementRecord, TargetEstimate


@dataclass(frozen=True)
class EstimatorConfig:
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    smoother: SmootherConfig = field(default_factory=SmootherConfig)
    depth_window_px: int = 2  # median over a 5x5 window: RealSense holes and edge pixels
    depth_foreground_gap_m: float | None = 0.02  # median of the nearest depth cluster (None: whole window)
    use_depth_image: bool = True  # False: use the source's per-keypoint depths even when an image exists
    # depth-image noise, sigma_z = k z^2 (active stereo: z^2 * subpixel / (f * baseline); RealSense D455 ~2 mm at
    # 1 m, the renderer's DepthNoise): points read from a depth image get per-point registration bounds
    # c_i = max(c, n_sigma * sigma_z(z_i)) and sigmas max(point_sigma, sigma_z(z_i)). None: the fixed c for all.
    depth_sigma_k_per_m: float | None = 0.002
    depth_bound_sigmas: float = 3.0  # c_i = 3 sigma (c = 10 mm is ~3.3x the 3 mm point sigma, paper)
    # the keypoint source's pixel error (1 sigma per image axis, px at the paper's 912 px width): a pixel error
    # moves a back-projected point sideways by z sigma_px / f, which the 10 mm bound (set for the paper's detector)
    # does not cover at our detector's errors; every point with a depth then gets sigma_xy in its bound (with the
    # depth term for points from a depth image). None: off (the fixed bound and the depth term only)
    keypoint_sigma_px_at_912: float | None = None
    # with the pixel term in the bounds (keypoint_sigma_px_at_912 set), a registered pose needs at least this share
    # of the detected keypoints among its inliers (those without a depth count against it): the widened bounds make
    # a chance consensus of three or four points easy. Ours, measured on flights on the shipped detector
    # (2026-12-17, 672 registrations): with 3 or 4 inliers of 10 the pose was 80-94 cm off in the median (the
    # keypoints on the table beside a 16 cm box seen from 3.6 m, bounds ~10 cm), with 5 of 10 8 cm, with 6 or
    # more 4-12 cm. With the paper's 10 mm bound four exact keypoints of ten are a good pose (a rendered bag's first
    # frame, 2 cm), so the fixed bound keeps min_inliers alone. 0: off
    min_inlier_share: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_inlier_share < 1.0:
            raise ValueError(f"min_inlier_share must be in [0, 1), got {self.min_inlier_share}")
        if self.keypoint_sigma_px_at_912 is not None and not self.keypoint_sigma_px_at_912 > 0:
            raise ValueError(f"keypoint_sigma_px_at_912 must be > 0 (or None), got {self.keypoint_sigma_px_at_912}")
        if self.depth_sigma_k_per_m is not None and not self.depth_sigma_k_per_m > 0:
            raise ValueError(f"depth_sigma_k_per_m must be > 0 (or None), got {self.depth_sigma_k_per_m}")
        if not self.depth_bound_sigmas > 0:
            raise ValueError(f"depth_bound_sigmas must be > 0, got {self.depth_bound_sigmas}")


def depth_noise_bounds(
    z_m: np.ndarray,
    registration: RegistrationConfig,
    sigma_k_per_m: float,
    n_sigma: float,
    pixel_sigma_rad: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-point registration bounds and sigmas (m) for points at optical depth ``z_m`` (K,).

    ``sigma_z = k z^2`` (a depth image's; k = 0 for depths the keypoint source gives), and with
    ``pixel_sigma_rad`` (the keypoint's pixel error over the focal length) the sideways error
    ``sigma_xy = z pixel_sigma_rad`` joins it, ``s = sqrt(sigma_z^2 + sigma_xy^2)``; bound ``max(c, n_sigma s)``,
    sigma ``max(point_sigma, s)``: never tighter than the fixed ones (keypoint and model errors stay), wider where
    the sensor or the detector is noisier (TEASER's per-point beta_i).
    """
    z = np.asarray(z_m, dtype=float)
    s = sigma_k_per_m * z**2
    if pixel_sigma_rad is not None:
        s = np.hypot(s, pixel_sigma_rad * z)
    return (np.maximum(registration.noise_bound_m, n_sigma * s), np.maximum(registration.point_sigma_m, s))


class TargetEstimator:
    """Turns (colour, depth, stamp, ``T_world_body``) into target estimates in world ENU.

    ``T_body_camera`` is the camera mount (body FLU -> optical); for a hand-held or
    fixed camera whose pose is given directly, pass the camera pose as
    ``T_world_body`` and the identity here. ``cov_world_body`` (6x6, rotation
    first) is the odometry's pose covariance, None for exact odometry.
    """

    def __init__(
        self,
        object_model: ObjectModel,
        source: KeypointSource,
        T_body_camera: SE3 | None = None,
        config: EstimatorConfig | None = None,
        cov_world_body: np.ndarray | None = None,
    ):
        self.object_model = object_model
        self.source = source
        self.T_body_camera = T_body_camera if T_body_camera is not None else SE3.identity()
        self.config = config or EstimatorConfig()
        self.cov_world_body = cov_world_body
        self.smoother = TargetSmoother(self.config.smoother)
        self.last_record: MeasurementRecord | None = None
        self.last_keypoints: Keypoints | None = None
        self.status_counts: collections.Counter[str] = collections.Counter()  # frames per final status
        self.no_consensus = 0  # of the registration_invalid ones: refused by min_inlier_share

    def status_summary(self) -> dict:
        """Frames seen and their final statuses (``MeasurementRecord.status``), for the flight log: why a flight
        lost its target is read from these (e.g. most frames refused for want of a consensus)."""
        return {
            "frames": int(sum(self.status_counts.values())),
            "statuses": {k: int(v) for k, v in sorted(self.status_counts.items())},
            "no_consensus": int(self.no_consensus),
        }

    def measure(self, frame: CameraFrame, T_world_body: SE3) -> MeasurementRecord:
        """Keypoints -> 3D -> registration -> world pose for one frame (no smoothing)."""
        cfg = self.config
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        T_world_camera = T_world_body @ self.T_body_camera
        kp = self.source.detect(frame, T_world_camera=T_world_camera)
        self.last_keypoints = kp
        t1 = time.perf_counter()
        timings["keypoints_ms"] = 1e3 * (t1 - t0)
        depth_image = frame.depth_m if cfg.use_depth_image else None
        if depth_image is None and kp.depth_m is None:
            points = np.full((len(kp.uv_px), 3), np.nan)
        else:
            points = backproject_keypoints(
                frame.camera,
                kp.uv_px,
                depth_image_m=depth_image,
                depth_m=kp.depth_m,
                window_px=cfg.depth_window_px,
                foreground_gap_m=cfg.depth_foreground_gap_m,
            )
        n_det = kp.num_detected
        n_depth = int(np.isfinite(points).all(axis=1).sum())
        if n_det == 0:
            return MeasurementRecord(frame.stamp_s, "no_keypoints", 0, 0, 0, timings_ms=timings)
        bounds = sigmas = None
        pixel_sigma_rad = None
        if cfg.keypoint_sigma_px_at_912 is not None:  # px at 912 -> this camera's px -> rad
            pixel_sigma_rad = cfg.keypoint_sigma_px_at_912 * frame.camera.width / REFERENCE_WIDTH_PX / frame.camera.fx
        # the depth term is the depth image's; the pixel term applies wherever the depth came from (a source's own
        # depths, e.g. the simulator's oracle: without it the oracle's detector-sized pixel errors failed the
        # 10 mm bound and three frames in four were "registration_invalid")
        depth_k = cfg.depth_sigma_k_per_m if depth_image is not None else None
        if depth_k is not None or pixel_sigma_rad is not None:
            bounds, sigmas = depth_noise_bounds(
                points[:, 2], cfg.registration, depth_k or 0.0, cfg.depth_bound_sigmas, pixel_sigma_rad
            )
        reg = register(self.object_model.keypoints_m, points, cfg.registration, bounds, sigmas)
        if pixel_sigma_rad is not None and reg.valid and reg.num_inliers < cfg.min_inlier_share * n_det:
            self.no_consensus += 1
            reg = replace(  # no consensus: most detected keypoints disagree with the pose
                reg,
                valid=False,
                reason=f"{reg.num_inliers} inliers of {n_det} detected keypoints (< {cfg.min_inlier_share:g} of them)",
            )
        if reg.valid and self.object_model.symmetries:
            reg = self._nearest_equivalent(reg, frame.stamp_s, T_world_camera)
        t2 = time.perf_counter()
        timings["registration_ms"] = 1e3 * (t2 - t1)
        if not reg.valid:
            return MeasurementRecord(
                frame.stamp_s,
                "registration_invalid",
                n_det,
                n_depth,
                0,
                inlier_mask=reg.inlier_mask,
                timings_ms=timings,
            )
        T_wo, cov = world_object_pose(
            T_world_body, self.T_body_camera, reg.T_cam_object, reg.covariance, self.cov_world_body
        )
        return MeasurementRecord(
            frame.stamp_s,
            "ok",
            n_det,
            n_depth,
            reg.num_inliers,
            reg.T_cam_object,
            T_wo,
            cov,
            reg.inlier_mask,
            timings_ms=timings,
        )

    def _nearest_equivalent(self, reg, stamp_s: float, T_world_camera: SE3):
        """A symmetric object's registration turned to the equivalent pose nearest the running estimate.

        A detector labels a symmetric object in its canonical pose (:mod:`softdrone_core.symmetry`), which
        flips by half a turn when the camera passes the object's side; the smoother must see one pose, so
        each measurement takes the equivalent nearest the track. The covariance (right perturbation) turns
        with it: ``T S Exp(Ad_{S^-1} d) = T Exp(d) S``. Without a track the registration is kept as it is.
        """
        est = self.smoother.estimate(stamp_s)
        if est is None:
            return reg
        T_ref = T_world_camera.inverse() @ est.T_world_object
        T_new, k = nearest_equivalent(self.object_model, reg.T_cam_object, T_ref)
        if k == 0:
            return reg
        A = symmetry_transforms(self.object_model)[k].inverse().adjoint()
        return replace(reg, T_cam_object=T_new, covariance=A @ reg.covariance @ A.T)

    def update(self, frame: CameraFrame, T_world_body: SE3) -> TargetEstimate | None:
        """Feed one frame taken at body pose ``T_world_body``; the estimate at the frame's stamp or None."""
        rec = self.measure(frame, T_world_body)
        if rec.status == "ok":
            t0 = time.perf_counter()
            step = self.smoother.add(frame.stamp_s, rec.T_world_object, rec.covariance, rec.num_inliers)
            timings = dict(rec.timings_ms, smoother_ms=1e3 * (time.perf_counter() - t0))
            status = rec.status if step.status == "ok" else step.status
            rec = MeasurementRecord(
                rec.stamp_s,
                status,
                rec.num_detected,
                rec.num_with_depth,
                rec.num_inliers,
                rec.T_cam_object,
                rec.T_world_object,
                rec.covariance,
                rec.inlier_mask,
                step.mahalanobis_sq,
                timings,
            )
        self.last_record = rec
        self.status_counts[rec.status] += 1
        return self.smoother.estimate(frame.stamp_s)

    def reset(self) -> None:
        """Forget the track (a new target or a new flight); the next measurement starts it again."""
        self.smoother = TargetSmoother(self.config.smoother)
        self.last_record = None
        self.last_keypoints = None
        self.status_counts.clear()
        self.no_consensus = 0

    def predict(self, t_s: float) -> TargetEstimate | None:
        """The estimate extrapolated to ``t_s`` under constant body twist; None before the first measurement."""
        return self.smoother.estimate(t_s)


def make_estimator(
    object_model: ObjectModel | str,
    T_body_camera: SE3 | None = None,
    *,
    model: str | None = None,
    backend: str = "onnxruntime",
    T_world_object_fn: Callable[[float], SE3] | None = None,
    oracle: OracleConfig | None = None,
    config: EstimatorConfig | None = None,
) -> TargetEstimator:
    """A ``TargetEstimator`` with the trained model (``model``: model.json or run dir) or, without
    one, the oracle fed by the true object pose (``T_world_object_fn(t_s)`` or ``CameraFrame.truth``)."""
    obj = load_object(object_model) if isinstance(object_model, str) else object_model
    if model is not None:
        source: KeypointSource = ModelSource(obj, ModelSourceConfig(pathlib.Path(model), backend=backend))
    else:
        source = OracleKeypointSource(obj, oracle or OracleConfig(), T_world_object_fn=T_world_object_fn)
    return TargetEstimator(obj, source, T_body_camera, config)
