"""Geometric error bounds of the soft gripper (paper, Supplementary Text S1) and the worst-case check.

With the object's extent ``l1`` along the grasp axis and ``l2`` across it (``ObjectModel.dimensions_m``):

* longitudinal: ``(L - l1) / 2``, L = 23.4 cm the gripper's effective longitudinal length;
* lateral:      ``(l2 - W) / 2``, W = 9.8 cm the lateral interior width;
* vertical:     ``H / 2``,        H = 15.2 cm the vertical span.

The worst-case total error per axis is ``|pose| + |drift| + |tracking|`` (signs chosen to
maximise, paper Tables S1-S3); an experiment is flagged when it exceeds the bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softdrone_core.errors import AnalyzeInputError

from .grasp import AXES


@dataclass(frozen=True)
class GripperDimensions:
    effective_longitudinal_length_m: float = 0.234  # paper S1: 23.4 cm
    lateral_interior_width_m: float = 0.098  # paper S1: 9.8 cm
    vertical_span_m: float = 0.152  # paper S1: 15.2 cm

    @staticmethod
    def from_dict(d: dict | None, source: str = "gripper") -> "GripperDimensions":
        if not d:
            return GripperDimensions()
        known = {f for f in GripperDimensions.__dataclass_fields__}
        unknown = set(d) - known
        if unknown:
            raise AnalyzeInputError(f"{source}: unknown field(s) {sorted(unknown)}; expected {sorted(known)}")
        vals = {k: float(v) for k, v in d.items()}
        if any(not np.isfinite(v) or v <= 0 for v in vals.values()):
            raise AnalyzeInputError(f"{source}: gripper dimensions must be positive lengths in m, got {vals}")
        return GripperDimensions(**vals)


@dataclass(frozen=True)
class ErrorBounds:
    """Half-margins (m) per grasp axis; a non-positive bound means the object cannot be grasped reliably."""

    longitudinal_m: float
    lateral_m: float
    vertical_m: float

    def as_array(self) -> np.ndarray:
        return np.array([self.longitudinal_m, self.lateral_m, self.vertical_m])

    def as_dict(self) -> dict[str, float]:
        return dict(zip(AXES, map(float, self.as_array())))


def error_bounds(object_dimensions_m, gripper: GripperDimensions = GripperDimensions()) -> ErrorBounds:
    """S1 bounds from the object's ``(l1, l2, h)`` (m) and the gripper dimensions."""
    dims = np.asarray(object_dimensions_m, dtype=float).reshape(-1)
    if dims.size < 2 or not np.all(np.isfinite(dims[:2])) or np.any(dims[:2] <= 0):
        raise AnalyzeInputError(f"bounds: expected object dimensions (l1, l2[, h]) in m, got {list(dims)}")
    l1, l2 = dims[0], dims[1]
    return ErrorBounds((gripper.effective_longitudinal_length_m - l1) / 2.0,
                       (l2 - gripper.lateral_interior_width_m) / 2.0,
                       gripper.vertical_span_m / 2.0)


@dataclass(frozen=True)
class WorstCase:
    total_m: np.ndarray  # (3,) |pose| + |drift| + |tracking| per axis
    bounds: ErrorBounds
    components_m: dict[str, np.ndarray]  # the terms that entered (absolute values)

    @property
    def outside(self) -> np.ndarray:
        """(3,) bool: the total exceeds the bound on that axis."""
        return self.total_m > self.bounds.as_array()

    def summary(self) -> dict:
        return {"total_m": dict(zip(AXES, map(float, self.total_m))), "bounds_m": self.bounds.as_dict(),
                "outside": dict(zip(AXES, map(bool, self.outside))),
                "components_m": {k: dict(zip(AXES, map(float, v))) for k, v in self.components_m.items()}}


def worst_case(bounds: ErrorBounds, **errors_grasp_m) -> WorstCase:
    """Sum the absolute per-axis errors given (e.g. ``pose=..., drift=..., tracking=...``; None entries skipped)."""
    comps = {k: np.abs(np.asarray(v, dtype=float).reshape(3)) for k, v in errors_grasp_m.items() if v is not None}
    if not comps:
        raise AnalyzeInputError("bounds: no error terms to sum")
    for k, v in comps.items():
        if not np.all(np.isfinite(v)):
            raise AnalyzeInputError(f"bounds: the {k} error is not finite")
    return WorstCase(np.sum(list(comps.values()), axis=0), bounds, comps)
