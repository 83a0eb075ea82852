"""The keypoint detector's errors in the simulator: the oracle source plus a persistent error.

:func:`make_oracle_source` builds the ``oracle`` keypoint source with the white-noise part
of :class:`fly.sim.config.DetectorErrorConfig` and wraps it in :class:`PersistentErrorSource`,
which adds, per flight, a fixed pixel offset per keypoint (N(0, keypoint_bias_px) per
coordinate) and a depth scale error (1 + N(0, depth_scale_sigma)) to every detection. A
learned detector's error on a given view is systematic (it repeats frame after frame), so
the fixed-lag smoother cannot average it away the way it averages white noise; this is what
sets the target-pose error at the trajectory start (paper: up to ~5 cm, yaw ~6 deg).
"""

from __future__ import annotations

import numpy as np

from softdrone_core.objects import ObjectModel
from softdrone_core.transforms import SE3

from ..perception.types import CameraFrame, Keypoints
from .config import REFERENCE_WIDTH_PX, DetectorErrorConfig


class PersistentErrorSource:
    """A keypoint source whose detections carry a per-flight pixel offset and depth scale error.

    The offset is drawn in pixels of a ``REFERENCE_WIDTH_PX`` wide image and scaled with the frame's
    width, so a resized (rendered) camera sees the same angular error.
    """

    def __init__(self, inner, cfg: DetectorErrorConfig, n_keypoints: int, rng: np.random.Generator) -> None:
        self.inner = inner
        self.name = getattr(inner, "name", "oracle")
        self.cfg = cfg
        self.bias_px = (
            rng.normal(0.0, cfg.keypoint_bias_px, (n_keypoints, 2))
            if cfg.keypoint_bias_px > 0
            else np.zeros((n_keypoints, 2))
        )
        self.depth_scale = 1.0 + (float(rng.normal(0.0, cfg.depth_scale_sigma)) if cfg.depth_scale_sigma > 0 else 0.0)

    def detect(self, frame: CameraFrame, T_world_camera: SE3 | None = None) -> Keypoints:
        kp = self.inner.detect(frame, T_world_camera)
        uv = kp.uv_px + self.bias_px * (frame.camera.width / REFERENCE_WIDTH_PX)  # NaN (missing) stays NaN
        depth = None if kp.depth_m is None else kp.depth_m * self.depth_scale
        return Keypoints(uv, kp.confidence, depth_m=depth, is_outlier=kp.is_outlier)


def make_oracle_source(object_model: ObjectModel, cfg: DetectorErrorConfig, rng: np.random.Generator):
    """The simulator's stand-in detector: oracle keypoints with ``cfg``'s white and persistent errors."""
    from ..perception.keypoint_sources import create_source

    inner = create_source("oracle", object_model, seed=int(rng.integers(1 << 31)), **cfg.oracle_options())
    if cfg.keypoint_bias_px == 0.0 and cfg.depth_scale_sigma == 0.0:
        return inner
    return PersistentErrorSource(inner, cfg, len(object_model.keypoints_m), rng)


# ---------------------------------------------------------------------------
def fit_detector_errors(keypoint_errors: list[dict], min_detections: int = 5) -> dict[str, float]:
    """The oracle's error model fitted to a learned detector's in-flight errors (issue 14: the oracle stands in
    for the detector, so its noise is the detector's, measured, not assumed).

    ``keypoint_errors``: the ``keypoint_error`` blocks of flights on the detector (flight.yaml, written by
    :class:`fly.perception.keypoint_error.KeypointErrorMeter`), each with its robust per-keypoint statistics at the
    912 px width. Per keypoint track (one keypoint in one flight, >= ``min_detections`` detections): median
    error m_k and median scatter r_k about it. Modelled as the oracle's per-flight offset (sigma_p per axis) plus
    white noise (sigma_w per axis):

    * ``pixel_sigma_px`` = sigma_w = RMS over tracks of r_k / 1.1774 (the median radius of a 2-D gaussian);
    * ``keypoint_bias_px`` = sigma_p: E|m_k|^2 / 2 = sigma_p^2 + (pi / 2) sigma_w^2 / n_k (a median's variance);
    * ``outlier_prob``: the share of detections beyond the meter's outlier threshold, over the share of the
      oracle's uniform-disc outliers that land beyond it;
    * ``dropout_prob`` = 1 - detected / in view.

    Pixel figures are returned at the oracle's reference width (:data:`REFERENCE_WIDTH_PX`), with ``flights``,
    ``keypoint_tracks`` and ``detections`` for the record.
    """
    from ..perception.keypoint_error import OUTLIER_PX_AT_912, RADIUS_MEDIAN_PER_SIGMA
    from ..perception.keypoint_error import REFERENCE_WIDTH_PX as METER_WIDTH_PX
    from ..perception.keypoint_sources import OracleConfig

    tracks: list[tuple[float, float, int]] = []  # (|m_k|^2, r_k, n_k)
    n_all = n_out = 0
    detected = in_view = 0
    flights = 0
    for ke in keypoint_errors:
        per = (ke or {}).get("per_keypoint_at_912")
        if not per:
            continue
        flights += 1
        detected += int(ke.get("keypoints_detected") or 0)
        in_view += int(ke.get("keypoints_in_view") or 0)
        for st in per.values():
            n = int(st["n"])
            n_all += n
            n_out += int(st["outliers"])
            if n >= min_detections:
                tracks.append((float(st["med_u"]) ** 2 + float(st["med_v"]) ** 2, float(st["r_med"]), n))
    if not tracks:
        raise ValueError("no flight with per-keypoint detector errors (fly a vision campaign on the model first)")
    var_w = float(np.mean([(r / RADIUS_MEDIAN_PER_SIGMA) ** 2 for _, r, _ in tracks]))
    var_p = float(np.mean([m2 / 2.0 - 0.5 * np.pi * var_w / n for m2, _, n in tracks]))
    to_ref = REFERENCE_WIDTH_PX / METER_WIDTH_PX
    thr_ref = OUTLIER_PX_AT_912 * to_ref
    # the oracle's outliers fall uniformly in a disc (OracleConfig.outlier_radius_px at the reference width): the
    # share of them beyond the meter's threshold turns the measured outlier share into the oracle's probability
    beyond = max(1e-9, 1.0 - (thr_ref / OracleConfig().outlier_radius_px) ** 2)
    return {
        "pixel_sigma_px": float(np.sqrt(var_w)) * to_ref,
        "keypoint_bias_px": float(np.sqrt(max(var_p, 0.0))) * to_ref,
        "outlier_prob": min(1.0, (n_out / n_all) / beyond) if n_all else 0.0,
        "dropout_prob": 1.0 - detected / in_view if in_view else 0.0,
        "flights": flights,
        "keypoint_tracks": len(tracks),
        "detections": n_all,
    }
