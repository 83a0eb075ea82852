"""Clock offsets, tracking and target-pose errors in the grasp frame, S1 bounds, worst case, grasp frame."""

import numpy as np
import pytest

from analyze.bounds import GripperDimensions, error_bounds, worst_case
from analyze.clock import estimate_clock_offset
from analyze.drift import compute_drift
from analyze.flight import analyze_flight
from analyze.grasp import R_world_grasp_from_direction, grasp_time
from analyze.readers import load_log
from analyze.tracking import aggregate_tracking
from analyze.trajectory import Trajectory
from softdrone_core.errors import AnalyzeInputError
from softdrone_core.objects import load_object
from tests.analyze.analyze_synth import write_flight


def _wiggle(t, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.5, 1.5, (3, 4))
    w = (0.7, 1.13, 1.9, 2.9)  # incommensurate: the motion does not repeat
    P = np.column_stack([sum(a[k, j] * np.sin(w[j] * t + k) for j in range(4)) for k in range(3)])
    return P


def test_clock_offset_is_recovered_by_speed_correlation_even_in_another_frame():
    t = np.arange(0.0, 30.0, 0.01)
    ref = Trajectory.build("mocap", t, _wiggle(t))
    true_offset = 0.237  # the estimate's clock runs 0.237 s behind
    t_est = np.arange(0.0, 30.0, 1 / 30.0)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    est = Trajectory.build("vio", t_est - true_offset, _wiggle(t_est) @ R.T + 5.0)
    off = estimate_clock_offset(ref, est)
    assert off.offset_s == pytest.approx(true_offset, abs=0.005)
    assert off.correlation > 0.99
    fixed = compute_drift(ref, est, 25.0, window_s=9.0, clock_offset_s=off.offset_s, max_diff_s=0.02)
    raw = compute_drift(ref, est, 25.0, window_s=9.0, max_diff_s=0.02)
    assert fixed.ape["rmse"] < 0.2 * raw.ape["rmse"]  # residual: stamp mismatch of the nearest association


def test_clock_offset_across_clocks_hours_apart():
    """A log stamped from boot against one stamped from the epoch."""
    t = np.arange(0.0, 60.0, 0.02)
    ref = Trajectory.build("mocap", t + 1.7e9, _wiggle(t, seed=4))
    est = Trajectory.build("vio", t[500:2500] - t[500] + 12.0, _wiggle(t[500:2500], seed=4))  # 40 s of it
    off = estimate_clock_offset(ref, est)
    assert off.offset_s == pytest.approx(1.7e9 + t[500] - 12.0, abs=0.005)
    with pytest.raises(AnalyzeInputError, match="within \\+-5.0 s"):
        estimate_clock_offset(ref, est, max_offset_s=5.0)


def test_clock_offset_needs_motion():
    t = np.arange(0.0, 5.0, 0.01)
    still = Trajectory.build("a", t, np.zeros((len(t), 3)))
    with pytest.raises(AnalyzeInputError, match="does not move"):
        estimate_clock_offset(still, still)


def test_tracking_and_pose_errors_come_out_in_the_grasp_frame(tmp_path):
    track, pose = (0.03, -0.02, 0.01), (0.02, 0.015, -0.01)
    a = analyze_flight(
        write_flight(tmp_path / "f", heading_rad=2.2, tracking_grasp_m=track, pose_grasp_m=pose, pose_yaw_rad=0.05)
    )
    np.testing.assert_allclose(a.R_world_grasp[:, 0], [np.cos(2.2), np.sin(2.2), 0.0], atol=1e-9)
    te = a.tracking["estimate"]
    np.testing.assert_allclose(te.at_grasp_position_m, track, atol=1e-6)
    np.testing.assert_allclose(te.position_error_grasp_m, np.tile(track, (len(te.t_rel_s), 1)), atol=1e-6)
    np.testing.assert_allclose(te.at_grasp_velocity_m_s, 0.0, atol=1e-6)
    assert te.t_rel_s[0] < -10.0 and te.t_rel_s[-1] > 2.0  # t = 0 at the grasp
    # truth = estimate - drift: against truth the vertical error adds the drift
    drift_z = a.drift.drift_at_grasp_grasp_m[2]
    np.testing.assert_allclose(
        a.tracking["ground_truth"].at_grasp_position_m, np.array(track) - [0, 0, drift_z], atol=1e-6
    )
    np.testing.assert_allclose(a.pose.translation_error_grasp_m, pose, atol=1e-6)
    assert a.pose.yaw_error_rad == pytest.approx(0.05, abs=1e-6)
    assert a.pose.rotation_error_rad == pytest.approx(0.05, abs=1e-6)
    assert a.pose.t_plan_s == pytest.approx(6.0)


@pytest.mark.parametrize("obj, expect_deg", [("medkit", 3.0), ("bottle", 3.0 - 180.0)])
def test_a_half_turned_estimate_of_a_symmetric_object_is_only_its_small_error(tmp_path, obj, expect_deg):
    """The detector labels the med-kit in its canonical pose (softdrone_core.symmetry): an estimate half a turn
    off is 3 deg off, not 183; the bottle declares no symmetry, so there the half turn is the error."""
    a = analyze_flight(write_flight(tmp_path / "f", obj=obj, pose_yaw_rad=np.pi + np.radians(3.0)))
    assert np.degrees(a.pose.yaw_error_rad) == pytest.approx(expect_deg, abs=1e-4)
    assert np.degrees(a.pose.rotation_error_rad) == pytest.approx(abs(expect_deg), abs=1e-4)


def test_s1_bounds_follow_the_gripper_and_object_dimensions():
    medkit = load_object("medkit")
    b = error_bounds(medkit.dimensions_m)
    l1, l2 = medkit.dimensions_m[:2]
    assert b.longitudinal_m == pytest.approx((0.234 - l1) / 2)
    assert b.lateral_m == pytest.approx((l2 - 0.098) / 2)
    assert b.vertical_m == pytest.approx(0.152 / 2)
    wide = error_bounds([0.1, 0.2], GripperDimensions(0.3, 0.1, 0.2))
    assert (wide.longitudinal_m, wide.lateral_m, wide.vertical_m) == pytest.approx((0.1, 0.05, 0.1))
    with pytest.raises(AnalyzeInputError, match="unknown field"):
        GripperDimensions.from_dict({"length": 0.2})


def test_worst_case_sums_absolute_errors_and_flags_the_axes_outside():
    b = error_bounds([0.13, 0.20])  # 5.2, 5.1, 7.6 cm
    w = worst_case(b, pose=[0.02, -0.03, 0.0], drift=[-0.01, 0.03, 0.01], tracking=[0.01, 0.0, -0.02])
    np.testing.assert_allclose(w.total_m, [0.04, 0.06, 0.03])
    assert list(w.outside) == [False, True, False]
    with pytest.raises(AnalyzeInputError, match="drift error is not finite"):
        worst_case(b, drift=[np.nan, 0, 0])


def test_aggregate_tracking_is_mean_and_std_over_flights(tmp_path):
    res = [
        analyze_flight(write_flight(tmp_path / f"f{i}", tracking_grasp_m=(0.01 * i, 0.0, 0.0), seed=i)).tracking[
            "estimate"
        ]
        for i in range(3)
    ]
    agg = aggregate_tracking(res)
    np.testing.assert_allclose(agg.at_grasp_position_mean_m, [0.01, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(agg.at_grasp_position_std_m, [0.01, 0.0, 0.0], atol=1e-9)
    k = int(np.argmin(np.abs(agg.t_rel_s)))
    np.testing.assert_allclose(agg.position_mean_m[k], [0.01, 0.0, 0.0], atol=1e-9)


def test_grasp_time_from_event_or_given_else_a_clear_error(tmp_path):
    log = load_log(write_flight(tmp_path / "f", t_grasp_s=6.0, grasp_event=False))
    with pytest.raises(AnalyzeInputError, match="no grasp time.*--grasp-time"):
        grasp_time(log)
    assert grasp_time(log, 4.5) == 4.5
    with pytest.raises(AnalyzeInputError, match="no horizontal component"):
        R_world_grasp_from_direction([0.0, 0.0, 1.0])
