"""``annotate run``: bags with a checkerboard + a few labelled frames -> COCO keypoint dataset.

Stages (issue 3):

1. board pose per colour frame (:mod:`annotate.board`), in worker processes;
   colour and depth paired by header stamp within a tolerance, never by index;
2. labelled clicks -> board-frame keypoints, refined over all labelled views
   (:mod:`annotate.keypoints3d`); clicks > 3 px off the consensus are flagged and left out;
3. CAD fit of the object model to the refined keypoints (:mod:`annotate.align`):
   always tried, for the object pose per annotation; ``align_cad`` also projects
   the CAD points (so unclicked keypoints get positions too);
4. projection into every frame with a board pose, COCO visibility (:mod:`annotate.visibility`);
5. export (images, depth, COCO files; optional crop/resize), split by bag;
6. quality report: ``summary.json`` and ``contact_sheet.png``.

Two passes over each bag (pose, then export), so nothing but poses is held in
memory. The output directory is built under a temporary name and appears only
when complete.
"""

from __future__ import annotations

import bisect
import logging
import pathlib
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field, replace

import numpy as np

from softdrone_core import bag_read as br
from softdrone_core.camera import PinholeCamera, PixelMap
from softdrone_core.coco import SPLITS, CocoDatasetWriter
from softdrone_core.config import dump_config
from softdrone_core.errors import AnnotateError, AnnotateInputError
from softdrone_core.io import atomic_output_dir, atomic_write_text, check_output, write_json
from softdrone_core.objects import ObjectModel, load_object
from softdrone_core.progress import track
from softdrone_core.transforms import SE3

from .align import INLIER_M, align_cad
from .board import MAX_RMS_PX, Board
from .export import assign_splits, contact_sheet
from .frames import (
    DetectBatch,
    ExportBatch,
    ExportContext,
    ExportItem,
    ExportStats,
    FrameInfo,
    detect_batch,
    detect_item,
    export_batch,
)
from .keypoints3d import DEPTH_WINDOW_PX, OUTLIER_PX, Click, keypoints_array, refine_keypoints
from .labels import LabelledFrame, Labels, load_labels
from .parallel import batched, ordered_map, worker_pool
from .visibility import VisibilitySettings

log = logging.getLogger(__name__)

SUMMARY_SCHEMA = "softdrone.annotate_summary/1"
PAPER_RESIZE = (912, 256)  # paper: network input = bottom half of 1280x720 resized to 912x256


@dataclass(frozen=True)
class AnnotateSettings:
    """Tunables of ``annotate run`` (defaults from issue 3 / the paper where they exist)."""

    color_topic: str | None = None  # None: guessed from the bag
    depth_topic: str | None = None  # None: guessed; "" = ignore depth
    camera_info_topic: str | None = None  # None: guessed
    sync_tolerance_ns: int = 20_000_000  # colour/depth pairing (D455 streams at 30 Hz: 33 ms apart)
    label_stamp_tolerance_ns: int = 1_000_000  # label stamps may have lost ns precision (JavaScript numbers)
    max_rms_px: float = MAX_RMS_PX
    every: int = 1  # use every n-th colour frame (labelled frames always)
    val_fraction: float = 0.2
    seed: int = 0
    jpeg_quality: int = 92
    write_depth: bool = True
    depth_window_px: int = DEPTH_WINDOW_PX
    outlier_px: float = OUTLIER_PX
    cad_inlier_m: float = INLIER_M
    batch_size: int = 8  # consecutive frames per detection task: corners are tracked within it
    export_batch_size: int = 8  # frames per export task (colour + depth in flight: 2 * jobs tasks)
    contact_sheet_frames: int = 12
    visibility: VisibilitySettings = field(default_factory=VisibilitySettings)


@dataclass(frozen=True)
class AnnotateResult:
    dataset: pathlib.Path
    summary: dict


@dataclass
class _Bag:
    path: pathlib.Path
    color_topic: str
    depth_topic: str | None
    camera: PinholeCamera
    camera_source: str
    labels: Labels
    frames: list[FrameInfo] = field(default_factory=list)
    frames_read: int = 0
    depth_paired: int = 0
    label_frame: dict[int, LabelledFrame] = field(default_factory=dict)  # colour index -> labels
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.path.name


# ---------------------------------------------------------------------------
# inputs
# ---------------------------------------------------------------------------
def resolve_topics(
    path: pathlib.Path, settings: AnnotateSettings, need_depth: bool = True
) -> tuple[str, str | None, str | None]:
    """(colour, depth or None, camera info or None) topics of a bag: given ones checked, others guessed."""
    topics = br.list_topics(path, quick=True)
    names = {t.topic: t for t in topics}
    have = ", ".join(f"{t.topic} ({t.msgtype})" for t in topics) or "none"

    def check(topic: str, what: str) -> str:
        if topic not in names:
            raise br.BagReadError(f"{path}: no topic '{topic}' ({what}); topics in the bag: {have}")
        return topic

    guess = br.guess_topics(topics)
    color = check(settings.color_topic, "colour") if settings.color_topic else guess.color
    if color is None:
        raise br.BagReadError(f"{path}: no colour image topic found; topics in the bag: {have}")
    if names[color].kind == "depth":
        raise AnnotateInputError(f"{path}: topic '{color}' holds depth images, not colour")
    if settings.depth_topic == "" or not need_depth:
        depth = None
    else:
        depth = check(settings.depth_topic, "depth") if settings.depth_topic else guess.depth
    info = check(settings.camera_info_topic, "camera info") if settings.camera_info_topic else guess.camera_info
    return color, depth, info


def _camera_for(path: pathlib.Path, info_topic: str | None, camera: PinholeCamera | None) -> tuple[PinholeCamera, str]:
    if camera is not None:
        return camera, "given"
    if info_topic is None:
        raise AnnotateInputError(
            f"{path}: the bag has no CameraInfo topic; calibrate first (softdrone annotate calibrate {path.name} "
            "--board COLSxROWS --square M --out camera.yaml) and pass --camera camera.yaml"
        )
    return br.read_camera_info(path, info_topic), info_topic


def _match_labels(bags: list[pathlib.Path], labels: list[Labels]) -> list[Labels]:
    """The labels of each bag: by the labels' ``bag`` field (file name), or one file for one bag."""
    if len(bags) == 1 and len(labels) == 1:
        return labels
    by_name: dict[str, Labels] = {}
    for lab in labels:
        if lab.bag is None:
            raise AnnotateInputError(f"{lab.source}: with several bags every labels file must name its 'bag'")
        by_name[pathlib.Path(lab.bag).name] = lab
    out = []
    for b in bags:
        lab = by_name.pop(b.name, None)
        if lab is None:
            raise AnnotateInputError(
                f"bag {b.name} has no labels file (labels name: {', '.join(sorted(by_name)) or 'none'})"
            )
        out.append(lab)
    if by_name:
        raise AnnotateInputError(f"labels given for bag(s) not in the run: {', '.join(sorted(by_name))}")
    return out


class _LabelIndex:
    """Finds the labelled frame of a colour message: by stamp (nearest within tolerance), else by index."""

    def __init__(self, labels: Labels, tol_ns: int):
        self.tol = tol_ns
        self.by_index = {f.frame: (i, f) for i, f in enumerate(labels.frames) if f.stamp_ns is None}
        st = sorted(
            ((f.stamp_ns, i, f) for i, f in enumerate(labels.frames) if f.stamp_ns is not None), key=lambda x: x[0]
        )
        self.stamps = [s for s, _, _ in st]
        self.by_stamp = [(i, f) for _, i, f in st]
        self.matched: dict[int, int] = {}  # label position -> colour index

    def find(self, index: int, stamp_ns: int) -> LabelledFrame | None:
        j = bisect.bisect_left(self.stamps, stamp_ns)
        for k in (j - 1, j):
            if 0 <= k < len(self.stamps) and abs(self.stamps[k] - stamp_ns) <= self.tol:
                pos, f = self.by_stamp[k]
                if pos not in self.matched:
                    self.matched[pos] = index
                    return f
        hit = self.by_index.get(index)
        if hit is not None:
            self.matched[hit[0]] = index
            return hit[1]
        return None

    def unmatched(self, labels: Labels) -> list[tuple[int, LabelledFrame]]:
        return [(i, f) for i, f in enumerate(labels.frames) if i not in self.matched]


def check_clicks_in_image(labels: Labels, camera: PinholeCamera, bag_name: str) -> None:
    """Refuse labels whose every click lies outside the colour image (wrong resolution, page or crop pixels).

    Clicks are in the bag's original colour image (the labels file format); the image covers
    [-0.5, W - 0.5] x [-0.5, H - 0.5] (pixel centres at integers, as the labelling page checks). A
    few clicks outside are named in a warning and kept (a simulated click on a keypoint at the
    image edge may fall a pixel outside); none inside would give an empty dataset, so it is an error.
    """
    where = [
        (f"frames[{i}].keypoints.{name}", uv) for i, f in enumerate(labels.frames) for name, uv in f.keypoints.items()
    ]
    if not where:
        return
    inside = camera.in_image(np.array([uv for _, uv in where], dtype=float))
    outside = [f"{w} = [{uv[0]:g}, {uv[1]:g}]" for (w, uv), ok in zip(where, inside) if not ok]
    if not outside:
        return
    shown = "; ".join(outside[:3]) + (f"; ... ({len(outside) - 3} more)" if len(outside) > 3 else "")
    if len(outside) == len(where):
        raise AnnotateInputError(
            f"{labels.source}: every click ({len(where)}) is outside the {camera.width}x{camera.height} colour image of "
            f"{bag_name} ({shown}); clicks must be pixels of the original colour image (0-based, before any crop/resize)"
        )
    log.warning(
        "%s: %d of %d clicks are outside the %dx%d colour image of %s: %s",
        labels.source,
        len(outside),
        len(where),
        camera.width,
        camera.height,
        bag_name,
        shown,
    )


def _timed(it: Iterable, timings: dict[str, float], key: str = "read") -> Iterator:
    """Yield from ``it``, adding the CPU time spent producing each item (bag reading) under ``key``."""
    it = iter(it)
    while True:
        t0 = time.process_time()
        try:
            x = next(it)
        except StopIteration:
            timings[key] = timings.get(key, 0.0) + time.process_time() - t0
            return
        timings[key] = timings.get(key, 0.0) + time.process_time() - t0
        yield x


def _frame_name(f: LabelledFrame) -> str:
    return f"frame {f.frame}" + (f" (stamp_ns {f.stamp_ns})" if f.stamp_ns is not None else "")


# ---------------------------------------------------------------------------
# pass 1: board pose per frame
# ---------------------------------------------------------------------------
def _detect_bag(bag: _Bag, board: Board, settings: AnnotateSettings, pool, jobs: int) -> None:
    idx = _LabelIndex(bag.labels, settings.label_stamp_tolerance_ns)

    def items():
        synced = br.iter_synced(bag.path, bag.color_topic, bag.depth_topic, settings.sync_tolerance_ns)
        for c, d in track(_timed(synced, bag.timings), f"board poses {bag.name}"):
            bag.frames_read += 1
            bag.depth_paired += d is not None
            lab = idx.find(c.index, c.stamp_ns)
            if lab is None and c.index % settings.every != 0:
                continue
            if lab is not None:
                bag.label_frame[c.index] = lab
            t0 = time.process_time()  # grey conversion in the reader (see detect_item) counts as decoding
            item = detect_item(c, d, dict(lab.keypoints)) if lab is not None else detect_item(c)
            bag.timings["decode"] = bag.timings.get("decode", 0.0) + time.process_time() - t0
            yield item

    batches = (
        DetectBatch(board, bag.camera, settings.max_rms_px, settings.depth_window_px, b)
        for b in batched(items(), settings.batch_size)
    )
    t_wall = time.perf_counter()
    for infos, t in ordered_map(detect_batch, batches, pool, jobs):
        bag.frames.extend(infos)
        for k, v in t.items():
            bag.timings[k] = bag.timings.get(k, 0.0) + v
    bag.timings["pass1_wall"] = time.perf_counter() - t_wall
    missing = idx.unmatched(bag.labels)
    if missing:
        i, f = missing[0]
        raise AnnotateInputError(
            f"{bag.labels.source}: frames[{i}] ({_frame_name(f)}) matches no colour frame of {bag.name} "
            f"({bag.frames_read} frames on '{bag.color_topic}')"
        )


# ---------------------------------------------------------------------------
# stage API
# ---------------------------------------------------------------------------
def run_annotate(
    bags: list[pathlib.Path] | list[str],
    object_name: str | pathlib.Path,
    labels: pathlib.Path | str | list[pathlib.Path] | list[str],
    out: pathlib.Path | str,
    board: tuple[int, int] = (8, 13),
    square_m: float = 0.04,
    crop: str | None = None,
    resize: tuple[int, int] | None = None,
    align_cad: bool = False,
    jobs: int = 2,
    overwrite: bool = False,
    camera: PinholeCamera | pathlib.Path | str | None = None,
    settings: AnnotateSettings | None = None,
    **overrides,
) -> AnnotateResult:
    """Annotate ``bags`` into a COCO keypoint dataset at ``out`` (see module doc).

    ``board`` = (cols, rows) **inner corners** (OpenCV patternSize), ``square_m``
    the square side (m). ``labels``: one labels file per bag (matched by its
    ``bag`` field; one file for one bag always matches). ``crop``: None or
    "bottom-half"; ``resize``: (width, height) of the stored images (with
    "bottom-half" and no resize: the paper's 912x256). ``camera``: intrinsics
    (PinholeCamera or YAML) instead of the bags' CameraInfo. ``overrides``:
    fields of :class:`AnnotateSettings`.
    """
    t_start = time.perf_counter()
    s = replace(settings or AnnotateSettings(), **overrides)
    if s.every < 1:
        raise AnnotateInputError(f"--every must be >= 1, got {s.every}")
    if not 0.0 <= s.val_fraction < 1.0:
        raise AnnotateInputError(f"val fraction must be in [0, 1), got {s.val_fraction}")
    out = check_output(out, overwrite)
    bag_paths = [pathlib.Path(b) for b in bags]
    if not bag_paths:
        raise AnnotateInputError("no bags given")
    names = [b.name for b in bag_paths]
    if len(set(names)) != len(names):
        raise AnnotateInputError(f"bag file names must be distinct (they name the runs): {', '.join(names)}")
    for b in bag_paths:
        if not b.exists():
            raise br.BagReadError(f"bag not found: {b}")
    if crop not in (None, "bottom-half"):
        raise AnnotateInputError(f"--crop: expected 'bottom-half', got '{crop}'")
    obj = load_object(object_name) if not isinstance(object_name, ObjectModel) else object_name
    b = Board(int(board[0]), int(board[1]), float(square_m))
    cam_override = PinholeCamera.from_yaml(camera) if isinstance(camera, (str, pathlib.Path)) else camera
    label_paths = [labels] if isinstance(labels, (str, pathlib.Path)) else list(labels)
    labs = _match_labels(bag_paths, [load_labels(p, obj) for p in label_paths])

    runs: list[_Bag] = []
    for path, lab in zip(bag_paths, labs):
        color, depth, info = resolve_topics(path, s)
        cam, cam_src = _camera_for(path, info, cam_override)
        check_clicks_in_image(lab, cam, path.name)
        runs.append(_Bag(path, color, depth, cam, cam_src, lab))

    with worker_pool(jobs) as pool:
        return _run(runs, obj, b, s, out, crop, resize, align_cad, pool, jobs, overwrite, t_start)


def _run(
    runs: list[_Bag],
    obj: ObjectModel,
    b: Board,
    s: AnnotateSettings,
    out: pathlib.Path,
    crop,
    resize,
    align_cad: bool,
    pool,
    jobs: int,
    overwrite: bool,
    t_start: float,
) -> AnnotateResult:
    # ---- pass 1 + keypoints per bag ---------------------------------------
    per_bag: list[dict] = []
    contexts = []
    for run in runs:
        _detect_bag(run, b, s, pool, jobs)
        posed = {f.index: f for f in run.frames if f.T_cam_board is not None}
        if not posed:
            raise AnnotateInputError(
                f"{run.name}: no checkerboard ({b.label()}) found in any of {len(run.frames)} frames on "
                f"'{run.color_topic}'; check --board (inner corners, COLSxROWS) and --square"
            )
        t0 = time.perf_counter()
        refined, fit, p_export = _keypoints(run, posed, obj, s, align_cad)
        run.timings["refine"] = time.perf_counter() - t0
        contexts.append((posed, p_export, fit))
        per_bag.append({"refined": refined, "fit": fit})

    # ---- pass 2: export ---------------------------------------------------
    splits = assign_splits([r.name for r in runs], s.val_fraction, s.seed)
    stats_all = ExportStats()
    next_id = 1
    info_block = {
        "object": obj.name,
        "board": {"cols": b.cols, "rows": b.rows, "square_m": b.square_m},
        "bags": [r.name for r in runs],
        "crop": crop,
        "resize": list(resize) if resize else None,
    }
    with atomic_output_dir(out, overwrite) as tmp:
        coco = CocoDatasetWriter(tmp, obj, info_block, s.jpeg_quality)  # the workers write the image files
        for split in ("train", "val"):
            (tmp / "images" / split).mkdir(parents=True)
            if s.write_depth and any(r.depth_topic for r in runs):
                (tmp / "depth" / split).mkdir(parents=True)
        for run, (posed, p_export, fit), info in zip(runs, contexts, per_bag):
            pm = _pixel_map(run.camera, crop, resize)
            ctx = ExportContext(
                run.camera,
                pm,
                p_export,
                None if fit.T_board_object is None else fit.T_board_object.matrix(),
                obj.dimensions_m if obj.shape == "box" else None,
                obj.keypoints_m,
                str(tmp),
                run.name,
                s.jpeg_quality,
                s.write_depth,
                s.visibility,
            )
            mode = splits[run.name]
            ordered = sorted(posed)
            val_from = (
                ordered[int(np.floor(len(ordered) * (1 - s.val_fraction)))] if mode == "time" and ordered else None
            )

            st = ExportStats()

            def items(run=run, posed=posed, mode=mode, val_from=val_from, st=st):
                nonlocal next_id
                synced = br.iter_synced(run.path, run.color_topic, run.depth_topic, s.sync_tolerance_ns)
                for c, d in track(_timed(synced, st.timings), f"export {run.name}"):
                    f = posed.get(c.index)
                    if f is None:
                        continue
                    split = mode if mode != "time" else ("val" if c.index >= val_from else "train")
                    yield ExportItem(next_id, split, c, d, f.T_cam_board, f.rms_px)
                    next_id += 1

            t_wall = time.perf_counter()
            batches = (ExportBatch(ctx, bt) for bt in batched(items(), s.export_batch_size))
            for res, bst in ordered_map(export_batch, batches, pool, jobs):
                st.merge(bst)
                for image, ann in res:
                    coco.add_record(image["file_name"].split("/")[1], image, ann)
            st.timings["pass2_wall"] = time.perf_counter() - t_wall
            stats_all.merge(st)
            info["stats"] = st
            info["split"] = mode
            info["exported"] = sum(1 for sp in SPLITS for im in coco.records(sp)[0] if im["source"] == run.name)

        images = {sp: coco.records(sp)[0] for sp in SPLITS}
        if not any(images.values()):
            raise AnnotateError(
                f"no frame has a keypoint inside the image ({sum(len(p) for p, _, _ in contexts)} frames with a board "
                f"pose, {stats_all.skipped_no_keypoints} skipped); check the labels "
                f"({', '.join(r.labels.source for r in runs)}): the refined keypoints project outside every frame"
            )
        coco.close()
        all_images = images["train"] + images["val"]
        all_anns = coco.records("train")[1] + coco.records("val")[1]
        sheet = contact_sheet(tmp, all_images, all_anns, obj.skeleton, s.contact_sheet_frames)
        write_json(
            tmp / "keypoints3d.json",
            {
                r.name: {
                    "keypoints": {n: k.to_dict() for n, k in info["refined"].items()},
                    "cad_fit": info["fit"].to_dict(obj.keypoint_names),
                }
                for r, info in zip(runs, per_bag)
            },
        )
        for r in runs:  # the labels used, beside the result (reproducible)
            write_json(tmp / "labels" / f"{r.name}.labels.json", r.labels.to_dict(obj.keypoint_names))
        summary = _summary(
            runs,
            per_bag,
            stats_all,
            images,
            obj,
            b,
            s,
            splits,
            crop,
            resize,
            align_cad,
            jobs,
            time.perf_counter() - t_start,
            sheet is not None,
        )
        if obj.symmetries:  # how many labels follow the canonical pose (softdrone_core.symmetry), and which could not
            summary["symmetry"] = {
                "symmetry_yaw_deg": [round(float(np.degrees(a)), 6) for a, _ in obj.symmetries],
                "turned": sum(1 for a in all_anns if float(a.get("symmetry_yaw_deg") or 0.0) != 0.0),
                "without_object_pose": sum(1 for a in all_anns if "symmetry_yaw_deg" not in a),
            }
        write_json(tmp / "summary.json", summary)
        atomic_write_text(
            tmp / "config.yaml",
            dump_config(s) + f"board: [{b.cols}, {b.rows}]\nsquare_m: {b.square_m}\n"
            f"object: {obj.name}\ncrop: {crop}\nresize: {list(resize) if resize else None}\n"
            f"align_cad: {align_cad}\n",
        )
    return AnnotateResult(pathlib.Path(out), summary)


def _pixel_map(camera: PinholeCamera, crop: str | None, resize: tuple[int, int] | None) -> PixelMap:
    if crop == "bottom-half":
        return PixelMap.bottom_half(camera.width, camera.height, tuple(resize) if resize else PAPER_RESIZE)
    if resize:
        return PixelMap((camera.width, camera.height), (0, 0, camera.width, camera.height), tuple(resize))
    return PixelMap.identity(camera.width, camera.height)


def _keypoints(run: _Bag, posed: dict[int, FrameInfo], obj: ObjectModel, s: AnnotateSettings, align: bool):
    clicks: dict[str, list[Click]] = {n: [] for n in obj.keypoint_names}
    for index, lab in sorted(run.label_frame.items()):
        f = next((x for x in run.frames if x.index == index), None)
        if f is None or f.T_cam_board is None:
            why = (
                "board not found"
                if f is None or f.reason == "not_found"
                else {
                    "partial": "board partly outside the image",
                    "rms": f"board reprojection RMS {f.rms_px:.2f} px > {s.max_rms_px}",
                }.get(f.reason, f.reason)
            )
            raise AnnotateInputError(
                f"{run.labels.source}: labelled {_frame_name(lab)} of {run.name} has no board pose ({why}); "
                "label frames where the whole board is visible"
            )
        T = SE3.from_matrix(f.T_cam_board)
        for name, uv in lab.keypoints.items():
            clicks[name].append(Click(uv, T, f.click_depth_m.get(name), index))
    refined = refine_keypoints(clicks, run.camera, obj.keypoint_names, outlier_px=s.outlier_px)
    P = keypoints_array(refined, obj.keypoint_names)
    if not np.isfinite(P).all(axis=1).any():
        reasons = "; ".join(f"{n}: {r.reason}" for n, r in refined.items() if r.reason and r.num_clicks)
        raise AnnotateInputError(f"{run.labels.source}: no keypoint could be placed in 3D ({reasons or 'no clicks'})")
    fit = align_cad(P, obj.keypoints_m, s.cad_inlier_m)
    if align:
        if fit.T_board_object is None:
            raise AnnotateError(
                f"{run.name}: --align-cad needs >= 3 placed keypoints that agree with the CAD model within "
                f"{s.cad_inlier_m * 100:g} cm; placed: {int(np.isfinite(P).all(axis=1).sum())}"
            )
        P = fit.T_board_object @ obj.keypoints_m
    return refined, fit, P


def _stats(x: list[float]) -> dict:
    if not x:
        return {"median": None, "p95": None, "max": None}
    a = np.asarray(x, float)
    return {
        "median": round(float(np.median(a)), 4),
        "p95": round(float(np.percentile(a, 95)), 4),
        "max": round(float(a.max()), 4),
    }


def _summary(
    runs,
    per_bag,
    st: ExportStats,
    images,
    obj,
    b: Board,
    s: AnnotateSettings,
    splits,
    crop,
    resize,
    align,
    jobs,
    wall_s,
    sheet,
) -> dict:
    bags = []
    tot_t: dict[str, float] = {}
    flagged = []
    for r, info in zip(runs, per_bag):
        reasons = {k: sum(1 for f in r.frames if f.reason == k) for k in ("not_found", "partial", "rms")}
        found = sum(1 for f in r.frames if f.T_cam_board is not None)
        for n, k in info["refined"].items():
            for i in k.flagged:
                flagged.append({"bag": r.name, "keypoint": n, "click": i, "residual_px": round(k.residuals_px[i], 3)})
        t = {**r.timings, **info["stats"].timings}
        for k, v in t.items():
            tot_t[k] = tot_t.get(k, 0.0) + v
        bags.append(
            {
                "bag": r.name,
                "color_topic": r.color_topic,
                "depth_topic": r.depth_topic,
                "camera": r.camera_source,
                "frames_read": r.frames_read,
                "frames_considered": len(r.frames),
                "board_found": found,
                "rejected": reasons,
                "depth_paired": r.depth_paired,
                "labelled_frames": len(r.label_frame),
                "clicks": r.labels.num_clicks,
                "split": info["split"],
                "exported": info["exported"],
                "board_reprojection_px": _stats([f.rms_px for f in r.frames if f.T_cam_board is not None]),
                "keypoints": {n: k.to_dict() for n, k in info["refined"].items()},
                "cad_fit": info["fit"].to_dict(obj.keypoint_names),
            }
        )
    frames_read = sum(r.frames_read for r in runs)
    n_exp = {k: len(v) for k, v in images.items()}
    mode = "depth" if st.by_geometry == 0 and st.by_depth > 0 else ("geometry" if st.by_depth == 0 else "mixed")
    summary = {
        "schema": SUMMARY_SCHEMA,
        "object": obj.name,
        "board": {"cols": b.cols, "rows": b.rows, "square_m": b.square_m, "meaning": "inner corners"},
        "frames_read": frames_read,
        "frames_considered": sum(len(r.frames) for r in runs),
        "board_found": sum(x["board_found"] for x in bags),
        "rejected": {k: sum(x["rejected"][k] for x in bags) for k in ("not_found", "partial", "rms")},
        "labelled_frames": sum(x["labelled_frames"] for x in bags),
        "exported": {**n_exp, "total": sum(n_exp.values())},
        "skipped_no_visible_keypoints": st.skipped_no_keypoints,
        "board_reprojection_px": _stats([f.rms_px for r in runs for f in r.frames if f.T_cam_board is not None]),
        "keypoint_reprojection_rms_px": {x["bag"]: {n: k["rms_px"] for n, k in x["keypoints"].items()} for x in bags},
        "flagged_clicks": flagged,
        "visibility": {"0": st.visibility[0], "1": st.visibility[1], "2": st.visibility[2]},
        "visibility_mode": mode,
        "visibility_decisions": {
            "depth": st.by_depth,
            "geometry": st.by_geometry,
            "depth_hole_occluded": st.by_hole,
            "self_occluded_by_cad": st.self_occluded,
        },
        "visibility_note": (
            "no depth: visibility from geometry alone (in image or not); occlusions are not detected"
            if mode == "geometry"
            else "occlusion from the depth test where depth was valid"
        ),
        "align_cad": align,
        "split": {
            "mode": "by_bag" if len(runs) > 1 else "by_time",
            "seed": s.seed,
            "val_fraction": s.val_fraction,
            "bags": splits,
        },
        "crop": crop,
        "resize": list(resize) if resize else None,
        "contact_sheet": "contact_sheet.png" if sheet else None,
        "jobs": jobs,
        "timings_s": {k: round(v, 3) for k, v in sorted(tot_t.items())},
        "wall_s": round(wall_s, 3),
        "frames_per_s": round(frames_read / wall_s, 2) if wall_s > 0 else None,
        "bags": bags,
    }
    return summary


def summary_line(summary: dict) -> str:
    """One human line for the CLI."""
    e = summary["exported"]
    v = summary["visibility"]
    return (
        f"{summary['frames_read']} frames, board in {summary['board_found']} "
        f"(rejected: {summary['rejected']['not_found']} not found, {summary['rejected']['partial']} partial, "
        f"{summary['rejected']['rms']} high RMS), exported {e['train']} train + {e['val']} val; "
        f"keypoints v2={v['2']} v1={v['1']} v0={v['0']} ({summary['visibility_mode']}); "
        f"{len(summary['flagged_clicks'])} click(s) flagged; {summary['frames_per_s']} frames/s"
    )
