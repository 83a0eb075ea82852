"""`fly sim-vehicle`: the flight-core simulator behind a MAVLink endpoint that behaves like PX4.

Everything the PX4 backend (:mod:`fly.px4.vehicle`) relies on behaves as PX4 documents it:

* HEARTBEAT at 1 Hz with ``MAV_AUTOPILOT_PX4``, ``MAV_TYPE_QUADROTOR``, the armed flag and
  PX4's custom mode encoding; COMMAND_ACK for every COMMAND_LONG;
* it flies like PX4: setpoints go through PX4's multicopter position-control cascade with its default
  parameters (:mod:`fly.sim.px4_position_control`: MPC_* gains and limits, spool-up and the take-off
  ramp, the landed tilt limit), PX4's land detector timing, and an EKF2-like estimate whose error
  (boot offset + random walk, :mod:`fly.sim.ekf_wander`) is configurable (``ekf_wander``);
* it boots in AUTO.LOITER, as PX4 does;
* arming is TEMPORARILY_REJECTED for ``boot_arm_delay_s`` after start (PX4 still
  initialising), DENIED in the air or without a valid position; auto-disarm after landing
  (COM_DISARM_LAND, 2 s) and when armed on the ground without taking off (COM_DISARM_PRFLT, 10 s);
* OFFBOARD is accepted only while setpoints stream and after they have streamed for 1 s;
  when the stream stops for ``offboard_loss_timeout_s`` (COM_OF_LOSS_T, 1 s) the vehicle leaves
  OFFBOARD and runs the offboard-loss action (COM_OBL_RC_ACT: hold position, or land);
* MAV_CMD_NAV_LAND -> AUTO.LAND (a jerk-limited descent at MPC_LAND_SPEED, landing detection, disarm);
* telemetry at the rates requested with SET_MESSAGE_INTERVAL: LOCAL_POSITION_NED,
  ATTITUDE_QUATERNION, EXTENDED_SYS_STATE (landed state), SYS_STATUS (battery), all NED/FRD.

Time is the wall clock: the simulator is paced to real time, as PX4 SITL is.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..interfaces import Setpoint
from ..px4 import protocol as P
from ..px4.protocol import mavlink, mavutil
from ..px4.sim_faults import SimFaultPlan, SimFaultState
from ..sim.config import SimConfig, load_default_sim_config
from ..sim.ekf_wander import EkfWander, EkfWanderConfig, WanderingEstimate
from ..sim.px4_emulation import LandDetector, Px4CascadeController
from ..sim.px4_position_control import (
    Px4McParams,
    TrajectorySetpoint,
    jerk_limited_step,
)
from ..sim.world import SimWorld

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimVehicleConfig:
    boot_arm_delay_s: float = 3.0  # PX4 refuses arming for a few seconds after boot
    offboard_loss_timeout_s: float = 1.0  # PX4 COM_OF_LOSS_T
    offboard_loss_action: str = "hold"  # PX4 COM_OBL_RC_ACT: "hold" (AUTO.LOITER) or "land"
    stream_required_s: float = 1.0  # setpoints must stream this long before OFFBOARD
    disarm_after_land_s: float = 2.0  # PX4 COM_DISARM_LAND
    disarm_preflight_s: float = 10.0  # PX4 COM_DISARM_PRFLT
    land_speed_m_s: float = 0.7  # PX4 MPC_LAND_SPEED default
    battery_drain_per_s: float = 1.0 / 1200  # 20 min of hover from full
    step_s: float = 0.004  # simulated time per loop iteration (several physics steps)
    default_rate_hz: float = 10.0  # telemetry rate until a SET_MESSAGE_INTERVAL arrives
    land_detect_s: float = 1.0  # PX4 MulticopterLandDetector: 3 stages of 1/3 of its 1 s detection time
    px4: Px4McParams = field(default_factory=Px4McParams)  # mc_pos_control parameters (PX4 defaults)
    ekf_wander: EkfWanderConfig = field(default_factory=EkfWanderConfig)  # estimate error (default: exact)


def soft_drone_world(rng: np.random.Generator | None = None) -> SimWorld:
    """The world ``fly sim-vehicle`` flies: the calibrated soft-drone airframe (``sample_data/sim.yaml``'s vehicle:
    mass, thrust, drag, which PX4's backend compensates with ``px4.drag_feedforward_per_s``, and which
    scripts/px4-sitl.sh gives SIH) with the simulator's other defaults (no wind; PX4's estimate error is
    modelled by ``--ekf-wander``)."""
    return SimWorld(replace(SimConfig(), vehicle=load_default_sim_config().vehicle), rng=rng)


class Px4SimEndpoint:
    """Runs :class:`SimWorld` and answers MAVLink as PX4 would, on ``url`` (e.g. ``udpout:127.0.0.1:14540``)."""

    def __init__(
        self,
        url: str = "udpout:127.0.0.1:14540",
        world: SimWorld | None = None,
        config: SimVehicleConfig | None = None,
        system_id: int = 1,
        faults: SimFaultPlan | None = None,
    ):
        self.cfg = config or SimVehicleConfig()
        self.faults = SimFaultState(faults or SimFaultPlan())  # fault hooks (fly sim-vehicle --link-drop-at ...)
        self.origin_offset = np.asarray(self.faults.plan.origin_offset_m, dtype=float)  # PX4 local = ours + this (ENU)
        self.gps_lost = False
        self.world = world or soft_drone_world()
        self.conn = mavutil.mavlink_connection(url, source_system=system_id, source_component=1, dialect="common")
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.t0 = time.monotonic()
        self.main_mode, self.sub_mode = P.MAIN_AUTO, P.SUB_AUTO_LOITER  # PX4 boots in AUTO.LOITER
        self.land_detector = LandDetector(self.cfg.land_detect_s, self.cfg.px4.thr_min)
        self._land_vz = self._land_az = 0.0
        # PX4's cascade flies the world, on an EKF2-like estimate (a localised hook: the world's
        # controller and estimate model are replaced, everything else is SimWorld's)
        self._cascade = Px4CascadeController(
            self.world.cfg,
            self.cfg.px4,
            landed=lambda: self.land_detector.landed,
            offboard=lambda: self.main_mode == P.MAIN_OFFBOARD,
        )
        self.world.controller = self._cascade  # type: ignore[assignment]  # a drop-in for SimWorld's controller
        if not self.cfg.ekf_wander.exact:
            self.wander = EkfWander(self.cfg.ekf_wander, np.random.default_rng(self.world.rng.integers(2**32)))
            self.world.estimator = WanderingEstimate(self.world.estimator, self.wander, lambda: self.world.in_air)
            # flush the estimate's latency line: the estimate seen from now on (and PX4's home) carries the boot offset
            self.world.advance(self.world.cfg.estimate.latency_s + 2 * self.world.cfg.dt_s)
        self.failsafe_reason: str | None = None
        self.battery = 1.0
        self._last_sp_time = -math.inf
        self._stream_start = math.inf
        self._landed_since: float | None = None
        self._armed_at = -math.inf
        self._rates = {
            mid: self.cfg.default_rate_hz
            for mid in (
                mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
                mavlink.MAVLINK_MSG_ID_SYS_STATUS,
            )
        }
        self._rates[mavlink.MAVLINK_MSG_ID_HEARTBEAT] = 1.0
        self._rates[mavlink.MAVLINK_MSG_ID_HOME_POSITION] = 0.5  # PX4 streams HOME_POSITION slowly
        self._home_p = np.array(self.world.estimate().p_world)  # PX4 sets home at boot and again at arming
        self._next_send: dict[int, float] = {}
        self._hold_p: np.ndarray | None = None
        self.events: list[tuple[float, str]] = []
        self.external_poses: list = []
        self.link_down = False  # test hook: the radio link is dead both ways (nothing in, nothing out)

    # ---- lifecycle ----------------------------------------------------------------------------
    def start(self) -> Px4SimEndpoint:
        self._thread = threading.Thread(target=self.run, name="sim-vehicle", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3)
        self.conn.close()

    def run(self, duration_s: float | None = None) -> None:
        end = None if duration_s is None else time.monotonic() + duration_s
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            self._apply_faults()
            self._receive()
            self._fly()
            self._send_telemetry()
            self.world.advance(self.cfg.step_s, paced=True)

    # ---- state --------------------------------------------------------------------------------
    @property
    def now(self) -> float:
        return time.monotonic() - self.t0

    @property
    def armed(self) -> bool:
        return self.world.armed

    @property
    def mode(self) -> str:
        return P.mode_name(P.encode_custom_mode(self.main_mode, self.sub_mode))

    def _event(self, text: str) -> None:
        log.info("sim-vehicle: %s", text)
        self.events.append((self.now, text))

    def _landed(self) -> bool:
        """PX4's land detector (landed about 1 s after touching down; not landed as soon as it climbs)."""
        return self.land_detector.landed

    # ---- MAVLink in ---------------------------------------------------------------------------
    def _receive(self) -> None:
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is None:
                return
            if self.link_down:
                continue
            t = msg.get_type()
            if t == "SET_POSITION_TARGET_LOCAL_NED":
                self._on_setpoint(msg)
            elif t == "COMMAND_LONG":
                self._on_command(msg)
            elif t in ("ODOMETRY", "ATT_POS_MOCAP", "VISION_POSITION_ESTIMATE"):
                # external pose (VIO / mocap): recorded for inspection; this simulator's estimate stays its own
                self.external_poses.append(msg)
                if len(self.external_poses) > 10_000:
                    del self.external_poses[:5_000]

    def _on_setpoint(self, msg) -> None:
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            return  # we, like the backend, use LOCAL_NED only
        now = time.monotonic()
        if now - self._last_sp_time > 0.5:  # the stream (re)starts
            self._stream_start = now
        self._last_sp_time = now
        vals = [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz, msg.yaw]
        if not all(math.isfinite(v) for v in vals):
            return  # PX4 ignores NaN fields; a full-state setpoint with NaN is dropped
        sp = Setpoint(
            self.world.t_s,
            P.p_enu_from_ned(vals[0:3]) - self.origin_offset,
            P.p_enu_from_ned(vals[3:6]),
            P.p_enu_from_ned(vals[6:9]),
            P.yaw_enu(vals[9]),
            yaw_rate=-msg.yaw_rate if math.isfinite(msg.yaw_rate) else 0.0,
        )  # NED yaw rate -> ENU
        if self.main_mode == P.MAIN_OFFBOARD and self.armed:
            self.world.set_setpoint(sp)

    def _ack(self, msg, result: int) -> None:
        self.conn.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def _on_command(self, msg) -> None:
        c = msg.command
        R = mavlink
        if c == R.MAV_CMD_SET_MESSAGE_INTERVAL:
            mid, interval_us = int(msg.param1), msg.param2
            if interval_us > 0:
                self._rates[mid] = 1e6 / interval_us
            elif interval_us < 0:
                self._rates.pop(mid, None)
            self._ack(msg, R.MAV_RESULT_ACCEPTED)
        elif c == R.MAV_CMD_COMPONENT_ARM_DISARM:
            self._ack(msg, self._arm_disarm(msg.param1 > 0.5))
        elif c == R.MAV_CMD_DO_SET_MODE:
            self._ack(msg, self._set_mode(int(msg.param2), int(msg.param3)))
        elif c == R.MAV_CMD_NAV_LAND:
            if not self.armed:
                self._ack(msg, R.MAV_RESULT_DENIED)
            else:
                self._enter_land("commanded")
                self._ack(msg, R.MAV_RESULT_ACCEPTED)
        else:
            self._ack(msg, R.MAV_RESULT_UNSUPPORTED)

    def _arm_disarm(self, arm: bool) -> int:
        R = mavlink
        if arm:
            if self.armed:
                return R.MAV_RESULT_ACCEPTED
            if self.now < self.cfg.boot_arm_delay_s:
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            if not self._landed() or self.battery < 0.1:
                return R.MAV_RESULT_DENIED
            self.world.arm()
            self._armed_at = time.monotonic()
            self._home_p = np.array(self.world.estimate().p_world)
            self._hold_p = np.array(self.world.estimate().p_world)
            self.world.set_setpoint(Setpoint.hold(self.world.t_s, self._hold_p, self.world.yaw_true()))
            self._event("armed")
            return R.MAV_RESULT_ACCEPTED
        if not self.armed:
            return R.MAV_RESULT_ACCEPTED
        if not self._landed():
            return R.MAV_RESULT_DENIED  # PX4 refuses to disarm in the air without the force flag
        self.world.disarm()
        self._event("disarmed")
        return R.MAV_RESULT_ACCEPTED

    def _set_mode(self, main: int, sub: int) -> int:
        R = mavlink
        if main == P.MAIN_OFFBOARD:
            if self.faults.deny_offboard():
                self._event(
                    f"fault: OFFBOARD denied ({self.faults.offboard_denied} of {self.faults.plan.offboard_deny})"
                )
                return R.MAV_RESULT_DENIED
            now = time.monotonic()
            streaming = now - self._last_sp_time < 0.5 and now - self._stream_start >= self.cfg.stream_required_s
            if not streaming:
                return R.MAV_RESULT_DENIED
            self.main_mode, self.sub_mode, self.failsafe_reason = P.MAIN_OFFBOARD, 0, None
            self._event("mode OFFBOARD")
            return R.MAV_RESULT_ACCEPTED
        if main in (P.MAIN_POSCTL, P.MAIN_ALTCTL) or (main == P.MAIN_AUTO and sub == P.SUB_AUTO_LOITER):
            self.main_mode, self.sub_mode = main, sub if main == P.MAIN_AUTO else 0
            self._hold_here()
            self._event(f"mode {self.mode}")
            return R.MAV_RESULT_ACCEPTED
        if main == P.MAIN_AUTO and sub == P.SUB_AUTO_LAND:
            self._enter_land("mode switch")
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_UNSUPPORTED

    def _apply_faults(self) -> None:
        """The fault plan, timed from the first take-off (:mod:`fly.px4.sim_faults`)."""
        if not self.faults.plan.any or not math.isfinite(self._took_off_at):
            return
        f, t = self.faults, time.monotonic() - self._took_off_at
        if f.plan.link_drop_at_s is not None:
            on = f.active("link_drop", t)
            if on and "link_drop" not in f.fired:
                f.fired.add("link_drop")
                self.link_down = True
                self._event("fault: link dropped")
            elif not on and self.link_down and "link_drop" in f.fired and "link_back" not in f.fired:
                f.fired.add("link_back")
                self.link_down = False
                self._event("fault: link back")
        if f.due("pilot_switch", t):
            self.pilot_switch()
        if f.due("gps_loss", t):
            self.gps_lost = True
            self._event("fault: position estimate lost (GPS)")
            if self.armed and self.world.in_air:
                self._enter_land("position lost failsafe")

    def pilot_switch(self, main: int = P.MAIN_POSCTL, sub: int = 0) -> None:
        """What a pilot's RC mode switch does (test hook): leave OFFBOARD for ``main``/``sub`` and hold."""
        self.main_mode, self.sub_mode = main, sub
        self._hold_here()
        self._event(f"pilot: mode {self.mode}")

    # ---- flight logic ---------------------------------------------------------------------------
    def _hold_here(self) -> None:
        est = self.world.estimate()
        self._hold_p = np.array(est.p_world)
        if self.armed:
            self.world.set_setpoint(Setpoint.hold(self.world.t_s, self._hold_p, est.yaw_rad))

    def _enter_land(self, why: str) -> None:
        self.main_mode, self.sub_mode = P.MAIN_AUTO, P.SUB_AUTO_LAND
        est = self.world.estimate()
        self._hold_p = np.array(est.p_world)
        self._land_vz, self._land_az = float(est.v_world[2]), 0.0
        self._event(f"mode AUTO.LAND ({why})")

    def _fly(self) -> None:
        now = time.monotonic()
        self.battery = max(0.0, self.battery - (self.cfg.battery_drain_per_s * self.cfg.step_s if self.armed else 0.0))
        if self.main_mode == P.MAIN_OFFBOARD and now - self._last_sp_time > self.cfg.offboard_loss_timeout_s:
            self.failsafe_reason = "offboard setpoints lost"
            if self.cfg.offboard_loss_action == "land":
                self._enter_land("offboard loss")
            else:
                self.main_mode, self.sub_mode = P.MAIN_AUTO, P.SUB_AUTO_LOITER
                self._hold_here()
                self._event("offboard loss: mode AUTO.LOITER")
        ctrl = self._cascade
        self.land_detector.update(
            self.cfg.step_s,
            self.armed,
            float(np.linalg.norm(ctrl.pos.control.thr_sp)),
            ctrl.params.thr_hover,
            float(self.world.estimate().v_world[2]),
            descending=ctrl.setpoint.v_world[2] < -1.1 * self.land_detector.z_vel_max,
        )
        if (
            self.armed
            and self.main_mode == P.MAIN_AUTO
            and self.sub_mode == P.SUB_AUTO_LAND
            and self._hold_p is not None
        ):
            # PX4 AUTO.LAND: hold x/y, descend at MPC_LAND_SPEED reached with its jerk/acceleration limits
            prm = self.cfg.px4
            self._land_vz, self._land_az = jerk_limited_step(
                self._land_vz,
                self._land_az,
                -self.cfg.land_speed_m_s,
                prm.acc_down_max_m_s2,
                prm.jerk_auto_m_s3,
                self.cfg.step_s,
            )
            hx, hy = float(self._hold_p[0]), float(self._hold_p[1])
            self._cascade.set_trajectory_setpoint(
                TrajectorySetpoint(
                    (hx, hy, math.nan), (0.0, 0.0, self._land_vz), (math.nan,) * 3, float(self.world.estimate().yaw_rad)
                )
            )
        if self.armed and self._landed():
            if self._landed_since is None:
                self._landed_since = now
            took_off = self._took_off
            if took_off and now - self._landed_since > self.cfg.disarm_after_land_s:
                self.world.disarm()
                self._event("landed: auto-disarm")
                self.main_mode, self.sub_mode = P.MAIN_POSCTL, 0
            elif not took_off and now - self._armed_at > self.cfg.disarm_preflight_s:
                self.world.disarm()
                self._event("no take-off: auto-disarm")
        else:
            self._landed_since = None
        if self.armed and self.world.in_air:
            if not self._took_off and not math.isfinite(self._took_off_at):
                self._took_off_at = now  # the fault plan's clock starts at the first take-off
                self._event("airborne")
            self._took_off = True
        if not self.armed:
            self._took_off = False

    _took_off = False
    _took_off_at = -math.inf

    # ---- MAVLink out --------------------------------------------------------------------------
    def _due(self, mid: int, now: float) -> bool:
        rate = self._rates.get(mid)
        if not rate:
            return False
        nxt = self._next_send.get(mid, now)
        if now + 1e-4 < nxt:
            return False
        self._next_send[mid] = max(nxt + 1.0 / rate, now)
        return True

    def _send_telemetry(self) -> None:
        now = time.monotonic()
        boot_ms = int((now - self.t0) * 1000) & 0xFFFFFFFF
        R = mavlink
        m = self.conn.mav
        if self.link_down:
            return
        if self._due(R.MAVLINK_MSG_ID_HEARTBEAT, now):
            base = R.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (R.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            m.heartbeat_send(
                R.MAV_TYPE_QUADROTOR,
                R.MAV_AUTOPILOT_PX4,
                base,
                P.encode_custom_mode(self.main_mode, self.sub_mode),
                R.MAV_STATE_ACTIVE if self.armed else R.MAV_STATE_STANDBY,
            )
        if math.isfinite(self._took_off_at) and self.faults.active("stall", now - self._took_off_at):
            return  # PX4's telemetry stalls (the heartbeat goes on)
        est = self.world.estimate()
        if self._due(R.MAVLINK_MSG_ID_LOCAL_POSITION_NED, now) and not self.gps_lost:
            p, v = P.p_ned_from_enu(est.p_world + self.origin_offset), P.p_ned_from_enu(est.v_world)
            m.local_position_ned_send(boot_ms, *map(float, p), *map(float, v))
        if self._due(R.MAVLINK_MSG_ID_HOME_POSITION, now):
            h = P.p_ned_from_enu(self._home_p + self.origin_offset)
            m.home_position_send(0, 0, 0, *map(float, h), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(now * 1e6))
        if self._due(R.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, now):
            q = P.q_ned_frd_from_enu_flu(est.q_wxyz)
            w = P.flu_to_frd(est.omega_body)
            m.attitude_quaternion_send(boot_ms, *map(float, q), *map(float, w))
        if self._due(R.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, now):
            if self._landed():
                ls = R.MAV_LANDED_STATE_ON_GROUND
            elif self.main_mode == P.MAIN_AUTO and self.sub_mode == P.SUB_AUTO_LAND:
                ls = R.MAV_LANDED_STATE_LANDING
            else:
                ls = R.MAV_LANDED_STATE_IN_AIR
            m.extended_sys_state_send(R.MAV_VTOL_STATE_MC, ls)
        if self._due(R.MAVLINK_MSG_ID_SYS_STATUS, now):
            m.sys_status_send(0, 0, 0, 500, 15800, -1, int(round(self.battery * 100)), 0, 0, 0, 0, 0, 0)


def serve_sim_vehicle(
    url: str,
    duration_s: float | None = None,
    offboard_loss_action: str = "hold",
    boot_arm_delay_s: float = 3.0,
    say=print,
    ekf_wander: str = "none",
    seed: int = 0,
    faults: SimFaultPlan | None = None,
    system_id: int = 1,
) -> list[tuple[float, str]]:
    """Run the endpoint in the foreground until ``duration_s`` or Ctrl+C; returns its event log.

    ``faults``: the fault hooks to rehearse failsafes with (:mod:`fly.px4.sim_faults`); ``system_id``:
    its MAVLink system id (1, as PX4's default MAV_SYS_ID).

    ``ekf_wander``: the estimate error profile (:data:`fly.sim.ekf_wander.WANDER_PROFILES`): ``none``
    (exact) or ``sih`` (EKF2 on SIH's sensors, as measured in PX4 SITL); ``seed`` draws it.
    """
    from softdrone_core.errors import FlightInputError

    from ..sim.ekf_wander import WANDER_PROFILES

    if offboard_loss_action not in ("hold", "land"):
        raise FlightInputError(f"--offboard-loss: expected hold or land, got '{offboard_loss_action}'")
    if not url.startswith(("udpout:", "udpin:", "udp:", "tcpin:", "tcp:")):
        raise FlightInputError(f"--listen {url}: expected udpout:HOST:PORT (or udpin:, tcpin:)")
    if ekf_wander not in WANDER_PROFILES:
        raise FlightInputError(f"--ekf-wander: expected one of {', '.join(WANDER_PROFILES)}, got '{ekf_wander}'")
    sim = Px4SimEndpoint(
        url,
        world=soft_drone_world(np.random.default_rng(seed)),
        config=SimVehicleConfig(
            boot_arm_delay_s=boot_arm_delay_s,
            offboard_loss_action=offboard_loss_action,
            ekf_wander=WANDER_PROFILES[ekf_wander],
        ),
        system_id=system_id,
        faults=faults,
    )
    say(f"sim-vehicle: PX4-compatible simulator on {url} (Ctrl+C stops)")
    if faults is not None and faults.any:
        say(f"sim-vehicle: fault plan (times after take-off): {faults.describe()}")
    try:
        sim.run(duration_s)
    except KeyboardInterrupt:
        pass
    finally:
        sim.conn.close()
    for t, e in sim.events:
        say(f"  {t:7.2f} s  {e}")
    say(
        f"sim-vehicle: final state: {'armed' if sim.armed else 'disarmed'}, "
        f"{'in the air' if sim.world.in_air else 'on the ground'}, mode {sim.mode}"
    )
    return sim.events
