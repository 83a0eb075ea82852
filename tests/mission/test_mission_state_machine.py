"""The grasp mission's phases, gripper timing and aborts on a kinematic vehicle."""

from dataclasses import replace

import numpy as np
import pytest

from fly.mission.config import MissionConfig, ObservationConfig
from fly.mission.machine import GraspMission, TargetPrior
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3
from tests.mission.mission_fakes import FakeGripper, Faults, HermitePlanner, KinematicVehicle, TruthTracker

T_OBJ = SE3.from_yaw(0.3, [3.0, 1.0, 0.75])  # on a table


def _mission(faults=None, planner=None, v_target=(0, 0, 0), prior=None, config=None, speed=1.0, track=False):
    veh = KinematicVehicle(faults=faults)
    tracker = TruthTracker(veh, T_OBJ, v_target)
    grip = FakeGripper()
    m = GraspMission(
        veh,
        grip,
        tracker,
        planner or HermitePlanner(),
        load_object("medkit"),
        prior or TargetPrior(T_OBJ.t + [0.2, -0.1, 0.0]),
        speed,
        config=config,
        rng=np.random.default_rng(1),
        track_target=track,
    )
    return m, veh, grip


def _names(res):
    return [e[1] for e in res.events]


def test_mission_runs_every_phase_in_order_and_closes_at_the_grasp_point():
    m, veh, grip = _mission()
    res = m.run()
    assert res.completed and res.reason == "" and res.landed
    names = _names(res)
    order = [
        "takeoff",
        "gripper_observation",
        "observe",
        "converged",
        "align",
        "aligned",
        "plan",
        "execute",
        "gripper_pre_grasp",
        "grasp_trigger",
        "gripper_closed",
        "grasp_close",
        "impulse",
        "hover",
        "land",
        "landed",
        "outcome",
    ]
    assert [n for n in names if n in order] == order
    assert grip.history == ["observation", "pre_grasp", "closed"]
    assert res.close_trigger == "distance"
    # the close command leads the grasp point by speed x lead (the gripper's latency), within one tick
    trig = next(e[2] for e in res.events if e[1] == "grasp_trigger")
    lead_m = 1.0 * m.cfg.approach.grasp_trigger_lead_s
    assert -lead_m - 1e-6 <= trig["along_axis_m"] <= -lead_m + 1.0 * m.dt * 1.5
    gp = T_OBJ.t + [0, 0, 0.215]
    # the grasp was flown along the object's grasp axis (medkit x), from the side the drone was on
    trig = next(e for e in res.events if e[1] == "plan")
    np.testing.assert_allclose(trig[2]["grasp_point"], gp, atol=1e-9)


def test_impulse_adds_vertical_feed_forward_after_closing():
    m, veh, _ = _mission()
    res = m.run()
    cfg = m.cfg.approach
    after = [sp for sp in veh.sent if res.t_close_s <= sp.t_s < res.t_close_s + cfg.impulse_duration_s]
    before = [sp for sp in veh.sent if res.t_close_s - 0.3 <= sp.t_s < res.t_close_s]
    assert (
        after
        and min(sp.a_world[2] for sp in after) > max(sp.a_world[2] for sp in before) + 0.5 * cfg.impulse_accel_m_s2
    )


def test_target_never_visible_aborts_and_lands_with_reason():
    m, veh, grip = _mission(faults=Faults(target_visible=False))
    res = m.run()
    assert not res.completed and res.landed and res.phase == "observe"
    assert res.reason.startswith("target never seen")
    assert ("abort" in _names(res)) and _names(res)[-2:] == ["landed", "outcome"]
    assert "closed" not in grip.history and not veh.in_air


def test_target_lost_before_planning_aborts():
    # visible at the observation point, hidden a little after convergence (during the alignment)
    m0, _, _ = _mission()
    t_conv = next(e[0] for e in m0.run().events if e[1] == "converged")
    m, _, _ = _mission(faults=Faults(target_hidden_from_s=t_conv + 0.1))
    res = m.run()
    assert not res.completed and res.reason.startswith("target lost before planning: estimate stale")
    assert res.phase in ("align", "settle")


def test_vehicle_estimate_stale_mid_approach_aborts():
    m0, _, _ = _mission()
    t_plan = m0.run().t_plan_s
    m, veh, grip = _mission(faults=Faults(estimate_freeze_at_s=t_plan + 0.5))
    res = m.run()
    assert res.phase == "execute" and res.reason.startswith("vehicle estimate stale")
    assert res.landed and "closed" not in grip.history


def test_a_stale_estimate_on_a_silent_link_is_reported_as_the_link_lost():
    m0, _, _ = _mission()
    t_plan = m0.run().t_plan_s
    m, _, grip = _mission(faults=Faults(estimate_freeze_at_s=t_plan + 0.5, link_silent=True))
    res = m.run()
    assert res.phase == "execute" and res.reason.startswith("link lost: nothing received"), res.reason
    assert res.landed and "closed" not in grip.history


def test_one_late_estimate_read_that_is_fresh_a_control_period_later_does_not_abort():
    m0, _, _ = _mission()
    t_plan = m0.run().t_plan_s
    m, _, grip = _mission(faults=Faults(estimate_late_once_at_s=t_plan + 0.5))
    res = m.run()
    assert res.completed and res.reason == "", res.reason
    assert grip.history[-1] == "closed"


def test_nan_setpoint_is_never_sent_and_aborts():
    m, veh, _ = _mission(planner=HermitePlanner(nan_after_s=0.5))
    res = m.run()
    assert res.reason == "setpoint refused: setpoint not finite (NaN/inf)" and res.phase == "execute"
    assert all(sp.is_finite() for sp in veh.sent)


def test_setpoint_far_from_the_estimate_is_refused():
    class Jumpy(HermitePlanner):
        def plan(self, *a):
            tr = super().plan(*a)
            tr.rel_start = np.zeros(3)
            orig = tr.setpoint
            tr.setpoint = lambda t, target: (lambda sp: type(sp)(sp.t_s, sp.p_world + [0, 2.0, 0.0]))(orig(t, target))
            return tr

    m, veh, _ = _mission(planner=Jumpy())
    res = m.run()
    assert res.reason.startswith("setpoint refused: setpoint") and "from the vehicle estimate" in res.reason
    assert max(sp.p_world[1] for sp in veh.sent) < T_OBJ.t[1] + 1.0  # the shifted setpoints never went out


def test_observation_point_outside_the_geofence_is_refused():
    cfg = MissionConfig(observation=ObservationConfig(distance_m=(13.0, 13.5)))
    m, veh, _ = _mission(config=cfg)
    res = m.run()
    assert res.phase == "observe" and "geofence" in res.reason
    assert all(np.all(sp.p_world >= -8.0) and np.all(sp.p_world <= 8.0) for sp in veh.sent)


def test_vehicle_failsafe_aborts_with_its_flags():
    m, _, _ = _mission(faults=Faults(failsafe_at_s=4.0))
    res = m.run()
    assert res.reason == "vehicle failsafe: autopilot failsafe"


def test_moving_target_is_tracked_through_the_grasp():
    m, veh, _ = _mission(v_target=(0.15, 0.0, 0.0), track=True)
    res = m.run()
    assert res.completed, res.reason
    gp_at_close = T_OBJ.t + np.array([0.15, 0, 0]) * res.t_close_s + [0, 0, 0.215]
    np.testing.assert_allclose(res.grasp_point_at_close, gp_at_close, atol=0.02)
    i_close = int(np.argmin([abs(sp.t_s - res.t_close_s) for sp in veh.sent]))
    assert np.linalg.norm(veh.sent[i_close].p_world - gp_at_close) < 0.05


def test_bad_speed_is_rejected():
    with pytest.raises(ValueError, match="grasp speed must be a positive"):
        _mission(speed=float("nan"))


def test_mission_flies_the_min_snap_planner_through_the_grasp_point():
    from fly.mission.planning import MinSnapGraspPlanner

    m, veh, grip = _mission(planner=MinSnapGraspPlanner())
    res = m.run()
    assert res.completed, res.reason
    np.testing.assert_allclose(res.grasp_point_at_close, T_OBJ.t + [0, 0, 0.215], atol=1e-9)
    # closed one gripper latency before the planned grasp time (the kinematic vehicle tracks exactly)
    lead = m.cfg.approach.grasp_trigger_lead_s
    assert -lead - 1.5 * m.dt < res.t_close_s - res.t_grasp_planned_s < -lead + 1.5 * m.dt


def test_moving_target_lost_mid_approach_aborts_after_the_prediction_horizon():
    m0, _, _ = _mission(v_target=(0.15, 0.0, 0.0), track=True, speed=0.5)
    t_plan = m0.run().t_plan_s
    m, veh, grip = _mission(
        faults=Faults(target_hidden_from_s=t_plan + 0.2), v_target=(0.15, 0.0, 0.0), track=True, speed=0.5
    )
    res = m.run()
    assert res.phase == "execute" and res.reason.startswith("target lost during the approach: estimate stale")
    t_abort = next(e[0] for e in res.events if e[1] == "abort")
    assert t_abort - (t_plan + 0.2) == pytest.approx(m.cfg.safety.target_predict_limit_s, abs=3 * m.dt)
    assert "closed" not in grip.history and res.landed


def test_the_settle_filter_passes_a_held_offset_and_smooths_jitter():
    """The settle test's low-pass (issue 17): a step reaches 1 - 1/e after one time constant whatever the tick
    spacing, and zero-mean jitter at a few Hz (SIH's reported speed in hover) comes out much smaller."""
    from fly.mission.machine import SettleFilter

    f = SettleFilter(1.1)
    f.update(0.0, np.zeros(3), np.zeros(3))
    for k in range(1, 56):  # 1.1 s at 50 Hz
        p, _ = f.update(k * 0.02, np.array([0.1, 0, 0]), np.zeros(3))
    assert p[0] == pytest.approx(0.1 * (1 - np.exp(-1.0)), rel=1e-9)
    g = SettleFilter(1.1)
    g.update(0.0, np.zeros(3), np.zeros(3))
    p, _ = g.update(1.1, np.array([0.1, 0, 0]), np.zeros(3))  # one late tick: the same weight
    assert p[0] == pytest.approx(0.1 * (1 - np.exp(-1.0)), rel=1e-9)
    h, out = SettleFilter(1.1), []
    for k in range(500):
        _, v = h.update(k * 0.02, np.zeros(3), np.array([0.15 * np.sin(2 * np.pi * 3 * k * 0.02), 0, 0]))
        out.append(abs(v[0]))
    assert max(out[100:]) < 0.01
    raw = SettleFilter(0.0)
    raw.update(0.0, np.zeros(3), np.zeros(3))
    assert raw.update(0.02, np.ones(3), np.ones(3))[0] == pytest.approx(np.ones(3))  # 0: the instantaneous value


def test_px4_flights_settle_on_the_position_loop_time_constant_unless_configured():
    from dataclasses import replace

    from fly.app.config import FlightConfig
    from fly.app.px4_flight import PX4_SETTLE_FILTER_S, with_px4_settle_filter

    cfg = FlightConfig()
    assert cfg.mission.approach.settle_filter_s is None
    assert with_px4_settle_filter(cfg).mission.approach.settle_filter_s == pytest.approx(2.0 / 1.8)
    assert PX4_SETTLE_FILTER_S == pytest.approx(2.0 / 1.8)  # 2 / MPC_XY_VEL_P_ACC (PX4 default 1.8)
    mine = replace(cfg, mission=replace(cfg.mission, approach=replace(cfg.mission.approach, settle_filter_s=0.0)))
    assert with_px4_settle_filter(mine).mission.approach.settle_filter_s == 0.0


def test_a_moving_start_that_jumps_is_slid_to_with_the_slide_in_the_velocity_feedforward():
    """A moving target's aligned start can jump (a new estimate): the settle hold slides there at transit speed,
    and the velocity it sends carries that slide, so position and velocity feed-forward agree (issue 17: PX4
    followed the start's own velocity while the position slid the other way, 0.6 m off)."""
    from fly.mission.machine import Phase

    m, veh, _ = _mission(v_target=(0.1, 0.0, 0.0), track=True, speed=0.5)
    jump = {"t": None}
    predict = m.tracker.predict

    def jumping(t):
        est = predict(t)
        if est is None or m.phase is not Phase.SETTLE:
            return est
        jump["t"] = jump["t"] if jump["t"] is not None else t
        return replace(est, T_world_object=SE3(est.T_world_object.R, est.T_world_object.t + [0.0, 0.5, 0.0]))

    m.tracker.predict = jumping
    res = m.run()
    assert res.completed, res.reason
    t_aligned = next(e[0] for e in res.events if e[1] == "aligned")
    sent = [sp for sp in veh.sent if jump["t"] + m.dt < sp.t_s < t_aligned]
    rates = [(b.p_world - a.p_world) / (b.t_s - a.t_s) for a, b in zip(sent[:-1], sent[1:])]
    assert max(np.linalg.norm(r - b.v_world) for r, b in zip(rates, sent[1:])) < 0.05
    assert max(float(np.linalg.norm(r)) for r in rates) > 0.9  # it did slide, at the transit speed


class _HalfTurnedAfter(TruthTracker):
    """The true pose, but its heading half a turn off from ``t_turn`` on (a symmetric object's canonical pose,
    or a cylinder's front and back keypoints taken for each other)."""

    t_turn = 6.0

    def predict(self, t):
        e = super().predict(t)
        if e is None or t < self.t_turn:
            return e
        return replace(e, T_world_object=e.T_world_object @ SE3.from_yaw(np.pi))


def test_an_estimate_that_turns_by_half_a_turn_after_the_align_keeps_its_approach():
    """Between the align (5 s) and the plan (8 s) the estimate's heading jumps by pi: the mission keeps flying
    the grasp axis from the side it aligned on (a flag fixed at the align reversed it: 'plan refused: start is
    2.50 m ahead of the grasp point')."""
    from fly.mission.planning import MinSnapGraspPlanner

    veh = KinematicVehicle()
    m = GraspMission(
        veh,
        FakeGripper(),
        _HalfTurnedAfter(veh, T_OBJ),
        MinSnapGraspPlanner(),
        load_object("medkit"),
        TargetPrior(T_OBJ.t + [0.2, -0.1, 0.0]),
        1.0,
        rng=np.random.default_rng(1),
    )
    res = m.run()
    assert res.completed, res.reason
    np.testing.assert_allclose(res.grasp_point_at_close, T_OBJ.t + [0, 0, 0.215], atol=1e-9)
    align = next(e[0] for e in res.events if e[1] == "align")
    assert align < _HalfTurnedAfter.t_turn < next(e[0] for e in res.events if e[1] == "plan")
