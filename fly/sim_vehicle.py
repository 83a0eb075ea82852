"""The simulator behind the :mod:`fly.interfaces` protocols.

* :class:`SimVehicle` (``VEHICLES["sim"]``) - :class:`fly.sim.SimWorld` (500 Hz physics
  + geometric adaptive controller flying on the mocap/VIO estimate) in lockstep
  (or paced); take-off and landing are flown with setpoints like PX4's.
* :class:`SimCamera` (``CAMERAS["sim"]``) - the D455 at its frame rate from the
  vehicle's *true* pose: geometry-only frames (``truth`` = true ``T_cam_object``,
  the oracle keypoint source needs no image) or images from the foundation
  renderer (:mod:`softdrone_core.render`).
* :class:`SimGripper` (``GRIPPERS["sim"]``) - named states with the winch angles of
  the gripper states file; "closed" takes ``close_latency_s`` and then the grasp
  model (:mod:`fly.grasp_model`) decides, from the true poses, whether the object
  is caught (its mass is then carried).
* :class:`MocapTargetTracker` - motion capture of the target (mocap mode).

:class:`SimFaults` injects the faults the tests need (hidden target, frozen
vehicle estimate mid-approach, autopilot failsafe, gripper without ack).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from softdrone_core.camera import PinholeCamera
from softdrone_core.errors import FlightError
from softdrone_core.grasp_bounds import GripperDims
from softdrone_core.objects import ObjectModel
from softdrone_core.transforms import SE3

from .grasp_model import GraspResult, evaluate_grasp
from .gripper_states import GripperCommand, gripper_command
from .interfaces import (
    CAMERAS,
    GRIPPERS,
    VEHICLES,
    CameraFrame,
    Setpoint,
    TargetEstimate,
    VehicleHealth,
    VehicleState,
)
from .planner.moves import plan_move
from .sim import SimWorld
from .sim.targets import TargetMotion

# a hidden target is placed 10 m behind the camera: every keypoint projects behind it
_T_CAM_HIDDEN = SE3(np.eye(3), (0.0, 0.0, -10.0))


@dataclass(frozen=True)
class SimFaults:
    """Faults to inject (all off by default)."""

    target_hidden: bool = False  # the camera never sees the target
    target_hidden_from_s: float | None = None  # ... from this flight time on
    estimate_freeze_within_m: float | None = None  # the vehicle estimate stops updating once the drone is this
    #                                                close (horizontally) to the target: stale mid-approach
    failsafe_at_s: float | None = None  # the autopilot reports a failsafe from this time
    gripper_no_ack: bool = False  # the gripper never acknowledges


class SimVehicle:
    """:class:`fly.interfaces.Vehicle` over :class:`fly.sim.SimWorld`.

    ``target`` (the target motion) is only used for the fault that freezes the
    estimate near the target. ``paced`` keeps the simulation at wall-clock pace.
    """

    def __init__(
        self,
        world: SimWorld,
        faults: SimFaults | None = None,
        target: TargetMotion | None = None,
        paced: bool = False,
        control_rate_hz: float = 50.0,
    ) -> None:
        self.world = world
        self.faults = faults or SimFaults()
        self.target = target
        self.paced = paced
        self.dt = 1.0 / control_rate_hz
        self._frozen: VehicleState | None = None
        self._events: list[tuple[float, int, Callable[[], None]]] = []
        self._n_events = 0
        self.refused_setpoints = 0
        self.sent_setpoints = 0
        self.t_land_command_s: float | None = None

    # ---- clock and scheduled events -------------------------------------
    def now(self) -> float:
        return self.world.t_s

    def schedule(self, t_s: float, fn: Callable[[], None]) -> None:
        """Run ``fn`` at flight time ``t_s`` (physics-step resolution), e.g. the gripper closing."""
        heapq.heappush(self._events, (float(t_s), self._n_events, fn))
        self._n_events += 1

    def wait(self, dt_s: float) -> None:
        w = self.world
        t_end = w.t_s + dt_s
        step = w.cfg.dt_s
        while w.t_s < t_end - 0.5 * step:
            if self._events:
                while self._events and self._events[0][0] <= w.t_s + 1e-12:
                    heapq.heappop(self._events)[2]()
                n = int(round((min(t_end, self._events[0][0] if self._events else t_end) - w.t_s) / step))
                w.advance(max(1, n) * step, paced=self.paced)
            else:
                w.advance(t_end - w.t_s, paced=self.paced)
        while self._events and self._events[0][0] <= w.t_s + 1e-12:
            heapq.heappop(self._events)[2]()

    # ---- state ----------------------------------------------------------
    def state(self) -> VehicleState:
        est = self.world.estimate()
        f = self.faults
        if f.estimate_freeze_within_m is not None and self.target is not None and self._frozen is None:
            d = self.world.true_state().p_world - self.target.pose(self.world.t_s).t
            if math.hypot(d[0], d[1]) < f.estimate_freeze_within_m:
                self._frozen = est
        return self._frozen if self._frozen is not None else est

    def ground_truth(self) -> VehicleState:
        return self.world.true_state()

    def health(self) -> VehicleHealth:
        f = self.faults
        msgs = ("vehicle crashed",) if self.world.body.crashed else ()
        return VehicleHealth(failsafe=f.failsafe_at_s is not None and self.world.t_s >= f.failsafe_at_s, messages=msgs)

    # ---- commands -------------------------------------------------------
    def arm(self) -> None:
        if self.world.body.crashed:
            raise FlightError("arming refused: the vehicle is wrecked")
        self.world.arm()

    def disarm(self) -> None:
        if self.world.in_air:
            raise FlightError("disarm refused: the vehicle is in the air")
        self.world.disarm()

    def send_setpoint(self, sp: Setpoint) -> None:
        self.sent_setpoints += 1
        if not self.world.set_setpoint(sp):
            self.refused_setpoints += 1  # the controller's own guard (never reached through the mission)

    def _fly_to(self, p_world, yaw_rad: float, speed_m_s: float, timeout_s: float, done: Callable[[], bool]) -> bool:
        est = self.world.estimate()
        move = plan_move(self.now(), est.p_world, p_world, est.yaw_rad, yaw_rad, speed_m_s)
        t_stop = self.now() + timeout_s
        while self.now() < t_stop:
            self.world.set_setpoint(move.sample(self.now()))
            self.wait(self.dt)
            if self.now() >= move.t_end_s and done():
                return True
        return False

    def takeoff(self, height_m: float, timeout_s: float = 10.0) -> None:
        if not self.world.armed:
            raise FlightError("takeoff refused: not armed")
        est = self.world.estimate()
        goal = est.p_world + np.array([0.0, 0.0, height_m])
        ok = self._fly_to(
            goal,
            est.yaw_rad,
            0.8,
            timeout_s,
            lambda: float(np.linalg.norm(self.world.estimate().p_world - goal)) < 0.10,
        )
        if not ok:
            raise FlightError(f"takeoff to {height_m:.2f} m did not complete within {timeout_s:.0f} s")

    def hold(self) -> None:
        est = self.world.estimate()
        self.world.set_setpoint(Setpoint.hold(self.now(), est.p_world, est.yaw_rad))

    def land(self, timeout_s: float = 30.0) -> bool:
        """Descend at 0.5 m/s to below the surface under the vehicle, then disarm on touchdown."""
        self.t_land_command_s = self.now() if self.t_land_command_s is None else self.t_land_command_s
        w = self.world
        est = w.estimate()
        ground = w.body.surface_height(*w.body.p[:2])
        goal = np.array([est.p_world[0], est.p_world[1], ground - 0.3])  # aim below: touch down, then stop
        move = plan_move(self.now(), est.p_world, goal, est.yaw_rad, est.yaw_rad, 0.5)
        t_stop = self.now() + timeout_s
        while self.now() < t_stop:
            if w.body.on_ground:
                self.wait(0.3)  # settle on the legs
                w.disarm()
                return True
            w.set_setpoint(move.sample(self.now()))
            self.wait(self.dt)
        return False

    def close(self) -> None:
        pass

    @property
    def setpoint_intervals_s(self) -> tuple[float, ...]:
        return ()  # setpoints are taken in-process, no stream to measure


# ---------------------------------------------------------------------------
class PoseTruth(Protocol):
    """Where the camera sees from: the simulated vehicle's truth (or, for a virtual target on a real vehicle,
    the pose the vehicle reports)."""

    def ground_truth(self) -> VehicleState: ...


class SimCamera:
    """The D455 on the simulated drone: frames at ``rate_hz`` from the true body pose.

    ``renderer`` (a :class:`softdrone_core.render.Renderer` of the flight scene)
    draws colour + depth; without it, frames carry only the true ``T_cam_object``
    (for the oracle keypoint source). ``target_pose(t)`` is the object's true pose. ``rows`` = (v0, v1): the
    image rows the perception reads (a bottom-half detector): only those are rendered.
    """

    def __init__(
        self,
        vehicle: PoseTruth,
        camera: PinholeCamera,
        T_body_camera: SE3,
        target_pose: Callable[[float], SE3],
        rate_hz: float = 30.0,
        renderer=None,
        rng: np.random.Generator | None = None,
        faults: SimFaults | None = None,
        rows: tuple[int, int] | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.camera = camera
        self.rows = rows
        self.T_body_camera = T_body_camera
        self.target_pose = target_pose
        self.period = 1.0 / rate_hz
        self.renderer = renderer
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.faults = faults or SimFaults()
        self._next_t = 0.0
        self.frames = 0

    def _hidden(self, t: float) -> bool:
        f = self.faults
        return f.target_hidden or (f.target_hidden_from_s is not None and t >= f.target_hidden_from_s)

    def read(self, t_s: float) -> CameraFrame | None:
        if t_s + 1e-9 < self._next_t:
            return None
        self._next_t = max(self._next_t + self.period, t_s - self.period)
        truth = self.vehicle.ground_truth()
        T_world_cam = truth.T_world_body @ self.T_body_camera
        T_world_obj = self.target_pose(t_s)
        T_cam_obj = T_world_cam.inverse() @ T_world_obj
        if self._hidden(t_s):
            T_cam_obj = _T_CAM_HIDDEN
            T_world_obj = T_world_cam @ _T_CAM_HIDDEN
        self.frames += 1
        if self.renderer is None:
            return CameraFrame(t_s, self.camera, truth=T_cam_obj)
        fr = self.renderer.render(self.camera, T_world_cam, self.rng, T_world_object=T_world_obj, rows=self.rows)
        return CameraFrame(t_s, self.camera, rgb=fr.rgb, depth_m=fr.depth_m, truth=T_cam_obj)


# ---------------------------------------------------------------------------
class SimGripper:
    """The soft gripper in the simulator: acknowledged states, closing with a latency
    (mean ``close_latency_s``, Gaussian jitter ``latency_jitter_s``: servo and tendon release).

    When "closed" completes, :func:`fly.grasp_model.evaluate_grasp` judges the
    true poses; a caught object's mass (and momentum) is attached to the vehicle
    and it rides along from then on (``carried``).
    """

    def __init__(
        self,
        vehicle: SimVehicle,
        states: dict[str, GripperCommand],
        object_model: ObjectModel,
        target: TargetMotion,
        grasp_offset_m: float,
        close_latency_s: float = 0.05,
        faults: SimFaults | None = None,
        latency_jitter_s: float = 0.0,
        rng: np.random.Generator | None = None,
        gripper_dims: GripperDims | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.states = states
        self.obj = object_model
        self.target = target
        self.grasp_offset_m = grasp_offset_m
        self.close_latency_s = close_latency_s
        self.latency_jitter_s = latency_jitter_s
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.faults = faults or SimFaults()
        self.gripper_dims = (
            gripper_dims  # the S1 dimensions the verdict uses (None: the paper's); the flight's drone.yaml
        )
        self._state: str | None = None
        self._angles = (0.0, 0.0)
        self.result: GraspResult | None = None
        self.t_closed_s: float | None = None
        self.T_body_object: SE3 | None = None  # where the caught object sits in the gripper

    @property
    def state(self) -> str | None:
        return self._state

    def set_state(self, name: str, timeout_s: float = 0.5) -> bool:
        cmd = gripper_command(self.states, name)
        if self.faults.gripper_no_ack:
            return False
        self._state = name
        self._angles = (cmd.front_winch_rad, cmd.rear_winch_rad)
        if name == "closed" and self.t_closed_s is None:
            latency = max(0.0, self.close_latency_s + self.latency_jitter_s * float(self.rng.standard_normal()))
            self.vehicle.schedule(self.vehicle.now() + latency, self._close)
        return True

    def winch_angles_rad(self) -> tuple[float, float]:
        return self._angles

    def check(self, timeout_s: float = 1.0) -> None:
        return None

    def close(self) -> None:
        return None

    def _close(self) -> None:
        v = self.vehicle
        t = v.now()
        truth = v.ground_truth()
        T_wo = self.target.pose(t)
        self.t_closed_s = t
        self.result = evaluate_grasp(
            truth.T_world_body, T_wo, self.obj, self.gripper_dims, grasp_offset_m=self.grasp_offset_m
        )
        if self.result.within_bounds():
            self.T_body_object = truth.T_world_body.inverse() @ T_wo
            v.world.attach_payload(self.obj.mass_kg, tuple(self.T_body_object.t.tolist()), self.target.state(t).v_world)

    def object_pose(self, t_s: float) -> SE3:
        """True object pose: its motion until caught, then carried by the vehicle."""
        if self.T_body_object is not None:
            return self.vehicle.ground_truth().T_world_body @ self.T_body_object
        return self.target.pose(t_s)


# ---------------------------------------------------------------------------
class MocapTargetTracker:
    """Motion capture of the target: true pose + mm noise, at every call (no camera)."""

    def __init__(
        self,
        target_pose: Callable[[float], SE3],
        target_state: Callable[[float], object],
        rng: np.random.Generator,
        noise_m: float = 0.001,
    ) -> None:
        self.target_pose = target_pose
        self.target_state = target_state
        self.rng = rng
        self.noise_m = noise_m
        self.last_record = None  # motion capture makes no measurement records

    def update(self, frame: CameraFrame, T_world_body: SE3) -> TargetEstimate | None:
        return self.predict(frame.stamp_s)

    def predict(self, t_s: float) -> TargetEstimate | None:
        T = self.target_pose(t_s)
        st = self.target_state(t_s)
        p = T.t + self.rng.normal(0.0, self.noise_m, 3)
        cov = np.diag([1e-6] * 3 + [self.noise_m**2] * 3)
        return TargetEstimate(
            t_s, SE3(T.R, p), np.asarray(st.v_world), np.asarray(st.omega_world), cov, cov, 0, True, 0.0
        )


@VEHICLES.register("sim")
def _make_sim_vehicle(**kwargs) -> SimVehicle:
    return SimVehicle(**kwargs)


@CAMERAS.register("sim")
def _make_sim_camera(**kwargs) -> SimCamera:
    return SimCamera(**kwargs)


@GRIPPERS.register("sim")
def _make_sim_gripper(**kwargs) -> SimGripper:
    return SimGripper(**kwargs)
