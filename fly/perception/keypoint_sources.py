"""Pluggable keypoint sources: ``create_source(name, object_model, **options)``.

* ``oracle`` - projects the object's true CAD keypoints (``frame.truth`` =
  ``T_cam_object``) through the camera, with configurable pixel noise, dropouts,
  outliers and per-keypoint depth noise: the simulator's detector when no model
  (or no rendering) is available.
* ``model`` - the exported detector (``softdrone_core.keypoint_model.KeypointModel``,
  ONNX Runtime or TorchScript), keypoints reordered to the object's order and
  thresholded on confidence.

Unknown names fail with the list of known ones. A source returns
:class:`~fly.perception.types.Keypoints` in the object model's keypoint order.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from softdrone_core.config import from_dict
from softdrone_core.errors import FlightInputError
from softdrone_core.objects import ObjectModel
from softdrone_core.registry import Registry
from softdrone_core.transforms import SE3

from .types import CameraFrame, Keypoints


@runtime_checkable
class KeypointSource(Protocol):
    """Anything that turns a camera frame into keypoints in the object's keypoint order."""

    name: str

    def detect(self, frame: CameraFrame, T_world_camera: SE3 | None = None) -> Keypoints:
        """Keypoints of ``frame``; ``T_world_camera`` is the camera's pose (only the oracle reads it)."""
        ...


SOURCES: Registry[KeypointSource] = Registry("keypoint source", FlightInputError)  # one mechanism for every part


def register_source(name: str) -> Callable[[Callable[..., KeypointSource]], Callable[..., KeypointSource]]:
    return SOURCES.register(name)


def known_sources() -> list[str]:
    return SOURCES.names()


def create_source(name: str, object_model: ObjectModel, **options) -> KeypointSource:
    """Build the keypoint source ``name`` for ``object_model``; ``options`` are its config fields."""
    return SOURCES.create(name, object_model=object_model, **options)


# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class OracleConfig:
    pixel_sigma_px: float = 1.0  # detector noise on each pixel coordinate (1 sigma)
    dropout_prob: float = 0.0  # probability a visible keypoint is not detected
    outlier_prob: float = 0.0  # probability a detection is replaced by a random one
    outlier_radius_px: float = 100.0  # outliers fall uniformly within this radius of the true pixel
    depth_sigma_m: float = 0.003  # per-keypoint depth noise (1 sigma), when no depth image
    outlier_depth_range_m: float = 0.5  # outlier depth: true depth + uniform(-r, r)
    margin_px: float = 0.0  # keypoints closer than this to the border are not detected
    seed: int = 0
    # pixel errors above (sigma, outlier radius) are given for an image this wide and scaled with the frame's
    # width, so a resized (e.g. rendered at low resolution) camera sees the same angular error; None: frame pixels
    reference_width_px: float | None = None

    def __post_init__(self) -> None:
        for name in ("dropout_prob", "outlier_prob"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {p}")
        for name in ("pixel_sigma_px", "depth_sigma_m", "outlier_radius_px", "outlier_depth_range_m"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.reference_width_px is not None and not self.reference_width_px > 0:
            raise ValueError(f"reference_width_px must be > 0 px or None, got {self.reference_width_px}")


class OracleSource:
    """True CAD keypoints projected through the camera, corrupted as configured (seeded).

    The true pose comes from ``frame.truth`` (``T_cam_object``) or, when that is
    None, from ``T_world_object_fn(stamp_s)`` (the simulator's true object pose)
    and the ``T_world_camera`` passed to :meth:`detect`. Outlier pixels read the
    depth image where there is one (as a real detector's would). The source also
    attaches per-keypoint depths, used when there is no image: the true depth
    plus noise, outliers offset uniformly.
    """

    name = "oracle"

    def __init__(
        self,
        object_model: ObjectModel,
        config: OracleConfig | None = None,
        T_world_object_fn: Callable[[float], SE3] | None = None,
        rng: np.random.Generator | None = None,
    ):
        self.object_model = object_model
        self.config = config or OracleConfig()
        self.T_world_object_fn = T_world_object_fn
        self._rng = rng if rng is not None else np.random.default_rng(self.config.seed)

    def true_T_cam_object(self, frame: CameraFrame, T_world_camera: SE3 | None) -> SE3:
        if frame.truth is not None:
            return frame.truth
        if self.T_world_object_fn is None or T_world_camera is None:
            raise FlightInputError(
                "the oracle keypoint source needs the true pose: CameraFrame.truth (T_cam_object), "
                "or T_world_object_fn and the camera pose"
            )
        return T_world_camera.inverse() @ self.T_world_object_fn(frame.stamp_s)

    def detect(self, frame: CameraFrame, T_world_camera: SE3 | None = None) -> Keypoints:
        cfg, rng, cam = self.config, self._rng, frame.camera
        p_cam = self.true_T_cam_object(frame, T_world_camera) @ self.object_model.keypoints_m
        uv, front = cam.project(p_cam)
        K = len(uv)
        visible = front & cam.in_image(uv, cfg.margin_px)
        px = 1.0 if cfg.reference_width_px is None else cam.width / cfg.reference_width_px
        uv = uv + rng.normal(0.0, cfg.pixel_sigma_px * px, uv.shape)
        depth = p_cam[:, 2] + rng.normal(0.0, cfg.depth_sigma_m, K)
        outlier = visible & (rng.random(K) < cfg.outlier_prob)
        if outlier.any():
            m = int(outlier.sum())
            ang = rng.uniform(0.0, 2.0 * np.pi, m)
            rad = cfg.outlier_radius_px * px * np.sqrt(rng.random(m))
            uv[outlier] += np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
            depth[outlier] += rng.uniform(-cfg.outlier_depth_range_m, cfg.outlier_depth_range_m, m)
        detected = visible & (rng.random(K) >= cfg.dropout_prob) & cam.in_image(uv)
        uv[~detected] = np.nan
        depth[~detected] = np.nan
        conf = np.where(detected, 1.0, 0.0)
        return Keypoints(uv, conf, depth_m=depth, is_outlier=outlier & detected)


OracleKeypointSource = OracleSource


@register_source("oracle")
def _make_oracle(
    object_model: ObjectModel, T_world_object_fn: Callable[[float], SE3] | None = None, **options
) -> OracleSource:
    cfg = from_dict(options, OracleConfig, source="oracle keypoint source")
    return OracleSource(object_model, cfg, T_world_object_fn=T_world_object_fn)


# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class ModelSourceConfig:
    path: pathlib.Path  # model.json or the run dir that holds it
    backend: str = "onnxruntime"  # onnxruntime | torch
    min_confidence: float = 0.1  # trt_pose cmap threshold (model.json's cmap_threshold if higher)
    threads: int | None = None
    camera_size: tuple[int, int] | None = None  # (W, H) of the flight camera: checked when the source is built


class ModelSource:
    """The trained detector; its channels are mapped to the object's keypoint order by name."""

    name = "model"

    def __init__(self, object_model: ObjectModel, config: ModelSourceConfig):
        """Load the model and check it before any flight: the object's keypoints (missing ones named), a
        readable network file that agrees with model.json, and (``camera_size``) the flight camera."""
        from softdrone_core.errors import InputError
        from softdrone_core.keypoint_model import KeypointModel

        self.object_model = object_model
        self.config = config
        try:
            self.model = KeypointModel.load(config.path, backend=config.backend, threads=config.threads)
        except InputError as exc:
            raise FlightInputError(f"keypoint model: {exc}") from None
        from softdrone_core.keypoint_model import object_channels

        channels, missing = object_channels(self.model.keypoint_names, object_model.name, object_model.keypoint_names)
        if missing:
            raise FlightInputError(
                f"model {config.path} (object '{self.model.meta.object}') lacks keypoints of object "
                f"'{object_model.name}': {', '.join(missing)}"
            )
        self._channel = np.array(channels)
        self._threshold = max(config.min_confidence, self.model.meta.cmap_threshold)
        self._checked: tuple[int, int] | None = None
        if config.camera_size is not None:
            self.check_camera(*config.camera_size)

    def check_camera(self, width: int, height: int) -> None:
        """Refuse a flight camera that cannot supply the model's input (one line, FlightInputError)."""
        from softdrone_core.errors import InputError

        try:
            self.model.check_frame_size(int(width), int(height))
        except InputError as exc:
            raise FlightInputError(f"keypoint model {self.config.path}: {exc}") from None
        self._checked = (int(width), int(height))

    def rows_read(self, width: int, height: int) -> tuple[int, int]:
        """The image rows (v0, v1) of a ``width`` x ``height`` frame that the network sees (its crop)."""
        _, y, _, h = self.model.meta.pixel_map_for(int(width), int(height)).crop_xywh
        return int(y), int(y + h)

    def detect(self, frame: CameraFrame, T_world_camera: SE3 | None = None) -> Keypoints:
        if frame.rgb is None:
            raise FlightInputError("the model keypoint source needs a colour image (CameraFrame.rgb is None)")
        if self._checked != (frame.rgb.shape[1], frame.rgb.shape[0]):  # a camera not checked at build time
            self.check_camera(frame.rgb.shape[1], frame.rgb.shape[0])
        uv, conf = self.model.detect(frame.rgb)
        uv, conf = uv[self._channel].copy(), conf[self._channel]
        uv[~(conf > self._threshold)] = np.nan
        return Keypoints(uv, conf)


@register_source("model")
def _make_model(object_model: ObjectModel, **options) -> ModelSource:
    return ModelSource(object_model, from_dict(options, ModelSourceConfig, source="model keypoint source"))
