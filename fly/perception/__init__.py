"""Flight perception: keypoints -> 3D points -> robust pose (TLS) -> fixed-lag smoother.

Modules: :mod:`.types` (value types shared with the mission), :mod:`.backproject`
(keypoints + depth -> camera-frame points), :mod:`.registration` (max clique +
GNC-TLS + least-squares refit), :mod:`.global_pose` (camera -> world pose and
covariance), :mod:`.keypoint_sources` (trained model, oracle), :mod:`.smoother`
(GTSAM fixed-lag smoother), :mod:`.estimator` (``TargetEstimator``,
``make_estimator``), :mod:`.replay` (``fly perceive``), :mod:`.synthetic`
(test/benchmark problems and target motions). Heavy imports (gtsam,
onnxruntime, torch) stay in their modules.
"""

from .types import CameraFrame, Keypoints, MeasurementRecord, TargetEstimate

__all__ = ["CameraFrame", "Keypoints", "MeasurementRecord", "TargetEstimate"]
