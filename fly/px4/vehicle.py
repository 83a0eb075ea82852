"""PX4 vehicle backend (pymavlink): the :class:`fly.interfaces.Vehicle` of a real or SITL PX4.

What it does, in PX4's terms:

* waits for a HEARTBEAT of an autopilot (of ``system_id`` when given: ``--system-id``); other
  systems and components on the link, GCSs, cameras, a second vehicle, are ignored from then on
  but named (:attr:`Px4Vehicle.other_systems`, logged when first heard). Requests the telemetry it
  needs with SET_MESSAGE_INTERVAL (LOCAL_POSITION_NED, ATTITUDE_QUATERNION, EXTENDED_SYS_STATE,
  SYS_STATUS, HOME_POSITION), and waits until the local position is valid (fresh);
* **home frame**: everything it returns and takes is world ENU relative to the take-off point
  (x, y from the body's position at arming, z = 0 on the ground under it), whatever PX4's local
  origin is. Before arming the reference is PX4's HOME_POSITION (or the estimate at connect);
  :meth:`Px4Vehicle.arm` resets it to the estimate it arms at. ``body_height_on_ground_m`` is the
  body origin's height above the ground when landed;
* streams SET_POSITION_TARGET_LOCAL_NED (MAV_FRAME_LOCAL_NED, position + velocity +
  acceleration feed-forward + yaw + yaw rate, nothing masked: what PX4's offboard mode honours) from a dedicated thread at ``setpoint_rate_hz`` (>= 50 Hz) from the moment
  it connects and never pauses: without a new setpoint it repeats the last one (at first a hold
  at the current position), since PX4 leaves OFFBOARD and runs its failsafe when the stream
  stops for COM_OF_LOSS_T (about 1 s);
* OFFBOARD with MAV_CMD_DO_SET_MODE (custom main mode 6), once the setpoint stream has been
  *continuous* (no gap above ``max_stream_gap_s``) for ``stream_before_offboard_s``, as PX4 needs an
  unbroken stream; a refusal is retried ``offboard_retries`` times after the stream is continuous
  again. Arm/disarm with MAV_CMD_COMPONENT_ARM_DISARM, reading COMMAND_ACK and retrying while
  PX4 answers TEMPORARILY_REJECTED (it refuses arming for a few seconds after boot);
* takes off by raising the setpoint only after arming, and reports airborne only when
  EXTENDED_SYS_STATE says IN_AIR (spool-up takes about a second); lands with
  MAV_CMD_NAV_LAND, waits for ON_GROUND and disarms. With the link lost it gives up after
  ``link_lost_land_wait_s`` of silence and says so (PX4's own offboard-loss failsafe has the vehicle);
  when PX4 already lands by itself (AUTO.LAND / AUTO.RTL failsafe) it waits for that landing;
* checks every setpoint (finite, inside the geofence, speed limit) before it is queued;
* forwards the external pose: VIO as ODOMETRY (VIO), motion capture as ODOMETRY typed VISION (EKF2 reads that).

Arming anything needs ``allow_arm=True`` (the CLI's ``--arm``); without it :meth:`arm` raises.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from softdrone_core.errors import ConfigError, FlightError, FlightInputError
from softdrone_core.transforms import SE3

from ..interfaces import VEHICLES, Setpoint, VehicleHealth, VehicleState
from . import protocol as P
from .protocol import mavlink, mavutil

log = logging.getLogger(__name__)


class Px4Error(FlightError):
    """PX4 refused a command or did not answer."""


class ConfigLimitError(ConfigError, ValueError):
    """A px4: limit that is NaN, infinite or negative (a ValueError too: the config loader names the file)."""


class SetpointRejected(FlightError):
    """A setpoint failed the pre-send check (non-finite, outside the geofence, too fast)."""


@dataclass(frozen=True)
class Geofence:
    """Axis-aligned box in world ENU (m) plus a speed limit (m/s) every setpoint must respect."""

    min_m: tuple[float, float, float] = (-20.0, -20.0, -0.5)
    max_m: tuple[float, float, float] = (20.0, 20.0, 6.0)
    max_speed_m_s: float = 4.0  # paper's fastest grasp is 3 m/s; leave margin for the approach

    def check(self, sp: Setpoint) -> str | None:
        """None when ``sp`` may be sent, else why not."""
        if not sp.is_finite():
            return "setpoint is not finite"
        p = sp.p_world
        if np.any(p < np.array(self.min_m)) or np.any(p > np.array(self.max_m)):
            return f"setpoint ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m is outside the geofence"
        speed = float(np.linalg.norm(sp.v_world))
        if speed > self.max_speed_m_s:
            return f"setpoint speed {speed:.2f} m/s exceeds the limit {self.max_speed_m_s:.2f} m/s"
        return None


@dataclass(frozen=True)
class Px4Config:
    setpoint_rate_hz: float = 60.0  # issue 8 asks >= 50 Hz; 60 leaves margin for scheduling stalls
    telemetry_rate_hz: float = 50.0  # LOCAL_POSITION_NED / ATTITUDE_QUATERNION
    status_rate_hz: float = 5.0  # EXTENDED_SYS_STATE, SYS_STATUS
    heartbeat_timeout_s: float = 1.5  # link considered lost after this long without an autopilot heartbeat
    link_silence_s: float = 0.5  # ... or this long without any message (telemetry streams at 50 Hz)
    position_timeout_s: float = 0.5  # estimate considered stale
    stream_before_offboard_s: float = 1.2  # PX4 wants >= 1 s of setpoints before switching to OFFBOARD
    command_timeout_s: float = 1.0
    arm_retry_s: float = 15.0  # PX4 denies arming for a few seconds after boot
    min_battery_fraction: float = 0.2
    geofence: Geofence = Geofence()
    max_stream_gap_s: float = 0.1  # a longer gap between setpoints restarts the continuity clock (5 periods at 50 Hz)
    stream_wait_s: float = 5.0  # how long to wait for a continuous stream before asking for OFFBOARD anyway
    offboard_retries: int = 3  # OFFBOARD refused: ask again this many times (the stream continuous again)
    link_lost_land_wait_s: float = 3.0  # link silent this long while landing: stop waiting for a confirmation
    #                                      (PX4 left OFFBOARD after COM_OF_LOSS_T = 1 s and runs COM_OBL_RC_ACT)
    body_height_on_ground_m: float = 0.12  # body origin above the ground when landed (the sim's contact_height_m)
    disarm_wait_s: float = 5.0  # on the ground: PX4's COM_DISARM_LAND (2 s) + margin before "still armed"
    # pre-flight, on the ground (fly.px4.preflight_px4): the estimate must be this close to PX4's home height and this
    # slow, steadily for ground_steady_s, within estimate_wait_s. Ours: 0.5 m refuses the 0.73 m issue 17 saw on the
    # ground, while the few tenths EKF2 on SIH wanders before arming are absorbed by the home reset at arming
    ground_max_height_error_m: float = 0.5
    ground_max_speed_m_s: float = 0.2  # EKF2 at rest reports a few cm/s
    ground_steady_s: float = 1.0
    estimate_wait_s: float = 10.0  # EKF2 converges within a few seconds of boot (tilt and height alignment)
    # PX4's position controller has no drag model: its feed-forward is the setpoint's acceleration, and drag is left
    # to the velocity loop, which holds a velocity error of drag / MPC_XY_VEL_P_ACC (0.5 m/s at 0.9 m/s on SIH's
    # default airframe, SIH_KDV 1 N s/m on 1 kg: the 0.4-0.6 m lag issue 17 saw at 1.25-2 m/s). The backend adds the
    # drag the vehicle will meet at the setpoint's velocity to the acceleration it sends: a_ff = a + k v.
    # k = linear drag per unit mass (1/s); ours: the soft drone, 0.4 N s/m / 1.3 kg (sample_data/sim.yaml vehicle),
    # which scripts/px4-sitl.sh gives SIH too (SIH_KDV). 0 leaves drag to PX4's feedback.
    drag_feedforward_per_s: float = 0.31

    def __post_init__(self) -> None:
        for name in (
            "setpoint_rate_hz",
            "telemetry_rate_hz",
            "status_rate_hz",
            "heartbeat_timeout_s",
            "link_silence_s",
            "position_timeout_s",
            "command_timeout_s",
            "max_stream_gap_s",
            "link_lost_land_wait_s",
            "disarm_wait_s",
            "ground_max_height_error_m",
            "ground_max_speed_m_s",
            "estimate_wait_s",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigLimitError(f"field '{name}': expected a finite positive number, got {v}")
        for name in (
            "stream_before_offboard_s",
            "arm_retry_s",
            "stream_wait_s",
            "offboard_retries",
            "ground_steady_s",
            "min_battery_fraction",
            "body_height_on_ground_m",
            "drag_feedforward_per_s",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigLimitError(f"field '{name}': expected a finite number >= 0, got {v}")


def drag_feedforward(a_world, v_world, k_per_s: float) -> np.ndarray:
    """Acceleration feed-forward (world, m/s^2) for a vehicle with linear drag k (1/s) flying at ``v_world``:
    the trajectory's acceleration plus the drag to overcome, a + k v (horizontal and vertical alike)."""
    return np.asarray(a_world, dtype=float) + float(k_per_s) * np.asarray(v_world, dtype=float)


class Px4Vehicle:
    """A PX4 autopilot over a MAVLink link (``udpin:0.0.0.0:14540``, ``serial:/dev/ttyTHS0:921600``, ...)."""

    def __init__(
        self,
        url: str,
        allow_arm: bool = False,
        config: Px4Config | None = None,
        source_system: int = 1,
        source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
        ground_truth=None,
        system_id: int | None = None,
    ):
        self.cfg = config or Px4Config()
        self.system_id = system_id  # lock on this autopilot only (None: the first one heard)
        self.other_systems: dict[int, str] = {}  # system id -> what its heartbeat says it is
        self._home_ned: np.ndarray | None = None  # take-off point (body origin) in PX4's local NED frame
        self.home_source = "none"
        self._px4_home_ned: np.ndarray | None = None  # PX4's HOME_POSITION (local NED), when it sends one
        self._stream_since = math.inf  # start of the current unbroken run of setpoints (monotonic)
        self._last_tx = -math.inf
        self.allow_arm = allow_arm
        self.url = url
        self._conn = _open(url, source_system, source_component)
        self._t0 = time.monotonic()
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self.target_system: int | None = None
        self.target_component: int | None = None
        self._hb_time = -math.inf
        self._rx_time = -math.inf
        self._lpos_time = -math.inf
        self._custom_mode = 0
        self._base_mode = 0
        self._landed_state = mavlink.MAV_LANDED_STATE_UNDEFINED
        self._p_ned = np.zeros(3)
        self._v_ned = np.zeros(3)
        self._q_ned_frd = np.array([1.0, 0, 0, 0])
        self._w_frd = np.zeros(3)
        self._battery = 1.0
        self._acks: dict[int, tuple[int, float]] = {}
        self._setpoint_ned: tuple | None = None
        self._engaged_offboard = False
        self._sent_setpoints = 0
        self.setpoint_intervals_s: list[float] = []  # for the jitter benchmark
        self._ground_truth = ground_truth
        self._rx = threading.Thread(target=self._rx_loop, name="px4-rx", daemon=True)
        self._tx = threading.Thread(target=self._tx_loop, name="px4-setpoints", daemon=True)

    # ---- connection -------------------------------------------------------------------------
    def connect(self, timeout_s: float = 30.0) -> None:
        """Wait for the autopilot, request telemetry, start the setpoint stream, wait for a valid position."""
        deadline = time.monotonic() + timeout_s
        while self.target_system is None:
            if time.monotonic() > deadline:
                raise Px4Error(f"no autopilot heartbeat on {self.url} within {timeout_s:.0f} s")
            self._conn.mav.heartbeat_send(mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = self._conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
            if msg is None:
                continue
            if not _is_autopilot(msg) or (self.system_id is not None and msg.get_srcSystem() != self.system_id):
                self._note_other(msg)
                continue
            self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
            self._on_message(msg)
        others = "; also heard " + self.describe_others() if self.other_systems else ""
        log.info(
            "PX4: locked on autopilot system %d component %d on %s%s",
            self.target_system,
            self.target_component,
            self.url,
            others,
        )
        self._rx.start()
        for msg_id, rate in (
            (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, self.cfg.telemetry_rate_hz),
            (mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, self.cfg.telemetry_rate_hz),
            (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, self.cfg.status_rate_hz),
            (mavlink.MAVLINK_MSG_ID_SYS_STATUS, self.cfg.status_rate_hz),
            (mavlink.MAVLINK_MSG_ID_HOME_POSITION, 1.0),
        ):
            self._command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / rate, wait_ack=False)
        while not self._position_fresh():
            if time.monotonic() > deadline:
                others = (
                    f"; also heard {self.describe_others()}: is that the vehicle? choose it with --system-id"
                    if self.other_systems
                    else ""
                )
                raise Px4Error(
                    f"PX4 (system {self.target_system}) sends no valid local position (is the estimator "
                    f"running? is VIO/mocap fed?){others}"
                )
            time.sleep(0.05)
        with self._lock:
            self._setpoint_ned = self._hold_here_ned()
            if self._home_ned is None:
                self._home_ned, self.home_source = self._p_ned.copy(), "the estimate at connect"
        self._tx.start()

    # ---- Vehicle protocol ---------------------------------------------------------------------
    def now(self) -> float:
        return time.monotonic() - self._t0

    def state(self) -> VehicleState:
        """The latest estimate PX4 sent, stamped with the time it arrived (flight clock), so that its age is
        ``now() - t_s``; ``-inf`` before the first LOCAL_POSITION_NED."""
        with self._lock:
            return VehicleState(
                self._lpos_time - self._t0,
                self._world_from_local(self._p_ned),
                P.p_enu_from_ned(self._v_ned),
                P.q_enu_flu_from_ned_frd(self._q_ned_frd),
                P.frd_to_flu(self._w_frd),
                armed=bool(self._base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
                in_air=self._landed_state in (mavlink.MAV_LANDED_STATE_IN_AIR, mavlink.MAV_LANDED_STATE_LANDING),
                landed=self._landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND,
                mode=P.mode_name(self._custom_mode),
                position_valid=self._position_fresh(),
                battery_fraction=self._battery,
            )

    def ground_truth(self) -> VehicleState | None:
        return self._ground_truth() if self._ground_truth else None

    def arm(self) -> None:
        """Arm in OFFBOARD: PX4 arms in offboard only with the setpoint stream already running (a hold at the
        current position), and this works without an RC transmitter, unlike arming in a manual mode."""
        if not self.allow_arm:
            raise FlightInputError("refusing to arm a real vehicle without --arm")
        if not self.state().armed:
            with self._lock:  # the take-off point: home from now on (the setpoints in flight keep their local frame)
                self._home_ned, self.home_source = self._p_ned.copy(), "the take-off point (estimate at arming)"
        if not self._engaged_offboard:
            with self._lock:
                self._setpoint_ned = self._hold_here_ned()
            self.engage_offboard()
        deadline = time.monotonic() + self.cfg.arm_retry_s
        while True:
            res = self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 0)
            if res == mavlink.MAV_RESULT_ACCEPTED:
                return
            if time.monotonic() > deadline or res not in (mavlink.MAV_RESULT_TEMPORARILY_REJECTED, None):
                raise Px4Error(
                    f"PX4 refused to arm ({_result_name(res)}); check the pre-arm messages in QGroundControl"
                )
            time.sleep(0.5)

    def disarm(self) -> None:
        res = self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0)
        if res != mavlink.MAV_RESULT_ACCEPTED:
            raise Px4Error(f"PX4 refused to disarm ({_result_name(res)})")

    def engage_offboard(self) -> None:
        """Switch to OFFBOARD (the stream has been running for the time PX4 requires)."""
        if self._engaged_offboard and P.decode_custom_mode(self._custom_mode)[0] == P.MAIN_OFFBOARD:
            return
        results = []
        for _attempt in range(1 + int(self.cfg.offboard_retries)):
            self._wait_for_continuous_stream()
            res = self._command(
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, P.MAIN_OFFBOARD, 0
            )
            if res == mavlink.MAV_RESULT_ACCEPTED:
                break
            results.append(_result_name(res))
            log.warning(
                "PX4 rejected OFFBOARD (%s), attempt %d of %d; the stream is %.2f s continuous",
                results[-1],
                len(results),
                1 + self.cfg.offboard_retries,
                self.stream_continuous_s(),
            )
        else:
            raise Px4Error(
                f"PX4 rejected OFFBOARD {len(results)} times ({', '.join(results)}); "
                "is the setpoint stream reaching it?"
            )
        deadline = time.monotonic() + self.cfg.command_timeout_s * 2
        while P.decode_custom_mode(self._custom_mode)[0] != P.MAIN_OFFBOARD:
            if time.monotonic() > deadline:
                raise Px4Error("PX4 accepted OFFBOARD but does not report it")
            time.sleep(0.02)
        self._engaged_offboard = True

    def takeoff(self, height_m: float, timeout_s: float = 10.0) -> None:
        st = self.state()
        target = st.p_world + np.array([0.0, 0.0, height_m])
        if not st.armed:
            self.arm()
        self.send_setpoint(Setpoint.hold(self.now(), target, st.yaw_rad))
        deadline = time.monotonic() + timeout_s
        while True:
            s = self.state()
            if s.in_air and s.p_world[2] > st.p_world[2] + 0.8 * height_m:
                return
            if time.monotonic() > deadline:
                raise Px4Error(
                    f"take-off did not reach {height_m:.2f} m within {timeout_s:.0f} s "
                    f"(landed state {self._landed_state}, z {s.p_world[2]:.2f} m)"
                )
            h = self.health()
            if not h.link_ok:
                raise Px4Error("link lost during take-off")
            if h.problems():  # PX4 left OFFBOARD (pilot, failsafe), the estimate went stale, ...: stop climbing
                raise Px4Error(f"take-off aborted: {', '.join(h.problems())}")
            time.sleep(0.05)

    def send_setpoint(self, sp: Setpoint) -> None:
        why = self.cfg.geofence.check(sp)
        if why:
            raise SetpointRejected(why)
        p, v = self._local_from_world(sp.p_world), P.p_ned_from_enu(sp.v_world)
        a = P.p_ned_from_enu(drag_feedforward(sp.a_world, sp.v_world, self.cfg.drag_feedforward_per_s))
        yaw_rate = float(sp.yaw_rate) if math.isfinite(sp.yaw_rate) else 0.0
        with self._lock:
            self._setpoint_ned = (p, v, a, P.yaw_ned(sp.yaw_rad), -yaw_rate)  # ENU yaw rate (about up) -> NED (down)

    def hold(self) -> None:
        with self._lock:
            self._setpoint_ned = self._hold_here_ned()

    def land(self, timeout_s: float = 30.0) -> bool:
        main, sub = P.decode_custom_mode(self._custom_mode)
        if self._engaged_offboard and main == P.MAIN_AUTO and sub in (P.SUB_AUTO_LAND, P.SUB_AUTO_RTL):
            # PX4 lands by itself (a failsafe): do not fight it, wait for its landing
            log.warning("PX4 is in %s (its failsafe): waiting for its landing", P.mode_name(self._custom_mode))
        elif self._engaged_offboard and main != P.MAIN_OFFBOARD and self.health().link_ok:
            # a pilot switched modes or PX4 holds: it has control now, we do not fight it
            log.warning("PX4 is in %s: control handed back, no landing commanded", P.mode_name(self._custom_mode))
            self._engaged_offboard = False
            return False
        else:
            if not self.health().link_ok:
                self._land_without_link()
            res = self._command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan)
            if res != mavlink.MAV_RESULT_ACCEPTED:
                log.warning("PX4 rejected NAV_LAND (%s)", _result_name(res))
        self._engaged_offboard = False
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            silent = time.monotonic() - self._rx_time
            if silent > self.cfg.link_lost_land_wait_s:
                raise Px4Error(_link_lost_landing_words(silent))
            if self._landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
                return self._disarmed_on_the_ground()
            time.sleep(0.05)
        return False

    def _disarmed_on_the_ground(self) -> bool:
        """Landed counts only once PX4 reports the vehicle disarmed (issue 16 saw 'landed: true' with it armed): ask,
        and allow PX4's own auto-disarm (COM_DISARM_LAND, 2 s) plus a margin."""
        deadline = time.monotonic() + self.cfg.disarm_wait_s
        asked = False
        while self.state().armed:
            if not asked:
                try:
                    self.disarm()
                except Px4Error as exc:  # PX4 may still be in its land-detector's "maybe landed" stage
                    log.info("PX4: %s; waiting for its auto-disarm", exc)
                asked = True
            if time.monotonic() > deadline:
                raise Px4Error(
                    f"on the ground, but PX4 still reports the vehicle armed after {self.cfg.disarm_wait_s:.0f} s "
                    "(disarm refused): disarm it from the ground station or the RC transmitter"
                )
            time.sleep(0.05)
        return True

    def wait(self, dt_s: float) -> None:
        time.sleep(max(0.0, dt_s))

    def health(self) -> VehicleHealth:
        now = time.monotonic()
        mode = P.decode_custom_mode(self._custom_mode)
        msgs = []
        offboard_ok = True
        if self._engaged_offboard and mode[0] != P.MAIN_OFFBOARD:
            offboard_ok = False
            msgs.append(f"PX4 left OFFBOARD (now {P.mode_name(self._custom_mode)})")
        failsafe = (
            self._engaged_offboard
            and mode[0] == P.MAIN_AUTO
            and mode[1] in (P.SUB_AUTO_LOITER, P.SUB_AUTO_LAND, P.SUB_AUTO_RTL)
        )
        silent_s = max(0.0, now - self._rx_time)  # inf before the first message
        link_ok = now - self._hb_time < self.cfg.heartbeat_timeout_s and silent_s < self.cfg.link_silence_s
        estimate_ok = self._position_fresh()
        if not estimate_ok and silent_s >= 0.5 * (now - self._lpos_time):
            # the estimate went stale because nothing at all arrives (same rule as the mission's stale check):
            # the cause is the link, whichever of the two timeouts (both 0.5 s) tripped first
            link_ok = False
        return VehicleHealth(
            link_ok=link_ok,
            estimate_ok=estimate_ok,
            battery_ok=self._battery >= self.cfg.min_battery_fraction,
            offboard_ok=offboard_ok,
            failsafe=failsafe,
            messages=tuple(msgs),
            silent_s=silent_s,
        )

    def close(self) -> None:
        self._stop.set()
        for t in (self._tx, self._rx):
            if t.is_alive():
                t.join(timeout=2)
        self._conn.close()

    # ---- external pose ------------------------------------------------------------------------
    def send_odometry(
        self,
        t_s: float,
        p_world,
        q_wxyz,
        v_world,
        omega_body=(0.0, 0.0, 0.0),
        estimator: int = mavlink.MAV_ESTIMATOR_TYPE_VIO,
    ) -> None:
        """Forward a VIO pose to PX4 as ODOMETRY (pose in MAV_FRAME_LOCAL_NED, twist in MAV_FRAME_BODY_FRD)."""
        q_ned = P.q_ned_frd_from_enu_flu(q_wxyz)
        p = P.p_ned_from_enu(p_world)
        R_ned_frd = SE3.from_quat_wxyz(q_ned).R
        v_body_frd = R_ned_frd.T @ P.p_ned_from_enu(v_world)
        w_frd = P.flu_to_frd(omega_body)
        nan21 = [math.nan] + [0.0] * 20
        self._conn.mav.odometry_send(
            int(t_s * 1e6),
            mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_FRAME_BODY_FRD,
            *map(float, p),
            [float(x) for x in q_ned],
            *map(float, v_body_frd),
            *map(float, w_frd),
            nan21,
            nan21,
            0,
            estimator,
            100,
        )

    def send_mocap(self, t_s: float, p_world, q_wxyz) -> None:
        """Forward a motion-capture pose as ODOMETRY typed MAV_ESTIMATOR_TYPE_VISION (pose in MAV_FRAME_LOCAL_NED,
        FRD attitude; no twist: velocity and rates NaN, so EKF2 fuses position and yaw only).

        Why not ATT_POS_MOCAP: in PX4 (mavlink_receiver.cpp, 1.14+) ATT_POS_MOCAP and ODOMETRY typed MOCAP are
        published on ``vehicle_mocap_odometry``, which EKF2 does not subscribe to; ODOMETRY typed VISION/VIO goes to
        ``vehicle_visual_odometry``, EKF2's external-vision input (PX4 docs, "Using Vision or Motion Capture
        Systems": EKF2_EV_CTRL position + yaw bits, EKF2_HGT_REF = Vision)."""
        q_ned = P.q_ned_frd_from_enu_flu(q_wxyz)
        p = P.p_ned_from_enu(p_world)
        nan = math.nan
        nan21 = [nan] + [0.0] * 20  # unknown covariance: EKF2 uses EKF2_EVP_NOISE / EKF2_EVA_NOISE
        self._conn.mav.odometry_send(
            int(t_s * 1e6),
            mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_FRAME_BODY_FRD,
            *map(float, p),
            [float(x) for x in q_ned],
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan21,
            [nan] * 21,
            0,
            mavlink.MAV_ESTIMATOR_TYPE_VISION,
            100,
        )

    # ---- internals ----------------------------------------------------------------------------
    def _position_fresh(self) -> bool:
        return time.monotonic() - self._lpos_time < self.cfg.position_timeout_s

    def _hold_here_ned(self) -> tuple:
        yaw = SE3.from_quat_wxyz(self._q_ned_frd).yaw()  # heading of FRD x in NED
        return (self._p_ned.copy(), np.zeros(3), np.zeros(3), yaw, 0.0)

    def _stream_age_s(self) -> float:
        return self._sent_setpoints / self.cfg.setpoint_rate_hz

    def stream_continuous_s(self) -> float:
        """How long the setpoint stream has run without a gap above ``max_stream_gap_s`` (0 when it is broken now)."""
        now = time.monotonic()
        if now - self._last_tx > self.cfg.max_stream_gap_s:
            return 0.0
        return max(0.0, now - self._stream_since)

    def _wait_for_continuous_stream(self) -> None:
        """PX4 switches to OFFBOARD only while it gets an unbroken stream: wait until ours has been continuous for
        ``stream_before_offboard_s`` (at most ``stream_wait_s``; the request then goes out and PX4 decides)."""
        deadline = time.monotonic() + self.cfg.stream_wait_s
        while self.stream_continuous_s() < self.cfg.stream_before_offboard_s and time.monotonic() < deadline:
            time.sleep(0.02)

    def _land_without_link(self) -> None:
        """Nothing arrives from PX4: send NAV_LAND without waiting for an ACK that cannot come, every 0.5 s, until the
        link is back (then :meth:`land` goes on normally) or it has been silent for ``link_lost_land_wait_s``."""
        while not self.health().link_ok:
            silent = time.monotonic() - self._rx_time
            if silent > self.cfg.link_lost_land_wait_s:
                raise Px4Error(_link_lost_landing_words(silent))
            self._command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan, wait_ack=False)
            time.sleep(0.5)

    # ---- home frame -----------------------------------------------------------------------------
    def _home(self) -> np.ndarray:
        return self._home_ned if self._home_ned is not None else np.zeros(3)

    def _world_from_local(self, p_ned) -> np.ndarray:
        """PX4 local NED -> world ENU from the take-off point (z = 0 on the ground under it)."""
        return P.p_enu_from_ned(np.asarray(p_ned, float) - self._home()) + np.array(
            [0.0, 0.0, self.cfg.body_height_on_ground_m]
        )

    def _local_from_world(self, p_world) -> np.ndarray:
        return (
            P.p_ned_from_enu(np.asarray(p_world, float) - np.array([0.0, 0.0, self.cfg.body_height_on_ground_m]))
            + self._home()
        )

    def ground_estimate(self) -> tuple[float, float, str]:
        """On the ground: (height of the estimate above PX4's home (m), its speed (m/s), what the height is against).
        Without a HOME_POSITION from PX4 the reference is its local origin (where its estimator started)."""
        with self._lock:
            ref = self._px4_home_ned
            z_ref = float(ref[2]) if ref is not None else 0.0
            return (
                z_ref - float(self._p_ned[2]),
                float(np.linalg.norm(self._v_ned)),  # NED z down: height up
                "PX4's home position" if ref is not None else "PX4's local origin (no HOME_POSITION)",
            )

    # ---- other systems on the link --------------------------------------------------------------
    def _note_other(self, msg) -> None:
        sysid = msg.get_srcSystem()
        if sysid == self.target_system or msg.get_type() != "HEARTBEAT":
            return
        what = _heartbeat_words(msg)
        if self.other_systems.get(sysid) != what:
            self.other_systems[sysid] = what
            log.warning(
                "MAVLink: system %d (%s) on %s is not the autopilot the mission uses (system %s); ignored",
                sysid,
                what,
                self.url,
                self.target_system if self.target_system is not None else "not yet chosen",
            )

    def describe_others(self) -> str:
        """``system 42 (GCS)`` for every other system heard on the link."""
        return ", ".join(f"system {k} ({v})" for k, v in sorted(self.other_systems.items()))

    def _command(self, command: int, *params: float, wait_ack: bool = True) -> int | None:
        ps = list(params) + [0.0] * (7 - len(params))
        deadline = time.monotonic() + self.cfg.command_timeout_s
        sent_at = time.monotonic()
        for confirmation in range(3):
            self._conn.mav.command_long_send(self.target_system, self.target_component, command, confirmation, *ps)
            if not wait_ack:
                return None
            while time.monotonic() < deadline:
                ack = self._acks.get(command)
                if ack and ack[1] >= sent_at:
                    if ack[0] == mavlink.MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + self.cfg.command_timeout_s
                        sent_at = ack[1]
                        continue
                    return ack[0]
                time.sleep(0.005)
            deadline = time.monotonic() + self.cfg.command_timeout_s
        return None

    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.1)
            except (OSError, ValueError) as exc:  # link gone; health() reports it
                log.debug("PX4 rx: %s", exc)
                time.sleep(0.05)
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if msg.get_srcSystem() != self.target_system or msg.get_srcComponent() != self.target_component:
                self._note_other(msg)
                continue  # another system or component on the link
            self._rx_time = time.monotonic()
            self._on_message(msg)

    def _on_message(self, msg) -> None:
        t = msg.get_type()
        now = time.monotonic()
        with self._lock:
            if t == "HEARTBEAT":
                self._hb_time, self._custom_mode, self._base_mode = now, msg.custom_mode, msg.base_mode
            elif t == "LOCAL_POSITION_NED":
                vals = (msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz)
                if all(math.isfinite(x) for x in vals):
                    self._p_ned, self._v_ned = np.array(vals[:3]), np.array(vals[3:])
                    self._lpos_time = now
            elif t == "ATTITUDE_QUATERNION":
                q = np.array([msg.q1, msg.q2, msg.q3, msg.q4])
                if np.all(np.isfinite(q)) and np.linalg.norm(q) > 0.5:
                    self._q_ned_frd = q / np.linalg.norm(q)
                    self._w_frd = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed])
            elif t == "HOME_POSITION":
                home = np.array([msg.x, msg.y, msg.z], dtype=float)
                if np.all(np.isfinite(home)):
                    self._px4_home_ned = home
                    if (
                        not (self._base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                        and self.home_source != "the take-off point (estimate at arming)"
                    ):
                        self._home_ned, self.home_source = home, "PX4's home position"
            elif t == "EXTENDED_SYS_STATE":
                self._landed_state = msg.landed_state
            elif t == "SYS_STATUS":
                if msg.battery_remaining >= 0:
                    self._battery = msg.battery_remaining / 100.0
            elif t == "COMMAND_ACK":
                self._acks[msg.command] = (msg.result, now)

    def _tx_loop(self) -> None:
        period = 1.0 / self.cfg.setpoint_rate_hz
        next_t = time.monotonic()
        last = None
        hb_next = next_t
        while not self._stop.is_set():
            now = time.monotonic()
            if now < next_t:
                time.sleep(next_t - now)
                continue
            next_t += period
            if next_t < now - period:  # fell behind (a stall): do not burst, resume the cadence
                next_t = now + period
            with self._lock:
                sp = self._setpoint_ned
            if sp is not None:
                p, v, a, yaw, yaw_rate = sp
                try:
                    self._conn.mav.set_position_target_local_ned_send(
                        int((now - self._t0) * 1000) & 0xFFFFFFFF,
                        self.target_system,
                        self.target_component,
                        mavlink.MAV_FRAME_LOCAL_NED,
                        P.TYPE_MASK_POS_VEL_ACC_YAW_RATE,
                        *map(float, p),
                        *map(float, v),
                        *map(float, a),
                        float(yaw),
                        float(yaw_rate),
                    )
                except OSError as exc:
                    log.debug("PX4 tx: %s", exc)
                self._sent_setpoints += 1
                if now - self._last_tx > self.cfg.max_stream_gap_s:
                    self._stream_since = now  # the stream (re)starts: PX4 would see a gap here
                self._last_tx = now
                if last is not None:
                    self.setpoint_intervals_s.append(now - last)
                    if len(self.setpoint_intervals_s) > 100_000:
                        del self.setpoint_intervals_s[:50_000]
                last = now
            if now >= hb_next:
                hb_next = now + 1.0
                try:
                    self._conn.mav.heartbeat_send(
                        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                        mavlink.MAV_AUTOPILOT_INVALID,
                        0,
                        0,
                        mavlink.MAV_STATE_ACTIVE,
                    )
                except OSError:
                    pass


def _open(url: str, source_system: int, source_component: int):
    dev = url
    baud = 57600
    if url.startswith("serial:"):
        parts = url.split(":")
        if len(parts) < 2 or not parts[1]:
            raise FlightInputError(f"--connect {url}: expected serial:DEVICE[:BAUD]")
        dev = parts[1]
        if len(parts) > 2:
            try:
                baud = int(parts[2])
            except ValueError:
                raise FlightInputError(f"--connect {url}: baud rate '{parts[2]}' is not a number") from None
    elif not url.startswith(("udpin:", "udpout:", "udp:", "tcp:", "tcpin:")):
        raise FlightInputError(
            f"--connect {url}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or serial:DEVICE:BAUD"
        )
    try:
        return mavutil.mavlink_connection(
            dev,
            baud=baud,
            source_system=source_system,
            source_component=source_component,
            dialect="common",
            autoreconnect=True,
        )
    except Exception as exc:  # pymavlink raises bare exceptions for bad devices/ports
        raise FlightInputError(f"--connect {url}: cannot open the link ({exc})") from None


def _is_autopilot(msg) -> bool:
    return msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID and msg.type not in (
        mavlink.MAV_TYPE_GCS,
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink.MAV_TYPE_GIMBAL,
        mavlink.MAV_TYPE_CAMERA,
    )


def _link_lost_landing_words(silent_s: float) -> str:
    return (
        f"link lost: nothing received from PX4 for {silent_s:.1f} s, so no landing can be commanded or confirmed; "
        "stopped waiting. PX4's own failsafe has the vehicle (offboard loss after COM_OF_LOSS_T: COM_OBL_RC_ACT, "
        "hold or land). Check it from the ground station or the RC transmitter"
    )


def _heartbeat_words(msg) -> str:
    types = mavlink.enums.get("MAV_TYPE", {})
    name = types[msg.type].name.replace("MAV_TYPE_", "") if msg.type in types else f"type {msg.type}"
    return f"{name}, autopilot" if _is_autopilot(msg) else name


def _result_name(res: int | None) -> str:
    if res is None:
        return "no COMMAND_ACK"
    enum = mavlink.enums.get("MAV_RESULT", {})
    return enum[res].name if res in enum else str(res)


@VEHICLES.register("px4")
def _make_px4(url: str, allow_arm: bool = False, system_id: int | None = None) -> Px4Vehicle:
    v = Px4Vehicle(url, allow_arm=allow_arm, system_id=system_id)
    v.connect()
    return v
