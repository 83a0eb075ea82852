"""Grasp model: Supplementary Text S1 bounds and the success verdict."""

import math

import numpy as np
import pytest

from fly.grasp_model import evaluate_grasp, grasp_bounds
from softdrone_core.camera import load_drone
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3


def _body_over(T_obj, d_grip=(0.0, 0.0, 0.0), yaw=None):
    """Body pose whose gripper reference is at object origin - d_grip (gripper axes)."""
    yaw = T_obj.yaw() if yaw is None else yaw
    R = SE3.from_yaw(yaw).R
    return SE3.from_yaw(yaw, T_obj.t + np.array([0, 0, 0.215]) - R @ np.asarray(d_grip))


def test_bounds_follow_the_papers_formulas_for_the_medkit():
    obj = load_object("medkit")
    b = grasp_bounds(obj.dimensions_m[0], obj.dimensions_m[1], load_drone().gripper)
    assert b.longitudinal_m == pytest.approx((0.234 - 0.13) / 2)
    assert b.lateral_m == pytest.approx((0.20 - 0.098) / 2)
    assert b.vertical_m == pytest.approx(0.152 / 2)


def test_errors_are_measured_in_gripper_axes_and_decide_success():
    obj = load_object("medkit")
    T_obj = SE3.from_yaw(0.7, (1.0, 2.0, 0.75))
    ok = evaluate_grasp(_body_over(T_obj, (0.03, -0.02, 0.01)), T_obj, obj)
    assert ok.success and ok.reason == ""
    np.testing.assert_allclose(ok.errors_m, [0.03, -0.02, 0.01], atol=1e-12)
    long_miss = evaluate_grasp(_body_over(T_obj, (0.06, 0.0, 0.0)), T_obj, obj)
    assert not long_miss.success and "longitudinal" in long_miss.reason
    lat_miss = evaluate_grasp(_body_over(T_obj, (0.0, -0.055, 0.0)), T_obj, obj)
    assert not lat_miss.success and "lateral" in lat_miss.reason
    low = evaluate_grasp(_body_over(T_obj, (0.0, 0.0, 0.08)), T_obj, obj)
    assert not low.success and "vertical" in low.reason


def test_a_grasp_within_bounds_fails_when_the_drone_does_not_stay_airborne():
    obj = load_object("box")
    T_obj = SE3.from_yaw(0.0, (0.0, 0.0, 0.75))
    r = evaluate_grasp(_body_over(T_obj), T_obj, obj, stayed_airborne=False)
    assert r.within_bounds() and not r.success and "ground" in r.reason


def test_a_turned_object_uses_its_footprint_along_the_gripper_axes():
    obj = load_object("medkit")
    T_obj = SE3.from_yaw(math.pi / 2, (0.0, 0.0, 0.75))  # grasp axis across the gripper
    r = evaluate_grasp(_body_over(T_obj, yaw=0.0), T_obj, obj)
    assert r.bounds.longitudinal_m == pytest.approx((0.234 - 0.20) / 2)
    assert r.bounds.lateral_m == pytest.approx((0.13 - 0.098) / 2)
