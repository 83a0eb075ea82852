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

from softdrone_core.config import from_dict, to_dict
from softdrone_core.errors import TrainInputError
from softdrone_core.keypoint_model import check_refine

from .checkpoint import CHECKPOINT_DIR, LAST, load_checkpoint, model_from_checkpoint
from .config import TrainConfig, load_train_config
from .data import load_dataset, load_split, resolve_dataset
from .evaluate import EvalResult, evaluate
from .export import ExportOptions, export_model, metadata_from_checkpoint
from .fit import FitResult, fit
from .init_weights import explicit_model_fields
from .model import build_model, describe

__all__ = [
    "EvalResult",
    "ExportResult",
    "FitResult",
    "model_info",
    "resolve_config",
    "run_eval",
    "run_export",
    "run_fit",
]


# on --resume these may change; every other field keeps the run's saved value (a different one is refused)
RESUME_MUTABLE = ("epochs", "workers", "device", "threads", "cache_max_mb")
_OPTION_FIELDS = {
    "input_size": "model.input_size",
    "upsample_channels": "model.upsample_channels",
    "crop": "model.crop",
    "pretrained": "model.pretrained",
    "augment": "augment.enabled",
    "stdev": "targets.stdev",
}


def resolve_config(
    config_path: str | pathlib.Path | None = None, overrides: dict[str, Any] | None = None, **options: Any
) -> TrainConfig:
    """Config file (or defaults) + dotted ``overrides`` + keyword ``options`` (None = keep).

    Keyword options: epochs, batch_size, workers, seed, lr, device, threads,
    input_size (w, h), upsample_channels, crop, pretrained, augment (bool), amp, stdev (cmap sigma / map height),
    init (fine-tune from), allow_resize.
    """
    field_of = _OPTION_FIELDS
    merged = dict(overrides or {})
    for k, v in options.items():
        if v is None:
            continue
        key = field_of.get(k, k)
        merged[key] = list(v) if isinstance(v, tuple) else (str(v) if isinstance(v, pathlib.Path) else v)
    return load_train_config(config_path, merged)


def _resume_config(saved: TrainConfig, source: str, config_path, overrides: dict, options: dict) -> TrainConfig:
    """The saved config with the changes ``--resume`` allows; anything else that differs is refused, named."""
    if config_path is not None:
        raise TrainInputError(
            f"--resume continues with the run's saved config ({source}); drop --config "
            f"(or start a new run, e.g. with --init from this one)"
        )
    wanted = {
        **{k: v for k, v in (overrides or {}).items()},
        **{
            _OPTION_FIELDS.get(k, k): (list(v) if isinstance(v, tuple) else v)
            for k, v in options.items()
            if v is not None
        },
    }
    saved_d = to_dict(saved)
    changed = []
    for key, value in wanted.items():
        node = saved_d
        for part in key.split(".")[:-1]:
            node = node.get(part, {}) if isinstance(node, dict) else {}
        old = node.get(key.split(".")[-1], "<unknown>") if isinstance(node, dict) else "<unknown>"
        new = str(value) if isinstance(value, pathlib.Path) else value
        if key in RESUME_MUTABLE or new == old:
            continue
        changed.append(f"{key} {_show(new)} (run: {_show(old)})")
    if changed:
        raise TrainInputError(
            f"--resume keeps the run's saved config; these differ: {'; '.join(changed)}. "
            f"Only {', '.join(RESUME_MUTABLE)} may change (start a new run with --init "
            f"to fine-tune from it instead)"
        )
    keep = {k: wanted[k] for k in RESUME_MUTABLE if k in wanted}
    return from_dict({**saved_d, **keep}, TrainConfig, source=source) if keep else saved


def _show(v) -> str:
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return f"{v[0]}x{v[1]}"
    return str(v)


def run_fit(
    dataset_dir: str | pathlib.Path,
    out: str | pathlib.Path,
    config: TrainConfig | None = None,
    *,
    config_path: str | pathlib.Path | None = None,
    overrides: dict[str, Any] | None = None,
    epochs: int | None = None,
    input_size: tuple[int, int] | None = None,
    upsample_channels: int | None = None,
    batch_size: int | None = None,
    workers: int | None = None,
    max_minutes: float | None = None,
    seed: int | None = None,
    device: str | None = None,
    pretrained: str | pathlib.Path | None = None,
    stdev: float | None = None,
    init: str | pathlib.Path | None = None,
    allow_resize: bool | None = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
) -> FitResult:
    """Train the detector; ``resume=True`` continues ``out`` with its saved config (``epochs`` may be raised).

    ``init``: start from the weights of a run dir, a checkpoint or an exported ``model.json`` (fine-tuning;
    the network fields come from it, another keypoint set or, without ``allow_resize``, another input size
    is refused). Example (a short CPU run; trt_pose's stdev 0.025 is a 0.8-pixel gaussian on the 32-row map
    of a 128-row input, which learns slowly from scratch: 0.075 left the all-zero plateau within 4 epochs)::

        run_fit(ds, out, epochs=40, input_size=(456, 128), upsample_channels=64, batch_size=8, workers=0,
                max_minutes=20, stdev=0.075)
    """
    out = pathlib.Path(out)
    options = {
        "epochs": epochs,
        "input_size": input_size,
        "upsample_channels": upsample_channels,
        "batch_size": batch_size,
        "workers": workers,
        "seed": seed,
        "device": device,
        "pretrained": pretrained,
        "stdev": stdev,
        "init": str(init) if init is not None else None,
        "allow_resize": allow_resize,
    }
    if resume:
        last = out / CHECKPOINT_DIR / LAST
        if not last.is_file():
            raise TrainInputError(f"--resume: no checkpoint to resume from ({last} not found)")
        ckpt, _ = load_checkpoint(last)
        saved = from_dict(ckpt["config"], TrainConfig, source=str(last))
        cfg = _resume_config(saved, str(last), config_path, overrides or {}, options)
        if int(ckpt["epoch"]) >= cfg.epochs:
            raise TrainInputError(
                f"--resume: {out} already completed {ckpt['epoch']} of {cfg.epochs} epochs "
                f"(pass --epochs N with N > {ckpt['epoch']} to train on)"
            )
    elif config is not None:
        cfg = config
    else:
        cfg = resolve_config(config_path, overrides, **options)
    return fit(
        dataset_dir,
        out,
        cfg,
        resume=resume,
        overwrite=overwrite,
        max_minutes=max_minutes,
        progress=progress,
        explicit=explicit_model_fields(cfg, options) if not resume else set(),
    )


def run_eval(
    run: str | pathlib.Path,
    dataset: str | pathlib.Path,
    out: str | pathlib.Path | None = None,
    *,
    split: str = "val",
    checkpoint: str = "best",
    overwrite: bool = False,
    device: str = "cpu",
    cmap_threshold: float | None = None,
    pck_px: float | None = None,
    refine: str | None = None,
    progress: bool = True,
) -> EvalResult:
    """Evaluate ``run`` (run dir or checkpoint file) on ``dataset`` (dir: its ``split``; or a COCO file).

    ``out`` None writes nothing (metrics only); the CLI defaults to ``RUN/eval_<split>``.
    """
    if refine is not None:
        check_refine(refine, "--refine")
    ckpt, ckpt_path = load_checkpoint(run, checkpoint)
    model = model_from_checkpoint(ckpt, str(ckpt_path))
    cfg = from_dict(ckpt["config"], TrainConfig, source=str(ckpt_path))
    ev = dataclasses.replace(
        cfg.eval,
        **{
            k: v
            for k, v in {"cmap_threshold": cmap_threshold, "pck_px": pck_px, "refine": refine}.items()
            if v is not None
        },
    )
    coco_file, split_obj = _eval_split(pathlib.Path(dataset), split)
    if list(split_obj.keypoint_names) != list(ckpt["keypoint_names"]):
        raise TrainInputError(
            f"{coco_file}: keypoints {list(split_obj.keypoint_names)} differ from the model's "
            f"{ckpt['keypoint_names']} ({ckpt_path})"
        )
    return evaluate(
        model,
        split_obj,
        coco_file,
        tuple(ckpt["input_size"]),
        ckpt["crop"],
        ckpt["norm"]["mean"],
        ckpt["norm"]["std"],
        int(ckpt["stride"]),
        ev,
        pathlib.Path(out) if out else None,
        overwrite,
        device,
        progress,
    )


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
    files: dict  # format -> path
    metadata_json: pathlib.Path
    info: dict  # per format: opset, max_abs_diff_cmap (onnx), fp16 (tensorrt), ...


def run_export(
    checkpoint: str | pathlib.Path,
    out: str | pathlib.Path,
    formats=("onnx",),
    overwrite: bool = False,
    *,
    which: str = "best",
    fp16: bool = False,
    max_batch: int = 8,
    verify: bool = True,
    precision: str = "fp32",
    calibration: str | pathlib.Path | None = None,
    keep_fp32: bool = False,
) -> ExportResult:
    """Export a checkpoint (or a run dir's best) into ``out`` with ``model.json`` beside the files.

    ``precision`` fp16 | int8 writes a compact ``model.onnx`` (see :mod:`train.export`); ``calibration``
    (a COCO dataset; required for int8) calibrates and measures the accuracy cost against FP32.
    """
    ckpt, ckpt_path = load_checkpoint(checkpoint, which)
    model = model_from_checkpoint(ckpt, str(ckpt_path))
    meta = metadata_from_checkpoint(
        ckpt,
        {
            "checkpoint": str(ckpt_path),
            "epoch": int(ckpt.get("epoch", 0)),
            "val_loss": float(ckpt.get("val_loss", float("nan"))),
        },
    )
    files, meta_path, info = export_model(
        model,
        meta,
        pathlib.Path(out),
        formats,
        ExportOptions(
            fp16=fp16,
            max_batch=max_batch,
            verify=verify,
            precision=precision,
            calibration=pathlib.Path(calibration) if calibration else None,
            keep_fp32=keep_fp32,
        ),
        overwrite,
    )
    return ExportResult(pathlib.Path(out), files, meta_path, info)


def model_info(cmap_channels: int = 18, paf_channels: int = 42, upsample_channels: int = 256) -> tuple[str, int]:
    """(summary text, parameter count) of the architecture for C cmap and P paf channels."""
    from .config import ARCHITECTURE
    from .model import count_parameters

    if paf_channels < 0 or paf_channels % 2:
        raise TrainInputError(f"--paf must be an even number >= 0 (2 per skeleton link), got {paf_channels}")
    model = build_model(ARCHITECTURE, cmap_channels, paf_channels, upsample_channels)
    return describe(model, cmap_channels, paf_channels, upsample_channels), count_parameters(model)
