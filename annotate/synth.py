"""``annotate synth``: render a hand-held RGB-D sweep of the tabletop scene into a rosbag + ground truth.

Output directory ``OUT``::

    OUT/<object>.bag        ROS 1 bag (fmt ros1), or
    OUT/<object>/           ROS 2 bag directory (fmt sqlite3 | mcap)
    OUT/truth.json          ground-truth sidecar (schema softdrone.synth/1, below)

Topics (RealSense naming, depth aligned to colour, stamps equal): colour
``/camera/color/image_raw`` (``sensor_msgs/Image`` rgb8) or ``.../compressed``
(JPEG); depth ``/camera/aligned_depth_to_color/image_raw`` (16UC1 mm) or
``.../compressedDepth`` (image_transport compressedDepth PNG); CameraInfo on
``/camera/color/camera_info`` and ``/camera/aligned_depth_to_color/camera_info``;
the true camera pose as ``geometry_msgs/PoseStamped`` on ``/synth/camera_pose``
and the target's on ``/synth/target_pose`` (as a lab's motion capture would give
them; frame ``world``).

Sidecar schema ``softdrone.synth/1`` (JSON; poses are 4x4 row-major matrices,
metres; pixels 0-based, OpenCV centre convention)::

    schema, object (name), bag (file/dir name inside OUT), format, compressed, seed, fps,
    topics {color, depth, camera_info, pose, target_pose},
    camera {name, width, height, fx, fy, cx, cy, distortion, depth_min_m, depth_max_m},
    depth_noise {sigma_k_per_m, ...}          # sigma_z = sigma_k_per_m * z^2 (m)
    board {cols, rows, square_m, margin_m},   # inner corners; board frame as OpenCV
    T_world_board, T_world_object, T_board_object,
    keypoint_names [K], keypoints_object_m [K][3],
    occluder (bool),
    frames [{index, stamp_ns, T_world_cam,
             keypoints_uv_px [K] ([u, v] or null behind the camera),
             visibility [K] (COCO: 0 outside/behind, 1 occluded, 2 visible),
             occluder [K] ("" | "object" | "scene")}]

:func:`labels_from_sidecar` turns the sidecar into simulated clicks in the
labels format ``annotate run`` reads. :func:`render_coco_dataset` writes
training data (COCO only, no bag) over several re-randomised scenes.
"""

from __future__ import annotations

import contextlib
import pathlib
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from softdrone_core.bag_write import BagWriter, CameraTopics, bag_format_of
from softdrone_core.camera import PinholeCamera, load_camera
from softdrone_core.coco import CocoDatasetWriter
from softdrone_core.errors import AnnotateInputError
from softdrone_core.io import atomic_output_dir, check_output, write_json
from softdrone_core.objects import ObjectModel, load_object
from softdrone_core.progress import track
from softdrone_core.render import RenderedFrame, Renderer, look_at
from softdrone_core.render_scene import scene_look_target, tabletop_scene
from softdrone_core.sidecar import SCHEMA, read_sidecar
from softdrone_core.transforms import SE3, interpolate

if TYPE_CHECKING:
    from .domain_randomization import DomainRandomization

LABELS_SCHEMA = "softdrone.labels/1"
POSE_TOPIC = "/synth/camera_pose"
TARGET_POSE_TOPIC = "/synth/target_pose"
FPS = 30.0  # D455 colour stream rate
T0_NS = 1_700_000_000_000_000_000  # first stamp (an arbitrary wall-clock time, as a real recording has)


@dataclass(frozen=True)
class SynthResult:
    out: pathlib.Path
    bag: pathlib.Path
    sidecar: pathlib.Path
    coco: pathlib.Path | None
    frames: int
    topics: CameraTopics


def sweep_poses(
    rng: np.random.Generator,
    target_world: np.ndarray,
    frames: int,
    distance_m: tuple[float, float] = (0.5, 2.0),
    side: int | None = None,
    tilt_up_deg: float = 0.0,
) -> list[SE3]:
    """A smooth hand-held sweep around ``target_world``: T_world_cam per frame.

    ``tilt_up_deg`` turns the camera up from the look point, so the scene sits below the image centre (by
    ``fy tan(tilt)`` px), as a drone's down-pitched camera sees its target: data for a bottom-half detector.

    Azimuth sweeps 60-100 deg centred on a side view across the world x axis
    (board and object side by side in the image; ``side`` = sign of world y the
    camera stays on, random if None), elevation 30-70 deg, distance over ``distance_m``
    (slow sinusoids with random phase); hand shake is a sum of low-frequency
    sinusoids on the eye (+-2 cm), the look point (+-4 cm) and roll (+-8 deg).
    """
    s = np.linspace(0.0, 1.0, max(frames, 1))
    span = np.radians(rng.uniform(60, 100)) * rng.choice([-1, 1])
    side = side if side is not None else int(rng.choice([-1, 1]))
    a0 = np.sign(side) * np.pi / 2 + np.radians(rng.uniform(-15, 15)) - span / 2
    az = a0 + span * (s - np.sin(2 * np.pi * s) / (2 * np.pi))  # ease in/out
    el = np.radians(50 + 20 * np.sin(2 * np.pi * (rng.uniform(0.6, 1.2) * s + rng.uniform())))
    dmin, dmax = distance_m
    dist = 0.5 * (dmin + dmax) + 0.5 * (dmax - dmin) * np.sin(2 * np.pi * (rng.uniform(0.8, 1.5) * s + rng.uniform()))

    def wobble(amp: float, dims: int) -> np.ndarray:
        out = np.zeros((len(s), dims))
        for f in (1.3, 2.9, 5.3):
            out += amp / 3 * np.sin(2 * np.pi * (f * s[:, None] * max(frames / 30.0, 1.0) + rng.uniform(size=dims)))
        return out

    eye_shake, look_shake, roll = wobble(0.02, 3), wobble(0.04, 3), wobble(np.radians(8), 1)[:, 0]
    poses = []
    for k in range(len(s)):
        dirn = np.array([np.cos(el[k]) * np.cos(az[k]), np.cos(el[k]) * np.sin(az[k]), np.sin(el[k])])
        eye = target_world + dist[k] * dirn + eye_shake[k]
        T = look_at(eye, target_world + look_shake[k]) @ SE3.from_rotvec([np.radians(tilt_up_deg), 0.0, 0.0])
        poses.append(T @ SE3.from_rotvec([0.0, 0.0, roll[k]]))
    return poses


def _bag_path(out: pathlib.Path, name: str, fmt: str) -> pathlib.Path:
    return out / (f"{name}.bag" if fmt == "ros1" else name)


def _frame_record(index: int, stamp_ns: int, f: RenderedFrame) -> dict:
    uv = [None if not np.all(np.isfinite(p)) else [float(p[0]), float(p[1])] for p in f.keypoints_uv_px]
    return {
        "index": index,
        "stamp_ns": int(stamp_ns),
        "T_world_cam": f.T_world_cam.matrix().tolist(),
        "keypoints_uv_px": uv,
        "visibility": [int(v) for v in f.keypoints_vis],
        "occluder": [str(o) for o in f.keypoints_occluder],
    }


def run_synth(
    out: str | pathlib.Path,
    object_name: str = "medkit",
    board: tuple[int, int] = (8, 13),
    square_m: float = 0.04,
    frames: int = 60,
    seed: int = 0,
    fmt: str = "ros1",
    size: tuple[int, int] = (1280, 720),
    compressed: bool = False,
    coco_dir: str | pathlib.Path | None = None,
    occluder: bool = False,
    overwrite: bool = False,
    camera: PinholeCamera | None = None,
    clutter: int = 6,
    motion_blur: bool = False,
    jpeg_quality: int = 90,
    val_every: int = 5,
    distance_m: tuple[float, float] = (0.5, 2.0),
    tilt_up_deg: float = 0.0,
) -> SynthResult:
    """Render ``frames`` frames of a seeded sweep and write the bag, the sidecar and optionally COCO.

    ``distance_m``: range of camera distances to the scene centre over the sweep; ``tilt_up_deg``: the
    camera turned up from the scene centre by this much (:func:`sweep_poses`).
    ``size`` resizes the D455 colour camera (default intrinsics of the paper) or
    ``camera``. With ``coco_dir`` the ground truth (visibility from the renderer)
    also goes straight into a COCO keypoint dataset (every ``val_every``-th frame
    in ``val``). Outputs are atomic and never overwritten without ``overwrite``.
    """
    fmt = bag_format_of(fmt)
    if frames < 1:
        raise AnnotateInputError(f"--frames must be at least 1, got {frames}")
    if square_m <= 0:
        raise AnnotateInputError(f"--square must be a positive length in m, got {square_m}")
    if min(board) < 2:
        raise AnnotateInputError(f"--board must have at least 2x2 inner corners, got {board[0]}x{board[1]}")
    out = pathlib.Path(out)
    check_output(out, overwrite)
    if coco_dir is not None:
        check_output(coco_dir, overwrite)
    obj = load_object(object_name)
    cam = camera or load_camera("d455_color")
    if (cam.width, cam.height) != tuple(size):
        cam = cam.resize(int(size[0]), int(size[1]))
    rng = np.random.default_rng(seed)
    side = int(rng.choice([-1, 1]))
    scene = tabletop_scene(obj, rng, board=board, square_m=square_m, clutter=clutter, occluder=occluder, view_side=side)
    renderer = Renderer(scene)
    poses = sweep_poses(rng, scene_look_target(scene), frames, distance_m, side, tilt_up_deg)
    topics = CameraTopics().compressed() if compressed else CameraTopics()
    T_wb, T_wo = scene.board.T_world_board, scene.T_world_object
    with contextlib.ExitStack() as stack:
        tmp = stack.enter_context(atomic_output_dir(out, overwrite))
        coco_tmp = stack.enter_context(atomic_output_dir(coco_dir, overwrite)) if coco_dir is not None else None
        bag = _bag_path(tmp, obj.name, fmt)
        coco = CocoDatasetWriter(coco_tmp, obj, info={"source": "annotate synth", "seed": seed}) if coco_tmp else None
        records = []
        with BagWriter(bag, fmt) as w:
            for k in track(range(frames), "rendering", total=frames):
                stamp = T0_NS + int(round(k * 1e9 / FPS))
                # auto-exposure flicker: a few percent from frame to frame
                light = replace(scene.lighting, exposure=scene.lighting.exposure * float(1 + 0.04 * np.sin(0.7 * k)))
                blur_from = interpolate(poses[k - 1], poses[k], 0.6) if motion_blur and k > 0 else None
                f = renderer.render(cam, poses[k], rng, noise=True, lighting=light, blur_from=blur_from)
                w.write_camera_frame(stamp, f.rgb, f.depth_mm, cam, topics, compressed, jpeg_quality)
                w.write_pose(POSE_TOPIC, stamp, poses[k])
                w.write_pose(TARGET_POSE_TOPIC, stamp, T_wo)
                records.append(_frame_record(k, stamp, f))
                if coco is not None:
                    split = "val" if val_every > 0 and k % val_every == val_every - 1 else "train"
                    coco.add(
                        split,
                        f.rgb,
                        f.keypoints_uv_px,
                        f.keypoints_vis,
                        cam,
                        f.depth_mm,
                        poses[k].inverse() @ T_wo,
                        stamp,
                        bag.name,
                        k,
                    )
        if coco is not None:
            coco.close()
            write_json(
                coco_tmp / "summary.json",
                {
                    "producer": "annotate synth",
                    "object": obj.name,
                    "seed": seed,
                    "counts": coco.counts(),
                    "bag": str(out / bag.name),
                },
            )
        doc = {
            "schema": SCHEMA,
            "object": obj.name,
            "bag": bag.name,
            "format": fmt,
            "compressed": bool(compressed),
            "seed": int(seed),
            "fps": FPS,
            "topics": {
                "color": topics.color,
                "depth": topics.depth,
                "camera_info": topics.camera_info,
                "pose": POSE_TOPIC,
                "target_pose": TARGET_POSE_TOPIC,
            },
            "camera": cam.to_dict(),
            "depth_noise": {k: getattr(scene.depth_noise, k) for k in scene.depth_noise.__dataclass_fields__},
            "board": {
                "cols": scene.board.cols,
                "rows": scene.board.rows,
                "square_m": scene.board.square_m,
                "margin_m": scene.board.margin_m,
            },
            "T_world_board": T_wb.matrix().tolist(),
            "T_world_object": T_wo.matrix().tolist(),
            "T_board_object": (T_wb.inverse() @ T_wo).matrix().tolist(),
            "keypoint_names": list(obj.keypoint_names),
            "keypoints_object_m": obj.keypoints_m.tolist(),
            "occluder": bool(occluder),
            "frames": records,
        }
        write_json(tmp / "truth.json", doc)
    return SynthResult(
        out,
        _bag_path(out, obj.name, fmt),
        out / "truth.json",
        pathlib.Path(coco_dir) if coco_dir is not None else None,
        frames,
        topics,
    )


def render_coco_dataset(
    coco_dir: str | pathlib.Path,
    object_name: str = "medkit",
    frames: int = 500,
    scenes: int = 10,
    seed: int = 0,
    size: tuple[int, int] = (1280, 720),
    camera: PinholeCamera | None = None,
    occluder_fraction: float = 0.3,
    clutter: int = 6,
    val_every: int = 5,
    distance_m: tuple[float, float] = (0.5, 2.0),
    overwrite: bool = False,
    randomize: DomainRandomization | None = None,
    role: str = "train",
) -> pathlib.Path:
    """Training data without a bag: ``frames`` rendered frames over ``scenes`` re-randomised scenes.

    Each scene (board, object yaw, clutter, lighting, textures, occluder in about
    ``occluder_fraction`` of them) gets an equal share of a fresh sweep, so the
    dataset varies more than one ``run_synth`` sweep. Writes a COCO keypoint
    dataset (every ``val_every``-th frame in ``val``) with depth and object poses;
    returns ``coco_dir``.

    ``randomize`` (:class:`annotate.domain_randomization.DomainRandomization`)
    renders domain-randomised scenes (no board) from flight-like views over its
    ``distance_m`` instead, with sensor noise, motion blur and JPEG artefacts.
    ``role="test"`` renders a held-out set: seeds and backgrounds disjoint from any
    ``train`` set, every frame in ``val`` (evaluate with ``train eval RUN DIR``).
    """
    from .domain_randomization import ROLES, flight_views, image_effects, randomized_scene

    if frames < 1 or scenes < 1:
        raise AnnotateInputError(f"frames and scenes must be at least 1, got {frames} and {scenes}")
    if role not in ROLES:
        raise AnnotateInputError(f"unknown role '{role}'; known: {', '.join(ROLES)}")
    obj = load_object(object_name)
    cam = camera or load_camera("d455_color")
    if (cam.width, cam.height) != tuple(size):
        cam = cam.resize(int(size[0]), int(size[1]))
    # train keeps the seed sequence it always had; a test set branches off it (never the same scene seeds)
    root_seq = np.random.SeedSequence(seed) if role == "train" else np.random.SeedSequence([seed, ROLES[role]])
    seeds = root_seq.spawn(scenes)
    counts = [frames // scenes + (1 if k < frames % scenes else 0) for k in range(scenes)]
    if role == "test":
        val_every = 1
    scene_log: list[dict] = []
    with atomic_output_dir(coco_dir, overwrite) as tmp:
        coco = CocoDatasetWriter(
            tmp,
            obj,
            info={
                "source": "annotate render_coco_dataset",
                "seed": seed,
                "role": role,
                "domain_randomization": randomize is not None,
            },
        )
        k_total = 0
        bar = track(range(frames), "rendering", total=frames)
        for scene_idx, (ss, n) in enumerate(zip(seeds, counts)):
            if n == 0:
                continue
            rng = np.random.default_rng(ss)
            if randomize is not None:
                scene = randomized_scene(obj, rng, randomize, role)
                views = flight_views(rng, scene, cam, n, randomize)
            else:
                side = int(rng.choice([-1, 1]))
                scene = tabletop_scene(
                    obj, rng, clutter=clutter, occluder=bool(rng.random() < occluder_fraction), view_side=side
                )
                views = sweep_poses(rng, scene_look_target(scene), n, distance_m, side)
            scene_log.append(
                {
                    "scene": scene_idx,
                    "seed_entropy": str(ss.entropy),
                    "spawn_key": list(ss.spawn_key),
                    "texture_seed": scene.texture_seed,
                    "frames": n,
                }
            )
            renderer = Renderer(scene)
            for T_wc in views:
                next(bar, None)
                extra: dict = {"scene": scene_idx}
                if randomize is not None:
                    f = renderer.render(cam, T_wc, rng, noise_gain=float(rng.uniform(*randomize.noise_gain)))
                    rgb, applied = image_effects(f.rgb, rng, randomize)
                    extra.update(applied)
                else:
                    f = renderer.render(cam, T_wc, rng)
                    rgb = f.rgb
                split = "val" if val_every > 0 and k_total % val_every == val_every - 1 else "train"
                coco.add(
                    split,
                    rgb,
                    f.keypoints_uv_px,
                    f.keypoints_vis,
                    cam,
                    f.depth_mm,
                    T_wc.inverse() @ scene.T_world_object,
                    T0_NS + int(round(k_total * 1e9 / FPS)),
                    f"render:{seed}",
                    k_total,
                    extra=extra,
                )
                k_total += 1
        for _ in bar:  # finish the progress bar
            pass
        coco.close()
        summary = {
            "producer": "annotate render_coco_dataset",
            "object": obj.name,
            "seed": seed,
            "scenes": scenes,
            "role": role,
            "counts": coco.counts(),
            "scene_seeds": scene_log,
            "texture_seeds": sorted({s["texture_seed"] for s in scene_log}),
        }
        if randomize is not None:
            from softdrone_core.config import to_dict

            summary["domain_randomization"] = to_dict(randomize)
        write_json(tmp / "summary.json", summary)
    return pathlib.Path(coco_dir)


def load_sidecar(path: str | pathlib.Path) -> dict:
    """Read a ``softdrone.synth/1`` sidecar (``truth.json``) as a dict; a clear error for anything else
    (:func:`softdrone_core.sidecar.read_sidecar`, the one reader)."""
    return read_sidecar(path, AnnotateInputError).doc


def frame_truth(obj: ObjectModel, frame: dict, annotation: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A sidecar frame's true keypoint pixels (K, 2; NaN where none) and visibility (K,), relabelled as the COCO
    ``annotation`` of that frame labels them (a symmetric object's canonical pose, ``symmetry_yaw_deg``)."""
    from softdrone_core.symmetry import applied_turn, relabel

    uv = np.array([[np.nan, np.nan] if p is None else p for p in frame["keypoints_uv_px"]], dtype=float)
    vis = np.asarray(frame["visibility"], dtype=int)
    return relabel(obj, 0 if annotation is None else applied_turn(obj, annotation), uv, vis)


def labels_from_sidecar(
    sidecar_path: str | pathlib.Path, frames: list[int], click_noise_px: float = 1.0, seed: int = 0
) -> dict:
    """Simulated clicks: the true pixels of visible (v=2) keypoints in ``frames`` plus uniform noise.

    Noise is uniform in [-click_noise_px, +click_noise_px] per axis (a careful
    human click). Keypoints that are not visible are ``null``. Returns the
    ``softdrone.labels/1`` document ``annotate run`` reads.
    """
    doc = load_sidecar(sidecar_path)
    rng = np.random.default_rng(seed)
    names = doc["keypoint_names"]
    by_index = {fr["index"]: fr for fr in doc["frames"]}
    out_frames = []
    for idx in frames:
        fr = by_index.get(int(idx))
        if fr is None:
            raise AnnotateInputError(f"frame {idx} is not in the sidecar (frames 0..{len(doc['frames']) - 1})")
        kps = {}
        for name, uv, v in zip(names, fr["keypoints_uv_px"], fr["visibility"]):
            if v == 2 and uv is not None:
                du, dv = rng.uniform(-click_noise_px, click_noise_px, 2)
                kps[name] = [float(uv[0] + du), float(uv[1] + dv)]
            else:
                kps[name] = None
        out_frames.append({"frame": int(idx), "stamp_ns": int(fr["stamp_ns"]), "keypoints": kps})
    return {"schema": LABELS_SCHEMA, "object": doc["object"], "bag": doc["bag"], "frames": out_frames}
