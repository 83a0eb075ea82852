"""``FlightConfig``: one schema for every flight (``fly sim``, ``fly campaign``, ``fly mission``; the perception
section also for ``fly perceive``).

Sections: ``flight`` (what is flown: object, speed, mode, target, seed ...), ``mission``
(:class:`fly.mission.config.MissionConfig`), ``perception`` (smoother, registration, detector), ``sim``
(:class:`fly.sim.config.SimConfig`), ``px4`` (:class:`fly.px4.vehicle.Px4Config`), ``camera`` and ``gripper``.

A flight records its resolved config in ``flight.yaml`` (``config:``): ``fly sim --config FLIGHT/flight.yaml``
reads it back and flies the same flight again (same seed, same numbers). ``--set section.key=value`` overrides
one field (values parsed as YAML); a misspelt key lists the known ones.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import yaml

from softdrone_core.camera import load_drone
from softdrone_core.config import apply_overrides, from_dict, read_yaml, to_dict
from softdrone_core.errors import ConfigError, FlightInputError
from softdrone_core.flightlog import METADATA_FILE
from softdrone_core.grasp_bounds import GripperDims

from ..mission.config import ApproachConfig, MissionConfig, ObservationConfig
from ..perception.estimator import EstimatorConfig
from ..perception.keypoint_error import RADIUS_MEDIAN_PER_SIGMA
from ..perception.registration import RegistrationConfig
from ..perception.smoother import SmootherConfig
from ..px4.vehicle import Px4Config
from ..sim import SimConfig
from ..sim.config import deep_merge, default_sim_config_data
from ..sim_vehicle import SimFaults

Mode = Literal["vision", "mocap"]
TargetKind = Literal["static", "linear", "turntable"]  # the target's motion (fly.sim.targets.TargetMotion models)
KeypointKind = Literal["auto", "oracle", "model"]  # auto: the shipped model in vision mode when one covers the object
SECTIONS = ("flight", "mission", "perception", "sim", "px4", "camera", "gripper")


@dataclass(frozen=True)
class FlightSection:
    """What is flown. ``render`` None: images only for the model. ``faults``: fault injection (simulator)."""

    object: str = "medkit"
    speed_m_s: float = 0.5
    mode: Mode = "vision"
    target: TargetKind = "static"
    target_speed_m_s: float | None = None  # linear walker / turntable (None: the motion model's default)
    keypoints: KeypointKind = "auto"  # resolved by FlightConfig.resolved() (a recorded flight names its choice)
    model: pathlib.Path | None = None  # None with keypoints 'model': the shipped model of the object
    seed: int = 0
    render: bool | None = None
    faults: SimFaults = field(default_factory=SimFaults)


@dataclass(frozen=True)
class DetectorConfig:
    """The keypoint detector (``keypoints: model``)."""

    min_confidence: float = 0.1  # trt_pose cmap threshold (model.json's cmap_threshold if higher)
    backend: str = "onnxruntime"  # onnxruntime | torch


@dataclass(frozen=True)
class PerceptionConfig:
    """Target perception: the fixed-lag smoother (lag, noise), the registration (TLS inlier bound c), the detector."""

    smoother: SmootherConfig = field(default_factory=SmootherConfig)
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    depth_window_px: int = 2  # median over a 5x5 window: RealSense holes and edge pixels
    depth_foreground_gap_m: float | None = 0.02  # median of the nearest depth cluster (None: whole window)
    # the detector's pixel error (1 sigma per axis, px at 912 width) widening the registration's per-point bounds
    # (EstimatorConfig). None: for a model flight, from the model's held-out median error (eval.json beside its
    # model.json: median / 1.1774, the radius median of a 2-D gaussian), else off
    keypoint_sigma_px_at_912: float | None = None
    # with those widened bounds a pose needs at least this share of the detected keypoints as inliers
    # (EstimatorConfig.min_inlier_share: the measurements behind the 0.5). 0: off
    min_inlier_share: float = EstimatorConfig.min_inlier_share

    def __post_init__(self) -> None:
        self.estimator()  # EstimatorConfig checks its fields: a bad value is refused when the config loads

    def estimator(self) -> EstimatorConfig:
        return EstimatorConfig(
            registration=self.registration,
            smoother=self.smoother,
            depth_window_px=self.depth_window_px,
            depth_foreground_gap_m=self.depth_foreground_gap_m,
            keypoint_sigma_px_at_912=self.keypoint_sigma_px_at_912,
            min_inlier_share=self.min_inlier_share,
        )


@dataclass(frozen=True)
class CameraConfig:
    mount: str = "front"  # drone.yaml camera used for perception
    rate_hz: float = 30.0  # D455 colour stream (paper: 30 fps)
    rendered_rate_hz: float = 15.0  # D455 at 15 fps when images are rendered (CPU ray casting is the cost)
    render_size: tuple[int, int] = (424, 240)  # rendered images: the D455 424x240 colour mode (~4 us/px to ray-cast)


@dataclass(frozen=True)
class GripperConfig:
    """``dimensions``: the S1 geometry of the grasp verdict (None: drone.yaml's; resolved and recorded)."""

    dimensions: GripperDims | None = None
    states: pathlib.Path | None = None  # winch angles per state (None: the shipped, FEM-optimised file)
    close_latency_s: float = 0.05  # ours: servo release + finger snap (simulator)
    latency_jitter_s: float = 0.01  # ours: 1 sigma of that latency (simulator)


@dataclass(frozen=True)
class FlightConfig:
    flight: FlightSection = field(default_factory=FlightSection)
    mission: MissionConfig = field(default_factory=MissionConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    px4: Px4Config = field(default_factory=Px4Config)
    camera: CameraConfig = field(default_factory=CameraConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)

    @property
    def gripper_dims(self) -> GripperDims:
        """The S1 dimensions of this flight's gripper (drone.yaml's unless the config names them)."""
        return self.gripper.dimensions if self.gripper.dimensions is not None else load_drone().gripper

    def resolved(self) -> FlightConfig:
        """Defaults that depend on other files filled in, so that the recorded config alone reproduces the flight:
        the gripper's dimensions from drone.yaml, ``keypoints: auto`` as the shipped model (vision) or the oracle,
        the keypoints' stated pixel error (the model's ``eval.json``, the oracle's ``sim.detector``), and for a
        bottom-half detector left at the default observation point and aligned start,
        :func:`bottom_half_observation` and :func:`bottom_half_approach`."""
        out = self
        if out.gripper.dimensions is None:
            out = replace(out, gripper=replace(out.gripper, dimensions=load_drone().gripper))
        f = out.flight
        if f.keypoints == "auto" or (f.keypoints == "model" and f.model is None):
            model = f.model
            if model is None and f.mode == "vision":
                model = shipped_model(f.object)
            kind: KeypointKind = (
                "model"
                if f.mode == "vision" and model is not None
                else ("oracle" if f.keypoints == "auto" else "model")
            )
            out = replace(out, flight=replace(f, keypoints=kind, model=model if kind == "model" else f.model))
        f = out.flight
        if out.perception.keypoint_sigma_px_at_912 is None:  # the registration is told its keypoints' error
            sigma = (
                model_keypoint_sigma_px(f.model)
                if f.keypoints == "model"
                else (out.sim.detector.keypoint_sigma_px_at_912() if f.mode == "vision" else None)
            )
            if sigma is not None:
                out = replace(out, perception=replace(out.perception, keypoint_sigma_px_at_912=sigma))
        if f.keypoints == "model" and f.mode == "vision" and _model_crop(f.model) == "bottom_half":
            m = out.mission
            if m.observation == ObservationConfig():
                m = replace(m, observation=bottom_half_observation(out))
            if m.approach.start_height_m == ApproachConfig().start_height_m:
                m = replace(m, approach=bottom_half_approach(out))
            out = replace(out, mission=m)
        return out


def _model_file(model: pathlib.Path | None, name: str | None = None) -> dict | None:
    """A model's ``model.json`` (``name`` None) or the JSON file ``name`` beside it, as a dict; None where there is
    no model or the file cannot be read (loading the model for the flight reports why)."""
    import json

    from softdrone_core.errors import InputError
    from softdrone_core.keypoint_model import resolve_metadata_path

    if model is None:
        return None
    try:
        meta = resolve_metadata_path(model)
        doc = json.loads((meta if name is None else meta.parent / name).read_text())
    except (InputError, OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _model_crop(model: pathlib.Path | None) -> str | None:
    """The crop rule of a model.json (None where it cannot be read)."""
    meta = _model_file(model)
    return None if meta is None else meta.get("crop", "bottom_half")


def model_keypoint_sigma_px(model: pathlib.Path | None) -> float | None:
    """Per-axis 1-sigma keypoint error (px at 912 width) of a model from its stated held-out median error
    (``eval.json`` beside ``model.json``, as ``make models`` ships it), or None when it states none."""
    ev = _model_file(model, "eval.json")
    try:
        med = float(ev["median_error_px"])  # type: ignore[index]
    except (KeyError, TypeError, ValueError):
        return None
    return med / RADIUS_MEDIAN_PER_SIGMA if math.isfinite(med) and med > 0 else None


BOTTOM_HALF_OBSERVATION_DISTANCE_M = (1.2, 1.5)  # ours: 1.9-2.6 m range to the target, where the detector holds
BOTTOM_HALF_START_ROW = 0.55  # the target's image row at the aligned start (fraction of H): just inside the crop


def _pitch_and_angle_below_axis(cfg: FlightConfig, row_frac: float) -> float | None:
    """Depression angle (rad) below the horizon at which a level vehicle's camera sees image row ``row_frac`` H."""
    mount = load_drone().cameras[cfg.camera.mount]
    cam = mount.camera
    if cam is None:
        return None
    z_body = mount.T_body_camera.R[:, 2]  # the optical axis in body FLU
    pitch_down = math.asin(max(-1.0, min(1.0, -float(z_body[2]))))
    return pitch_down + math.atan((row_frac * cam.height - cam.cy) / cam.fy)


def bottom_half_approach(cfg: FlightConfig) -> ApproachConfig:
    """The aligned start for a bottom-half detector: high enough that the target stays in the crop while the
    vehicle settles there (the estimate must be fresh when the grasp is planned). The default start, 0.5 m above
    the grasp point, sees the target in the top half (measured: row 76 of 240), and every flight on the shipped
    detector aborted "target lost before planning". Height above the grasp point = D tan(depression of row
    0.55 H) - grasp offset, D the start distance at this speed."""
    from ..planner.grasp import DEFAULT_GRASP_OFFSET_M

    ap = cfg.mission.approach
    dep = _pitch_and_angle_below_axis(cfg, BOTTOM_HALF_START_ROW)
    if dep is None:
        return ap
    d = ap.start_distance(cfg.flight.speed_m_s)  # the mission's own rule
    offset = cfg.mission.grasp_offset_m if cfg.mission.grasp_offset_m is not None else DEFAULT_GRASP_OFFSET_M
    return replace(ap, start_height_m=max(ap.start_height_m, d * math.tan(dep) - offset))


def bottom_half_observation(cfg: FlightConfig) -> ObservationConfig:
    """The observation point for a detector that sees only the bottom half of the frame (the paper's crop): the
    default point puts the target at the image centre (1.3-1.6 m above it at 1.9-2.4 m, the camera 35 deg
    down), i.e. on the crop's edge, where a flight on the learned detector measured 0.28 detection rate. This
    one puts it at the centre of the bottom half (row 0.75 H) from 1.2-1.5 m away, for a level hover.
    """
    dep = _pitch_and_angle_below_axis(cfg, 0.75)
    if dep is None:
        return cfg.mission.observation
    t = math.tan(dep)
    d = BOTTOM_HALF_OBSERVATION_DISTANCE_M
    return replace(cfg.mission.observation, distance_m=d, height_m=(d[0] * t, d[1] * t))


def shipped_model(object_name: str) -> pathlib.Path | None:
    """The shipped detector (``sample_data/models/``) that covers the object, or None (also for an object file
    that cannot be read: the flight reports that itself)."""
    from softdrone_core.errors import InputError
    from softdrone_core.objects import load_object
    from softdrone_core.shipped_models import shipped_model_for

    try:
        obj = load_object(object_name)
    except (InputError, OSError):
        return None
    return shipped_model_for(obj.name, obj.keypoint_names)


def parse_sets(items: list[str] | tuple[str, ...] | None) -> dict[str, Any]:
    """``["perception.smoother.lag_s=2", ...]`` -> ``{"perception.smoother.lag_s": 2}`` (values parsed as YAML)."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, eq, value = str(item).partition("=")
        if not eq or not key.strip():
            raise FlightInputError(
                f"--set: expected SECTION.KEY=VALUE (e.g. perception.smoother.lag_s=2), got '{item}'"
            )
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise FlightInputError(f"--set {key}: value '{value}' is not valid YAML") from None
    return out


def _document(path: pathlib.Path) -> tuple[dict, str]:
    """The config mapping of ``path``: a FlightConfig YAML, or a flight's ``flight.yaml`` (its recorded ``config``)."""
    p = pathlib.Path(path)
    if p.is_dir() and (p / METADATA_FILE).is_file():
        p = p / METADATA_FILE
    data = read_yaml(p)
    if isinstance(data, dict) and str(data.get("schema", "")).startswith("softdrone.flight/"):
        if not isinstance(data.get("config"), dict):
            raise ConfigError(f"{p}: a flight.yaml without its recorded config (flown before configs were recorded)")
        return data["config"], f"{p}#config"
    return _moved_keys({} if data is None else data), str(p)


# the top-level keys of the config files before the sections (fly sim's and fly mission's); read into their section
LEGACY_KEYS = {
    "camera_rate_hz": ("camera", "rate_hz"),
    "rendered_camera_rate_hz": ("camera", "rendered_rate_hz"),
    "render_size": ("camera", "render_size"),
    "gripper_close_latency_s": ("gripper", "close_latency_s"),
    "gripper_latency_jitter_s": ("gripper", "latency_jitter_s"),
}


def _moved_keys(data: Any) -> Any:
    if not isinstance(data, dict) or not set(data) & set(LEGACY_KEYS):
        return data
    out = {k: v for k, v in data.items() if k not in LEGACY_KEYS}
    for old, (section, key) in LEGACY_KEYS.items():
        if old in data:
            sec = out.setdefault(section, {})
            if isinstance(sec, dict):
                if key in sec:
                    raise ConfigError(f"'{old}' and '{section}.{key}' both given; keep '{section}.{key}'")
                out[section] = {**sec, key: data[old]}
    return out


def load_flight_config(
    path: str | pathlib.Path | None = None, sets: dict[str, Any] | None = None, **flight: Any
) -> FlightConfig:
    """The config file (or defaults), then ``flight`` (``flight:`` fields given as options, None = keep), then the
    ``--set`` overrides; resolved. Errors name the file (or ``--set``) and the field."""
    data, source = _document(pathlib.Path(path)) if path is not None else ({}, "<defaults>")
    data = _over_calibrated_sim(data)
    given = {f"flight.{k}": to_dict(v) for k, v in flight.items() if v is not None}
    if given:
        data = apply_overrides(data, given)
    if sets:
        _check_set_keys(sets)
        data = apply_overrides(data, sets)
        source = f"{source} with --set"
    return from_dict(data, FlightConfig, source=source).resolved()


def perception_from_sets(items: list[str] | None) -> PerceptionConfig:
    """``fly perceive --set perception.KEY=VALUE``: the perception section alone (a replay flies nothing)."""
    sets = parse_sets(items)
    other = [k for k in sets if not k.startswith("perception.")]
    if other:
        raise FlightInputError(f"--set {other[0]}: fly perceive takes perception settings only (perception.KEY=VALUE)")
    return load_flight_config(sets=sets).perception


def _over_calibrated_sim(data: Any) -> Any:
    """The ``sim`` section merged over the calibrated ``sample_data/sim.yaml`` (issue 14), field by field: a file's
    or a recorded flight's ``sim:`` wins where it names a field."""
    if not isinstance(data, dict) or not isinstance(data.get("sim", {}), dict):
        return data  # from_dict names the bad type
    return {**data, "sim": deep_merge(default_sim_config_data(), data.get("sim") or {})}


def _check_set_keys(sets: dict[str, Any]) -> None:
    bad = [k for k in sets if k.split(".")[0] not in SECTIONS or "." not in k]
    if bad:
        raise ConfigError(f"--set {bad[0]}: expected SECTION.KEY=VALUE with a section of {', '.join(SECTIONS)}")


def px4_geofence_refused(data: Any, source: str) -> None:
    """One geofence for the mission and the PX4 backend: a second one under ``px4:`` would be silently replaced."""
    if isinstance(data, dict) and isinstance(data.get("px4"), dict) and "geofence" in data["px4"]:
        raise ConfigError(
            f"{source}: field 'px4.geofence': set the geofence under 'mission.geofence' "
            "(the PX4 backend enforces the mission's)"
        )


__all__ = [
    "SECTIONS",
    "CameraConfig",
    "DetectorConfig",
    "FlightConfig",
    "FlightSection",
    "GripperConfig",
    "PerceptionConfig",
    "load_flight_config",
    "parse_sets",
]
