"""The grasp mission as a state machine over the :mod:`fly.interfaces` protocols.

takeoff -> observe (fly to a randomised observation point, wait for a converged
target estimate within 1.25 m of the prior) -> align (fly to the aligned start on
the grasp axis) -> settle -> plan -> execute (gripper: observation -> pre-grasp
-> closed when the *estimated* position passes the trigger distance; optional
post-grasp vertical feed-forward) -> hover -> land.

Every control tick goes through :meth:`GraspMission._tick`: health, estimate
freshness, geofence and tracking error are checked, camera frames are fed to the
tracker, and the setpoint passes :func:`fly.mission.guard.check_setpoint` - the
only path to ``vehicle.send_setpoint``. Any problem raises :class:`MissionAbort`
with a one-line reason; the mission then holds and lands, and the reason is
logged. Time is ``vehicle.now()`` only, so the same code flies PX4 (issue 8).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import Enum

import numpy as np

from softdrone_core.errors import FlightError
from softdrone_core.objects import ObjectModel
from softdrone_core.transforms import SE3

from ..interfaces import (
    Camera,
    Gripper,
    Setpoint,
    TargetEstimate,
    TargetTracker,
    Vehicle,
    VehicleState,
)
from ..planner.grasp import DEFAULT_GRASP_OFFSET_M, grasp_frame, moving_frame_to_world
from ..planner.moves import plan_move
from ..planner.types import FlatState, TargetState
from . import geometry as geo
from .config import MissionConfig
from .guard import check_setpoint, outside_fence
from .interrupt import Interrupted, blocking_call
from .planning import GraspPlanner, PlannedGrasp, PlanningError
from .recorder import MissionRecorder

log = logging.getLogger(__name__)

MAX_CATCH_UP_TICKS = 5  # late by up to this many control periods: catch up; later: resume the cadence from now


class Phase(str, Enum):
    PREFLIGHT = "preflight"  # the mission's own checks, on the ground and not armed
    TAKEOFF = "takeoff"
    OBSERVE = "observe"
    ALIGN = "align"
    SETTLE = "settle"
    PLAN = "plan"
    EXECUTE = "execute"
    HOVER = "hover"
    LAND = "land"
    DONE = "done"


class MissionAbort(FlightError):
    """The mission stopped early; the message is the logged reason."""


@dataclass(frozen=True)
class TargetPrior:
    """Where the operator says the target roughly is (world ENU); yaw if known."""

    p_world: np.ndarray
    yaw_rad: float | None = None


@dataclass(frozen=True)
class MissionResult:
    """What happened. ``completed``: every phase ran and the vehicle landed without an abort."""

    completed: bool
    reason: str  # "" when completed, else the abort reason
    phase: str  # the phase the mission ended (or aborted) in
    landed: bool
    t_start_s: float
    t_end_s: float
    t_plan_s: float | None = None
    t_grasp_planned_s: float | None = None
    t_close_s: float | None = None  # gripper close command
    close_trigger: str | None = None  # "distance" | "time"
    target_at_plan: SE3 | None = None
    grasp_point_at_close: np.ndarray | None = None
    events: tuple[tuple[float, str, dict], ...] = field(default_factory=tuple)
    loop: dict = field(default_factory=dict)  # the achieved control-loop rate (see :func:`loop_stats`)


def loop_stats(tick_times_s, rate_hz: float, phases=None) -> dict:
    """Achieved control-loop timing from the flight-clock times of its ticks: mean rate, median / p99 /
    max period and the ticks that came more than half a period late (a deadline missed). With ``phases``
    (the phase of each tick) the periods are those inside a phase's loop; the steps between phases (the
    planner's solve, where the backend keeps streaming the last setpoint) are reported apart as gaps."""
    t = np.asarray(tick_times_s, dtype=float)
    if t.size < 2:
        return {"target_rate_hz": rate_hz, "ticks": int(t.size)}
    d = np.diff(t)
    same = np.ones(d.size, bool) if phases is None else np.array([a == b for a, b in zip(phases[:-1], phases[1:])])
    gaps, d = d[~same], d[same]
    if d.size == 0:
        return {"target_rate_hz": rate_hz, "ticks": int(t.size)}
    return {
        "target_rate_hz": float(rate_hz),
        "ticks": int(t.size),
        "rate_hz": float(1.0 / d.mean()),
        "median_period_s": float(np.median(d)),
        "p99_period_s": float(np.percentile(d, 99)),
        "max_period_s": float(d.max()),
        "late_ticks": int(np.count_nonzero(d > 1.5 / rate_hz)),
        "phase_changes": int(gaps.size),
        "max_phase_change_s": float(gaps.max()) if gaps.size else 0.0,
    }


class SettleFilter:
    """First-order low-pass (time constant ``tau_s``; 0: none) of the position and velocity offsets from the hold
    setpoint, started at the first sample; exact for any step (``1 - exp(-dt / tau)``), so a late tick weighs more."""

    def __init__(self, tau_s: float) -> None:
        self.tau_s = float(tau_s)
        self._t: float | None = None
        self._p = np.zeros(3)
        self._v = np.zeros(3)

    def update(self, t_s: float, dp: np.ndarray, dv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dp, dv = np.asarray(dp, dtype=float), np.asarray(dv, dtype=float)
        if self._t is None or self.tau_s <= 0:
            self._p, self._v = dp.copy(), dv.copy()
        else:
            k = 1.0 - math.exp(-max(0.0, t_s - self._t) / self.tau_s)
            self._p = self._p + k * (dp - self._p)
            self._v = self._v + k * (dv - self._v)
        self._t = t_s
        return self._p, self._v


def _estimate_to_state(est: TargetEstimate, static: bool) -> TargetState:
    if static:
        T = est.T_world_object
        return TargetState(SE3.from_yaw(T.yaw(), T.t), t_s=est.stamp_s)
    return TargetState(est.T_world_object, est.v_world, est.omega_world, t_s=est.stamp_s)


class GraspMission:
    """One grasp mission. ``run()`` flies it and returns a :class:`MissionResult`.

    ``camera`` may be None when the tracker gets its measurements elsewhere
    (motion capture of the target); ``track_target`` keeps the target estimate
    live during the grasp (moving targets) instead of freezing it at planning.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        gripper: Gripper,
        tracker: TargetTracker,
        planner: GraspPlanner,
        object_model: ObjectModel,
        prior: TargetPrior,
        speed_m_s: float,
        config: MissionConfig | None = None,
        camera: Camera | None = None,
        recorder: MissionRecorder | None = None,
        rng: np.random.Generator | None = None,
        track_target: bool = False,
        stop_requested: Callable[[], str | None] | None = None,
        preflight: Callable[[], str | None] | None = None,
    ) -> None:
        """``stop_requested``: polled every control tick; a non-empty reason (``"interrupted by SIGTERM"``,
        :mod:`fly.mission.interrupt`) aborts the mission through its failsafe path. ``preflight``: called once
        before arming; a problem (one line) ends the mission on the ground, never armed
        (:func:`fly.mission.preflight_checks.mission_check` on the prior: the geofence, the planner)."""
        if not (math.isfinite(speed_m_s) and speed_m_s > 0):
            raise ValueError(f"grasp speed must be a positive number of m/s, got {speed_m_s}")
        self.vehicle, self.gripper, self.tracker, self.planner = vehicle, gripper, tracker, planner
        self.camera = camera
        self.obj = object_model
        self.prior = prior
        self.speed = float(speed_m_s)
        self.cfg = config or MissionConfig()
        self.rec = recorder or MissionRecorder(None)
        self.rng = rng or np.random.default_rng(0)
        self.track_target = track_target
        self._preflight = preflight
        self.dt = 1.0 / self.cfg.control_rate_hz
        self.offset_m = self.cfg.grasp_offset_m if self.cfg.grasp_offset_m is not None else DEFAULT_GRASP_OFFSET_M
        self.phase = Phase.TAKEOFF
        self._sp: Setpoint | None = None
        self._est: TargetEstimate | None = None
        self._history: deque[TargetEstimate] = deque()
        self._flip = False
        self._axis_ref: np.ndarray | None = None  # the approach axis (world, horizontal) the grasp is flown along
        self._info: dict = {}
        self._check_tracking = False
        self._stop_requested = stop_requested
        self._next_tick: float | None = None
        self._tick_times: list[float] = []
        self._tick_phases: list[str] = []
        self._arm_asked = False
        self._land_failure = ""  # why a landing could not be commanded or confirmed (plain words for the operator)

    # ------------------------------------------------------------------ run
    def run(self) -> MissionResult:
        v = self.vehicle
        t_start = v.now()
        reason = ""
        landed = False
        try:
            problem = None
            if self._preflight is not None:
                self.phase = Phase.PREFLIGHT
                problem = self._preflight()
            if problem:
                self.rec.event(v.now(), "preflight", ok=False, detail=problem)
                raise MissionAbort(f"pre-flight check failed: {problem}; not arming")
            self._takeoff()
            self._observe()
            self._align()
            self._settle()
            traj, target = self._plan()
            target = self._execute(traj, target)
            self._hover(traj, target)
        except (MissionAbort, Interrupted) as exc:
            reason = str(exc)
        except FlightError as exc:  # the vehicle refused something (arming, takeoff)
            reason = f"vehicle: {exc}"
        except KeyboardInterrupt:  # Ctrl+C without fly.mission.interrupt's guard: land all the same
            reason = "interrupted by SIGINT (KeyboardInterrupt)"
        except Exception as exc:  # no internal error in the air: the same failsafe path as any abort
            log.exception("internal error in the %s phase; aborting the mission", self.phase.value)
            reason = f"internal error: {type(exc).__name__}: {exc}"
        phase = self.phase.value
        if reason:
            self.rec.event(v.now(), "abort", reason=reason, phase=phase)
            landed = self._abort_landing()
        else:
            landed = self._land()
            self.phase = Phase.DONE
        completed = not reason and landed
        if not reason and not landed:
            reason = "landing did not complete"
        if self._land_failure:
            reason = f"{reason}; {self._land_failure}"
        self.rec.event(v.now(), "outcome", completed=completed, reason=reason, phase=phase)
        loop = loop_stats(self._tick_times, self.cfg.control_rate_hz, self._tick_phases)
        return MissionResult(
            completed=completed,
            reason=reason,
            phase=phase,
            landed=landed,
            t_start_s=t_start,
            t_end_s=v.now(),
            events=tuple(self.rec.events),
            loop=loop,
            **self._info,
        )

    # ------------------------------------------------------------- the tick
    def _state(self) -> VehicleState:
        """The vehicle estimate, after the health / freshness / geofence checks."""
        v, s = self.vehicle, self.cfg.safety
        stop = self._stop_requested() if self._stop_requested is not None else None
        if stop:
            raise MissionAbort(stop)
        problems = v.health().problems()
        if problems:
            raise MissionAbort(f"vehicle failsafe: {', '.join(problems)}")
        st = v.state()
        t = v.now()
        if st.is_finite() and (not st.position_valid or t - st.t_s > s.vehicle_estimate_stale_s):
            # after this process was descheduled, a fresh estimate may sit in the link's receive buffer, not
            # yet handed over: one control period for the receiver before calling the estimate stale
            v.wait(self.dt)
            st = v.state()
            t = v.now()
        if not st.is_finite():
            raise MissionAbort("vehicle estimate stale: not finite")
        if not st.position_valid or t - st.t_s > s.vehicle_estimate_stale_s:
            age = t - st.t_s
            silent = v.health().silent_s
            if silent >= 0.5 * age:  # not only the estimate: nothing at all arrived for most of its age
                raise MissionAbort(
                    f"link lost: nothing received from the vehicle for {silent:.2f} s (estimate {age:.2f} s old)"
                )
            raise MissionAbort(f"vehicle estimate stale: {age:.2f} s old (limit {s.vehicle_estimate_stale_s:.2f} s)")
        if self.phase is not Phase.TAKEOFF:
            face = outside_fence(st.p_world, self.cfg.geofence)
            if face is not None:
                raise MissionAbort(f"geofence: vehicle estimate {face}")
        return st

    def _sense(self, st: VehicleState) -> None:
        """Feed new camera frames to the tracker; refresh the target estimate."""
        t = self.vehicle.now()
        # a static target is frozen at planning: no more perception from then on (nor after the grasp)
        perceive = self.phase not in (Phase.EXECUTE, Phase.HOVER, Phase.LAND) or (
            self.track_target and self.phase is Phase.EXECUTE and self._info.get("t_close_s") is None
        )
        if not perceive:
            return
        if self.camera is not None:
            frame = self.camera.read(t)
            if frame is not None:
                self.tracker.update(frame, st.T_world_body)
                rec = self.tracker.last_record  # perception's MeasurementRecord (None: the tracker measures nothing)
                if rec is not None and rec.stamp_s == frame.stamp_s and rec.T_world_object is not None:
                    self.rec.measurement(frame.stamp_s, rec.T_world_object, rec.covariance)
        est = self.tracker.predict(t)
        if est is not None and est.valid and np.all(np.isfinite(est.T_world_object.t)):
            self._est = est
            self._history.append(est)
            while self._history and self._history[0].stamp_s < t - self.cfg.observation.converge_window_s:
                self._history.popleft()
        self.rec.target(t, self._est)

    @staticmethod
    def _age(est: TargetEstimate, t: float) -> float:
        """Time since the measurement behind ``est`` (its age plus how long ago it was made)."""
        return est.age_s + max(0.0, t - est.stamp_s)

    def _target_fresh(self, what: str, limit_s: float | None = None) -> TargetEstimate:
        t = self.vehicle.now()
        est = self._est
        limit = self.cfg.safety.target_estimate_stale_s if limit_s is None else limit_s
        if est is None:
            raise MissionAbort(f"target {what}: no estimate")
        age = self._age(est, t)
        if age > limit:
            raise MissionAbort(f"target {what}: estimate stale ({age:.2f} s old, limit {limit:.2f} s)")
        return est

    def _tick(self, sp: Setpoint, st: VehicleState) -> None:
        """Check ``sp`` (the one guard), send it, log, and let one control period pass."""
        why = check_setpoint(sp, st.p_world, self.cfg.geofence)
        if why is not None:
            raise MissionAbort(f"setpoint refused: {why}")
        if self._check_tracking:
            err = float(np.linalg.norm(sp.p_world - st.p_world))
            if err > self.cfg.safety.max_tracking_error_m:
                raise MissionAbort(
                    f"tracking error {err:.2f} m above the limit {self.cfg.safety.max_tracking_error_m:.2f} m"
                )
        self.vehicle.send_setpoint(sp)
        self._sp = sp
        self.rec.tick(self.vehicle.now(), st, self.vehicle.ground_truth(), sp)
        self._wait_for_next_tick()

    def _wait_for_next_tick(self) -> None:
        """Deadline-based pacing: wait until the next multiple of the control period, not a full period after
        this tick's work (which ran the loop at 23-44 Hz on PX4, issue 17). A few late ticks are caught up at once
        (each samples the setpoint at its own time; the backend streams them at its own rate); after a longer
        stall (planning, a descheduled process) the cadence resumes from now rather than bursting."""
        v = self.vehicle
        now = v.now()
        self._tick_times.append(now)
        self._tick_phases.append(self.phase.value)
        nxt = (now if self._next_tick is None else self._next_tick) + self.dt
        if nxt < now - MAX_CATCH_UP_TICKS * self.dt:
            nxt = now + self.dt
        self._next_tick = nxt
        v.wait(max(0.0, nxt - now))

    def _step(self, make_sp) -> tuple[VehicleState, Setpoint]:
        st = self._state()
        self._sense(st)
        sp = make_sp(self.vehicle.now(), st)
        self._tick(sp, st)
        return st, sp

    def _fly_move(self, move) -> VehicleState:
        """Follow a :class:`~fly.planner.moves.Move` to its end."""
        while True:
            st, _ = self._step(lambda t, _st: move.sample(t))
            if self.vehicle.now() >= move.t_end_s:
                return st

    def _set_gripper(self, name: str) -> None:
        t = self.vehicle.now()
        if not self.gripper.set_state(name):
            raise MissionAbort(f"gripper did not acknowledge '{name}'")
        self.rec.gripper(self.vehicle.now(), self.gripper.state, self.gripper.winch_angles_rad())
        self.rec.event(t, f"gripper_{name}")

    # --------------------------------------------------------------- phases
    def _takeoff(self) -> None:
        v, cfg = self.vehicle, self.cfg
        self.phase = Phase.TAKEOFF
        self.rec.event(v.now(), "takeoff", height_m=cfg.takeoff_height_m)
        self._state()
        with blocking_call():  # seconds on PX4: a signal aborts here at once, not after the climb
            self._arm_asked = True
            v.arm()
            v.takeoff(cfg.takeoff_height_m, timeout_s=cfg.takeoff_timeout_s)
        st = self._state()
        self._sp = Setpoint.hold(v.now(), st.p_world, st.yaw_rad)
        self._check_tracking = True
        self._set_gripper("observation")

    def _observe(self) -> None:
        v, oc = self.vehicle, self.cfg.observation
        self.phase = Phase.OBSERVE
        st = self._state()
        prior = np.asarray(self.prior.p_world, dtype=float)
        if self.prior.yaw_rad is not None:
            T_prior = SE3.from_yaw(self.prior.yaw_rad, prior)
            axis = geo.grasp_axis_world(T_prior, self.obj, st.p_world)
        else:
            d = prior - st.p_world
            d[2] = 0.0
            axis = d / max(float(np.linalg.norm(d)), 1e-9)
        dist = self.rng.uniform(*oc.distance_m)
        bearing = math.radians(self.rng.uniform(*oc.bearing_deg))
        height = self.rng.uniform(*oc.height_m)
        p_obs = geo.observation_point_world(prior, axis, dist, bearing, height)
        yaw_obs = geo.heading_to(p_obs, prior)
        self.rec.event(v.now(), "observe", point=p_obs, yaw_rad=yaw_obs)
        move = plan_move(
            v.now(), self._sp.p_world, p_obs, self._sp.yaw_rad, yaw_obs, self.cfg.approach.transit_speed_m_s
        )
        self._fly_move(move)
        t_arrive = v.now()
        hold = Setpoint.hold(0.0, p_obs, yaw_obs)
        while True:
            self._step(lambda t, _st: replace(hold, t_s=t))
            t = v.now()
            if self._converged(prior):
                est = self._est
                self.rec.event(
                    t,
                    "converged",
                    p_world=est.T_world_object.t,
                    yaw_rad=est.T_world_object.yaw(),
                    error_to_prior_m=float(np.linalg.norm(est.T_world_object.t - prior)),
                )
                return
            if self._est is None and t - t_arrive > oc.never_seen_timeout_s:
                raise MissionAbort(f"target never seen ({oc.never_seen_timeout_s:.0f} s at the observation point)")
            if self._est is not None:
                self._target_fresh("lost before planning")
            if t - t_arrive > oc.converge_timeout_s:
                est = self._est
                err = float(np.linalg.norm(est.T_world_object.t - prior))
                if err > oc.converge_radius_m:
                    raise MissionAbort(
                        f"target estimate {err:.2f} m from the prior (limit {oc.converge_radius_m:.2f} m)"
                    )
                raise MissionAbort(f"target estimate did not converge within {oc.converge_timeout_s:.0f} s")

    def _converged(self, prior: np.ndarray) -> bool:
        """Estimate within ``converge_radius_m`` of the prior and steady over the window:
        every estimate of the window, propagated to now with the latest velocity, lies
        within ``converge_tolerance_m`` of the latest one (works for moving targets)."""
        oc = self.cfg.observation
        est = self._est
        if est is None or len(self._history) < oc.min_measurements:
            return False
        if float(np.linalg.norm(est.T_world_object.t - prior)) > oc.converge_radius_m:
            return False
        if self._history[-1].stamp_s - self._history[0].stamp_s < 0.9 * oc.converge_window_s:
            return False
        p_now = est.T_world_object.t
        spread = max(
            float(np.linalg.norm(h.T_world_object.t + est.v_world * (est.stamp_s - h.stamp_s) - p_now))
            for h in self._history
        )
        return spread <= oc.converge_tolerance_m

    def _oriented(self, target: TargetState) -> TargetState:
        """The target with its frame turned by pi when the grasp is flown from its other end.

        Decided per estimate, by continuity with the approach axis (set at the align, then the last one used): an
        estimate whose heading jumps by half a turn (a symmetric object, or a cylinder's front and back keypoints
        taken for each other) keeps the approach it had, where a flag fixed at the align reversed it ("start is
        2.80 m ahead of the grasp point", measured on the learned detector), while a slowly turning target is
        followed. The gripper is the same from both ends."""
        if self._axis_ref is None:
            return target
        axis = geo.grasp_axis_world(target.T_world_object, self.obj)
        if float(axis @ self._axis_ref) < 0.0:
            target = replace(target, T_world_object=target.T_world_object @ SE3.from_yaw(math.pi))
            axis = -axis
        self._axis_ref = axis
        return target

    def _target_state(self, t: float, static: bool) -> TargetState:
        est = self._est
        if not static:
            p = self.tracker.predict(t)
            est = p if p is not None else est
        return self._oriented(_estimate_to_state(est, static))

    def _start_distance(self) -> float:
        return self.cfg.approach.start_distance(self.speed)

    def _start_for(self, target: TargetState) -> Setpoint:
        """The aligned start: a point fixed in the target's grasp frame G (``start_distance``
        back along the grasp axis, ``start_height_m`` above the grasp point), with the
        velocity and acceleration it has when G moves (the paper's moving-frame terms)."""
        T_world_G = grasp_frame(target.T_world_object, self.obj.grasp_axis)
        x_rel = np.array([-self._start_distance(), 0.0, self.offset_m + self.cfg.approach.start_height_m])
        omega = np.array([0.0, 0.0, float(target.omega_world[2])])
        p, vel, acc = moving_frame_to_world(
            T_world_G, target.v_world, omega, target.a_world, x_rel, np.zeros(3), np.zeros(3)
        )
        return Setpoint(target.t_s, p, vel, acc, yaw_rad=T_world_G.yaw(), yaw_rate=float(omega[2]))

    def _align(self) -> None:
        v = self.vehicle
        self.phase = Phase.ALIGN
        est = self._target_fresh("lost before planning")
        st = self._state()
        axis = geo.grasp_axis_world(est.T_world_object, self.obj)
        away = geo.grasp_axis_world(est.T_world_object, self.obj, st.p_world)
        self._flip = bool(float(axis @ away) < 0.0)
        self._axis_ref = away
        static = not self.track_target
        start = self._start_for(self._target_state(v.now(), static))
        move = plan_move(
            v.now(),
            self._sp.p_world,
            start.p_world,
            self._sp.yaw_rad,
            start.yaw_rad,
            self.cfg.approach.transit_speed_m_s,
        )
        if not static:  # aim at where the start will be when we arrive
            start = self._start_for(self._target_state(move.t_end_s, static))
            move = plan_move(
                v.now(),
                self._sp.p_world,
                start.p_world,
                self._sp.yaw_rad,
                start.yaw_rad,
                self.cfg.approach.transit_speed_m_s,
            )
        self.rec.event(v.now(), "align", start=start.p_world, yaw_rad=start.yaw_rad, flipped=self._flip)
        self._fly_move(move)

    def _settle(self) -> None:
        v, ac = self.vehicle, self.cfg.approach
        self.phase = Phase.SETTLE
        static = not self.track_target
        t0 = v.now()
        t_ok: float | None = None

        p_hold, yaw_hold = self._sp.p_world, self._sp.yaw_rad

        def hold_sp(t: float, _st: VehicleState) -> Setpoint:
            if static:  # hold where the alignment ended: the plan starts from wherever we are,
                return Setpoint.hold(t, p_hold, yaw_hold)  # so estimate noise must not stir the hover
            sp = replace(self._start_for(self._target_state(t, static)), t_s=t)
            # the start moved (new estimate, end of the move): slide there at transit speed, no jump, and say so in
            # the velocity feed-forward: PX4 follows the velocity it is sent, and a position sliding one way under
            # the start's own velocity the other way ran 0.6 m off on PX4 SITL (turntable, issue 17)
            expected = self._sp.p_world + sp.v_world * self.dt
            step = sp.p_world - expected
            n = float(np.linalg.norm(step))
            if n > ac.transit_speed_m_s * self.dt:
                slide = step / n * ac.transit_speed_m_s
                sp = replace(sp, p_world=expected + slide * self.dt, v_world=sp.v_world + slide)
            return sp

        offset = SettleFilter(ac.settle_filter_s or 0.0)
        while True:
            st, sp = self._step(hold_sp)
            self._target_fresh("lost before planning")
            t = v.now()
            e_p, e_v = offset.update(t, st.p_world - sp.p_world, st.v_world - sp.v_world)
            ok = (
                float(np.linalg.norm(e_p)) <= ac.settle_tolerance_m
                and float(np.linalg.norm(e_v)) <= ac.settle_speed_m_s
            )
            t_ok = (t_ok if t_ok is not None else t) if ok else None
            if t_ok is not None and t - t_ok >= ac.settle_s:
                self.rec.event(t, "aligned", start=sp.p_world, settle_s=t - t0)
                return
            if t - t0 > ac.settle_timeout_s:
                raise MissionAbort(f"did not settle at the aligned start within {ac.settle_timeout_s:.0f} s")

    def _plan(self) -> tuple[PlannedGrasp, TargetState]:
        v = self.vehicle
        self.phase = Phase.PLAN
        self._target_fresh("lost before planning")
        t0 = v.now()
        static = not self.track_target
        target = self._target_state(t0, static)
        sp = self._sp
        start = FlatState(sp.p_world, sp.v_world, sp.a_world, sp.yaw_rad)
        try:
            traj = self.planner.plan(t0, start, target, self.speed)
        except PlanningError as exc:
            raise MissionAbort(f"plan refused: {exc}") from None
        gp = traj.grasp_point_world(target)
        self.rec.event(
            t0,
            "plan",
            t_grasp_s=traj.t_grasp_s,
            t_end_s=traj.t_end_s,
            grasp_point=gp,
            target_p_world=target.T_world_object.t,
            target_yaw_rad=target.T_world_object.yaw(),
            speed_m_s=self.speed,
            static=static,
        )
        self._info.update(t_plan_s=t0, t_grasp_planned_s=traj.t_grasp_s, target_at_plan=target.T_world_object)
        return traj, target

    def _execute(self, traj: PlannedGrasp, target0: TargetState) -> TargetState:
        """Fly the grasp; returns the target state the rest of the trajectory is flown in
        (frozen at closure: the object is in the gripper from then on)."""
        v, ac = self.vehicle, self.cfg.approach
        self.phase = Phase.EXECUTE
        static = not self.track_target
        self.rec.event(v.now(), "execute")
        pre_grasp = False
        t_close: float | None = None
        target = target0

        def exec_sp(t: float, _st: VehicleState) -> Setpoint:
            sp = traj.setpoint(t, target)
            if t_close is not None and ac.impulse_enabled and t - t_close < ac.impulse_duration_s:
                sp = replace(sp, a_world=sp.a_world + np.array([0.0, 0.0, ac.impulse_accel_m_s2]))
            return sp

        while True:
            st = self._state()
            self._sense(st)
            t = v.now()
            if not static and t_close is None:  # a moving target stays tracked until the grasp
                self._target_fresh("lost during the approach", self.cfg.safety.target_predict_limit_s)
                target = self._target_state(t, static=False)
            if not pre_grasp and t >= traj.t_grasp_s - ac.pre_grasp_lead_s:
                self._set_gripper("pre_grasp")
                pre_grasp = True
            if pre_grasp and t_close is None:
                gp = traj.grasp_point_world(target)
                axis = geo.grasp_axis_world(target.T_world_object, self.obj)
                along = float((st.p_world - gp) @ axis)
                closing = max(0.0, float((st.v_world - target.v_world) @ axis))
                by = (
                    "distance"
                    if along >= -(ac.grasp_trigger_distance_m + closing * ac.grasp_trigger_lead_s)
                    else ("time" if t >= traj.t_grasp_s + ac.grasp_trigger_timeout_s else None)
                )
                if by is not None:
                    self.rec.event(
                        t, "grasp_trigger", by=by, along_axis_m=along, p_est_world=st.p_world, grasp_point=gp
                    )
                    self._set_gripper("closed")
                    t_close = t
                    target = replace(target, v_world=np.zeros(3), omega_world=np.zeros(3))
                    self.rec.event(t, "grasp_close")
                    self._info.update(t_close_s=t, close_trigger=by, grasp_point_at_close=gp)
                    if ac.impulse_enabled:
                        self.rec.event(t, "impulse", accel_m_s2=ac.impulse_accel_m_s2, duration_s=ac.impulse_duration_s)
            self._tick(exec_sp(t, st), st)
            if v.now() >= traj.t_end_s and t_close is not None:
                return target
            if v.now() >= traj.t_end_s + 1.0:
                raise MissionAbort("grasp never triggered")

    def _hover(self, traj: PlannedGrasp, target: TargetState) -> None:
        """Climb away from the surface (the grasp trajectory ends at grasp height), then hover."""
        v, ac = self.vehicle, self.cfg.approach
        self.phase = Phase.HOVER
        end = traj.setpoint(traj.t_end_s, target)
        top = end.p_world + np.array([0.0, 0.0, ac.climb_m])
        self.rec.event(v.now(), "hover", point=top)
        self._fly_move(
            plan_move(v.now(), self._sp.p_world, top, self._sp.yaw_rad, self._sp.yaw_rad, ac.transit_speed_m_s)
        )
        hold = Setpoint.hold(0.0, top, self._sp.yaw_rad)
        t0 = v.now()
        while v.now() - t0 < ac.hover_s:
            self._step(lambda t, _st: replace(hold, t_s=t))

    def _land(self) -> bool:
        v = self.vehicle
        self.phase = Phase.LAND
        self.rec.event(v.now(), "land")
        try:
            landed = bool(v.land(timeout_s=self.cfg.approach.land_timeout_s))
        except FlightError as exc:
            self._land_failure = str(exc)
            self.rec.event(v.now(), "land_failed", reason=str(exc))
            return False
        st = v.state()
        self.rec.tick(v.now(), st, v.ground_truth(), None)
        if landed:
            self.rec.event(v.now(), "landed")
        return landed

    def _abort_landing(self) -> bool:
        """After an abort: hover where we are (the vehicle's own hold), then land (or keep holding)."""
        v, s = self.vehicle, self.cfg.safety
        try:
            return self._hold_then_land()
        except FlightError as exc:
            self.rec.event(v.now(), "land_failed", reason=str(exc))
            return False
        except Exception as exc:  # e.g. the flight log's disk is full: still try to land, once
            log.exception("internal error while aborting; commanding a landing")
            self.rec.event(v.now(), "land_failed", reason=f"internal error: {type(exc).__name__}: {exc}")
            try:
                return bool(v.land(timeout_s=self.cfg.approach.land_timeout_s)) if s.abort_action == "land" else False
            except Exception:
                log.exception("landing after an internal error failed")
                return False

    def _hold_then_land(self) -> bool:
        v, s = self.vehicle, self.cfg.safety
        st = v.state()
        if st.landed and not st.in_air:
            if self._arm_asked:  # aborted around arming: never leave it armed on the ground
                try:
                    v.disarm()
                except FlightError as exc:
                    self.rec.event(v.now(), "disarm_failed", reason=str(exc))
            return True
        v.hold()
        t0 = v.now()
        while v.now() - t0 < s.abort_hold_s:
            v.wait(self.dt)
            self.rec.tick(v.now(), v.state(), v.ground_truth(), None)
        if s.abort_action == "hold":
            return False
        return self._land()
