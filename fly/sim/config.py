"""Configuration of the quadrotor simulator (frozen dataclasses, loadable from YAML)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from softdrone_core.errors import ConfigError

from ..control.geometric import ControllerConfig


@dataclass(frozen=True)
class VehicleConfig:
    """Rigid body, rotors and aerodynamics of the simulated soft drone."""

    mass_kg: float = 1.3                                     # issue 7 default (paper's platform ~1.3 kg)
    inertia_kg_m2: tuple[float, float, float] = (0.005, 0.005, 0.01)  # issue 7 default
    arm_length_m: float = 0.225                              # centre to rotor (X frame, ~450 mm class; ours)
    rotor_radius_m: float = 0.127                            # 10 inch propellers (ours)
    thrust_to_weight: float = 1.9                            # low, as the paper's platform near its payload limit (ours)
    yaw_moment_coeff_m: float = 0.016                        # rotor drag torque / thrust (ours)
    motor_time_constant_s: float = 0.025                     # first-order motor/rotor lag (ours)
    drag_linear_n_s_m: float = 0.08                          # F = -c1 v (ours)
    drag_quadratic_n_s2_m2: float = 0.03                     # F = -c2 |v| v (ours)
    angular_drag_nm_s: float = 0.002                         # M = -c w (ours)
    ground_effect: bool = True                               # Cheeseman-Bennett T_IGE/T_OGE = 1 / (1 - (R / 4z)^2)
    ground_effect_max_gain: float = 1.3                      # cap very near a surface (ours)
    contact_height_m: float = 0.12                           # CoM above the lowest point (legs / soft fingers; ours)

    def __post_init__(self) -> None:
        for name in ("mass_kg", "arm_length_m", "rotor_radius_m", "motor_time_constant_s", "contact_height_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"sim vehicle: field '{name}': expected a positive number, got {v}")
        if any(not (math.isfinite(j) and j > 0) for j in self.inertia_kg_m2):
            raise ConfigError(f"sim vehicle: field 'inertia_kg_m2': expected three positive values, got {self.inertia_kg_m2}")
        if self.thrust_to_weight <= 1.0:
            raise ConfigError(f"sim vehicle: field 'thrust_to_weight': must exceed 1 to fly, got {self.thrust_to_weight}")

    @property
    def max_rotor_thrust_n(self) -> float:
        return self.thrust_to_weight * self.mass_kg * 9.81 / 4.0


@dataclass(frozen=True)
class SurfaceConfig:
    """A horizontal surface above the floor (a table): centre, half-size in x/y, top height (m)."""

    center_xy_m: tuple[float, float]
    half_size_xy_m: tuple[float, float]
    height_m: float


@dataclass(frozen=True)
class EstimateConfig:
    """State estimate model.

    ``mocap``: white noise on position (``mocap_position_noise_m``) and velocity.
    ``vio``: position drift p_est - p = d(t), with d' = b and b an
    Ornstein-Uhlenbeck velocity bias (time constant ``vio_bias_time_constant_s``)
    whose standard deviation per axis grows with the speed:
    sigma_b = vio_bias_sigma_m_s + vio_bias_sigma_per_speed * |v|. The defaults
    are calibrated (``tests/sim/test_sim_estimate.py``) so that the mean drift
    after 9 s at constant speed is ~2 cm at 0.5 m/s and ~7 cm at 3 m/s (paper:
    T265 drift before the grasp).
    """

    mode: Literal["mocap", "vio"] = "mocap"
    mocap_position_noise_m: float = 0.001                   # mm-level motion capture
    mocap_velocity_noise_m_s: float = 0.005
    vio_position_noise_m: float = 0.002
    vio_velocity_noise_m_s: float = 0.01
    vio_bias_time_constant_s: float = 2.0
    vio_bias_sigma_m_s: float = 0.00122                     # calibrated: 2 cm after 9 s at 0.5 m/s (paper)
    vio_bias_sigma_per_speed: float = 0.00244               # calibrated: 7 cm after 9 s at 3 m/s (paper)
    attitude_noise_rad: float = 0.002                       # attitude estimate noise (both modes)
    # latency of the estimate the controller and the mission see, i.e. what is left after the
    # autopilot's delay compensation (ours): at speed v the vehicle runs v * latency ahead of it
    mocap_latency_s: float = 0.005
    vio_latency_s: float = 0.015

    @property
    def latency_s(self) -> float:
        return self.mocap_latency_s if self.mode == "mocap" else self.vio_latency_s


@dataclass(frozen=True)
class SimConfig:
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimate: EstimateConfig = field(default_factory=EstimateConfig)
    surfaces: tuple[SurfaceConfig, ...] = ()
    physics_rate_hz: float = 500.0                          # >= 500 Hz fixed step (semi-implicit Euler)
    controller_rate_hz: float = 500.0                       # attitude + position loop rate (PX4 runs ~250-1000 Hz)
    crash_speed_m_s: float = 1.5                            # vertical contact speed above which the drone is wrecked
    hard_impact_speed_m_s: float = 0.6                      # contact faster than this "hit the ground"
    crash_tilt_rad: float = 1.0                             # contact with more tilt than ~57 deg is a crash

    def __post_init__(self) -> None:
        if self.physics_rate_hz < 500.0:
            raise ConfigError(f"SimConfig.physics_rate_hz must be >= 500 Hz, got {self.physics_rate_hz}")
        ratio = self.physics_rate_hz / self.controller_rate_hz
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"SimConfig: physics_rate_hz ({self.physics_rate_hz}) must be an integer multiple of "
                f"controller_rate_hz ({self.controller_rate_hz})"
            )
        if not math.isfinite(self.crash_speed_m_s) or self.crash_speed_m_s <= 0:
            raise ConfigError("SimConfig.crash_speed_m_s must be positive")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.physics_rate_hz

    @property
    def controller_decimation(self) -> int:
        return int(round(self.physics_rate_hz / self.controller_rate_hz))
