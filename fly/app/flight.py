"""``fly_one``: the one mission run behind every flight entry point (``fly sim``, ``fly campaign``,
``fly mission``), and the honest grasp verdict.

An entry point assembles the parts (:class:`FlightParts`: vehicle, gripper, tracker, planner, camera, prior)
from its :class:`fly.app.config.FlightConfig`; :func:`fly_one` flies the grasp mission with them, writes the
flight log, judges the grasp and records :class:`softdrone_core.flight_metadata.FlightMetadata` with the
resolved config.

The verdict (:func:`judge_grasp`): the grasp is evaluated at closure against the Supplementary Text S1 bounds on
all three axes, from the best poses there are - the vehicle's true pose where the backend knows it (the
simulator, sim-vehicle), else its estimate; the target's truth where there is one (the simulator, a virtual
target), else its estimate. ``success`` needs a target truth; without one (a real target on real hardware) the
outcome is ``flown`` with the estimated errors, never ``success`` without evidence.
"""

from __future__ import annotations

import contextlib
import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softdrone_core.config import to_dict
from softdrone_core.flight_metadata import (
    FlightMetadata,
    FlightTimes,
    GraspRecord,
    vec3,
)
from softdrone_core.flightlog import FlightLogWriter
from softdrone_core.grasp_bounds import GripperDims
from softdrone_core.objects import ObjectModel
from softdrone_core.transforms import SE3

from ..grasp_model import GraspResult, evaluate_grasp
from ..interfaces import Camera, Gripper, TargetTracker, Vehicle
from ..mission.machine import GraspMission, MissionResult, TargetPrior
from ..mission.planning import GraspPlanner
from ..mission.recorder import MissionRecorder
from ..sim.seeding import flight_seed_sequence
from .config import FlightConfig
from .outcome import MissionOutcome

STREAMS = ("scene", "world", "mission", "perception", "camera", "mocap", "gripper")


@dataclass(frozen=True)
class FlightStreams:
    """The independent random streams of one flight, spawned from its seed in this order (sim and PX4 alike)."""

    scene: np.random.Generator
    world: np.random.Generator
    mission: np.random.Generator
    perception: np.random.Generator
    camera: np.random.Generator
    mocap: np.random.Generator
    gripper: np.random.Generator

    @staticmethod
    def of(seed: int, object_name: str | None = None) -> FlightStreams:
        """``object_name``: mixed into the seed (:func:`fly.sim.flight_seed_sequence`), so that the same trial seed
        gives each object independent draws (issue 14)."""
        root = np.random.SeedSequence(seed) if object_name is None else flight_seed_sequence(seed, object_name)
        return FlightStreams(*(np.random.default_rng(s) for s in root.spawn(len(STREAMS))))


@dataclass
class FlightParts:
    """What :func:`fly_one` flies: the assembled parts and the mission's inputs."""

    vehicle: Vehicle
    gripper: Gripper
    tracker: TargetTracker
    planner: GraspPlanner
    obj: ObjectModel
    prior: TargetPrior
    speed_m_s: float
    camera: Camera | None = None
    target_truth: Callable[[float], SE3] | None = None  # the target's true pose (None: unknown, a real target)
    track_target: bool = False
    rng: np.random.Generator | None = None  # the mission's stream (observation point)
    preflight: Callable[[], str | None] | None = None  # checked before arming: a problem keeps it on the ground


@dataclass(frozen=True)
class Verdict:
    outcome: str  # success | failure | flown
    reason: str = ""
    grasp: GraspRecord | None = None

    @property
    def success(self) -> bool:
        return self.outcome == "success"


@dataclass(frozen=True)
class FlightRun:
    """One flown mission: its result, verdict and the wall/CPU time of the mission loop."""

    result: MissionResult
    verdict: Verdict
    mission_wall_s: float
    mission_cpu_s: float
    outcome: MissionOutcome


@dataclass
class ClosureSnapshot:
    t_s: float
    T_world_body: SE3
    body_from: str  # "truth" | "estimate"
    T_world_target: SE3 | None
    target_from: str  # "truth" | "estimate" | "none"


class GraspWitness:
    """A :class:`fly.interfaces.Gripper` wrapper that notes, when "closed" is acknowledged, the best vehicle pose
    (true where the vehicle knows it, else its estimate) and target pose (truth, else the tracker's estimate)
    at the moment the fingers close: ``close_latency_s`` after the acknowledgement (servo release and finger
    snap), the vehicle carried on at its velocity meanwhile. The mission triggers that much early
    (``grasp_trigger_lead_s``); judging the pose at the command instead would count the lead as a miss
    (12 cm at 2 m/s)."""

    def __init__(
        self,
        gripper: Gripper,
        vehicle: Vehicle,
        tracker: TargetTracker,
        target_truth: Callable[[float], SE3] | None,
        close_latency_s: float = 0.0,
    ) -> None:
        self.inner, self.vehicle, self.tracker, self.target_truth = gripper, vehicle, tracker, target_truth
        self.close_latency_s = float(close_latency_s)
        self.closure: ClosureSnapshot | None = None

    @property
    def state(self) -> str | None:
        return self.inner.state

    def set_state(self, name: str, timeout_s: float = 0.5) -> bool:
        ok = self.inner.set_state(name, timeout_s)
        if ok and name == "closed" and self.closure is None:
            self.closure = self._snapshot()
        return ok

    def _snapshot(self) -> ClosureSnapshot:
        dt = self.close_latency_s
        t = self.vehicle.now() + dt
        truth = self.vehicle.ground_truth()
        body, body_from = (truth, "truth") if truth is not None else (self.vehicle.state(), "estimate")
        T_body = body.T_world_body
        if dt > 0 and np.all(np.isfinite(body.v_world)):  # constant velocity over tens of ms: mm-level
            T_body = SE3(T_body.R, T_body.t + np.asarray(body.v_world, dtype=float) * dt)
        T_target: SE3 | None
        if self.target_truth is not None:
            T_target, target_from = self.target_truth(t), "truth"
        else:
            est = self.tracker.predict(t)
            T_target, target_from = (None, "none") if est is None else (est.T_world_object, "estimate")
        return ClosureSnapshot(t, T_body, body_from, T_target, target_from)

    def winch_angles_rad(self) -> tuple[float, float]:
        return self.inner.winch_angles_rad()

    def check(self, timeout_s: float = 1.0) -> None:
        self.inner.check(timeout_s)

    def close(self) -> None:
        self.inner.close()


def grasp_record(g: GraspResult, judged_from: str, grasp_point_world=None) -> GraspRecord:
    return GraspRecord(
        vec3(g.errors_m),
        vec3(g.bounds.as_array()),
        g.within_bounds(),
        g.reason,
        judged_from,
        None if grasp_point_world is None else vec3(grasp_point_world),
    )


def judge_grasp(
    res: MissionResult, closure: ClosureSnapshot | None, obj: ObjectModel, gripper: GripperDims, grasp_offset_m: float
) -> Verdict:
    """The mission's verdict from the poses at closure (see the module notes)."""
    if not res.completed:
        return Verdict("failure", res.reason)
    if res.t_close_s is None or closure is None:
        return Verdict("failure", res.reason or "gripper never closed")
    if closure.T_world_target is None:
        return Verdict("flown", "no target pose at closure: the grasp cannot be judged")
    g = evaluate_grasp(closure.T_world_body, closure.T_world_target, obj, gripper, grasp_offset_m=grasp_offset_m)
    judged = f"vehicle {closure.body_from}, target {closure.target_from}"
    rec = grasp_record(g, judged, res.grasp_point_at_close)
    if closure.target_from != "truth":
        errs = ", ".join(f"{e * 100:+.1f}" for e in g.errors_m)
        return Verdict(
            "flown",
            f"no target truth: estimated grasp errors ({errs}) cm "
            f"({'within' if g.within_bounds() else 'outside'} the S1 bounds)",
            rec,
        )
    if not g.within_bounds():
        return Verdict("failure", f"grasp missed: {g.reason}", rec)
    return Verdict("success", "", rec)


def fly_one(
    cfg: FlightConfig,
    parts: FlightParts,
    out: pathlib.Path,
    overwrite: bool,
    judge: Callable[[MissionResult], Verdict],
    metadata: Callable[[FlightRun], FlightMetadata],
    *,
    interruptible: bool = False,
    say: Callable[[str], None] | None = None,
) -> FlightRun:
    """Fly the grasp mission with ``parts``, log it to ``out``, judge it (``judge``) and write its metadata
    (``metadata``, which gets the finished run). ``interruptible``: SIGINT/SIGTERM abort through the mission's
    failsafe path (MAVLink flights; lockstep simulations are interrupted like any program)."""
    from ..mission.interrupt import describe as describe_interrupt
    from ..mission.interrupt import interrupt_guard

    guard = interrupt_guard() if interruptible else contextlib.nullcontext(None)
    with FlightLogWriter(out, overwrite=overwrite) as log, guard as stop:
        rec = MissionRecorder(log, cfg.mission.log_rate_hz, target_truth=parts.target_truth)
        kw = {} if stop is None else {"stop_requested": stop.reason}
        mission = GraspMission(
            parts.vehicle,
            parts.gripper,
            parts.tracker,
            parts.planner,
            parts.obj,
            parts.prior,
            float(parts.speed_m_s),
            cfg.mission,
            camera=parts.camera,
            recorder=rec,
            rng=parts.rng,
            track_target=parts.track_target,
            preflight=parts.preflight,
            **kw,
        )
        t_run, c_run = time.perf_counter(), time.process_time()
        res = mission.run()
        wall, cpu = time.perf_counter() - t_run, time.process_time() - c_run
        told = describe_interrupt(stop, res.phase, res.landed, cfg.mission.safety.abort_action) if stop else None
        if told and say is not None:
            say(told)
        verdict = judge(res)
        run = FlightRun(
            res, verdict, wall, cpu, MissionOutcome(verdict.success, verdict.reason, pathlib.Path(out), verdict.outcome)
        )
        log.finish(metadata(run).to_dict())
    return run


def mission_times(res: MissionResult, t_closed_s: float | None = None) -> FlightTimes:
    return FlightTimes(res.t_start_s, res.t_plan_s, res.t_grasp_planned_s, res.t_close_s, t_closed_s, res.t_end_s)


def mission_details(res: MissionResult) -> dict:
    return {
        "mission": {
            "completed": res.completed,
            "phase": res.phase,
            "reason": res.reason,
            "landed": res.landed,
            "close_trigger": res.close_trigger,
        },
        "target_at_plan": None
        if res.target_at_plan is None
        else {"p_world": [float(c) for c in res.target_at_plan.t], "yaw_rad": res.target_at_plan.yaw()},
    }


def config_record(cfg: FlightConfig) -> dict:
    return to_dict(cfg)


__all__ = ["FlightParts", "FlightRun", "FlightStreams", "GraspWitness", "Verdict", "fly_one", "judge_grasp"]
