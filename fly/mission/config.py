"""Mission configuration (frozen dataclasses; YAML via :func:`softdrone_core.config.load_config`).

Defaults: "paper" = Ubellacker et al. (main text / supplementary), "original
code" = the authors' released mission code as described in the issue, "ours" =
chosen here for the simulator and documented as such.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from . import limits as L


@dataclass(frozen=True)
class GeofenceConfig:
    """Axis-aligned box in world ENU (m) that no setpoint and no estimate may leave."""

    min_m: tuple[float, float, float] = (-8.0, -8.0, 0.0)  # ours: a 16 m x 16 m flight area
    max_m: tuple[float, float, float] = (8.0, 8.0, 4.0)  # ours: 4 m ceiling
    max_speed_m_s: float = 4.5  # ours: above the paper's fastest grasp (3 m/s) + margin
    max_accel_m_s2: float = 12.0  # ours: the setpoint guard's "absurd" limit, not the planner's
    max_setpoint_jump_m: float = 1.5  # a setpoint this far from the estimate is refused as absurd (ours)

    def __post_init__(self) -> None:
        L.finite_vector(self, "min_m")
        L.finite_vector(self, "max_m")
        if any(lo >= hi for lo, hi in zip(self.min_m, self.max_m)):
            raise L.LimitError(
                f"geofence: min_m {list(self.min_m)} must be below max_m {list(self.max_m)} on every axis"
            )
        L.positive(self, ("max_speed_m_s", "max_accel_m_s2", "max_setpoint_jump_m"))


@dataclass(frozen=True)
class ObservationConfig:
    """Where the drone hovers to find the target (relative to the target prior)."""

    distance_m: tuple[float, float] = (1.9, 2.4)  # horizontal range from the prior (ours: 35 deg camera pitch)
    bearing_deg: tuple[float, float] = (-15.0, 15.0)  # offset from the grasp approach direction (ours)
    height_m: tuple[float, float] = (1.3, 1.6)  # above the target (ours)
    never_seen_timeout_s: float = 8.0  # no estimate at all -> abort "target never seen" (ours)
    converge_timeout_s: float = 15.0  # no converged estimate -> abort (ours)
    converge_radius_m: float = 1.25  # issue 7 / original code: estimate within 1.25 m of the prior
    converge_window_s: float = 1.0  # estimate steady over this window ... (ours)
    converge_tolerance_m: float = 0.03  # ... within this spread (ours)
    min_measurements: int = 5  # valid estimates in the window before convergence can be declared (ours)

    def __post_init__(self) -> None:
        L.interval(self, "distance_m", low=0.0)
        L.interval(self, "bearing_deg", low=-180.0)
        L.interval(self, "height_m", low=0.0)
        L.positive(
            self,
            (
                "never_seen_timeout_s",
                "converge_timeout_s",
                "converge_radius_m",
                "converge_window_s",
                "converge_tolerance_m",
                "min_measurements",
            ),
        )


@dataclass(frozen=True)
class ApproachConfig:
    """Aligned start on the grasp axis, settling, and the grasp timing."""

    start_distance_m: float | None = None  # back along the grasp axis; None: 1.5 s of flight + 1 m (ours)
    start_height_m: float = 0.5  # above the grasp point (ours)
    transit_speed_m_s: float = 1.0  # peak speed of point-to-point moves (ours)
    settle_s: float = 1.0  # hover at the start before planning (ours)
    settle_tolerance_m: float = 0.08  # estimate within this of the start ... (ours)
    settle_speed_m_s: float = 0.1  # ... and slower than this (ours)
    settle_timeout_s: float = 8.0
    # the settle test may look at the offset and speed low-passed with this time constant (s). None: the vehicle's
    # own - the simulator's exact estimate needs none (0); on PX4 (fly.app.px4_flight) it is the position loop's
    # 1/(zeta w_n) = 2 / MPC_XY_VEL_P_ACC = 1.1 s (the cascade x'' + K_v x' + K_v K_p x = 0 decays at K_v / 2):
    # what PX4 cannot follow faster than that (SIH's IMU gives ~0.15 m/s RMS of reported speed at a few Hz in
    # hover, issue 17) says nothing about whether the arrival transient is over.
    settle_filter_s: float | None = None
    pre_grasp_lead_s: float = 1.0  # switch observation -> pre-grasp this long before t_g (ours)
    grasp_trigger_distance_m: float = (
        0.0  # close when the estimate is this far before the grasp point (original code triggers on distance)
    )
    grasp_trigger_lead_s: float = (
        0.06  # ... plus speed x this: the gripper's closing latency (sim 50 ms) + half a control period (ours)
    )
    grasp_trigger_timeout_s: float = 0.3  # ... or this long after the planned grasp time, whichever first (ours)
    impulse_enabled: bool = True  # post-grasp vertical feed-forward (original code option)
    impulse_accel_m_s2: float = 2.0  # ours: ~ payload weight share of a 1.3 kg vehicle
    impulse_duration_s: float = 0.3  # ours
    climb_m: float = 0.5  # after the grasp trajectory (which ends at grasp height): climb this much (ours)
    hover_s: float = 2.0  # terminal hover before landing (ours)
    land_timeout_s: float = 30.0

    def __post_init__(self) -> None:
        L.positive(
            self,
            (
                "start_distance_m",
                "transit_speed_m_s",
                "settle_tolerance_m",
                "settle_speed_m_s",
                "settle_timeout_s",
                "land_timeout_s",
            ),
        )
        L.positive(
            self,
            (
                "start_height_m",
                "settle_s",
                "settle_filter_s",
                "pre_grasp_lead_s",
                "grasp_trigger_distance_m",
                "grasp_trigger_lead_s",
                "grasp_trigger_timeout_s",
                "impulse_duration_s",
                "climb_m",
                "hover_s",
            ),
            allow_zero=True,
        )
        L.finite(self, ("impulse_accel_m_s2",))

    def start_distance(self, speed_m_s: float) -> float:
        """Distance back along the grasp axis of the aligned start at this grasp speed (m)."""
        return self.start_distance_m if self.start_distance_m is not None else 1.5 * speed_m_s + 1.0


@dataclass(frozen=True)
class SafetyConfig:
    """Abort limits."""

    vehicle_estimate_stale_s: float = 0.2  # vehicle estimate older than this -> abort (ours; PX4 uses ~0.5 s)
    target_estimate_stale_s: float = 1.0  # target estimate age limit while it is still needed (ours)
    target_predict_limit_s: float = 2.0  # moving target, during the grasp: the 35 deg camera loses it ~0.3 m before
    #                                      the grasp; the smoother's constant-velocity prediction carries it this long (ours)
    max_tracking_error_m: float = 0.6  # |setpoint - estimate| during the mission (ours)
    abort_action: Literal["land", "hold"] = "land"  # after an abort in the air (issue 8: configurable)
    abort_hold_s: float = 1.0  # hover this long before landing after an abort (ours)

    def __post_init__(self) -> None:
        L.positive(
            self,
            ("vehicle_estimate_stale_s", "target_estimate_stale_s", "target_predict_limit_s", "max_tracking_error_m"),
        )
        L.positive(self, ("abort_hold_s",), allow_zero=True)
        if self.abort_action not in ("land", "hold"):
            raise L.LimitError(f"field 'abort_action': expected land or hold, got {self.abort_action!r}")


@dataclass(frozen=True)
class MissionConfig:
    control_rate_hz: float = 50.0  # setpoint rate; PX4 offboard needs >= 2 Hz, issue 8 asks >= 50 Hz
    takeoff_height_m: float = 1.2  # ours
    takeoff_timeout_s: float = 10.0
    grasp_offset_m: float | None = None  # grasp point above the target; None: the planner's default (21.5 cm)
    geofence: GeofenceConfig = field(default_factory=GeofenceConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    approach: ApproachConfig = field(default_factory=ApproachConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    log_rate_hz: float = 50.0  # state/setpoint records per second in the flight log

    def __post_init__(self) -> None:
        for name in ("control_rate_hz", "log_rate_hz", "takeoff_height_m", "takeoff_timeout_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise L.LimitError(f"field '{name}': expected a positive number, got {v}")
        L.positive(self, ("grasp_offset_m",), allow_zero=True)
