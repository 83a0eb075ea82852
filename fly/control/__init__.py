"""Tracking control: the geometric adaptive controller of Goodarzi, Lee & Lee (2015)."""

from .geometric import ControlOutput, ControllerConfig, GeometricAdaptiveController
from .state import RigidBodyState

__all__ = ["ControlOutput", "ControllerConfig", "GeometricAdaptiveController", "RigidBodyState"]
