"""In-flight keypoint errors against the simulator's truth (fly.perception.keypoint_error)."""

import numpy as np
import pytest

from fly.perception.keypoint_error import ScoredSource, keypoint_errors_px
from fly.perception.types import CameraFrame, Keypoints
from softdrone_core.camera import load_camera
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3


class _Shifted:
    """Detects the true projection shifted by (3, 4) px, and misses keypoint 0."""

    name = "shifted"

    def __init__(self, obj):
        self.obj = obj

    def detect(self, frame, T_world_camera=None):
        uv, _ = frame.camera.project(frame.truth @ self.obj.keypoints_m)
        uv = uv + np.array([3.0, 4.0])
        uv[0] = np.nan
        return Keypoints(uv, np.isfinite(uv[:, 0]).astype(float))


def test_errors_are_measured_against_the_projected_truth_and_summarised_at_the_reference_width():
    obj = load_object("medkit")
    cam = load_camera("d455_color").resize(456, 256)
    T_cam_obj = SE3(np.eye(3), np.array([0.0, 0.1, 1.5]))
    scored = ScoredSource(_Shifted(obj), obj)
    for _ in range(3):
        scored.detect(CameraFrame(0.0, cam, truth=T_cam_obj))
    s = scored.meter.summary()
    K = obj.num_keypoints
    assert s["frames"] == 3 and s["keypoints_in_view"] == 3 * K and s["keypoints_detected"] == 3 * (K - 1)
    assert s["detection_rate"] == pytest.approx((K - 1) / K)
    assert s["median_px"] == pytest.approx(5.0) and s["median_px_at_912"] == pytest.approx(10.0)


def test_keypoints_outside_the_image_or_behind_the_camera_do_not_count():
    obj = load_object("medkit")
    cam = load_camera("d455_color").resize(456, 256)
    behind = CameraFrame(0.0, cam, truth=SE3(np.eye(3), np.array([0.0, 0.0, -2.0])))
    nothing = Keypoints(np.full((obj.num_keypoints, 2), np.nan), np.zeros(obj.num_keypoints))
    assert keypoint_errors_px(nothing, behind, obj)[1] == 0
    no_truth = CameraFrame(0.0, cam)
    assert keypoint_errors_px(nothing, no_truth, obj)[1] == 0
    scored = ScoredSource(_Shifted(obj), obj)
    scored.meter.add(np.zeros(0), 0, 456)
    assert scored.meter.summary()["detection_rate"] is None and scored.meter.summary()["median_px"] is None


def test_a_half_turned_labelling_of_a_symmetric_object_is_not_an_error():
    """The detector labels the med-kit in its canonical pose: detections of the half-turned pose score 0 px,
    while on the bottle (no symmetry) the same turn is a large error."""
    cam = load_camera("d455_color").resize(456, 256)
    T_cam_obj = SE3.from_rotvec([0.0, 0.0, 0.4], [0.0, 0.1, 1.5])
    for name, expect_zero in (("medkit", True), ("bottle", False)):
        obj = load_object(name)
        uv, _ = cam.project(T_cam_obj @ SE3.from_yaw(np.pi) @ obj.keypoints_m)
        err, n = keypoint_errors_px(Keypoints(uv, np.ones(len(uv))), CameraFrame(0.0, cam, truth=T_cam_obj), obj)
        assert n > 0
        assert (np.median(err) < 1e-6) == expect_zero


def test_a_source_that_reads_only_a_band_of_rows_is_scored_on_the_keypoints_in_it():
    """A bottom-half detector cannot find a keypoint in the top half: it is not counted as missed there, and the
    signed per-keypoint statistics (for the simulator's detector fit) keep the repeating shift."""

    class _BottomHalf(_Shifted):
        def rows_read(self, width, height):
            return height // 2, height

    obj = load_object("medkit")
    cam = load_camera("d455_color").resize(456, 256)
    T_cam_obj = SE3(np.eye(3), np.array([0.0, 0.0, 1.5]))  # centred: keypoints above and below the middle row
    uv, _ = cam.project(T_cam_obj @ obj.keypoints_m)
    lower = int(np.sum(uv[:, 1] >= 128 - 0.5))
    assert 0 < lower < obj.num_keypoints
    full, half = ScoredSource(_Shifted(obj), obj), ScoredSource(_BottomHalf(obj), obj)
    for s in (full, half):
        s.detect(CameraFrame(0.0, cam, truth=T_cam_obj))
    assert full.meter.summary()["keypoints_in_view"] == obj.num_keypoints
    assert half.meter.summary()["keypoints_in_view"] == lower
    per = full.meter.summary()["per_keypoint_at_912"]
    assert 0 not in per and len(per) == obj.num_keypoints - 1  # keypoint 0 is never detected
    assert all(st["med_u"] == pytest.approx(6.0) and st["med_v"] == pytest.approx(8.0) for st in per.values())
    assert all(st["r_med"] == pytest.approx(0.0, abs=1e-9) and st["outliers"] == 0 for st in per.values())
