"""In-flight keypoint errors of a detector against the simulator's truth (the renderer's object pose).

:class:`ScoredSource` wraps any keypoint source: every frame that carries the true ``T_cam_object``
(``CameraFrame.truth``, the simulator's) has its detections compared with the object's CAD keypoints
projected through the true pose. A keypoint counts when its true projection is in front of the camera
and inside the image (occluded ones included: the renderer's depth test is not repeated here). Errors are
in the flight camera's pixels and at the paper's 912x256 scale (the bottom half of the frame at
912 px width), as ``train eval`` reports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from softdrone_core.objects import ObjectModel
from softdrone_core.symmetry import equivalent_poses

from .types import CameraFrame, Keypoints

REFERENCE_WIDTH_PX = 912  # the paper's network input width (train.config.EvalConfig.reference_size)


RADIUS_MEDIAN_PER_SIGMA = float(np.sqrt(2.0 * np.log(2.0)))  # median |e| of a 2-D gaussian, in per-axis sigmas
OUTLIER_PX_AT_912 = 30.0  # a detection this far off is an outlier (the shipped model's report: "> 30 px share")


@dataclass(frozen=True)
class KeypointErrors:
    """One frame's detector errors: ``index`` (n,) of the detected keypoints in view, ``d_uv_px`` (n, 2) signed
    error (detected - true, flight camera px) and ``in_view`` (the keypoints the detector could have found)."""

    index: np.ndarray
    d_uv_px: np.ndarray
    in_view: int

    @property
    def norms_px(self) -> np.ndarray:
        return np.linalg.norm(self.d_uv_px, axis=1)


def keypoint_error_vectors(
    kp: Keypoints, frame: CameraFrame, object_model: ObjectModel, rows: tuple[int, int] | None = None
) -> KeypointErrors:
    """The signed errors of one frame with truth (``rows`` = (v0, v1): only keypoints whose true projection
    lies in those image rows count, e.g. a bottom-half detector's crop).

    A symmetric object is scored against the equivalent of the true pose its detections fit best (the
    detector labels its canonical pose, :mod:`softdrone_core.symmetry`): a half-turned labelling is not an error.
    """
    if frame.truth is None:
        return KeypointErrors(np.zeros(0, int), np.zeros((0, 2)), 0)
    scored = [_errors_against(kp, frame, object_model, T, rows) for T in equivalent_poses(object_model, frame.truth)]
    return min(scored, key=lambda e: (float(np.median(e.norms_px)) if e.index.size else np.inf, -e.index.size))


def keypoint_errors_px(kp: Keypoints, frame: CameraFrame, object_model: ObjectModel) -> tuple[np.ndarray, int]:
    """(errors of the detected keypoints that are in view, px; number in view) for one frame with truth."""
    e = keypoint_error_vectors(kp, frame, object_model)
    return e.norms_px, e.in_view


def _errors_against(
    kp: Keypoints, frame: CameraFrame, object_model: ObjectModel, T_cam_object, rows: tuple[int, int] | None
) -> KeypointErrors:
    cam = frame.camera
    v0, v1 = (0, cam.height) if rows is None else rows
    uv_true, in_front = cam.project(T_cam_object @ object_model.keypoints_m)
    in_view = (
        in_front
        & (uv_true[:, 0] >= -0.5)
        & (uv_true[:, 0] <= cam.width - 0.5)
        & (uv_true[:, 1] >= v0 - 0.5)
        & (uv_true[:, 1] <= v1 - 0.5)
    )
    hit = in_view & np.isfinite(kp.uv_px).all(axis=1)
    idx = np.flatnonzero(hit)
    return KeypointErrors(idx, kp.uv_px[idx] - uv_true[idx], int(in_view.sum()))


@dataclass
class KeypointErrorMeter:
    """Accumulates the per-keypoint errors and detection counts of a flight."""

    errors_px: list[float] = field(default_factory=list)
    in_view: int = 0
    frames: int = 0
    width_px: int = 0
    vectors: dict[int, list[tuple[float, float]]] = field(default_factory=dict)  # keypoint -> signed errors, px

    def add(self, errors_px: np.ndarray, in_view: int, width_px: int, errors: KeypointErrors | None = None) -> None:
        if in_view == 0:
            return
        self.errors_px.extend(float(e) for e in errors_px)
        self.in_view += in_view
        self.frames += 1
        self.width_px = int(width_px)
        if errors is not None:
            for k, d in zip(errors.index.tolist(), errors.d_uv_px.tolist()):
                self.vectors.setdefault(int(k), []).append((d[0], d[1]))

    def summary(self) -> dict:
        """Median / p90 error (flight camera px and at the 912 px reference width), detection rate, counts, and
        (with signed errors) each keypoint's statistics for the simulator's detector fit."""
        e = np.asarray(self.errors_px)
        scale = REFERENCE_WIDTH_PX / self.width_px if self.width_px else float("nan")
        out: dict = {"frames": self.frames, "keypoints_in_view": self.in_view, "keypoints_detected": len(e)}
        out["detection_rate"] = len(e) / self.in_view if self.in_view else None
        for name, q in (("median", 50), ("p90", 90)):
            v = float(np.percentile(e, q)) if e.size else None
            out[f"{name}_px"] = v
            out[f"{name}_px_at_912"] = None if v is None else v * scale
        out["camera_width_px"] = self.width_px
        if self.vectors:
            out["per_keypoint_at_912"] = per_keypoint_statistics(self.vectors, scale)
        return out


def per_keypoint_statistics(vectors: dict[int, list[tuple[float, float]]], scale: float) -> dict:
    """Robust statistics of a flight's signed errors per keypoint, at the 912 px width: detections ``n``,
    ``outliers`` (beyond OUTLIER_PX_AT_912 of the truth), the component-wise median error (``med_u``, ``med_v``:
    the error that repeats frame after frame) and ``r_med``, the median distance of the detections from it
    (1.1774 sigma for gaussian scatter). Medians, so that a few wild detections do not widen the bulk."""
    out = {}
    for k, vs in sorted(vectors.items()):
        d = np.asarray(vs, float) * scale
        m = np.median(d, axis=0)
        out[int(k)] = {
            "n": len(d),
            "outliers": int(np.sum(np.linalg.norm(d, axis=1) > OUTLIER_PX_AT_912)),
            "med_u": float(m[0]),
            "med_v": float(m[1]),
            "r_med": float(np.median(np.linalg.norm(d - m, axis=1))),
        }
    return out


class ScoredSource:
    """A keypoint source whose detections are scored against the frame's truth as they pass (the simulator).

    A source that reads only some rows (``rows_read``, a bottom-half detector) is scored on the keypoints in them.
    """

    def __init__(self, source, object_model: ObjectModel):
        self.source = source
        self.object_model = object_model
        self.name = getattr(source, "name", "source")
        self.meter = KeypointErrorMeter()

    def detect(self, frame: CameraFrame, T_world_camera=None) -> Keypoints:
        kp = self.source.detect(frame, T_world_camera=T_world_camera)
        rows_read = getattr(self.source, "rows_read", None)
        rows = rows_read(frame.camera.width, frame.camera.height) if rows_read is not None else None
        e = keypoint_error_vectors(kp, frame, self.object_model, rows)
        self.meter.add(e.norms_px, e.in_view, frame.camera.width, e)
        return kp
