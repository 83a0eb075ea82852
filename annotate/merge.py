"""Merge single-object COCO keypoint datasets into one dataset for one network over several objects.

The merged dataset has one category whose keypoints are every object's keypoints, each named
``<object>/<keypoint>`` (:data:`softdrone_core.keypoint_model.OBJECT_SEPARATOR`), in the order the
datasets are given; the skeletons are concatenated. An image of one object labels only that object's
keypoints (the others are v=0, i.e. "not in this image", so the network also learns to tell the objects
apart). The category lists the objects and their first channel (``objects``), and every annotation
names its ``object``, so evaluation can report each object alone. This is how the shipped detector
covers the med-kit, the box and the bottle in one ResNet-18 (12 MB INT8 instead of three).

A built-in object with a declared symmetry (the med-kit, the box) gets its labels in the canonical
equivalent pose (:func:`softdrone_core.symmetry.canonical_annotation`) where a source dataset was written
before softdrone labelled them so; annotations that are canonical already are kept as they are.

Image and depth files are hard-linked where the file system allows it (else copied); the sources are
left as they are.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil

from softdrone_core.coco import SCHEMA, SPLITS
from softdrone_core.errors import AnnotateInputError
from softdrone_core.io import atomic_output_dir, atomic_write_text, read_json, write_json
from softdrone_core.keypoint_model import OBJECT_SEPARATOR
from softdrone_core.objects import ObjectModel, builtin_object_names, load_object
from softdrone_core.symmetry import canonical_annotation


def _link(src: pathlib.Path, dst: pathlib.Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _category(doc: dict, path: pathlib.Path) -> dict:
    cats = [c for c in doc.get("categories", []) if c.get("keypoints")]
    if len(cats) != 1:
        raise AnnotateInputError(f"{path}: expected one keypoint category, found {len(cats)}")
    return cats[0]


def _symmetric_object(name: str, keypoints: list[str]) -> ObjectModel | None:
    """The built-in object ``name`` when it has these keypoints and a declared symmetry, else None."""
    if name not in builtin_object_names():
        return None
    obj = load_object(name)
    return obj if obj.symmetries and list(obj.keypoint_names) == list(keypoints) else None


def merge_datasets(
    out: str | pathlib.Path, datasets: list[str | pathlib.Path], overwrite: bool = False
) -> pathlib.Path:
    """Write the merged dataset of ``datasets`` (one object each, distinct objects) to ``out``."""
    if len(datasets) < 2:
        raise AnnotateInputError(f"merge needs at least two datasets, got {len(datasets)}")
    srcs = [pathlib.Path(d) for d in datasets]
    docs: list[dict[str, dict]] = []
    objects: list[dict] = []
    for src in srcs:
        split_docs = {}
        for split in SPLITS:
            p = src / f"{split}.json"
            if not p.is_file():
                raise AnnotateInputError(f"{src}: not a COCO dataset folder ({split}.json missing)")
            split_docs[split] = read_json(p, AnnotateInputError, "COCO file")
        cat = _category(split_docs["train"], src / "train.json")
        if _category(split_docs["val"], src / "val.json")["keypoints"] != cat["keypoints"]:
            raise AnnotateInputError(f"{src}: train.json and val.json have different keypoints")
        name = str(cat["name"])
        if OBJECT_SEPARATOR in name or any(OBJECT_SEPARATOR in k for k in cat["keypoints"]):
            raise AnnotateInputError(f"{src}: already a merged dataset (names contain '{OBJECT_SEPARATOR}')")
        if any(o["name"] == name for o in objects):
            raise AnnotateInputError(f"{src}: object '{name}' is in two of the datasets")
        first = sum(len(o["keypoints"]) for o in objects)
        objects.append({"name": name, "keypoints": list(cat["keypoints"]), "first_channel": first, "source": str(src)})
        docs.append(split_docs)
    K = sum(len(o["keypoints"]) for o in objects)
    category = {
        "id": 1,
        "name": "+".join(o["name"] for o in objects),
        "supercategory": "object",
        "keypoints": [f"{o['name']}{OBJECT_SEPARATOR}{k}" for o in objects for k in o["keypoints"]],
        "skeleton": [
            [a + o["first_channel"], b + o["first_channel"]]
            for o, d in zip(objects, docs)
            for a, b in _category(d["train"], pathlib.Path(o["source"]))["skeleton"]
        ],
        "objects": [{k: o[k] for k in ("name", "keypoints", "first_channel")} for o in objects],
    }
    counts = {s: 0 for s in SPLITS}
    with atomic_output_dir(out, overwrite) as tmp:
        image_id = ann_id = 0
        for split in SPLITS:
            images, anns = [], []
            for o, d, src in zip(objects, docs, srcs):
                doc = d[split]
                cat_id = _category(doc, src)["id"]
                by_image: dict[int, list[dict]] = {}
                for a in doc["annotations"]:
                    if a.get("category_id") == cat_id:
                        by_image.setdefault(a["image_id"], []).append(a)
                k0, k = o["first_channel"], len(o["keypoints"])
                sym = _symmetric_object(o["name"], o["keypoints"])
                for im in doc["images"]:
                    image_id += 1
                    stem = f"{image_id:06d}"
                    new = dict(im, id=image_id, file_name=f"images/{split}/{stem}.jpg")
                    _link(src / im["file_name"], tmp / new["file_name"])
                    if im.get("depth_file"):
                        new["depth_file"] = f"depth/{split}/{stem}.png"
                        _link(src / im["depth_file"], tmp / new["depth_file"])
                    new["source_dataset"] = str(src)
                    images.append(new)
                    for a in by_image.get(im["id"], []):
                        if sym is not None:
                            a = canonical_annotation(sym, a)
                        ann_id += 1
                        kps = [0.0, 0.0, 0] * k0 + list(a["keypoints"]) + [0.0, 0.0, 0] * (K - k0 - k)
                        anns.append(dict(a, id=ann_id, image_id=image_id, keypoints=kps, object=o["name"]))
            counts[split] = len(images)
            info = {
                **docs[0][split].get("info", {}),
                "description": f"softdrone keypoint dataset of {category['name']} (merged)",
                "softdrone_schema": SCHEMA,
                "merged_from": [str(s) for s in srcs],
            }
            doc = {"info": info, "licenses": [], "images": images, "annotations": anns, "categories": [category]}
            atomic_write_text(tmp / f"{split}.json", json.dumps(doc) + "\n")
        write_json(
            tmp / "summary.json",
            {
                "producer": "annotate merge",
                "objects": category["objects"],
                "counts": counts,
                "sources": [str(s) for s in srcs],
            },
        )
    return pathlib.Path(out)
