"""Object models of the grasp targets (keypoints, dimensions, mass, grasp axis).

Object frame: origin at the centre of the bottom face of the bounding box,
x along the grasp axis (the direction of flight at grasp), y lateral, z up.
``dimensions_m = (l1, l2, h)``: extent along the grasp axis, lateral, vertical
(the l1 and l2 of the paper's Supplementary Text S1).
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .config import ConfigError, from_dict, read_yaml
from .paths import sample_data_dir


@dataclass(frozen=True)
class KeypointSpec:
    name: str
    p_m: tuple[float, float, float]


@dataclass(frozen=True)
class _ObjectFile:
    name: str
    mass_kg: float
    shape: Literal["box", "cylinder"]
    dimensions_m: tuple[float, float, float]
    grasp_axis: tuple[float, float, float]
    keypoints: list[KeypointSpec]
    skeleton: list[tuple[str, str]] = field(default_factory=list)
    color_rgb: tuple[int, int, int] = (200, 30, 30)
    # rotations about the object's z axis (deg) that map its shape and its keypoints onto themselves and that a
    # camera cannot tell apart (a plain box's 180 deg): the labels and the pose are then defined up to them
    symmetry_yaw_deg: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class ObjectModel:
    """A grasp target: ``keypoints_m`` (N, 3) are CAD points in the object frame (m)."""

    name: str
    mass_kg: float
    shape: str
    dimensions_m: np.ndarray
    grasp_axis: np.ndarray
    keypoint_names: tuple[str, ...]
    keypoints_m: np.ndarray
    skeleton: tuple[tuple[int, int], ...]  # 0-based index pairs into keypoint_names
    color_rgb: tuple[int, int, int]
    # (angle about z in rad, keypoint permutation) per declared symmetry; perm[i] = the keypoint that lands where
    # keypoint i was (-1: none, an unpaired keypoint such as the med-kit's handle): softdrone_core.symmetry
    symmetries: tuple[tuple[float, tuple[int, ...]], ...] = ()

    @property
    def num_keypoints(self) -> int:
        return len(self.keypoint_names)

    def index(self, keypoint_name: str) -> int:
        try:
            return self.keypoint_names.index(keypoint_name)
        except ValueError:
            raise ConfigError(
                f"object '{self.name}' has no keypoint '{keypoint_name}'; known: {', '.join(self.keypoint_names)}"
            ) from None

    def skeleton_1based(self) -> list[list[int]]:
        """Skeleton in COCO convention (1-based keypoint indices)."""
        return [[a + 1, b + 1] for a, b in self.skeleton]


def _validate(raw: _ObjectFile, source: str) -> ObjectModel:
    names = [k.name for k in raw.keypoints]
    if len(names) < 3:
        raise ConfigError(f"{source}: field 'keypoints': expected at least 3 keypoints, got {len(names)}")
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ConfigError(f"{source}: field 'keypoints': duplicate keypoint names {dupes}")
    if raw.mass_kg <= 0:
        raise ConfigError(f"{source}: field 'mass_kg': expected a positive mass in kg, got {raw.mass_kg}")
    dims = np.array(raw.dimensions_m, dtype=float)
    if np.any(dims <= 0):
        raise ConfigError(f"{source}: field 'dimensions_m': expected three positive lengths in m, got {list(dims)}")
    axis = np.array(raw.grasp_axis, dtype=float)
    if np.linalg.norm(axis) < 1e-9:
        raise ConfigError(f"{source}: field 'grasp_axis': expected a non-zero vector")
    pts = np.array([k.p_m for k in raw.keypoints], dtype=float)
    if np.any(np.abs(pts) > 2.0):
        raise ConfigError(
            f"{source}: field 'keypoints': coordinates must be metres (|p| <= 2 m); got {np.abs(pts).max():.3g}"
        )
    skel = []
    for i, (a, b) in enumerate(raw.skeleton):
        for n in (a, b):
            if n not in names:
                raise ConfigError(f"{source}: field 'skeleton[{i}]': unknown keypoint '{n}'; known: {', '.join(names)}")
        skel.append((names.index(a), names.index(b)))
    pts.setflags(write=False)
    from .symmetry import keypoint_permutation

    symmetries = []
    for i, deg in enumerate(raw.symmetry_yaw_deg):
        where = f"{source}: field 'symmetry_yaw_deg[{i}]'"
        if not (isinstance(deg, (int, float)) and 0.0 < float(deg) < 360.0):
            raise ConfigError(f"{where}: expected an angle in (0, 360) deg, got {deg!r}")
        if raw.shape == "box" and abs(float(deg) - 180.0) > 1e-9 and abs(dims[0] - dims[1]) > 1e-6:
            raise ConfigError(f"{where}: a box with l1 != l2 is symmetric only under 180 deg, got {deg}")
        perm = keypoint_permutation(pts, np.radians(float(deg)))
        if sum(p >= 0 for p in perm) < 3:
            raise ConfigError(f"{where}: fewer than 3 keypoints map onto keypoints under {deg} deg about z")
        symmetries.append((float(np.radians(float(deg))), perm))
    return ObjectModel(
        name=raw.name,
        mass_kg=raw.mass_kg,
        shape=raw.shape,
        dimensions_m=dims,
        grasp_axis=axis / np.linalg.norm(axis),
        keypoint_names=tuple(names),
        keypoints_m=pts,
        skeleton=tuple(skel),
        color_rgb=(int(raw.color_rgb[0]), int(raw.color_rgb[1]), int(raw.color_rgb[2])),
        symmetries=tuple(symmetries),
    )


def builtin_object_names() -> list[str]:
    return sorted(p.stem for p in (sample_data_dir() / "objects").glob("*.yaml"))


def load_object(name_or_path: str | pathlib.Path) -> ObjectModel:
    """Load a built-in object by name (``medkit``, ``box``, ``bottle``) or a YAML file."""
    p = pathlib.Path(name_or_path)
    if not (p.suffix in (".yaml", ".yml") or p.exists()):
        p = sample_data_dir() / "objects" / f"{name_or_path}.yaml"
        if not p.exists():
            raise ConfigError(
                f"unknown object '{name_or_path}'; built-in objects: {', '.join(builtin_object_names())} "
                "(or give a path to an object YAML)"
            )
    raw = from_dict(read_yaml(p), _ObjectFile, source=str(p))
    return _validate(raw, str(p))


def object_from_dict(data: dict, source: str = "<object>") -> ObjectModel:
    return _validate(from_dict(data, _ObjectFile, source=source), source)
