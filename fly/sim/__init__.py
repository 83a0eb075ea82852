"""Quadrotor simulator: physics, state-estimate models, target motion.

Public API::

    SimWorld(SimConfig(), rng, p_world, yaw_rad)   physics + controller + estimate
        .arm() .set_setpoint(sp) .advance(dt_s, paced=False) .attach_payload(kg, offset_body, v_object)
        .true_state() / .estimate() -> fly.interfaces.VehicleState
    Quadrotor(VehicleConfig(), surfaces)           the rigid body alone (.step(dt, thrust_N, Mx, My, Mz))
    make_target("static" | "linear" | "turntable", T_world_object) -> TargetMotion (.pose(t), .state(t))
"""

from .config import EstimateConfig, SimConfig, SurfaceConfig, VehicleConfig
from .estimate import MocapEstimate, VioEstimate, make_estimate
from .quadrotor import Contact, Quadrotor
from .targets import TARGET_KINDS, LinearTarget, StaticTarget, TargetMotion, TurntableTarget, make_target
from .world import SimWorld

__all__ = [
    "EstimateConfig", "SimConfig", "SurfaceConfig", "VehicleConfig", "MocapEstimate", "VioEstimate", "make_estimate",
    "Contact", "Quadrotor", "TARGET_KINDS", "LinearTarget", "StaticTarget", "TargetMotion", "TurntableTarget",
    "make_target", "SimWorld",
]
