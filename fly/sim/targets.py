"""Target motion models: static, linear (a quadruped carrying the target), turntable.

Each model gives the object's pose ``T_world_object`` at a flight time and its
exact twist (:meth:`state`: velocity of the origin, angular velocity,
acceleration), so tests can check the planner's moving-frame transform and the
mission can compare estimates with the truth. The paper's moving-target
experiments: a quadruped walking at 0.15 and 0.3 m/s (speed wobbles with the
gait) and a turntable (lever arm, ~0.08 m/s tangential).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from softdrone_core.errors import FlightInputError
from softdrone_core.transforms import SE3

from ..planner.types import TargetState


@runtime_checkable
class TargetMotion(Protocol):
    def pose(self, t_s: float) -> SE3:
        """T_world_object at ``t_s``."""

    def state(self, t_s: float) -> TargetState:
        """Pose, twist and acceleration at ``t_s``."""


@dataclass(frozen=True)
class StaticTarget:
    T_world_object: SE3

    def pose(self, t_s: float) -> SE3:
        return self.T_world_object

    def state(self, t_s: float) -> TargetState:
        return TargetState.static(self.T_world_object, t_s)


@dataclass(frozen=True)
class LinearTarget:
    """Walks along its heading from ``T0_world_object`` (at t = ``t_start_s``) with speed
    s(t) = speed (1 + wobble sin(2 pi f t + phase)) - the quadruped's gait."""

    T0_world_object: SE3
    speed_m_s: float = 0.15                      # paper: 0.15 and 0.3 m/s
    direction_object: tuple[float, float, float] = (1.0, 0.0, 0.0)  # walking direction in the object frame
    wobble: float = 0.15                         # relative speed wobble (ours)
    wobble_hz: float = 1.5                       # gait frequency (ours)
    phase_rad: float = 0.0
    t_start_s: float = 0.0

    def _u(self) -> np.ndarray:
        u = self.T0_world_object.R @ np.asarray(self.direction_object, dtype=float)
        u[2] = 0.0
        return u / np.linalg.norm(u)

    def _s(self, t: float) -> tuple[float, float, float]:
        """distance, speed, acceleration along the direction at time t."""
        tau = max(0.0, t - self.t_start_s)
        w = 2.0 * math.pi * self.wobble_hz
        a, s0, ph = self.wobble, self.speed_m_s, self.phase_rad
        if t < self.t_start_s:
            return 0.0, 0.0, 0.0
        dist = s0 * (tau - a / w * (math.cos(w * tau + ph) - math.cos(ph)))
        return dist, s0 * (1.0 + a * math.sin(w * tau + ph)), s0 * a * w * math.cos(w * tau + ph)

    def pose(self, t_s: float) -> SE3:
        d, _, _ = self._s(t_s)
        return SE3(self.T0_world_object.R, self.T0_world_object.t + d * self._u())

    def state(self, t_s: float) -> TargetState:
        d, v, a = self._s(t_s)
        u = self._u()
        return TargetState(SE3(self.T0_world_object.R, self.T0_world_object.t + d * u), v * u, np.zeros(3), t_s, a * u)


@dataclass(frozen=True)
class TurntableTarget:
    """On a turntable arm: the object sits ``lever_arm_m`` from ``center_world`` and turns
    with it at tangential speed ``tangential_speed_m_s`` (angular rate v / r about +z)."""

    center_world: tuple[float, float, float]
    lever_arm_m: float = 0.5                     # ours
    tangential_speed_m_s: float = 0.08           # paper: ~0.08 m/s
    angle0_rad: float = 0.0                      # arm angle at t = 0
    yaw_offset_rad: float = math.pi / 2          # object yaw relative to the arm (grasp axis tangential)

    def __post_init__(self) -> None:
        if self.lever_arm_m <= 0:
            raise FlightInputError(f"turntable lever arm must be positive, got {self.lever_arm_m}")

    @property
    def omega_rad_s(self) -> float:
        return self.tangential_speed_m_s / self.lever_arm_m

    def state(self, t_s: float) -> TargetState:
        w = self.omega_rad_s
        th = self.angle0_rad + w * t_s
        rho = self.lever_arm_m * np.array([math.cos(th), math.sin(th), 0.0])
        T = SE3.from_yaw(th + self.yaw_offset_rad, np.asarray(self.center_world, dtype=float) + rho)
        omega = np.array([0.0, 0.0, w])
        return TargetState(T, np.cross(omega, rho), omega, t_s, -w * w * rho)

    def pose(self, t_s: float) -> SE3:
        return self.state(t_s).T_world_object


TARGET_KINDS = ("static", "linear", "turntable")
LINEAR_WALK_START_S = 5.0  # ours: the quadruped starts walking after the drone's take-off


def make_target(kind: str, T_world_object: SE3, *, speed_m_s: float | None = None, rng: np.random.Generator | None = None,
                t_start_s: float = 0.0) -> TargetMotion:
    """A target motion of ``kind`` starting at ``T_world_object`` (the turntable centre is
    placed one lever arm from the object, behind its grasp axis)."""
    if kind == "static":
        return StaticTarget(T_world_object)
    if kind == "linear":
        phase = float(rng.uniform(0, 2 * math.pi)) if rng is not None else 0.0
        return LinearTarget(T_world_object, speed_m_s if speed_m_s is not None else 0.15, phase_rad=phase, t_start_s=t_start_s)
    if kind == "turntable":
        arm = TurntableTarget((0.0, 0.0, 0.0)).lever_arm_m
        yaw = T_world_object.yaw()
        th0 = yaw - math.pi / 2  # arm angle so that the object's x axis is tangential
        center = T_world_object.t - arm * np.array([math.cos(th0), math.sin(th0), 0.0])
        v = speed_m_s if speed_m_s is not None else 0.08
        return TurntableTarget(tuple(center.tolist()), arm, v, th0 - v / arm * t_start_s, math.pi / 2)
    raise FlightInputError(f"unknown target motion '{kind}'; known: {', '.join(TARGET_KINDS)}")
