"""One simulated grasp flight, end to end: scene, simulator adapters, perception,
mission, flight log and verdict (the body of :func:`fly.app.campaign.run_sim`).

The scene (seeded): the target on a small table (static), on a turntable, or on
a walking quadruped's back (linear); the drone on the floor 3-4 m away on the
approach side. The operator's prior is the true pose plus noise (0.15 m, 10 deg).
"""

from __future__ import annotations

import math
import pathlib
import time
from dataclasses import replace
from typing import Literal

import numpy as np

from softdrone_core.camera import load_drone
from softdrone_core.config import to_dict
from softdrone_core.errors import FlightInputError
from softdrone_core.flight_metadata import FlightMetadata
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3

from ..gripper_states import load_gripper_states
from ..mission.machine import MissionResult, TargetPrior
from ..mission.planning import MinSnapGraspPlanner
from ..sim import SimWorld, SurfaceConfig
from ..sim.targets import LINEAR_WALK_START_S, make_target
from ..sim_vehicle import SimGripper, SimVehicle
from .config import FlightConfig, FlightSection, load_flight_config
from .flight import (
    FlightParts,
    FlightRun,
    FlightStreams,
    Verdict,
    fly_one,
    grasp_record,
    mission_details,
    mission_times,
)
from .outcome import MissionOutcome
from .parts import CAMERAS, GRIPPERS, PLANNERS, TRACKERS, VEHICLES

TABLE_HEIGHT_M = 0.75  # ours: a lab table
TABLE_HALF_SIZE_M = 0.3  # ours: a small stand (the min-snap path dips before the grasp; a wide table would be hit)
QUADRUPED_BACK_M = 0.5  # ours: the target rides on a quadruped's back (paper: Spot-like walker)
PRIOR_SIGMA_M = 0.15  # ours: how well the operator knows where the target is
PRIOR_SIGMA_YAW_DEG = 10.0
START_DISTANCE_M = (3.0, 4.0)  # ours: drone start from the target on the floor


def load_sim_file_config(path: pathlib.Path | None, sets: dict | None = None) -> FlightConfig:
    """The ``--config`` YAML of a simulated flight (a FlightConfig file or a flight's ``flight.yaml``; defaults when
    ``None``) with ``--set`` overrides; errors name file and field."""
    return load_flight_config(path, sets)


def _target_and_surfaces(spec: FlightSection, rng: np.random.Generator):
    """True target pose and the surfaces under it: a small stand (static), none for the
    walking quadruped (linear) or the turntable (its arm sweeps; physics ignores it)."""
    yaw = float(rng.uniform(-math.pi, math.pi))
    z = QUADRUPED_BACK_M if spec.target == "linear" else TABLE_HEIGHT_M
    T_world_obj = SE3.from_yaw(yaw, (0.0, 0.0, z))
    surfaces: tuple[SurfaceConfig, ...] = ()
    if spec.target == "static":
        surfaces = (SurfaceConfig((0.0, 0.0), (TABLE_HALF_SIZE_M, TABLE_HALF_SIZE_M), TABLE_HEIGHT_M),)
    return T_world_obj, surfaces


def _start_and_prior(T_world_obj: SE3, rng: np.random.Generator):
    """Drone start on the floor behind the target along its grasp axis (either end, +-30 deg)
    and the operator's prior (true pose + noise)."""
    yaw = T_world_obj.yaw()
    side = 1.0 if rng.random() < 0.5 else -1.0
    a = yaw + (0.0 if side > 0 else math.pi) + math.radians(rng.uniform(-30.0, 30.0))
    r = float(rng.uniform(*START_DISTANCE_M))
    p0 = T_world_obj.t * np.array([1.0, 1.0, 0.0]) + np.array([-r * math.cos(a), -r * math.sin(a), 0.0])
    yaw0 = math.atan2(T_world_obj.t[1] - p0[1], T_world_obj.t[0] - p0[0])
    prior_p = T_world_obj.t + np.append(rng.normal(0.0, PRIOR_SIGMA_M, 2), 0.0)
    prior_yaw = yaw + math.radians(rng.normal(0.0, PRIOR_SIGMA_YAW_DEG))
    return p0, yaw0, TargetPrior(prior_p, prior_yaw)


def _rendered_scene(obj, rng: np.random.Generator, render_threads: int = 0):
    """For rendered static flights: the annotation tabletop scene (board, clutter, random
    lighting: what the detector was trained on), its table as the physics surface."""
    from softdrone_core.render import Renderer
    from softdrone_core.render_scene import tabletop_scene

    scene = tabletop_scene(obj, rng, clutter=4)
    tb = scene.table
    assert tb is not None  # the tabletop scene always has its table
    surf = SurfaceConfig(
        (float(tb.T_world_table.t[0]), float(tb.T_world_table.t[1])),
        (tb.size_m[0] / 2.0, tb.size_m[1] / 2.0),
        tb.height_m,
    )
    return Renderer(scene, threads=render_threads), scene.T_world_object, (surf,)


def _simple_renderer(obj, T_world_obj, surfaces, seed: int, threads: int = 0):
    from softdrone_core.render import Renderer, Scene, Table

    table = None
    if surfaces:
        s = surfaces[0]
        table = Table(
            SE3(np.eye(3), np.array([s.center_xy_m[0], s.center_xy_m[1], s.height_m])),
            size_m=(2 * s.half_size_xy_m[0], 2 * s.half_size_xy_m[1]),
            height_m=s.height_m,
        )
    return Renderer(
        Scene(obj=obj, T_world_object=T_world_obj, table=table, ground=True, texture_seed=seed), threads=threads
    )


def _tracker(cfg: FlightConfig, obj, T_body_camera: SE3, rng: np.random.Generator, threads: int = 0):
    """The perception tracker and its keypoint source, scored against the renderer's truth as it flies.
    ``threads``: the network's intra-op threads (0: ONNX Runtime's default, all cores)."""
    from ..perception.keypoint_error import ScoredSource
    from ..perception.keypoint_sources import create_source
    from ..sim.detector import make_oracle_source

    det = cfg.perception.detector
    if cfg.flight.keypoints == "model":
        source = create_source(
            "model",
            obj,
            path=cfg.flight.model,
            min_confidence=det.min_confidence,
            backend=det.backend,
            threads=threads or None,
        )
    else:
        source = make_oracle_source(obj, cfg.sim.detector, rng)  # oracle + the calibrated detector errors
    scored = ScoredSource(source, obj)
    tracker = TRACKERS.create(
        "perception", obj=obj, source=scored, T_body_camera=T_body_camera, config=cfg.perception.estimator()
    )
    return tracker, scored


def _mission_preflight(prior, speed_m_s: float, obj, cfg: FlightConfig, planner, home_world) -> str | None:
    """The mission part of the pre-flight check a PX4 flight runs before arming (fly.app.px4_flight), on the
    prior the mission starts from and the vehicle's start ``home_world``: the target, the take-off point, the
    observation box, the aligned start and the planned grasp inside the geofence and reachable. None: fine (or no
    prior yaw to place the approach by)."""
    from ..mission.preflight_checks import mission_check

    if prior.yaw_rad is None:
        return None
    ok, detail = mission_check(
        (*prior.p_world, prior.yaw_rad), speed_m_s, obj, cfg.mission, planner, home_world=home_world
    )
    return None if ok else detail


def _rows_read(source, cam, depth_window_px: int) -> tuple[int, int] | None:
    """The rows a rendered camera must trace for ``source``: a bottom-half detector reads only its crop (half
    the ray casting), widened by the depth window read around a keypoint on the crop's edge; None: all rows."""
    from ..perception.keypoint_sources import ModelSource

    if not isinstance(source, ModelSource):
        return None  # oracle keypoints can fall anywhere in the image
    v0, v1 = source.rows_read(cam.width, cam.height)
    return max(0, v0 - depth_window_px - 1), v1


def _airborne_after(world: SimWorld, t_closed: float | None, t_land: float | None) -> bool:
    if world.body.crashed:
        return False
    if t_closed is None:
        return True
    t_end = t_land if t_land is not None else math.inf
    return not any(t_closed < c.t_s < t_end for c in world.body.contacts)


def fly_simulated(
    cfg: FlightConfig, out: pathlib.Path, overwrite: bool = False, paced: bool = False, render_threads: int = 0
) -> MissionOutcome:
    """Fly the resolved ``cfg`` in the simulator and write the flight folder ``out``. ``paced``: keep to wall-clock
    time (lockstep, as fast as possible, otherwise); ``render_threads``: Open3D ray-casting and detector threads
    (0: all)."""
    wall0 = time.perf_counter()
    spec = cfg.flight
    obj = load_object(spec.object)
    faults = spec.faults
    rs = FlightStreams.of(spec.seed, spec.object)
    r_scene, r_world, r_mission, r_perc, r_cam, r_mocap, r_grip = (
        rs.scene,
        rs.world,
        rs.mission,
        rs.perception,
        rs.camera,
        rs.mocap,
        rs.gripper,
    )
    renderer = None
    if spec.render and spec.mode == "vision" and spec.target == "static":
        renderer, T_world_obj, surfaces = _rendered_scene(obj, r_scene, render_threads)
    else:
        T_world_obj, surfaces = _target_and_surfaces(spec, r_scene)
        if spec.render and spec.mode == "vision":
            renderer = _simple_renderer(obj, T_world_obj, surfaces, spec.seed, render_threads)
    p0, yaw0, prior = _start_and_prior(T_world_obj, r_scene)
    est_mode: Literal["mocap", "vio"] = "mocap" if spec.mode == "mocap" else "vio"
    sim_cfg = replace(
        cfg.sim, estimate=replace(cfg.sim.estimate, mode=est_mode), surfaces=tuple(cfg.sim.surfaces) + surfaces
    )
    mcfg = cfg.mission
    world = SimWorld(sim_cfg, r_world, p0, yaw0)
    target = make_target(
        spec.target,
        T_world_obj,
        speed_m_s=spec.target_speed_m_s,
        rng=r_scene,
        t_start_s=LINEAR_WALK_START_S if spec.target == "linear" else 0.0,
    )
    # every part from its registry (fly.app.parts): the simulator's vehicle, gripper and camera
    vehicle = VEHICLES.create(
        "sim", world=world, faults=faults, target=target, paced=paced, control_rate_hz=mcfg.control_rate_hz
    )
    planner = PLANNERS.create("minsnap", grasp_axis=obj.grasp_axis, grasp_offset_m=mcfg.grasp_offset_m)
    assert isinstance(vehicle, SimVehicle) and isinstance(planner, MinSnapGraspPlanner)
    offset = planner.grasp_offset_m
    gc = cfg.gripper
    gripper = GRIPPERS.create(
        "sim",
        vehicle=vehicle,
        states=load_gripper_states(gc.states),
        object_model=obj,
        target=target,
        grasp_offset_m=offset,
        close_latency_s=gc.close_latency_s,
        faults=faults,
        latency_jitter_s=gc.latency_jitter_s,
        rng=r_grip,
        gripper_dims=gc.dimensions,
    )
    assert isinstance(gripper, SimGripper)
    mount = load_drone().cameras[cfg.camera.mount]
    camera = None
    if spec.mode == "vision":
        if mount.camera is None:
            raise FlightInputError(f"drone.yaml: camera mount '{cfg.camera.mount}' has no intrinsics")
        cam = mount.camera.resize(*cfg.camera.render_size) if renderer is not None else mount.camera
        rate = cfg.camera.rendered_rate_hz if renderer is not None else cfg.camera.rate_hz
        # a campaign's parallel flights get one thread each for the network too (as for the ray casting)
        tracker, scored = _tracker(cfg, obj, mount.T_body_camera, r_perc, threads=render_threads)
        camera = CAMERAS.create(
            "sim",
            vehicle=vehicle,
            camera=cam,
            T_body_camera=mount.T_body_camera,
            target_pose=gripper.object_pose,
            rate_hz=rate,
            renderer=renderer,
            rng=r_cam,
            faults=faults,
            rows=_rows_read(scored.source, cam, cfg.perception.depth_window_px) if renderer is not None else None,
        )
    else:
        scored = None
        tracker = TRACKERS.create("mocap", target_pose=gripper.object_pose, target_state=target.state, rng=r_mocap)
    parts = FlightParts(
        vehicle,
        gripper,
        tracker,
        planner,
        obj,
        prior,
        spec.speed_m_s,
        camera=camera,
        target_truth=gripper.object_pose,
        track_target=spec.target != "static",
        rng=r_mission,
        preflight=lambda: _mission_preflight(prior, spec.speed_m_s, obj, cfg, planner, p0),
    )

    def metadata(run: FlightRun) -> FlightMetadata:
        return _metadata(
            cfg,
            run,
            obj,
            gripper,
            world,
            vehicle,
            prior,
            T_world_obj,
            time.perf_counter() - wall0,
            camera,
            scored,
            tracker,
        )

    run = fly_one(cfg, parts, out, overwrite, lambda res: _verdict(res, gripper, world, vehicle), metadata)
    return run.outcome


def _verdict(res: MissionResult, gripper: SimGripper, world: SimWorld, vehicle: SimVehicle) -> Verdict:
    """The simulator's verdict: the grasp model on the true poses at the moment the fingers close (after the
    gripper's latency), all three S1 axes, then the flight after the grasp."""
    if not res.completed:
        return Verdict("failure", res.reason)
    g = gripper.result
    if g is None:
        return Verdict("failure", "gripper never closed")
    rec = grasp_record(g, "truth", res.grasp_point_at_close)
    if not g.within_bounds():
        return Verdict("failure", f"grasp missed: {g.reason}", rec)
    if not _airborne_after(world, gripper.t_closed_s, vehicle.t_land_command_s):
        return Verdict("failure", "hit the ground after the grasp", rec)
    return Verdict("success", "", rec)


def _metadata(
    cfg: FlightConfig,
    run: FlightRun,
    obj,
    gripper: SimGripper,
    world: SimWorld,
    vehicle: SimVehicle,
    prior: TargetPrior,
    T_world_obj: SE3,
    wall_s: float,
    camera,
    scored=None,
    tracker=None,
) -> FlightMetadata:
    spec, res = cfg.flight, run.result
    return FlightMetadata(
        producer="fly sim",
        backend="sim",
        object=obj.name,
        outcome=run.verdict.outcome,
        reason=run.verdict.reason,
        mode=spec.mode,
        speed_m_s=spec.speed_m_s,
        target_motion=spec.target,
        object_dimensions_m=tuple(float(x) for x in obj.dimensions_m),
        seed=spec.seed,
        gripper=cfg.gripper_dims,
        times=mission_times(res, gripper.t_closed_s),
        grasp=run.verdict.grasp,
        config=to_dict(cfg),
        details={
            "target_speed_m_s": spec.target_speed_m_s,
            "keypoints": spec.keypoints if spec.mode == "vision" else None,
            "model": str(spec.model) if spec.model else None,
            "render": spec.render,
            **mission_details(res),
            "target_true": {"p_world": T_world_obj.t, "yaw_rad": T_world_obj.yaw()},
            "target_prior": {"p_world": prior.p_world, "yaw_rad": prior.yaw_rad},
            "vehicle": {
                "crashed": bool(world.body.crashed),
                "contacts": len(world.body.contacts),
                "estimate_error_at_end_m": world.estimate_error_m,
                "refused_setpoints": vehicle.refused_setpoints,
            },
            "gripper_states": str(cfg.gripper.states) if cfg.gripper.states else "sample_data/gripper_states.yaml",
            "camera_frames": 0 if camera is None else camera.frames,
            # the detector's in-flight keypoint errors against the renderer's truth (fly.perception.keypoint_error)
            "keypoint_error": None if scored is None else scored.meter.summary(),
            # frames per perception status (fly.perception.estimator.TargetEstimator.status_summary)
            "perception": tracker.status_summary() if hasattr(tracker, "status_summary") else None,
            "sim_time_s": res.t_end_s - res.t_start_s,
            "wall_time_s": wall_s,
            "mission_wall_s": run.mission_wall_s,
            "mission_cpu_s": run.mission_cpu_s,
            "faults": to_dict(spec.faults),
        },
    )


__all__ = ["fly_simulated", "load_sim_file_config"]
