"""Issue 17, deliver 2: the mission judges the grasp at closure against the S1 bounds on all three axes, from
the best poses it has, and never says ``success`` without a target truth."""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest

from fly.app.flight import ClosureSnapshot, judge_grasp
from fly.app.px4_flight import Px4MissionFile, fly_mission
from fly.gripper_states import load_gripper_states
from fly.hardware.gripper_virtual import VirtualGripper
from fly.sim import SimWorld
from fly.sim_vehicle import SimVehicle
from softdrone_core.flightlog import read_flight
from softdrone_core.grasp_bounds import GripperDims
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3

TARGET = [2.5, 0.3, 0.75, 0.2]
OFFSET_Y_M = 0.61  # the estimate off the truth, sideways: PX4 SIH's EKF2 showed up to 1.7 m


def _silent(_):
    pass


def _offset_estimate(world: SimWorld, offset) -> SimWorld:
    """The vehicle flies (and reports) an estimate that is off the truth by a constant ``offset``, as PX4's local
    estimate was off SIH's truth: perception, seen from the reported pose, puts the virtual target where it is,
    so the vehicle flies its *estimate* onto the grasp point and the true gripper misses by the offset."""
    update = world.estimator.update

    def biased(dt, p, v):
        p_est, v_est, att = update(dt, p, v)
        return tuple(np.add(p_est, offset)), v_est, att

    world.estimator.update = biased
    return world


@pytest.mark.slow
def test_a_lateral_miss_at_closure_is_a_failure_with_the_error_and_the_bound(tmp_path):
    world = _offset_estimate(SimWorld(), (0.0, OFFSET_Y_M, 0.0))
    res = fly_mission(
        SimVehicle(world),
        VirtualGripper(load_gripper_states()),
        load_object("medkit"),
        0.5,
        "oracle",
        SE3.from_yaw(TARGET[3], TARGET[:3]),
        None,
        "none",
        Px4MissionFile(),
        3,
        tmp_path / "f",
        False,
        _silent,
    )
    assert not res.success and res.outcome == "failure"
    # the worst axis first: "grasp missed: lateral error +59.7 cm beyond the bound 5.1 cm, longitudinal error ..."
    m = re.match(r"grasp missed: lateral error ([+-]\d+\.\d) cm beyond the bound (\d+\.\d) cm(, |$)", res.reason)
    assert m, res.reason
    # the estimate was 61 cm to the left (+y) of the truth, so the true gripper closed 61 cm to the right of the
    # object: the object is to the gripper's left, lateral error + (grasp axis ~ +x after the 0.2 rad yaw)
    assert float(m.group(1)) == pytest.approx(100 * OFFSET_Y_M * np.cos(TARGET[3]), abs=6.0)
    assert float(m.group(2)) == pytest.approx(100 * (0.20 - 0.098) / 2, abs=0.05)
    meta = read_flight(tmp_path / "f").metadata
    assert meta["outcome"] == "failure" and meta["mission"]["completed"] is True  # the mission itself ran to the end
    assert meta["grasp"]["within_bounds"] is False and meta["grasp"]["judged_from"] == "vehicle truth, target truth"
    assert abs(meta["grasp"]["errors_m"][1]) > meta["grasp"]["bounds_m"][1]


def _res(**kw):
    base = {"completed": True, "t_close_s": 10.0, "reason": "", "grasp_point_at_close": None}
    return SimpleNamespace(**{**base, **kw})


def _closure(d_grip, target_from="truth"):
    obj = SE3.from_yaw(0.0, (1.0, 0.0, 0.75))
    body = SE3.from_yaw(0.0, obj.t + np.array([0.0, 0.0, 0.215]) - np.asarray(d_grip))
    return ClosureSnapshot(10.0, body, "estimate", obj, target_from)


def test_each_axis_is_judged_at_closure():
    obj, dims = load_object("medkit"), GripperDims()
    assert judge_grasp(_res(), _closure((0.02, 0.01, 0.0)), obj, dims, 0.215).outcome == "success"
    for d, axis in (((0.06, 0, 0), "longitudinal"), ((0, 0.06, 0), "lateral"), ((0, 0, 0.08), "vertical")):
        v = judge_grasp(_res(), _closure(d), obj, dims, 0.215)
        assert v.outcome == "failure" and v.reason.startswith(f"grasp missed: {axis} error"), v.reason


def test_without_target_truth_the_outcome_is_flown_with_the_estimated_errors():
    obj, dims = load_object("medkit"), GripperDims()
    v = judge_grasp(_res(), _closure((0.0, 0.01, 0.0), target_from="estimate"), obj, dims, 0.215)
    assert v.outcome == "flown" and not v.success
    assert "estimated grasp errors (+0.0, +1.0, +0.0) cm" in v.reason and v.grasp.judged_from.endswith("estimate")
    nothing = judge_grasp(_res(), ClosureSnapshot(10.0, SE3.identity(), "estimate", None, "none"), obj, dims, 0.215)
    assert nothing.outcome == "flown" and not nothing.success


def test_an_aborted_mission_or_one_that_never_closed_is_a_failure():
    obj, dims = load_object("medkit"), GripperDims()
    assert judge_grasp(_res(completed=False, reason="link lost"), None, obj, dims, 0.215).reason == "link lost"
    v = judge_grasp(_res(t_close_s=None), None, obj, dims, 0.215)
    assert v.outcome == "failure" and v.reason == "gripper never closed"


class _MovingVehicle:
    """Reports an estimate moving at 2 m/s along x, 12 cm before the grasp point (as the mission triggers at 2 m/s
    with its 0.06 s lead), and no truth (PX4)."""

    def __init__(self, p, v):
        self.p, self.v = np.asarray(p, float), np.asarray(v, float)

    def now(self):
        return 10.0

    def ground_truth(self):
        return None

    def state(self):
        return SimpleNamespace(T_world_body=SE3.from_yaw(0.0, self.p), v_world=self.v)


def test_the_closure_is_judged_where_the_fingers_close_not_where_they_were_commanded():
    """The mission commands "closed" grasp_trigger_lead_s early (the gripper's closing latency); the witness judges
    the pose close_latency_s later, carried on at the vehicle's velocity. At the command instant the 2 m/s grasp
    looked 12 cm short (issue 17 SITL flight: 'longitudinal error +12.2 cm beyond the bound')."""
    from fly.app.flight import GraspWitness

    obj_pose = SE3.from_yaw(0.0, (2.0, 0.0, 0.0))
    grasp_point = obj_pose.t + np.array([0.0, 0.0, 0.215])
    veh = _MovingVehicle(grasp_point - np.array([0.12, 0.0, 0.0]), (2.0, 0.0, 0.0))
    grip = VirtualGripper(load_gripper_states(None))
    late = GraspWitness(grip, veh, tracker=None, target_truth=lambda t: obj_pose, close_latency_s=0.06)
    assert late.set_state("closed")
    assert late.closure.t_s == pytest.approx(10.06)
    np.testing.assert_allclose(late.closure.T_world_body.t, grasp_point, atol=1e-9)
    obj, dims = load_object("medkit"), GripperDims()
    assert judge_grasp(_res(), late.closure, obj, dims, 0.215).outcome == "success"
    at_command = GraspWitness(VirtualGripper(load_gripper_states(None)), veh, None, lambda t: obj_pose)
    at_command.set_state("closed")
    v = judge_grasp(_res(), at_command.closure, obj, dims, 0.215)
    assert v.outcome == "failure" and "longitudinal error" in v.reason
