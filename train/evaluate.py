"""Evaluation of a checkpoint on a COCO split: pixel errors, detection rate, PCK, by distance, COCO AP.

Keypoints are detected as the flight pipeline does (``parse_cmap``: best peak
per channel above the threshold, sub-pixel refinement, missing = NaN), mapped
back to the original image and compared with the labels. Errors are reported
at the reference scale (the paper's 912x256 network input, bottom half of the
frame), so runs at lower input resolutions are comparable.

A ground-truth keypoint counts when it is labelled (v > 0) and inside the
crop. ``detection_rate`` = detected / counted; mean/median error over the
detected ones; ``pck`` = share of counted keypoints detected within
``pck_px``. ``false_detections`` = detections of keypoints that are not
labelled or outside the crop. ``mean_keypoint_baseline`` is the error of
always predicting each keypoint's mean network-frame position over the split
(what a network that learned nothing about the image would score).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import pathlib
import warnings
from dataclasses import dataclass

import cv2
import numpy as np
import torch
from torch import nn

from softdrone_core.coco import oks_sigmas
from softdrone_core.io import atomic_output_dir, write_json
from softdrone_core.keypoint_model import (
    OBJECT_SEPARATOR,
    make_pixel_map,
    model_objects,
    normalize_image,
    parse_cmap,
)
from softdrone_core.progress import track

from .config import EvalConfig
from .data import KeypointSplit, read_rgb


@dataclass(frozen=True)
class Predictions:
    """Per image: predicted and labelled keypoints in original pixels, confidences, distances."""

    image_ids: np.ndarray  # (N,)
    uv_pred_px: np.ndarray  # (N, C, 2) NaN where not detected
    confidence: np.ndarray  # (N, C)
    uv_gt_px: np.ndarray  # (N, C, 2) NaN where not labelled / outside the crop
    uv_pred_ref: np.ndarray  # (N, C, 2) at the reference scale
    uv_gt_ref: np.ndarray  # (N, C, 2)
    distance_m: np.ndarray  # (N,) NaN if unknown


def predict(
    model: nn.Module,
    split: KeypointSplit,
    input_size: tuple[int, int],
    crop: str,
    mean,
    std,
    stride: int,
    cfg: EvalConfig,
    device: torch.device | str = "cpu",
    batch_size: int = 8,
    progress: bool = True,
) -> Predictions:
    """Run the network over every image of ``split`` (single best instance per image)."""
    model = model.eval().to(device)
    C = len(split.keypoint_names)
    N = len(split.images)
    out = {k: np.full((N, C, 2), np.nan) for k in ("pred", "gt", "pred_ref", "gt_ref")}
    conf = np.zeros((N, C))
    dist = np.full(N, np.nan)
    W, H = input_size
    batches = [list(range(i, min(i + batch_size, N))) for i in range(0, N, batch_size)]
    it = track(batches, "evaluating") if progress else batches
    for idx in it:
        xs, pms = [], []
        for i in idx:
            rec = split.images[i]
            rgb = read_rgb(rec.path)
            pm = make_pixel_map(crop, (rgb.shape[1], rgb.shape[0]), input_size)
            xs.append(normalize_image(pm.apply_image(rgb, cv2.INTER_AREA), mean, std))
            pms.append(pm)
        with torch.no_grad():
            cmap, _ = model(torch.from_numpy(np.stack(xs)).to(device))
        cmap = cmap.float().cpu().numpy()
        for b, i in enumerate(idx):
            rec, pm = split.images[i], pms[b]
            uv_net, c = parse_cmap(cmap[b], cfg.cmap_threshold, cfg.refine_window, stride, input_size, cfg.refine)
            out["pred"][i] = pm.inverse(uv_net)
            conf[i] = c
            if len(rec.uv_px):
                best = int(np.argmax(np.isfinite(rec.uv_px[..., 0]).sum(axis=1)))  # the most complete instance
                gt = rec.uv_px[best].copy()
                g = pm.forward(gt)
                outside = ~((g[:, 0] >= -0.5) & (g[:, 0] <= W - 0.5) & (g[:, 1] >= -0.5) & (g[:, 1] <= H - 0.5))
                gt[outside] = np.nan
                out["gt"][i] = gt
                if len(rec.distance_m):
                    dist[i] = rec.distance_m[best]
            ref = make_pixel_map(crop, (rec.width, rec.height), cfg.reference_size)
            out["pred_ref"][i] = ref.forward(out["pred"][i])
            out["gt_ref"][i] = ref.forward(out["gt"][i])
    return Predictions(
        np.array([r.image_id for r in split.images]), out["pred"], conf, out["gt"], out["pred_ref"], out["gt_ref"], dist
    )


def keypoint_metrics(pred_ref: np.ndarray, gt_ref: np.ndarray, pck_px: float) -> dict[str, float]:
    """Detection rate, mean/median pixel error, PCK for arrays (..., 2) at the reference scale."""
    has_gt = np.isfinite(gt_ref).all(-1)
    has_pred = np.isfinite(pred_ref).all(-1)
    hit = has_gt & has_pred
    err = np.linalg.norm(pred_ref - gt_ref, axis=-1)[hit]
    n_gt = int(has_gt.sum())
    return {
        "keypoints_labelled": n_gt,
        "keypoints_detected": int(hit.sum()),
        "detection_rate": float(hit.sum() / n_gt) if n_gt else float("nan"),
        "mean_error_px": float(err.mean()) if err.size else float("nan"),
        "median_error_px": float(np.median(err)) if err.size else float("nan"),
        "pck": float((err <= pck_px).sum() / n_gt) if n_gt else float("nan"),
        "false_detections": int((has_pred & ~has_gt).sum()),
    }


def mean_keypoint_baseline(gt_ref: np.ndarray, pck_px: float) -> dict[str, float]:
    """Errors of predicting each keypoint's mean position over the split (a no-learning baseline)."""
    with warnings.catch_warnings():  # a keypoint never visible in the split has no mean (NaN), which is right
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(gt_ref, axis=0) if np.isfinite(gt_ref).any() else np.full(gt_ref.shape[1:], np.nan)
    m = keypoint_metrics(np.broadcast_to(mean, gt_ref.shape), gt_ref, pck_px)
    return {"mean_error_px": m["mean_error_px"], "median_error_px": m["median_error_px"], "pck": m["pck"]}


def by_distance(pred: Predictions, cfg: EvalConfig) -> list[dict[str, float]]:
    """Metrics per object-distance bin (the paper's Fig. 3D)."""
    rows = []
    edges = list(cfg.distance_bins_m)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (pred.distance_m >= lo) & (pred.distance_m < hi)
        if not sel.any():
            continue
        m = keypoint_metrics(pred.uv_pred_ref[sel], pred.uv_gt_ref[sel], cfg.pck_px)
        rows.append({"distance_min_m": lo, "distance_max_m": hi, "images": int(sel.sum()), **m})
    return rows


def coco_keypoint_ap(
    coco_file: pathlib.Path, pred: Predictions, category_id: int, oks_sigma: float
) -> dict[str, float | None]:
    """COCO keypoint AP/AR with pycocotools (per-keypoint OKS sigma ``oks_sigma``), over the evaluated images."""
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    results = []
    for iid, uv, c in zip(pred.image_ids, pred.uv_pred_px, pred.confidence):
        found = np.isfinite(uv).all(-1)
        if not found.any():
            continue
        kps = np.zeros((len(uv), 3))
        kps[found, :2] = uv[found]
        kps[found, 2] = 1.0
        results.append(
            {
                "image_id": int(iid),
                "category_id": int(category_id),
                "keypoints": kps.ravel().round(3).tolist(),
                "score": float(np.mean(np.where(found, c, 0.0))),
            }
        )
    if not results:
        return {"AP": 0.0, "AP50": 0.0, "AP75": 0.0, "AR": 0.0, "note": "no detections"}
    with contextlib.redirect_stdout(io.StringIO()):
        gt = COCO(str(coco_file))
        dt = gt.loadRes(results)
        ev = COCOeval(gt, dt, "keypoints")
        ev.params.imgIds = [int(i) for i in pred.image_ids]
        ev.params.catIds = [int(category_id)]
        ev.params.kpt_oks_sigmas = oks_sigmas(pred.uv_pred_px.shape[1], oks_sigma)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    s = ev.stats
    return {"AP": float(s[0]), "AP50": float(s[1]), "AP75": float(s[2]), "AR": float(s[5]), "oks_sigma": oks_sigma}


def plot_by_distance(
    rows: list[dict[str, float]], path: pathlib.Path, pck_px: float, reference_size: tuple[int, int] = (912, 256)
) -> pathlib.Path:
    """Pixel error and detection rate against object distance (paper Fig. 3D)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mid = [(r["distance_min_m"] + r["distance_max_m"]) / 2 for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    ax.plot(mid, [r["mean_error_px"] for r in rows], "o-", label="mean error")
    ax.plot(mid, [r["median_error_px"] for r in rows], "s--", label="median error")
    ax.axhline(pck_px, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("object distance [m]")
    ax.set_ylabel(f"keypoint error [px @ {reference_size[0]}x{reference_size[1]}]")
    ax2 = ax.twinx()
    ax2.plot(mid, [r["detection_rate"] for r in rows], "^-", color="tab:green", label="detection rate")
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("detection rate")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class EvalResult:
    metrics: dict  # overall keypoint metrics + baseline + coco AP
    by_distance: list  # rows of by_distance()
    out_dir: pathlib.Path | None
    files: dict  # name -> path

    def table(self) -> str:
        """Plain-text table of the distance bins."""
        hdr = f"{'distance [m]':>13} {'images':>6} {'det.rate':>8} {'mean px':>8} {'median px':>9} {'PCK':>6}"
        lines = [hdr]
        for r in self.by_distance:
            lines.append(
                f"{r['distance_min_m']:5.1f}-{r['distance_max_m']:<5.1f}   {r['images']:6d} {r['detection_rate']:8.3f} "
                f"{r['mean_error_px']:8.2f} {r['median_error_px']:9.2f} {r['pck']:6.3f}"
            )
        return "\n".join(lines)


def evaluate(
    model: nn.Module,
    split: KeypointSplit,
    coco_file: pathlib.Path | None,
    input_size,
    crop: str,
    mean,
    std,
    stride: int,
    cfg: EvalConfig,
    out: pathlib.Path | None = None,
    overwrite: bool = False,
    device: str = "cpu",
    progress: bool = True,
) -> EvalResult:
    """All metrics of the module docstring; with ``out``: eval.json, by_distance.csv/png, predictions.json."""
    pred = predict(model, split, input_size, crop, mean, std, stride, cfg, device, progress=progress)
    metrics = keypoint_metrics(pred.uv_pred_ref, pred.uv_gt_ref, cfg.pck_px)
    metrics.update(
        {
            "images": len(split.images),
            "reference_size": list(cfg.reference_size),
            "pck_px": cfg.pck_px,
            "cmap_threshold": cfg.cmap_threshold,
            "refine": cfg.refine,
            "split": split.source,
        }
    )
    metrics["mean_keypoint_baseline"] = mean_keypoint_baseline(pred.uv_gt_ref, cfg.pck_px)
    if coco_file is not None:
        try:
            metrics["coco"] = coco_keypoint_ap(coco_file, pred, _category_id(coco_file), cfg.oks_sigma)
        except Exception as exc:  # noqa: BLE001 - a non-standard COCO file must not lose the other metrics
            metrics["coco"] = {"AP": None, "note": f"pycocotools failed: {type(exc).__name__}: {exc}"}
    rows = by_distance(pred, cfg)
    per_object = per_object_metrics(pred, split.keypoint_names, coco_file, cfg)
    if per_object:
        metrics["per_object"] = per_object
    files: dict = {}
    if out is not None:
        with atomic_output_dir(out, overwrite) as tmp:
            write_json(tmp / "eval.json", {**metrics, "by_distance": rows})
            _write_csv(tmp / "by_distance.csv", rows)
            if rows:
                plot_by_distance(rows, tmp / "error_vs_distance.png", cfg.pck_px, cfg.reference_size)
            write_json(
                tmp / "predictions.json",
                {
                    "image_ids": pred.image_ids,
                    "uv_pred_px": np.where(np.isfinite(pred.uv_pred_px), pred.uv_pred_px, None),
                    "confidence": pred.confidence.round(4),
                },
            )
            names = [p.name for p in tmp.iterdir()]
        files = {n: pathlib.Path(out) / n for n in sorted(names)}
    return EvalResult(metrics, rows, pathlib.Path(out) if out else None, files)


def subset(pred: Predictions, images: np.ndarray, channels: list[int]) -> Predictions:
    """The predictions of some images (boolean mask) and channels."""
    return Predictions(
        pred.image_ids[images],
        pred.uv_pred_px[images][:, channels],
        pred.confidence[images][:, channels],
        pred.uv_gt_px[images][:, channels],
        pred.uv_pred_ref[images][:, channels],
        pred.uv_gt_ref[images][:, channels],
        pred.distance_m[images],
    )


def per_object_metrics(
    pred: Predictions, keypoint_names, coco_file: pathlib.Path | None, cfg: EvalConfig
) -> dict[str, dict]:
    """For a network over several objects (channels ``<object>/<keypoint>``): every metric per object, on the
    images that label that object and its channels only; ``confusions`` counts the other objects' channels
    firing in those images. ``{}`` for a single-object network."""
    out: dict[str, dict] = {}
    for obj in model_objects(keypoint_names):
        ch = [i for i, n in enumerate(keypoint_names) if n.startswith(obj + OBJECT_SEPARATOR)]
        others = [i for i in range(len(keypoint_names)) if i not in ch]
        images = np.isfinite(pred.uv_gt_ref[:, ch]).all(-1).any(-1)
        if not images.any():
            continue
        sub = subset(pred, images, ch)
        m = keypoint_metrics(sub.uv_pred_ref, sub.uv_gt_ref, cfg.pck_px)
        m["images"] = int(images.sum())
        m["confusions"] = int(np.isfinite(pred.uv_pred_ref[images][:, others]).all(-1).sum())
        if coco_file is not None:
            try:  # OKS only counts labelled keypoints, so the image subset is this object's AP
                m["coco"] = coco_keypoint_ap(
                    coco_file,
                    subset(pred, images, list(range(len(keypoint_names)))),
                    _category_id(coco_file),
                    cfg.oks_sigma,
                )
            except Exception as exc:  # noqa: BLE001 - as in evaluate()
                m["coco"] = {"AP": None, "note": f"pycocotools failed: {type(exc).__name__}: {exc}"}
        m["by_distance"] = by_distance(sub, cfg)
        out[obj] = m
    return out


def _category_id(coco_file: pathlib.Path) -> int:
    doc = json.loads(pathlib.Path(coco_file).read_text())
    return int(next(c for c in doc["categories"] if c.get("keypoints"))["id"])


def _write_csv(path: pathlib.Path, rows: list[dict]) -> None:
    from softdrone_core.io import atomic_write_text

    keys = list(rows[0]) if rows else ["distance_min_m", "distance_max_m", "images"]
    lines = [",".join(keys)] + [
        ",".join(f"{r[k]:.6g}" if isinstance(r[k], float) else str(r[k]) for k in keys) for r in rows
    ]
    atomic_write_text(path, "\n".join(lines) + "\n")


def replace_eval(cfg: EvalConfig, **kw) -> EvalConfig:
    return dataclasses.replace(cfg, **{k: v for k, v in kw.items() if v is not None})
