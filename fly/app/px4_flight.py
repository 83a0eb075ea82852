"""`fly mission`: the grasp mission of :mod:`fly.mission` flown on PX4 over MAVLink.

The same :class:`GraspMission` that flies the simulator, with the PX4 vehicle backend, a
gripper backend (serial board, GPIO bits, or a virtual one for SITL/dry runs) and a target
source:

* ``oracle`` - a virtual target at ``--target-pose`` (world ENU relative to take-off): the
  oracle keypoint source observes it from the vehicle's *reported* pose through the D455
  model with its configured pixel noise, and the real perception pipeline (back-projection,
  TLS registration, fixed-lag smoother) estimates it. For SITL and dry runs in an empty field.
* ``model`` - the trained detector on a real camera (``--camera realsense`` or ``replay:BAG``).
* ``mocap`` - the target's pose from motion capture. No mocap client ships yet, so the pose is
  ``--target-pose`` with motion-capture noise (mm); this is stated in the flight metadata.

The oracle's and the mocap's virtual target may move (``--target-motion linear|turntable``, the
paper's walking quadruped and turntable); the mission then keeps estimating it through the approach,
as it does for a real moving target with ``--track-target``.

Before arming, a pre-flight check lists link, estimate, battery, gripper, camera and config;
any failure stops the mission on the ground. ``allow_arm`` (``--arm``) is required to arm.
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from softdrone_core.camera import load_drone
from softdrone_core.config import read_yaml, to_dict
from softdrone_core.errors import FlightInputError
from softdrone_core.flight_metadata import FlightMetadata, vec3
from softdrone_core.io import check_output
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3

from ..gripper_states import load_gripper_states
from ..interfaces import Camera, Gripper, TargetTracker
from ..mission.machine import TargetPrior
from ..mission.planning import MinSnapGraspPlanner
from ..mission.preflight_checks import mission_check
from ..px4.external_pose import (
    ExternalPoseForwarder,
    ReplayPoseSource,
    parse_external_pose,
)
from ..px4.preflight_px4 import ground_estimate_check, other_systems_check
from ..px4.vehicle import Geofence, Px4Vehicle
from ..sim.targets import LINEAR_WALK_START_S, TARGET_KINDS, make_target
from .config import FlightConfig, load_flight_config, px4_geofence_refused
from .flight import (
    FlightParts,
    FlightRun,
    FlightStreams,
    GraspWitness,
    fly_one,
    judge_grasp,
    mission_details,
    mission_times,
)
from .outcome import MissionOutcome
from .parts import PLANNERS, TRACKERS, make_camera, make_gripper

TARGET_SOURCES = ("oracle", "model", "mocap")


Px4MissionFile = FlightConfig  # ``fly mission --config``: the one flight schema (mission:, px4:, perception:, ...)


@dataclass(frozen=True)
class PreflightItem:
    name: str
    ok: bool
    detail: str


def preflight(
    vehicle: Px4Vehicle,
    gripper: Gripper,
    camera: Camera | None,
    object_name: str,
    cfg: Px4MissionFile,
    target_source: str,
) -> list[PreflightItem]:
    """The checks before arming (each one line)."""
    items = []
    h = vehicle.health()
    st = vehicle.state()
    who = (
        f"autopilot {vehicle.target_system}/{vehicle.target_component} on {vehicle.url}"
        if isinstance(vehicle, Px4Vehicle)
        else type(vehicle).__name__
    )
    others_ok, others = other_systems_check(vehicle, getattr(vehicle, "system_id", None) is not None)
    items.append(
        PreflightItem("link", h.link_ok and others_ok, f"{who}, mode {st.mode}" + (f"; {others}" if others else ""))
    )
    items.append(PreflightItem("ground", *ground_estimate_check(vehicle)))
    items.append(
        PreflightItem(
            "estimate",
            h.estimate_ok and st.is_finite(),
            f"local position ({st.p_world[0]:.2f}, {st.p_world[1]:.2f}, {st.p_world[2]:.2f}) m",
        )
    )
    items.append(
        PreflightItem(
            "battery",
            h.battery_ok,
            f"{st.battery_fraction * 100:.0f} % (minimum {cfg.px4.min_battery_fraction * 100:.0f} %)",
        )
    )
    try:
        gripper.check()
        ok = gripper.set_state("closed")
        items.append(
            PreflightItem(
                "gripper",
                ok,
                f"{type(gripper).__name__} acknowledged 'closed'"
                if ok
                else f"{type(gripper).__name__} did not acknowledge",
            )
        )
    except Exception as exc:  # noqa: BLE001 - a dead board must stop the flight here, not in the air
        items.append(PreflightItem("gripper", False, str(exc)))
    if camera is None:
        items.append(PreflightItem("camera", target_source == "mocap", "no camera"))
    else:
        items.append(PreflightItem("camera", True, f"{type(camera).__name__}"))
    items.append(
        PreflightItem(
            "config",
            not st.armed,
            f"object {object_name}, geofence {list(cfg.px4.geofence.min_m)}..{list(cfg.px4.geofence.max_m)} m, "
            f"max speed {cfg.px4.geofence.max_speed_m_s} m/s"
            + ("" if not st.armed else "; vehicle is already armed (refusing to take over)"),
        )
    )
    return items


def _warm_up(obj, mount, target_source: str, model) -> None:
    """Run perception once on a throw-away estimator: imports, graph set-up and (for the model) the
    inference session cost ~1 s the first time, which must not stall the control loop in the air."""
    from ..interfaces import CameraFrame
    from ..perception.estimator import TargetEstimator
    from ..perception.keypoint_sources import create_source

    src = create_source("oracle", obj, seed=0) if target_source != "model" else create_source("model", obj, path=model)
    est = TargetEstimator(obj, src, mount.T_body_camera)
    T_cam_obj = SE3.from_rpy(0.0, 0.0, 0.0, (0.0, 0.2, 1.5))
    cam = mount.camera
    frame = (
        CameraFrame(0.0, cam, truth=T_cam_obj)
        if target_source != "model"
        else CameraFrame(
            0.0,
            cam,
            rgb=np.zeros((cam.height, cam.width, 3), np.uint8),
            depth_m=np.full((cam.height, cam.width), np.nan, np.float32),
        )
    )
    for k in range(3):
        est.update(replace(frame, stamp_s=k / 30.0), SE3.identity())


def _load(config: pathlib.Path | None, sets: dict | None = None) -> FlightConfig:
    if config is not None:
        px4_geofence_refused(read_yaml(config), str(config))
    if sets and any(k.startswith("px4.geofence") for k in sets):
        px4_geofence_refused({"px4": {"geofence": None}}, "--set")
    return load_flight_config(config, sets)


def run_px4_mission(
    connect: str,
    object_name: str = "medkit",
    speed: float = 0.5,
    target_source: str = "oracle",
    target_pose: list[float] | None = None,
    model: pathlib.Path | None = None,
    gripper: str | Gripper = "sim",
    camera: str = "none",
    allow_arm: bool = False,
    config: pathlib.Path | None = None,
    seed: int = 0,
    out: pathlib.Path = pathlib.Path("flight"),
    overwrite: bool = False,
    say: Callable[[str], None] = print,
    connect_timeout_s: float = 30.0,
    gripper_states: pathlib.Path | None = None,
    external_pose: str = "none",
    target_motion: str = "static",
    target_speed: float | None = None,
    track_target: bool = False,
    system_id: int | None = None,
    sets: dict | None = None,
) -> MissionOutcome:
    """Connect, pre-flight check, fly the grasp mission on PX4, write the flight log; the outcome.

    ``target_motion`` (static, linear, turntable; ``target_speed`` m/s) moves the oracle's / mocap's
    simulated target from ``target_pose``; ``track_target`` keeps estimating the target through the
    approach (implied by a moving simulated target; give it for a real moving target seen by the model)."""
    if target_source not in TARGET_SOURCES:
        raise FlightInputError(f"--target-source: unknown '{target_source}'; choose one of {', '.join(TARGET_SOURCES)}")
    if not (isinstance(speed, (int, float)) and 0 < speed <= 4.0):
        raise FlightInputError(f"--speed: expected a grasp speed in (0, 4] m/s, got {speed}")
    if target_pose is None:
        raise FlightInputError("--target-pose X,Y,Z,YAW is required (the virtual target, or the prior of a real one)")
    if target_source == "model" and model is None:
        from .config import shipped_model

        model = shipped_model(object_name)
    if target_source == "model" and model is None:
        raise FlightInputError(
            f"--target-source model: no shipped model covers '{object_name}'; give --model MODEL.json"
        )
    if target_source == "model" and camera in ("none", "oracle"):
        raise FlightInputError("--target-source model needs --camera realsense|replay:BAG")
    if target_motion not in TARGET_KINDS:
        raise FlightInputError(f"--target-motion: unknown '{target_motion}'; choose one of {', '.join(TARGET_KINDS)}")
    if target_motion != "static" and target_source == "model":
        raise FlightInputError(
            "--target-motion moves the simulated target of the oracle / mocap sources; "
            "a real moving target seen by the model needs --track-target"
        )
    if target_speed is not None and not 0.0 <= target_speed <= 1.0:
        raise FlightInputError(f"--target-speed: expected 0-1 m/s, got {target_speed}")
    out = pathlib.Path(out)
    check_output(out, overwrite)
    cfg = _load(config, sets)
    # one geofence: the mission's, also enforced by the backend before anything is sent
    gf = cfg.mission.geofence
    cfg = replace(cfg, px4=replace(cfg.px4, geofence=Geofence(vec3(gf.min_m), vec3(gf.max_m), gf.max_speed_m_s)))
    obj = load_object(object_name)
    x, y, z, yaw = target_pose
    T_world_target = SE3.from_yaw(yaw, (x, y, z))
    grip = make_gripper(gripper, load_gripper_states(gripper_states)) if isinstance(gripper, str) else gripper

    ext = parse_external_pose(external_pose)
    ext_source = ReplayPoseSource(ext[0], ext[1]) if ext else None
    ext_kind, ext_where = (ext[2], f"{ext[0]}#{ext[1]}") if ext else ("", "")
    vehicle = Px4Vehicle(connect, allow_arm=allow_arm, config=cfg.px4, system_id=system_id)
    forwarder = None
    try:
        say(f"connecting to PX4 on {connect} ...")
        vehicle.connect(connect_timeout_s)
        if ext_source is not None:
            forwarder = ExternalPoseForwarder(vehicle, ext_source, ext_kind).start()
            say(f"forwarding {ext_kind} poses from {ext_where}")
        return fly_mission(
            vehicle,
            grip,
            obj,
            float(speed),
            target_source,
            T_world_target,
            model,
            camera,
            cfg,
            seed,
            out,
            overwrite,
            say,
            allow_arm=allow_arm,
            label=connect,
            target_motion=target_motion,
            target_speed=target_speed,
            track_target=track_target,
        )
    finally:
        if forwarder is not None:
            forwarder.stop()
        vehicle.close()
        grip.close()


# PX4's position loop settles at zeta w_n = MPC_XY_VEL_P_ACC / 2: 1/(zeta w_n) with PX4's default 1.8 (a stiffer
# tuning settles faster; the longer constant only makes settling a little slower)
PX4_SETTLE_FILTER_S = 2.0 / 1.8


def with_px4_settle_filter(cfg: FlightConfig) -> FlightConfig:
    """``cfg`` with the settle test's low-pass set to PX4's position-loop time constant where it leaves it open."""
    ac = cfg.mission.approach
    if ac.settle_filter_s is not None:
        return cfg
    return replace(cfg, mission=replace(cfg.mission, approach=replace(ac, settle_filter_s=PX4_SETTLE_FILTER_S)))


def fly_mission(
    vehicle,
    grip: Gripper,
    obj,
    speed: float,
    target_source: str,
    T_world_target: SE3,
    model,
    camera: str,
    cfg: FlightConfig,
    seed: int,
    out: pathlib.Path,
    overwrite: bool,
    say: Callable[[str], None],
    allow_arm: bool = True,
    label: str = "",
    target_motion: str = "static",
    target_speed: float | None = None,
    track_target: bool = False,
) -> MissionOutcome:
    """Pre-flight check, then the grasp mission on any connected :class:`fly.interfaces.Vehicle`, logged to ``out``.

    The simulated target (oracle / mocap sources) starts at ``T_world_target`` and follows ``target_motion``
    on the vehicle's flight clock; the linear walker starts walking 5 s after the mission starts."""
    wall0 = time.perf_counter()
    cfg = with_px4_settle_filter(cfg.resolved())
    rs = FlightStreams.of(seed)  # the simulator's streams: the same seed draws the same noise in both
    mount = load_drone().cameras[cfg.camera.mount]
    t_start = vehicle.now() + (LINEAR_WALK_START_S if target_motion == "linear" else 0.0)
    motion = make_target(target_motion, T_world_target, speed_m_s=target_speed, t_start_s=t_start)
    track_target = track_target or target_motion != "static"
    cam = None
    tracker: TargetTracker
    if target_source == "mocap":
        tracker = TRACKERS.create("mocap", target_pose=motion.pose, target_state=motion.state, rng=rs.mocap)
    else:
        from ..perception.keypoint_sources import create_source

        cam = make_camera(
            "oracle" if target_source == "oracle" else camera,
            vehicle=vehicle,
            target_pose=motion.pose,
            camera=mount.camera,
            T_body_camera=mount.T_body_camera,
            rate_hz=cfg.camera.rate_hz,
            rng=rs.camera,
        )
        det = cfg.perception.detector
        source = (
            create_source("model", obj, path=model, min_confidence=det.min_confidence, backend=det.backend)
            if target_source == "model"
            else create_source("oracle", obj, seed=int(rs.perception.integers(1 << 31)))
        )
        tracker = TRACKERS.create(
            "perception", obj=obj, source=source, T_body_camera=mount.T_body_camera, config=cfg.perception.estimator()
        )
        _warm_up(obj, mount, target_source, model)
    items = preflight(vehicle, grip, cam, obj.name, cfg, target_source)
    planner = PLANNERS.create("minsnap", grasp_axis=obj.grasp_axis, grasp_offset_m=cfg.mission.grasp_offset_m)
    assert isinstance(planner, MinSnapGraspPlanner)
    items.append(
        PreflightItem(
            "mission", *mission_check((*T_world_target.t, T_world_target.yaw()), speed, obj, cfg.mission, planner)
        )
    )
    for it in items:
        say(f"  pre-flight {it.name:9s} {'ok  ' if it.ok else 'FAIL'} {it.detail}")
    failed = [it.name for it in items if not it.ok]
    if failed:
        raise FlightInputError(f"pre-flight check failed: {', '.join(failed)}; not arming")
    if not allow_arm:
        raise FlightInputError("pre-flight check passed; pass --arm to arm and fly")
    truth = motion.pose if target_source != "model" else None  # a virtual target's truth; none for a real one
    witness = GraspWitness(grip, vehicle, tracker, truth, cfg.gripper.close_latency_s)
    parts = FlightParts(
        vehicle,
        witness,
        tracker,
        planner,
        obj,
        TargetPrior(T_world_target.t, T_world_target.yaw()),
        float(speed),
        camera=cam,
        target_truth=truth,
        track_target=track_target,
        rng=rs.mission,
    )

    def metadata(run: FlightRun) -> FlightMetadata:
        res = run.result
        intervals = np.array(list(vehicle.setpoint_intervals_s)[-10000:])
        return FlightMetadata(
            producer="fly mission",
            backend="px4" if isinstance(vehicle, Px4Vehicle) else "sim",
            object=obj.name,
            outcome=run.verdict.outcome,
            reason=run.verdict.reason,
            mode="px4" if isinstance(vehicle, Px4Vehicle) else "sim",
            speed_m_s=float(speed),
            target_motion=target_motion,
            object_dimensions_m=tuple(float(x) for x in obj.dimensions_m),
            seed=seed,
            gripper=cfg.gripper_dims,
            times=mission_times(res),
            grasp=run.verdict.grasp,
            config=to_dict(cfg),
            details={
                "vehicle_backend": type(vehicle).__name__,
                "target_source": target_source,
                "target_note": (
                    "virtual target observed from the reported pose"
                    if target_source == "oracle"
                    else "mocap target pose given by --target-pose (no mocap client)"
                    if target_source == "mocap"
                    else "trained detector on the live camera"
                ),
                "vehicle": label,
                **mission_details(res),
                "target_pose": {"p_world": [float(c) for c in T_world_target.t], "yaw_rad": T_world_target.yaw()},
                "target_motion": {
                    "kind": target_motion,
                    "speed_m_s": target_speed,
                    "simulated": target_source != "model",
                    "tracked": track_target,
                },
                "grasp_point_at_close": None
                if res.grasp_point_at_close is None
                else [float(c) for c in res.grasp_point_at_close],
                "setpoint_stream": {
                    "rate_hz": float(1 / intervals.mean()) if intervals.size else None,
                    "p99_interval_s": float(np.percentile(intervals, 99)) if intervals.size else None,
                },
                "preflight": [it.__dict__ for it in items],
                "control_loop": res.loop,
                "wall_time_s": time.perf_counter() - wall0,
            },
        )

    say(f"flying: {obj.name} at {speed:g} m/s, target source {target_source}")
    run = fly_one(
        cfg,
        parts,
        out,
        overwrite,
        lambda res: judge_grasp(res, witness.closure, obj, cfg.gripper_dims, planner.grasp_offset_m),
        metadata,
        interruptible=True,
        say=say,
    )
    return run.outcome
