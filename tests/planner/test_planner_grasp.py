"""Grasp trajectory in the target frame: waypoint, moving frame, yaw, feasibility."""

import math

import numpy as np
import pytest

from fly.planner import (
    CvxpyMinSnap,
    FlatState,
    GraspPlanRequest,
    PlannerLimits,
    PlanningError,
    TargetState,
    grasp_frame,
    moving_frame_to_world,
    plan_grasp,
    world_to_moving_frame,
)
from softdrone_core.transforms import SE3


def _static_request(speed=1.0, yaw=0.4, distance=None, offset=0.215):
    T_world_obj = SE3.from_yaw(yaw, (1.0, -2.0, 0.75))
    G = grasp_frame(T_world_obj)
    d = distance if distance is not None else 1.5 * speed + 1.0
    start = FlatState(G @ np.array([-d, 0.1, offset + 0.5]))
    return GraspPlanRequest(start, TargetState.static(T_world_obj, t_s=3.0), speed, grasp_offset_m=offset)


@pytest.mark.parametrize("speed", [0.5, 1.25, 2.0, 3.0])
def test_static_grasp_passes_the_grasp_point_at_speed_along_the_axis(speed):
    req = _static_request(speed)
    traj = plan_grasp(req)
    sp = traj.sample(traj.t_grasp_s)
    want = req.target.T_world_object.t + np.array([0.0, 0.0, 0.215])
    np.testing.assert_allclose(sp.p_world, want, atol=1e-9)
    axis = req.target.T_world_object.R[:, 0]
    np.testing.assert_allclose(sp.v_world, speed * axis, atol=1e-9)
    np.testing.assert_allclose(sp.a_world, 0.0, atol=1e-9)
    # starts where the drone is, at rest; ends at rest
    s0 = traj.sample(traj.t0_s)
    np.testing.assert_allclose(s0.p_world, req.start.p_world, atol=1e-9)
    np.testing.assert_allclose(s0.v_world, 0.0, atol=1e-9)
    end = traj.sample(traj.t_end_s)
    np.testing.assert_allclose(end.v_world, 0.0, atol=1e-9)
    np.testing.assert_allclose(end.a_world, 0.0, atol=1e-9)


def test_grasp_offset_is_configurable():
    traj = plan_grasp(_static_request(offset=0.30))
    assert traj.sample(traj.t_grasp_s).p_world[2] == pytest.approx(0.75 + 0.30, abs=1e-9)


@pytest.mark.parametrize("speed", [0.5, 1.25, 3.0])
def test_cvxpy_planned_grasp_agrees_with_kkt_to_1e6(speed):
    req = _static_request(speed)
    a = plan_grasp(req)
    b = plan_grasp(req, solver=CvxpyMinSnap())
    for t in np.linspace(a.t0_s, a.t_end_s, 23):
        sa, sb = a.sample(t), b.sample(t)
        for name in ("p_world", "v_world", "a_world", "j_world"):
            np.testing.assert_allclose(getattr(sa, name), getattr(sb, name), atol=1e-6, rtol=0)


def test_moving_frame_inverse_round_trips(rng):
    T = SE3.from_yaw(1.1, (0.3, 0.2, 0.1))
    args = [rng.normal(size=3) for _ in range(6)]
    vm, w, am = args[0], args[1], args[2]
    rel = world_to_moving_frame(T, vm, w, am, *moving_frame_to_world(T, vm, w, am, *args[3:]))
    for got, want in zip(rel, args[3:]):
        np.testing.assert_allclose(got, want, atol=1e-12)


def _turntable_state(t, center=np.array([0.5, 0.5, 0.75]), r=0.4, w=0.2, yaw0=0.3):
    th = yaw0 + w * t
    rho = r * np.array([math.cos(th), math.sin(th), 0.0])
    T = SE3.from_yaw(th + math.pi / 2, center + rho)  # grasp axis tangential
    omega = np.array([0.0, 0.0, w])
    return TargetState(T, np.cross(omega, rho), omega, t, -w * w * rho)


def test_moving_frame_setpoint_matches_finite_differences_of_world_trajectory():
    t0 = 2.0
    tgt0 = _turntable_state(t0)
    G = grasp_frame(tgt0.T_world_object)
    start = FlatState(G @ np.array([-2.0, 0.0, 0.7]), tgt0.v_world)
    traj = plan_grasp(GraspPlanRequest(start, tgt0, 0.8))
    h = 1e-4
    for t in np.linspace(t0 + 0.2, traj.t_end_s - 0.2, 9):
        sp = traj.sample_moving(t, _turntable_state(t))
        p_plus = traj.sample_moving(t + h, _turntable_state(t + h))
        p_minus = traj.sample_moving(t - h, _turntable_state(t - h))
        v_fd = (p_plus.p_world - p_minus.p_world) / (2 * h)
        a_fd = (p_plus.v_world - p_minus.v_world) / (2 * h)
        a_fd2 = (p_plus.p_world - 2 * sp.p_world + p_minus.p_world) / h**2
        np.testing.assert_allclose(sp.v_world, v_fd, atol=1e-6)
        np.testing.assert_allclose(sp.a_world, a_fd, atol=1e-6)
        np.testing.assert_allclose(sp.a_world, a_fd2, atol=1e-3)
        yaw_fd = math.remainder(p_plus.yaw_rad - p_minus.yaw_rad, 2 * math.pi) / (2 * h)
        assert sp.yaw_rate == pytest.approx(yaw_fd, abs=1e-5)
    # the moving grasp point is reached relative to the target
    sp = traj.sample_moving(traj.t_grasp_s, _turntable_state(traj.t_grasp_s))
    T = _turntable_state(traj.t_grasp_s).T_world_object
    np.testing.assert_allclose(sp.p_world, T.t + [0, 0, 0.215], atol=1e-9)


def test_yaw_points_at_the_target_before_the_grasp_and_is_held_after():
    req = _static_request(1.0, yaw=0.4)
    traj = plan_grasp(req)
    tgt = req.target.T_world_object.t
    for t in np.linspace(traj.t0_s, traj.t0_s + traj.yaw.t_hold_s - 0.05, 7):
        sp = traj.sample(t)
        bearing = math.atan2(tgt[1] - sp.p_world[1], tgt[0] - sp.p_world[0])
        assert sp.yaw_rad == pytest.approx(bearing, abs=1e-9)
    held = traj.sample(traj.t_grasp_s).yaw_rad
    assert held == pytest.approx(0.4, abs=0.1)  # roughly the grasp axis
    for t in np.linspace(traj.t_grasp_s, traj.t_end_s, 5):
        assert traj.sample(t).yaw_rad == pytest.approx(held, abs=1e-12)
        assert traj.sample(t).yaw_rate == 0.0


def test_infeasible_timing_is_stretched_within_limits():
    req = _static_request(1.0, distance=2.5)
    tight = GraspPlanRequest(req.start, req.target, 1.0, t_g_s=2.3, t_f_s=3.6)
    limits = PlannerLimits(max_accel_m_s2=1.5)
    traj = plan_grasp(tight, limits)
    assert traj.stretch > 1.0
    ts = np.linspace(traj.t0_s, traj.t_end_s, 400)
    _, _, a = traj.sample_many(ts)
    assert np.linalg.norm(a, axis=1).max() <= 1.5


def test_grasp_too_fast_for_the_approach_is_refused_with_the_limit_named():
    req = _static_request(3.0, distance=0.6)
    with pytest.raises(PlanningError, match="acceleration"):
        plan_grasp(req, PlannerLimits(max_accel_m_s2=3.0))
    with pytest.raises(PlanningError, match="speed limit"):
        plan_grasp(_static_request(5.0))


def test_non_finite_target_estimate_is_refused():
    req = _static_request()
    bad = GraspPlanRequest(req.start, TargetState(req.target.T_world_object, v_world=[np.nan, 0, 0]), 1.0)
    with pytest.raises(PlanningError, match="non-finite"):
        plan_grasp(bad)


@pytest.mark.parametrize("speed", [0.5, 1.25, 3.0])
def test_default_grasp_never_dips_below_the_grasp_point(speed):
    req = _static_request(speed)
    traj = plan_grasp(req)
    p, _, _ = traj.sample_many(np.linspace(traj.t0_s, traj.t_end_s, 500))
    assert p[:, 2].min() > 0.75 + 0.215 - 0.05


def test_an_end_point_that_climbs_is_refused_for_dipping_into_the_table():
    req = _static_request(1.25)
    climb = GraspPlanRequest(req.start, req.target, 1.25, end_offset_m=(1.25, 0.0, 0.3))
    with pytest.raises(PlanningError, match="dip below the grasp point.*end point"):
        plan_grasp(climb)
