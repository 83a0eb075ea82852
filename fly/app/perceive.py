"""``fly perceive``'s entry point: replay colour, depth and odometry from a bag through the ``TargetEstimator``
and write the outputs (see :mod:`fly.perception.replay` for the inputs, outputs and the readers).

It flies nothing, so it does not go through :func:`fly.app.flight.fly_one`; its flight log is written with the
same :class:`softdrone_core.flight_metadata.FlightMetadata` (``backend: replay``) and records its perception
settings (the ``perception`` section of :class:`fly.app.config.FlightConfig`, ``--set perception.KEY=VALUE``).
"""

from __future__ import annotations

import contextlib
import csv
import pathlib
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import cv2
import numpy as np

from softdrone_core.bag_read import (
    guess_topics,
    iter_synced,
    list_topics,
    read_camera_info,
)
from softdrone_core.camera import load_drone
from softdrone_core.config import to_dict
from softdrone_core.errors import FlightInputError
from softdrone_core.flight_metadata import FlightMetadata
from softdrone_core.flightlog import FlightLogWriter
from softdrone_core.io import atomic_output_dir, check_output, write_json
from softdrone_core.objects import ObjectModel, load_object
from softdrone_core.progress import track
from softdrone_core.transforms import SE3

from ..perception.estimator import EstimatorConfig, TargetEstimator
from ..perception.keypoint_sources import (
    KeypointSource,
    ModelSource,
    ModelSourceConfig,
    OracleConfig,
    OracleKeypointSource,
)
from ..perception.replay import (
    CSV_FIELDS,
    GroundTruth,
    _errors,
    _log_frame,
    _plain,
    _row,
    _shifted,
    draw_overlay,
    error_table,
    find_pose_track,
    load_ground_truth,
    read_pose_track,
)
from ..perception.types import CameraFrame, MeasurementRecord, TargetEstimate
from .config import model_keypoint_sigma_px


@dataclass(frozen=True)
class PerceiveOptions:
    color_topic: str | None = None
    depth_topic: str | None = None
    camera_info_topic: str | None = None
    pose_topic: str | None = None
    mount: str = "front"  # drone.yaml camera used with body odometry
    overlay_every: int = 1  # write every n-th overlay PNG (0: none)
    max_frames: int | None = None
    oracle: OracleConfig = field(default_factory=OracleConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    backend: str = "onnxruntime"  # model runtime: onnxruntime | torch
    min_confidence: float = 0.1  # detector: trt_pose cmap threshold (model.json's if higher)
    truth_topic: str | None = None  # target motion-capture pose topic (same world as the pose topic)
    pose_time_offset_s: float = 0.0  # added to the pose (and truth) stamps: camera clock - pose clock
    flight_log: bool = True  # also write OUT/flight/ (softdrone.flight/1: MCAP bag + flight.yaml)


@dataclass(frozen=True)
class PerceiveResult:
    out: pathlib.Path
    estimates_csv: pathlib.Path
    summary_json: pathlib.Path
    overlays: pathlib.Path | None
    flight_log: pathlib.Path | None
    frames: int
    measured: int
    rate_hz: float
    errors: list[dict]


def _make_source(
    object_model: ObjectModel,
    model: str | pathlib.Path | None,
    truth: GroundTruth | None,
    oracle: bool,
    opts: PerceiveOptions,
) -> KeypointSource:
    if oracle:
        if truth is None:
            raise FlightInputError("the oracle keypoint source needs the ground-truth sidecar (--oracle SIDECAR)")
        T_wo = truth.T_world_object
        if T_wo is None:
            raise FlightInputError("the oracle keypoint source needs the sidecar's T_world_object")
        return OracleKeypointSource(object_model, opts.oracle, T_world_object_fn=lambda t: T_wo)
    if model is None:
        from .config import shipped_model

        model = shipped_model(object_model.name)
    if model is None:
        raise FlightInputError(
            f"no shipped model covers '{object_model.name}': give a keypoint model (--model MODEL) "
            "or the oracle (--oracle SIDECAR)"
        )
    return ModelSource(
        object_model, ModelSourceConfig(pathlib.Path(model), backend=opts.backend, min_confidence=opts.min_confidence)
    )


def run_perceive(
    bag: str | pathlib.Path,
    out: str | pathlib.Path,
    object_name: str = "medkit",
    model: str | pathlib.Path | None = None,
    oracle: str | pathlib.Path | None = None,
    truth: str | pathlib.Path | None = None,
    options: PerceiveOptions | None = None,
    overwrite: bool = False,
    on_frame: Callable[[TargetEstimate | None], None] | None = None,
) -> PerceiveResult:
    """Replay ``bag`` through the estimator (model or oracle keypoints) and write the outputs to ``out``."""
    opts = options or PerceiveOptions()
    bag = pathlib.Path(bag)
    if not bag.exists():
        raise FlightInputError(f"bag not found: {bag}")
    out = pathlib.Path(out)
    check_output(out, overwrite)
    obj = load_object(object_name)
    gt_path = oracle if oracle is not None else truth
    if opts.truth_topic is not None and truth is not None:
        raise FlightInputError("give one ground truth for the errors: --truth SIDECAR or --truth-topic TOPIC")
    gt = load_ground_truth(gt_path) if gt_path is not None else None
    if gt is not None and gt.object_name and gt.object_name != obj.name:
        raise FlightInputError(f"sidecar {gt_path} is for object '{gt.object_name}', not '{obj.name}'")
    source = _make_source(obj, model, gt, oracle is not None, opts)

    topics = list_topics(bag)
    guess = guess_topics(topics)
    color = opts.color_topic or guess.color
    depth = opts.depth_topic or guess.depth
    info = opts.camera_info_topic or guess.camera_info
    if color is None:
        raise FlightInputError(f"{bag}: no colour image topic; give --color-topic")
    if info is None:
        raise FlightInputError(f"{bag}: no CameraInfo topic; give --camera-info-topic")
    camera = read_camera_info(bag, info)
    track_ = _shifted(find_pose_track(bag, topics, opts.pose_topic), opts.pose_time_offset_s)
    if opts.truth_topic is not None:
        if opts.truth_topic not in {t.topic for t in topics}:
            raise FlightInputError(
                f"{bag}: no topic '{opts.truth_topic}' (--truth-topic); "
                f"topics: {', '.join(sorted(t.topic for t in topics))}"
            )
        if track_ is None:
            raise FlightInputError(
                f"{bag}: --truth-topic needs camera poses in the same world frame "
                f"(an odometry or camera-pose topic; give --pose-topic)"
            )
        # the errors are against the motion capture; an oracle still draws its keypoints from its sidecar
        gt = GroundTruth(
            None, {}, obj.name, _shifted(read_pose_track(bag, opts.truth_topic, "target"), opts.pose_time_offset_s)
        )
    if track_ is not None and track_.kind == "body":
        mounts = load_drone().cameras
        if opts.mount not in mounts:
            raise FlightInputError(f"unknown camera mount '{opts.mount}'; known: {', '.join(sorted(mounts))}")
        T_body_camera = mounts[opts.mount].T_body_camera
    else:
        T_body_camera = SE3.identity()  # the track is the camera pose (or there is none: camera = world)
    est_cfg = opts.estimator
    if model is not None and est_cfg.keypoint_sigma_px_at_912 is None:  # the model's stated error widens the bounds
        sigma = model_keypoint_sigma_px(pathlib.Path(model))
        if sigma is not None:
            est_cfg = replace(est_cfg, keypoint_sigma_px_at_912=sigma)
    est = TargetEstimator(obj, source, T_body_camera, est_cfg)

    n = measured = no_pose = no_truth = 0
    first_ns: int | None = None
    proc_s = 0.0
    t0_ns: int | None = None
    err_rows: list[dict] = []
    loop_start = time.perf_counter()
    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(atomic_output_dir(out, overwrite))
        overlay_dir = tmp / "overlays" if opts.overlay_every > 0 else None
        if overlay_dir is not None:
            overlay_dir.mkdir()
        log = stack.enter_context(FlightLogWriter(tmp / "flight")) if opts.flight_log else None
        with open(tmp / "estimates.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_FIELDS)
            for c_raw, d_raw in track(iter_synced(bag, color, depth), "perceive"):
                if opts.max_frames is not None and n >= opts.max_frames:
                    break
                stamp_ns = c_raw.stamp_ns
                t0_ns = stamp_ns if t0_ns is None else t0_ns
                first_ns = stamp_ns if first_ns is None else min(first_ns, stamp_ns)
                t_s = (stamp_ns - t0_ns) * 1e-9
                rgb = c_raw.decode()
                depth_m = d_raw.decode() if d_raw is not None else None
                T_wb: SE3 | None
                if track_ is None:
                    T_wb = SE3.identity()
                else:
                    T_wb = track_.at(stamp_ns)
                if T_wb is None:  # no odometry at this stamp: never guess a pose
                    no_pose += 1
                    w.writerow(_row(stamp_ns, t_s, MeasurementRecord(t_s, "no_pose", 0, 0, 0), None, 0.0))
                    n += 1
                    continue
                frame = CameraFrame(t_s, camera, rgb, depth_m)
                tic = time.perf_counter()
                e = est.update(frame, T_wb)
                dt_ms = 1e3 * (time.perf_counter() - tic)
                proc_s += dt_ms * 1e-3
                rec = est.last_record
                assert rec is not None  # every update leaves its measurement record
                measured += rec.T_world_object is not None
                w.writerow(_row(stamp_ns, t_s, rec, e, dt_ms))
                if on_frame is not None:
                    on_frame(e)
                T_world_cam = T_wb @ T_body_camera
                T_world_true = gt.object_pose(stamp_ns) if gt is not None else None
                if log is not None:
                    _log_frame(log, t_s, T_wb, rec, e, T_world_true)
                if T_world_true is not None:
                    err_rows.append(_errors(T_world_true, T_world_cam, rec, e, stamp_ns))
                elif gt is not None:
                    no_truth += 1  # a motion-capture dropout: no error for this frame, never a guessed one
                if overlay_dir is not None and n % opts.overlay_every == 0:
                    T_cam_est = T_world_cam.inverse() @ e.T_world_object if e is not None else None
                    kp = est.last_keypoints
                    text = f"t={t_s:6.2f}s {rec.status} inliers={rec.num_inliers}/{rec.num_detected}"
                    img = draw_overlay(
                        rgb,
                        camera,
                        obj,
                        None if kp is None else kp.uv_px,
                        rec.inlier_mask,
                        rec.T_cam_object,
                        T_cam_est,
                        text,
                    )
                    cv2.imwrite(str(overlay_dir / f"{n:06d}.png"), img)
                n += 1
        if track_ is not None and first_ns is not None and n > 0 and no_pose == n:
            start, end = int(track_.stamps_ns[0]), int(track_.stamps_ns[-1])
            if start <= first_ns <= end:
                raise FlightInputError(
                    f"{bag}: the pose topic {track_.topic} has a gap over 0.1 s at every one of "
                    f"the {n} colour frames; no frame has a camera pose"
                )
            # not one frame inside the pose track: on a recorded bag that is a clock offset, not a dropout
            gap_s = (first_ns - (start if first_ns < start else end)) * 1e-9
            raise FlightInputError(
                f"{bag}: the pose topic {track_.topic} covers none of the {n} colour frames (the first frame is "
                f"{gap_s:+.3f} s from the pose track's {'start' if gap_s < 0 else 'end'}); if the two clocks differ, "
                f"pass --pose-time-offset SECONDS (camera clock - pose clock)"
            )
        errors = error_table(err_rows)
        if err_rows:
            with open(tmp / "errors.csv", "w", newline="") as fh:
                ew = csv.DictWriter(fh, fieldnames=list(err_rows[0]))
                ew.writeheader()
                ew.writerows(err_rows)
        rate = (n - no_pose) / proc_s if proc_s > 0 else float("nan")
        loop_s = time.perf_counter() - loop_start
        summary = {
            "producer": "fly perceive",
            "bag": str(bag),
            "object": obj.name,
            "source": "oracle" if oracle is not None else "model",
            "model": str(source.config.path) if isinstance(source, ModelSource) else None,  # the shipped one too
            "topics": {
                "color": color,
                "depth": depth,
                "camera_info": info,
                "pose": None if track_ is None else track_.topic,
                "pose_kind": None if track_ is None else track_.kind,
            },
            "frames": n,
            "frames_without_pose": no_pose,
            "measured": measured,
            "processing_rate_hz": None if not np.isfinite(rate) else round(rate, 2),  # estimator only
            "replay_rate_hz": round(n / loop_s, 2) if loop_s > 0 else None,  # with decoding, overlays, I/O
            "truth": None
            if gt is None
            else {
                "source": "topic" if gt.object_track is not None else "sidecar",
                "topic": opts.truth_topic,
                "sidecar": None if gt.object_track is not None else str(gt_path),
                "frames_without_truth": no_truth,
            },
            "errors_vs_distance": errors,
            "options": _plain(asdict(opts)),
        }
        write_json(tmp / "summary.json", summary)
        if log is not None:
            log.finish(
                FlightMetadata(
                    producer="fly perceive",
                    backend="replay",
                    mode="replay",
                    object=obj.name,
                    outcome="none",
                    reason="perception replay, no flight",
                    object_dimensions_m=tuple(map(float, obj.dimensions_m)),
                    config={
                        "perception": {
                            "smoother": to_dict(opts.estimator.smoother),
                            "registration": to_dict(opts.estimator.registration),
                            "detector": {"min_confidence": opts.min_confidence, "backend": opts.backend},
                            "depth_window_px": opts.estimator.depth_window_px,
                            "depth_foreground_gap_m": opts.estimator.depth_foreground_gap_m,
                            "keypoint_sigma_px_at_912": est.config.keypoint_sigma_px_at_912,
                        }
                    },
                    details={"bag": str(bag), "source": summary["source"]},
                ).to_dict()
            )
    return PerceiveResult(
        out,
        out / "estimates.csv",
        out / "summary.json",
        out / "overlays" if opts.overlay_every > 0 else None,
        out / "flight" if opts.flight_log else None,
        n,
        measured,
        rate,
        errors,
    )


__all__ = ["PerceiveOptions", "PerceiveResult", "run_perceive"]
