"""Flight perception: keypoints -> 3D points -> robust pose (TLS) -> fixed-lag smoother.

Modules: :mod:`.types` (value types shared with the mission), :mod:`.backproject`
(keypoints + depth -> camera-frame points), :mod:`.registration` (max clique +
GNC-TLS + least-squares refit), :mod:`.keypoint_sources` (trained model, oracle),
:mod:`.smoother` (GTSAM fixed-lag smoother), :mod:`.estimator` (``TargetEstimator``).
Heavy imports (gtsam, onnxruntime) stay in their modules.
"""

from .types import CameraFrame, Keypoints, MeasurementRecord, TargetEstimate

__all__ = ["CameraFrame", "Keypoints", "MeasurementRecord", "TargetEstimate"]
