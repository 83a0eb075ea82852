"""CLI commands: train fit / eval / export / info (thin: parse options, call ``train.api``)."""

from __future__ import annotations

import json
import os
import pathlib
from typing import Optional

import typer
import yaml

from softdrone_core.errors import InputError

from .common import console, parse_list, parse_size, print_outputs


def _parse_sets(items: list[str] | None) -> dict:
    """``--set model.input_size=[456,128]`` -> {"model.input_size": [456, 128]} (values parsed as YAML)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise InputError(f"--set: expected KEY=VALUE (e.g. model.upsample_channels=64), got '{item}'")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = yaml.safe_load(v)
        except yaml.YAMLError:
            raise InputError(f"--set {k}: value '{v}' is not valid YAML") from None
    return out


def fit(
    dataset: pathlib.Path = typer.Argument(
        ..., help="COCO dataset dir (train.json, val.json) or one COCO keypoint file."
    ),
    out: pathlib.Path = typer.Option(..., "--out", "-o", help="Run directory (checkpoints, metrics.csv, loss.png)."),
    config: Optional[pathlib.Path] = typer.Option(None, "--config", "-c", help="train.yaml (TrainConfig fields)."),
    sets: Optional[list[str]] = typer.Option(None, "--set", help="Override a config field: KEY=VALUE (repeatable)."),
    epochs: Optional[int] = typer.Option(None, help="Epochs (paper: 75)."),
    batch_size: Optional[int] = typer.Option(None, help="Batch size per process."),
    workers: Optional[int] = typer.Option(None, help="DataLoader worker processes."),
    input_size: Optional[str] = typer.Option(None, help="Network input WxH (paper: 912x256; CPU: e.g. 456x128)."),
    upsample_channels: Optional[int] = typer.Option(None, help="Head width (paper: 256; CPU: e.g. 64)."),
    pretrained: Optional[pathlib.Path] = typer.Option(None, help="torchvision resnet18 ImageNet state_dict (.pth)."),
    stdev: Optional[float] = typer.Option(None, help="cmap sigma / map height (trt_pose 0.025; CPU runs: 0.075)."),
    device: Optional[str] = typer.Option(None, help="auto | cpu | cuda."),
    seed: Optional[int] = typer.Option(None, help="Random seed."),
    max_minutes: Optional[float] = typer.Option(None, help="Stop (after a validation and checkpoint) after this time."),
    init: Optional[pathlib.Path] = typer.Option(
        None,
        "--init",
        help="Fine-tune from earlier weights: a run dir, a checkpoint or an exported model.json (e.g. sample_data/models/medkit).",
    ),
    allow_resize: bool = typer.Option(
        False, "--allow-resize", help="With --init: allow another --input-size than the model was trained at."
    ),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in --out after its last completed epoch."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing run directory."),
) -> None:
    """Train the trt_pose-style ResNet-18 keypoint detector (multi-GPU: torchrun --nproc-per-node N -m softdrone_cli.main train fit ...).

    Example: softdrone train fit data/medkit --out runs/medkit --input-size 456x128 --upsample-channels 64 --stdev 0.075
    """
    from train.api import run_fit

    res = run_fit(
        dataset,
        out,
        config_path=config,
        overrides=_parse_sets(sets),
        epochs=epochs,
        batch_size=batch_size,
        workers=workers,
        input_size=parse_size(input_size, "--input-size") if input_size else None,
        upsample_channels=upsample_channels,
        pretrained=pretrained,
        stdev=stdev,
        device=device,
        seed=seed,
        init=init,
        allow_resize=allow_resize or None,
        max_minutes=max_minutes,
        resume=resume,
        overwrite=overwrite,
    )
    if int(os.environ.get("RANK", "0")) != 0:  # torchrun: rank 0 reports
        return
    console.print(
        f"epochs completed: {res.epochs_completed}{' (time budget reached)' if res.stopped_by_time else ''}; "
        f"val loss {res.initial_val_loss:.4g} -> best {res.best_val_loss:.4g}; "
        f"{res.train_images_per_s:.1f} train images/s"
    )
    if init is not None:
        before, after = res.initial_val_metrics, res.final_val_metrics
        console.print(
            f"fine-tuned from {init}: val median error {_px(before)} -> {_px(after)}, detection rate "
            f"{before.get('val_detection_rate', float('nan')):.2f} -> {after.get('val_detection_rate', float('nan')):.2f}"
        )
    print_outputs(
        "outputs",
        {
            "run": res.run_dir,
            "best checkpoint": res.best_checkpoint,
            "metrics": res.metrics_csv,
            "loss curve": res.loss_png or "-",
            "config": res.config_yaml,
        },
    )


def _px(m: dict) -> str:
    v = m.get("val_median_px", float("nan"))
    return f"{v:.2f} px" if v == v else "- (nothing detected)"


def evaluate(
    run: pathlib.Path = typer.Argument(..., help="Run directory (uses checkpoints/best.pt) or a checkpoint file."),
    dataset: pathlib.Path = typer.Argument(..., help="COCO dataset dir or COCO keypoint file."),
    out: Optional[pathlib.Path] = typer.Option(None, "--out", "-o", help="Output folder (default RUN/eval_<split>)."),
    split: str = typer.Option("val", help="train | val (for a dataset dir)."),
    checkpoint: str = typer.Option("best", help="best | last (in a run dir)."),
    threshold: Optional[float] = typer.Option(None, help="cmap peak threshold (default: the run's, 0.1)."),
    pck_px: Optional[float] = typer.Option(None, help="PCK threshold in pixels at 912x256 (default 5)."),
    refine: Optional[str] = typer.Option(
        None, help="Sub-pixel refinement: taylor (DARK) | centroid (trt_pose's) (default: the run's, taylor)."
    ),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output folder."),
) -> None:
    """Pixel error, detection rate, PCK (also against object distance) and COCO keypoint AP of a run.

    Example: softdrone train eval runs/medkit data/medkit
    """
    from train.api import run_eval

    if out is None:
        out = (run if run.is_dir() else run.parent) / f"eval_{split}"
    res = run_eval(
        run,
        dataset,
        out,
        split=split,
        checkpoint=checkpoint,
        overwrite=overwrite,
        cmap_threshold=threshold,
        pck_px=pck_px,
        refine=refine,
    )
    m = res.metrics
    base = m["mean_keypoint_baseline"]
    console.print(
        f"images {m['images']}, keypoints {m['keypoints_labelled']}: detection rate {m['detection_rate']:.3f}, "
        f"mean error {m['mean_error_px']:.2f} px, median {m['median_error_px']:.2f} px, "
        f"PCK@{m['pck_px']:g}px {m['pck']:.3f} (at {m['reference_size'][0]}x{m['reference_size'][1]})"
    )
    console.print(
        f"mean-keypoint baseline: median {base['median_error_px']:.2f} px; "
        f"COCO keypoint AP {json.dumps(m.get('coco', {}).get('AP'))}"
    )
    console.print(res.table(), markup=False)
    print_outputs("outputs", res.files)


def export(
    run: pathlib.Path = typer.Argument(..., help="Run directory (uses checkpoints/best.pt) or a checkpoint file."),
    formats: list[str] = typer.Option(
        ["onnx"], "--format", "-f", help="onnx | torchscript | tensorrt (repeatable or comma-separated)."
    ),
    out: Optional[pathlib.Path] = typer.Option(None, "--out", "-o", help="Export folder (default RUN/export)."),
    checkpoint: str = typer.Option("best", help="best | last (in a run dir)."),
    fp16: bool = typer.Option(False, "--fp16", help="TensorRT: build an FP16 engine."),
    max_batch: int = typer.Option(8, help="TensorRT: largest batch of the optimisation profile."),
    precision: str = typer.Option(
        "fp32", help="ONNX storage: fp32 | fp16 (FP16-stored weights) | int8 (ORT static quantisation)."
    ),
    calibration: Optional[pathlib.Path] = typer.Option(
        None, help="COCO dataset: int8 calibration (train images) and the accuracy cost vs FP32 (val images)."
    ),
    keep_fp32: bool = typer.Option(False, "--keep-fp32", help="With --precision fp16/int8: also keep model_fp32.onnx."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing export folder."),
) -> None:
    """Export the detector with its metadata (model.json) for the flight pipeline.

    Example: softdrone train export runs/medkit --format onnx --precision int8 --calibration data/medkit
    """
    from train.api import run_export

    fs = [f for item in formats for f in parse_list(item)]
    if out is None:
        out = (run if run.is_dir() else run.parent) / "export"
    res = run_export(
        run,
        out,
        formats=fs,
        overwrite=overwrite,
        which=checkpoint,
        fp16=fp16,
        max_batch=max_batch,
        precision=precision,
        calibration=calibration,
        keep_fp32=keep_fp32,
    )
    diff = res.info.get("onnx", {}).get("max_abs_diff_cmap")
    if diff is not None:
        console.print(f"ONNX Runtime vs torch: max |cmap difference| {diff:.2e}")
    comp = res.info.get("onnx", {}).get("compact")
    if comp:
        b = comp["bytes"]
        console.print(
            f"{comp['precision']}: {b['compact'] / 1e6:.1f} MB (FP32 {b['fp32'] / 1e6:.1f} MB), max |cmap "
            f"difference| vs FP32 {comp['max_abs_diff_cmap_vs_fp32']:.2e}"
        )
        acc = comp.get("accuracy")
        if acc:
            console.print(
                f"median keypoint error on {acc['images']} val images: FP32 "
                f"{acc['fp32']['median_error_px']:.2f} px, {comp['precision']} "
                f"{acc['compact']['median_error_px']:.2f} px (detection rate {acc['fp32']['detection_rate']:.2f}"
                f" -> {acc['compact']['detection_rate']:.2f})"
            )
    print_outputs("outputs", {**{f: p for f, p in res.files.items()}, "metadata": res.metadata_json})


def info(
    cmap: int = typer.Option(18, "--cmap", help="cmap channels C (keypoints)."),
    paf: int = typer.Option(42, "--paf", help="paf channels P (2 per skeleton link)."),
    upsample_channels: int = typer.Option(256, help="Head width (trt_pose: 256)."),
) -> None:
    """Print the architecture summary and the parameter count.

    Example: softdrone train info --cmap 10 --paf 18
    """
    from train.api import model_info

    text, _ = model_info(cmap, paf, upsample_channels)
    console.print(text, markup=False)


def register(app: typer.Typer) -> None:
    """Add this module's commands to the group."""
    app.command("fit")(fit)
    app.command("eval")(evaluate)
    app.command("export")(export)
    app.command("info")(info)
