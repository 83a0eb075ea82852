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


def keypoint_errors_px(kp: Keypoints, frame: CameraFrame, object_model: ObjectModel) -> tuple[np.ndarray, int]:
    """(errors of the detected keypoints that are in view, px; number in view) for one frame with truth.

    A symmetric object is scored against the equivalent of the true pose its detections fit best (the
    detector labels its canonical pose, :mod:`softdrone_core.symmetry`): a half-turned labelling is not an error.
    """
    if frame.truth is None:
        return np.zeros(0), 0
    scored = [_errors_against(kp, frame, object_model, T) for T in equivalent_poses(object_model, frame.truth)]
    return min(scored, key=lambda en: (float(np.median(en[0])) if en[0].size else np.inf, -en[0].size))


def _errors_against(
    kp: Keypoints, frame: CameraFrame, object_model: ObjectModel, T_cam_object
) -> tuple[np.ndarray, int]:
    cam = frame.camera
    uv_true, in_front = cam.project(T_cam_object @ object_model.keypoints_m)
    in_view = (
        in_front
        & (uv_true[:, 0] >= -0.5)
        & (uv_true[:, 0] <= cam.width - 0.5)
        & (uv_true[:, 1] >= -0.5)
        & (uv_true[:, 1] <= cam.height - 0.5)
    )
    hit = in_view & np.isfinite(kp.uv_px).all(axis=1)
    return np.linalg.norm(kp.uv_px[hit] - uv_true[hit], axis=1), int(in_view.sum())


@dataclass
class KeypointErrorMeter:
    """Accumulates the per-keypoint errors and detection counts of a flight."""

    errors_px: list[float] = field(default_factory=list)
    in_view: int = 0
    frames: int = 0
    width_px: int = 0

    def add(self, errors_px: np.ndarray, in_view: int, width_px: int) -> None:
        if in_view == 0:
            return
        self.errors_px.extend(float(e) for e in errors_px)
        self.in_view += in_view
        self.frames += 1
        self.width_px = int(width_px)

    def summary(self) -> dict:
        """Median / p90 error (flight camera px and at the 912 px reference width), detection rate, counts."""
        e = np.asarray(self.errors_px)
        scale = REFERENCE_WIDTH_PX / self.width_px if self.width_px else float("nan")
        out: dict = {"frames": self.frames, "keypoints_in_view": self.in_view, "keypoints_detected": len(e)}
        out["detection_rate"] = len(e) / self.in_view if self.in_view else None
        for name, q in (("median", 50), ("p90", 90)):
            v = float(np.percentile(e, q)) if e.size else None
            out[f"{name}_px"] = v
            out[f"{name}_px_at_912"] = None if v is None else v * scale
        out["camera_width_px"] = self.width_px
        return out


class ScoredSource:
    """A keypoint source whose detections are scored against the frame's truth as they pass (the simulator)."""

    def __init__(self, source, object_model: ObjectModel):
        self.source = source
        self.object_model = object_model
        self.name = getattr(source, "name", "source")
        self.meter = KeypointErrorMeter()

    def detect(self, frame: CameraFrame, T_world_camera=None) -> Keypoints:
        kp = self.source.detect(frame, T_world_camera=T_world_camera)
        err, n = keypoint_errors_px(kp, frame, self.object_model)
        self.meter.add(err, n, frame.camera.width)
        return kp
