"""The COCO keypoint dataset that connects ``annotate`` to ``train`` (schema ``softdrone.coco/1``).

Layout of a dataset directory::

    DATASET/
      train.json, val.json     COCO keypoint files (one category: the object)
      images/<split>/NNNNNN.jpg
      depth/<split>/NNNNNN.png 16-bit PNG, millimetres (optional, aligned to the image)
      summary.json             written by the producer (annotate run / synth)

Standard COCO fields, readable by pycocotools and trt_pose's loader: 0-based
pixels, keypoints ``[x, y, v]`` (v=0 not labelled/outside -> x=y=0, v=1 occluded,
v=2 visible), ``num_keypoints`` = count of v > 0, ``bbox`` from the labelled
keypoints clipped to the image, 1-based skeleton. Extra per-image fields:
``depth_file``, ``stamp_ns``, ``source`` (bag), ``frame_index``, ``camera``
(intrinsics of the stored image). Extra per-annotation fields: ``T_cam_object``
(4x4, object pose in the camera optical frame, m) and ``distance_m``. For an object with a declared
symmetry (``symmetry_yaw_deg``) the labels and ``T_cam_object`` are those of the canonical equivalent pose
and ``symmetry_yaw_deg`` says which turn was applied (:mod:`softdrone_core.symmetry`).
"""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from .camera import PinholeCamera
from .errors import InputError
from .io import atomic_write_text, read_json
from .objects import ObjectModel
from .symmetry import canonical_annotation
from .transforms import SE3

SCHEMA = "softdrone.coco/1"
SPLITS = ("train", "val")


def bbox_from_keypoints(
    uv_px: np.ndarray, vis: np.ndarray, width: int, height: int, pad_px: float = 4.0
) -> list[float]:
    """COCO bbox [x, y, w, h] around keypoints with v > 0, padded, clipped to the image."""
    m = (np.asarray(vis) > 0) & np.isfinite(uv_px).all(axis=1)
    if not np.any(m):
        return [0.0, 0.0, 0.0, 0.0]
    p = np.asarray(uv_px)[m]
    x0, y0 = np.clip(p.min(axis=0) - pad_px, 0, [width - 1, height - 1])
    x1, y1 = np.clip(p.max(axis=0) + pad_px, 0, [width - 1, height - 1])
    return [float(x0), float(y0), float(x1 - x0), float(y1 - y0)]


def keypoint_annotation(
    ann_id: int,
    image_id: int,
    uv_px: np.ndarray,
    visibility: np.ndarray,
    width: int,
    height: int,
    T_cam_object: SE3 | None = None,
) -> dict:
    """One COCO keypoint annotation (category 1): ``keypoints`` as ``[x, y, v, ...]`` with v=0 entries at
    x=y=0 (the COCO convention; a non-finite pixel counts as v=0), ``bbox`` around the labelled ones, and,
    with ``T_cam_object``, the object pose in the camera optical frame and its distance (m)."""
    kps: list = []
    for (u, v), vv in zip(np.asarray(uv_px, dtype=float), np.asarray(visibility, dtype=int)):
        if vv > 0 and np.isfinite(u) and np.isfinite(v):
            kps += [round(float(u), 3), round(float(v), 3), int(vv)]
        else:
            kps += [0.0, 0.0, 0]
    vis_eff = np.array(kps[2::3])
    bbox = bbox_from_keypoints(uv_px, vis_eff, width, height)
    ann = {
        "id": int(ann_id),
        "image_id": int(image_id),
        "category_id": 1,
        "keypoints": kps,
        "num_keypoints": int((vis_eff > 0).sum()),
        "bbox": bbox,
        "area": float(bbox[2] * bbox[3]),
        "iscrowd": 0,
    }
    if T_cam_object is not None:
        ann["T_cam_object"] = np.round(T_cam_object.matrix(), 8).tolist()
        ann["distance_m"] = float(np.linalg.norm(T_cam_object.t))
    return ann


def oks_sigmas(num_keypoints: int, sigma: float = 0.05) -> np.ndarray:
    """Per-keypoint OKS sigmas for COCOeval (pycocotools defaults to the 17 person sigmas).

    Set ``COCOeval.params.kpt_oks_sigmas = oks_sigmas(K)`` for our K-keypoint objects.
    """
    return np.full(int(num_keypoints), float(sigma))


def coco_category(obj: ObjectModel) -> dict:
    return {
        "id": 1,
        "name": obj.name,
        "supercategory": "object",
        "keypoints": list(obj.keypoint_names),
        "skeleton": obj.skeleton_1based(),
    }


class CocoDatasetWriter:
    """Write images (+ depth) and keypoint annotations into a dataset directory, and its COCO files.

    :meth:`add` encodes and writes one frame itself; :meth:`add_record` takes a frame whose files a
    producer already wrote under ``root`` (``annotate run`` writes them in worker processes). Either
    way :meth:`close` writes ``train.json`` and ``val.json`` with the one envelope (info, licenses,
    images, annotations, the object's category).
    """

    def __init__(self, root: str | pathlib.Path, obj: ObjectModel, info: dict | None = None, jpeg_quality: int = 92):
        self.root = pathlib.Path(root)
        self.obj = obj
        from .version import softdrone_version

        self.info = {
            "description": f"softdrone keypoint dataset of {obj.name}",
            "softdrone_schema": SCHEMA,
            "softdrone_version": softdrone_version(),
            **(info or {}),
        }
        self.jpeg_quality = int(jpeg_quality)
        self._images: dict[str, list] = {s: [] for s in SPLITS}
        self._anns: dict[str, list] = {s: [] for s in SPLITS}
        self._image_ids: set[int] = set()

    def add(
        self,
        split: str,
        rgb: np.ndarray,
        uv_px: np.ndarray,
        visibility: np.ndarray,
        camera: PinholeCamera,
        depth_mm: np.ndarray | None = None,
        T_cam_object: SE3 | None = None,
        stamp_ns: int | None = None,
        source: str = "",
        frame_index: int | None = None,
        extra: dict | None = None,
    ) -> int:
        """Add one frame with one object annotation; returns the image id."""
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        n = self.obj.num_keypoints
        uv = np.asarray(uv_px, dtype=float).reshape(n, 2)
        vis = np.asarray(visibility, dtype=int).reshape(n)
        h, w = rgb.shape[:2]
        image_id = sum(len(v) for v in self._images.values()) + 1
        if image_id in self._image_ids:
            raise ValueError(f"image id {image_id} is taken (by add_record); use one way of adding per writer")
        stem = f"{image_id:06d}"
        img_rel = f"images/{split}/{stem}.jpg"
        (self.root / "images" / split).mkdir(parents=True, exist_ok=True)
        ok, buf = cv2.imencode(
            ".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
        )
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        (self.root / img_rel).write_bytes(buf.tobytes())
        image = {
            "id": image_id,
            "file_name": img_rel,
            "width": int(w),
            "height": int(h),
            "camera": camera.to_dict(),
            "source": source,
        }
        if stamp_ns is not None:
            image["stamp_ns"] = int(stamp_ns)
        if frame_index is not None:
            image["frame_index"] = int(frame_index)
        if depth_mm is not None:
            d_rel = f"depth/{split}/{stem}.png"
            (self.root / "depth" / split).mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(self.root / d_rel), np.asarray(depth_mm, dtype=np.uint16))
            image["depth_file"] = d_rel
        ann = keypoint_annotation(sum(len(v) for v in self._anns.values()) + 1, image_id, uv, vis, w, h, T_cam_object)
        ann = canonical_annotation(self.obj, ann)
        if extra:
            ann.update(extra)
        self._images[split].append(image)
        self._anns[split].append(ann)
        self._image_ids.add(image_id)
        return image_id

    def add_record(self, split: str, image: dict, annotation: dict) -> int:
        """Add a frame whose image (and depth) files are already under ``root``: its COCO ``image`` record
        (``id``, ``file_name`` relative to ``root``, ...) and its ``annotation`` (of ``image["id"]``,
        e.g. from :func:`keypoint_annotation`), stored as given. Returns the image id."""
        if split not in SPLITS:
            raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
        image_id = int(image["id"])
        if image_id in self._image_ids:
            raise ValueError(f"image id {image_id} was added twice")
        if int(annotation["image_id"]) != image_id:
            raise ValueError(f"annotation {annotation.get('id')} is of image {annotation['image_id']}, not {image_id}")
        if not (self.root / image["file_name"]).is_file():
            raise ValueError(f"image {image_id}: {image['file_name']} is not under {self.root}")
        self._images[split].append(image)
        self._anns[split].append(canonical_annotation(self.obj, annotation))
        self._image_ids.add(image_id)
        return image_id

    def counts(self) -> dict[str, int]:
        return {s: len(v) for s, v in self._images.items()}

    def records(self, split: str) -> tuple[list[dict], list[dict]]:
        """(images, annotations) of ``split`` so far, in the order added (the writer's own lists: read only)."""
        return self._images[split], self._anns[split]

    def close(self) -> dict[str, pathlib.Path]:
        """Write ``train.json`` and ``val.json`` (atomically); returns their paths."""
        out = {}
        for split in SPLITS:
            doc = {
                "info": self.info,
                "licenses": [],
                "images": self._images[split],
                "annotations": self._anns[split],
                "categories": [coco_category(self.obj)],
            }
            out[split] = atomic_write_text(self.root / f"{split}.json", json.dumps(doc) + "\n")
        return out


@dataclass
class CocoSample:
    image_path: pathlib.Path
    width: int
    height: int
    uv_px: np.ndarray  # (K, 2); NaN where v == 0
    visibility: np.ndarray  # (K,) int in {0, 1, 2}
    image: dict = field(default_factory=dict)
    annotation: dict = field(default_factory=dict)
    root: pathlib.Path = pathlib.Path(".")  # folder of the COCO file

    @property
    def depth_path(self) -> pathlib.Path | None:
        d = self.image.get("depth_file")
        return self.root / d if d else None

    @property
    def T_cam_object(self) -> SE3 | None:
        m = self.annotation.get("T_cam_object")
        return SE3.from_matrix(np.array(m)) if m is not None else None


@dataclass
class CocoKeypointFile:
    path: pathlib.Path
    keypoint_names: list[str]
    skeleton_0based: list[tuple[int, int]]
    samples: list[CocoSample]
    raw: dict[str, Any]


def load_coco_keypoints(path: str | pathlib.Path, check_images: bool = True) -> CocoKeypointFile:
    """Read a COCO keypoint file (ours or any standard one with a single keypoint category).

    Images are resolved relative to the JSON's folder (then ``images/`` beside it).
    Errors name the file and the first offending entries.
    """
    p = pathlib.Path(path)
    doc = read_json(p, InputError, "COCO file")
    for key in ("images", "annotations", "categories"):
        if key not in doc:
            raise InputError(f"{p}: not a COCO file: missing '{key}'")
    cats = [c for c in doc["categories"] if c.get("keypoints")]
    if not cats:
        raise InputError(f"{p}: no category with keypoints")
    cat = cats[0]
    names = list(cat["keypoints"])
    K = len(names)
    skel = [(a - 1, b - 1) for a, b in cat.get("skeleton", [])]
    images = {im["id"]: im for im in doc["images"]}
    samples, missing = [], []
    for ann in doc["annotations"]:
        if ann.get("category_id") != cat["id"]:
            continue
        kps = ann.get("keypoints", [])
        if len(kps) != 3 * K:
            raise InputError(
                f"{p}: annotation {ann.get('id')} has {len(kps) // 3} keypoints, category '{cat['name']}' has {K}"
            )
        im = images.get(ann["image_id"])
        if im is None:
            raise InputError(f"{p}: annotation {ann.get('id')} names unknown image {ann['image_id']}")
        ip = p.parent / im["file_name"]
        if not ip.exists() and (p.parent / "images" / im["file_name"]).exists():
            ip = p.parent / "images" / im["file_name"]
        if check_images and not ip.exists():
            missing.append(str(ip))
        k = np.array(kps, dtype=float).reshape(K, 3)
        vis = k[:, 2].astype(int)
        uv = k[:, :2].copy()
        uv[vis == 0] = np.nan
        samples.append(CocoSample(ip, int(im["width"]), int(im["height"]), uv, vis, im, ann, p.parent))
    if missing:
        raise InputError(f"{p}: {len(missing)} image file(s) missing, first: {', '.join(missing[:3])}")
    return CocoKeypointFile(p, names, skel, samples, doc)
