"""Stage functions of ``softdrone train`` (what the CLI and the demo call).

* :func:`run_fit` - train a run dir from a COCO dataset (config file + overrides).
* :func:`run_eval` - metrics of a run (or checkpoint) on a dataset split.
* :func:`run_export` - ONNX / TorchScript / TensorRT + ``model.json``.
* :func:`model_info` - architecture summary and parameter count.
"""

from __future__ import annotations

import dataclasses
import pathlib
from dataclasses import dataclass
from typing import Any

from softdrone_core.config import from_dict
from softdrone_core.errors import TrainInputError

from .checkpoint import CHECKPOINT_DIR, LAST, load_checkpoint, model_from_checkpoint
from .config import TrainConfig, load_train_config
from .data import load_dataset, load_split, resolve_dataset
from .evaluate import EvalResult, evaluate
from .export import ExportOptions, export_model, metadata_from_checkpoint
from .fit import FitResult, fit
from .model import build_model, describe

__all__ = ["FitResult", "EvalResult", "ExportResult", "run_fit", "run_eval", "run_export", "model_info", "resolve_config"]


def resolve_config(config_path: str | pathlib.Path | None = None, overrides: dict[str, Any] | None = None,
                   **options: Any) -> TrainConfig:
    """Config file (or defaults) + dotted ``overrides`` + keyword ``options`` (None = keep).

    Keyword options: epochs, batch_size, workers, seed, lr, device, threads,
    input_size (w, h), upsample_channels, crop, pretrained, augment (bool), amp, stdev (cmap sigma / map height).
    """
    field_of = {"input_size": "model.input_size", "upsample_channels": "model.upsample_channels",
                "crop": "model.crop", "pretrained": "model.pretrained", "augment": "augment.enabled",
                "stdev": "targets.stdev"}
    merged = dict(overrides or {})
    for k, v in options.items():
        if v is None:
            continue
        key = field_of.get(k, k)
        merged[key] = list(v) if isinstance(v, tuple) else (str(v) if isinstance(v, pathlib.Path) else v)
    return load_train_config(config_path, merged)


def run_fit(dataset_dir: str | pathlib.Path, out: str | pathlib.Path, config: TrainConfig | None = None, *,
            config_path: str | pathlib.Path | None = None, overrides: dict[str, Any] | None = None,
            epochs: int | None = None, input_size: tuple[int, int] | None = None, upsample_channels: int | None = None,
            batch_size: int | None = None, workers: int | None = None, max_minutes: float | None = None,
            seed: int | None = None, device: str | None = None, pretrained: str | pathlib.Path | None = None,
            stdev: float | None = None, resume: bool = False, overwrite: bool = False,
            progress: bool = True) -> FitResult:
    """Train the detector; ``resume=True`` continues ``out`` with its saved config (``epochs`` may be raised).

    Example (a short CPU run; trt_pose's stdev 0.025 is a 0.8-pixel gaussian on the 32-row map of a
    128-row input, which learns slowly from scratch: 0.075 left the all-zero plateau within 4 epochs)::

        run_fit(ds, out, epochs=40, input_size=(456, 128), upsample_channels=64, batch_size=8, workers=0,
                max_minutes=20, stdev=0.075)
    """
    out = pathlib.Path(out)
    if resume:
        last = out / CHECKPOINT_DIR / LAST
        if not last.is_file():
            raise TrainInputError(f"--resume: no checkpoint to resume from ({last} not found)")
        ckpt, _ = load_checkpoint(last)
        cfg = from_dict(ckpt["config"], TrainConfig, source=str(last))
        if epochs is not None:
            cfg = dataclasses.replace(cfg, epochs=epochs)
        if workers is not None:
            cfg = dataclasses.replace(cfg, workers=workers)
        if int(ckpt["epoch"]) >= cfg.epochs:
            raise TrainInputError(f"--resume: {out} already completed {ckpt['epoch']} of {cfg.epochs} epochs "
                                  f"(pass --epochs N with N > {ckpt['epoch']} to train on)")
    elif config is not None:
        cfg = config
    else:
        cfg = resolve_config(config_path, overrides, epochs=epochs, input_size=input_size,
                             upsample_channels=upsample_channels, batch_size=batch_size, workers=workers, seed=seed,
                             device=device, pretrained=pretrained, stdev=stdev)
    return fit(dataset_dir, out, cfg, resume=resume, overwrite=overwrite, max_minutes=max_minutes, progress=progress)


def run_eval(run: str | pathlib.Path, dataset: str | pathlib.Path, out: str | pathlib.Path | None = None, *,
             split: str = "val", checkpoint: str = "best", overwrite: bool = False, device: str = "cpu",
             cmap_threshold: float | None = None, pck_px: float | None = None, progress: bool = True) -> EvalResult:
    """Evaluate ``run`` (run dir or checkpoint file) on ``dataset`` (dir: its ``split``; or a COCO file).

    ``out`` None writes nothing (metrics only); the CLI defaults to ``RUN/eval_<split>``.
    """
    ckpt, ckpt_path = load_checkpoint(run, checkpoint)
    model = model_from_checkpoint(ckpt, str(ckpt_path))
    cfg = from_dict(ckpt["config"], TrainConfig, source=str(ckpt_path))
    ev = dataclasses.replace(cfg.eval, **{k: v for k, v in {"cmap_threshold": cmap_threshold, "pck_px": pck_px}.items()
                                          if v is not None})
    coco_file, split_obj = _eval_split(pathlib.Path(dataset), split)
    if list(split_obj.keypoint_names) != list(ckpt["keypoint_names"]):
        raise TrainInputError(f"{coco_file}: keypoints {list(split_obj.keypoint_names)} differ from the model's "
                              f"{ckpt['keypoint_names']} ({ckpt_path})")
    return evaluate(model, split_obj, coco_file, tuple(ckpt["input_size"]), ckpt["crop"], ckpt["norm"]["mean"],
                    ckpt["norm"]["std"], int(ckpt["stride"]), ev, pathlib.Path(out) if out else None, overwrite,
                    device, progress)


def _eval_split(dataset: pathlib.Path, split: str):
    if split not in ("train", "val"):
        raise TrainInputError(f"unknown split '{split}'; known: train, val")
    if dataset.is_file():
        return dataset, load_split(dataset)
    train_file, val_file = resolve_dataset(dataset)
    if split == "val" and val_file is None:
        _, val = load_dataset(dataset)  # the held-out share of the train file
        return train_file, val
    f = train_file if split == "train" else val_file
    return f, load_split(f)


@dataclass(frozen=True)
class ExportResult:
    out_dir: pathlib.Path
    files: dict                 # format -> path
    metadata_json: pathlib.Path
    info: dict                  # per format: opset, max_abs_diff_cmap (onnx), fp16 (tensorrt), ...


def run_export(checkpoint: str | pathlib.Path, out: str | pathlib.Path, formats=("onnx",), overwrite: bool = False,
               *, which: str = "best", fp16: bool = False, max_batch: int = 8, verify: bool = True) -> ExportResult:
    """Export a checkpoint (or a run dir's best) into ``out`` with ``model.json`` beside the files."""
    ckpt, ckpt_path = load_checkpoint(checkpoint, which)
    model = model_from_checkpoint(ckpt, str(ckpt_path))
    meta = metadata_from_checkpoint(ckpt, {"checkpoint": str(ckpt_path), "epoch": int(ckpt.get("epoch", 0)),
                                           "val_loss": float(ckpt.get("val_loss", float("nan")))})
    files, meta_path, info = export_model(model, meta, pathlib.Path(out), formats,
                                          ExportOptions(fp16=fp16, max_batch=max_batch, verify=verify), overwrite)
    return ExportResult(pathlib.Path(out), files, meta_path, info)


def model_info(cmap_channels: int = 18, paf_channels: int = 42, upsample_channels: int = 256) -> tuple[str, int]:
    """(summary text, parameter count) of the architecture for C cmap and P paf channels."""
    from .config import ARCHITECTURE
    from .model import count_parameters

    if paf_channels < 0 or paf_channels % 2:
        raise TrainInputError(f"--paf must be an even number >= 0 (2 per skeleton link), got {paf_channels}")
    model = build_model(ARCHITECTURE, cmap_channels, paf_channels, upsample_channels)
    return describe(model, cmap_channels, paf_channels, upsample_channels), count_parameters(model)
