"""Export a checkpoint for the flight pipeline: ONNX, TorchScript, TensorRT, plus ``model.json``.

Exporters are a registry (``EXPORTERS``); each writes one file into the export
folder and returns its name. ONNX (opset 17, dynamic batch, BatchNorm folded
into the convolutions so every weight keeps its torch name, see
:mod:`train.onnx_weights`) is checked against the torch model with ONNX Runtime
(max |cmap difference| <= 1e-4).

Compact ONNX (``precision``, for shipping small models; issue 13):

* ``fp16`` - weights stored as FP16 and cast to FP32 when the session loads
  (half the file; compute stays FP32, so latency is FP32's). Tolerance vs the
  FP32 export: max |cmap difference| <= ``FP16_CMAP_TOLERANCE``.
* ``int8`` - static INT8 quantisation with ``onnxruntime.quantization``
  (QDQ, per-channel symmetric INT8 weights, UINT8 activations calibrated by
  MinMax on up to ``CALIBRATION_IMAGES`` training images of ``--calibration``):
  a quarter of the file, and faster where ORT has INT8 kernels. Target (issue
  13): median keypoint error within 10 % of the FP32 model's.

With a dataset (``calibration``; required for int8) the accuracy cost is
measured on up to ``ACCURACY_IMAGES`` of its validation images, FP32 and
compact side by side (median keypoint error, detection rate, PCK at the 912x256
reference scale, and the median shift of the compact model's keypoints from
the FP32 ones), and recorded in ``model.json`` (``precision``, ``compact``) and
in ``compact.json`` beside it. TensorRT is
built from the ONNX file with the ``tensorrt`` module where it is importable
(Jetson, GPU machines); elsewhere it fails with what to install. The metadata
(:class:`softdrone_core.keypoint_model.ModelMetadata`) is what
:class:`~softdrone_core.keypoint_model.KeypointModel` loads.
"""

from __future__ import annotations

import pathlib
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import torch
from torch import nn

from softdrone_core.camera import PixelMap
from softdrone_core.errors import TrainError, TrainInputError
from softdrone_core.io import atomic_output_dir, write_json
from softdrone_core.keypoint_model import (
    METADATA_FILE,
    ModelMetadata,
    make_pixel_map,
    save_metadata,
)
from softdrone_core.version import softdrone_version

from .config import EvalConfig

ONNX_OPSET = 17
ONNX_TOLERANCE = 1e-4  # issue: max |cmap(onnx) - cmap(torch)| <= 1e-4
PRECISIONS = ("fp32", "fp16", "int8")
FP16_CMAP_TOLERANCE = 2e-2  # FP16 weights (11-bit mantissa) on a cmap of peak ~1: ours, measured ~1e-3
INT8_MEDIAN_TOLERANCE = 0.10  # issue 13: a compact model within 10 % of the FP32 model's median error
CALIBRATION_IMAGES = 32
ACCURACY_IMAGES = 64
FORMAT_FILES = {"onnx": "model.onnx", "torchscript": "model.ts", "tensorrt": "model.engine"}


class _Outputs(nn.Module):
    """The network with plain tuple outputs (cmap, paf), as the runtime expects."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        cmap, paf = self.model(x)
        return cmap, paf


@dataclass(frozen=True)
class ExportOptions:
    fp16: bool = False  # TensorRT only
    max_batch: int = 8  # TensorRT optimisation profile (dynamic batch 1..max_batch)
    verify: bool = True  # compare ONNX Runtime with torch
    workspace_mb: int = 1024  # TensorRT builder workspace
    precision: str = "fp32"  # ONNX storage: fp32 | fp16 (weights) | int8 (static QDQ)
    calibration: pathlib.Path | None = None  # COCO dataset: int8 calibration (train) and accuracy (val) images
    keep_fp32: bool = False  # with a compact precision, also keep model_fp32.onnx


def export_onnx(model: nn.Module, example: torch.Tensor, path: pathlib.Path, opts: ExportOptions) -> dict:
    """ONNX, opset 17, dynamic batch, BatchNorm folded; verified against torch with ONNX Runtime."""
    from .onnx_weights import fold_batchnorm

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript-based exporter is deprecated but needs no onnxscript
        torch.onnx.export(
            _Outputs(fold_batchnorm(model)).eval(),
            (example,),
            str(path),
            input_names=["input"],
            output_names=["cmap", "paf"],
            dynamic_axes={"input": {0: "batch"}, "cmap": {0: "batch"}, "paf": {0: "batch"}},
            opset_version=ONNX_OPSET,
            do_constant_folding=True,
            dynamo=False,
        )
    info: dict = {"opset": ONNX_OPSET}
    if opts.verify:
        info["max_abs_diff_cmap"] = verify_onnx(model, path, example)
    return info


def verify_onnx(model: nn.Module, path: pathlib.Path, example: torch.Tensor) -> float:
    """max |cmap| difference between ONNX Runtime and torch on ``example`` (batch 2 checks the dynamic axis)."""
    import onnxruntime as ort

    x = torch.cat([example, example.flip(-1)], 0)
    with torch.no_grad():
        ref = model(x)[0].numpy()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(["cmap"], {"input": x.numpy()})[0]
    diff = float(np.max(np.abs(got - ref)))
    if not diff <= ONNX_TOLERANCE:
        raise TrainError(f"ONNX export differs from torch: max |cmap difference| {diff:.3g} > {ONNX_TOLERANCE}")
    return diff


def export_torchscript(model: nn.Module, example: torch.Tensor, path: pathlib.Path, opts: ExportOptions) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(_Outputs(model).eval(), example, check_trace=False)
        traced.save(str(path))
    return {}


def tensorrt_available() -> bool:
    try:
        import tensorrt  # noqa: F401
    except ImportError:
        return False
    return True


TENSORRT_HINT = (
    "TensorRT export needs the 'tensorrt' Python module and an NVIDIA GPU: on a Jetson it comes with "
    "JetPack; on a CUDA machine 'pip install tensorrt' (TensorRT >= 8.6). Export --format onnx here and "
    "build the engine on the target, e.g. trtexec --onnx=model.onnx --saveEngine=model.engine --fp16"
)


def export_tensorrt(
    model: nn.Module,
    example: torch.Tensor,
    path: pathlib.Path,
    opts: ExportOptions,
    onnx_path: pathlib.Path | None = None,
) -> dict:
    """Build a serialized engine from the ONNX file (dynamic batch profile 1..max_batch, optional FP16)."""
    import tensorrt as trt

    if onnx_path is None or not onnx_path.is_file():
        onnx_path = path.with_suffix(".onnx")
        export_onnx(model, example, onnx_path, ExportOptions(verify=False))
    logger = trt.Logger(trt.Logger.WARNING)
    builder = trt.Builder(logger)
    flags = 0
    if hasattr(trt.NetworkDefinitionCreationFlag, "EXPLICIT_BATCH"):  # implicit in TensorRT >= 10
        flags = 1 << int(trt.NetworkDefinitionCreationFlag.EXPLICIT_BATCH)
    network = builder.create_network(flags)
    parser = trt.OnnxParser(network, logger)
    if not parser.parse(onnx_path.read_bytes()):
        errs = "; ".join(str(parser.get_error(i)) for i in range(parser.num_errors))
        raise TrainError(f"TensorRT could not parse {onnx_path}: {errs}")
    config = builder.create_builder_config()
    config.set_memory_pool_limit(trt.MemoryPoolType.WORKSPACE, opts.workspace_mb << 20)
    if opts.fp16:
        if not builder.platform_has_fast_fp16:
            raise TrainError("--fp16: this GPU has no fast FP16 support")
        config.set_flag(trt.BuilderFlag.FP16)
    _, c, h, w = example.shape
    profile = builder.create_optimization_profile()
    profile.set_shape("input", (1, c, h, w), (1, c, h, w), (opts.max_batch, c, h, w))
    config.add_optimization_profile(profile)
    engine = builder.build_serialized_network(network, config)
    if engine is None:
        raise TrainError("TensorRT engine build failed (see the TensorRT log above)")
    path.write_bytes(bytes(engine))
    return {"fp16": opts.fp16, "max_batch": opts.max_batch, "tensorrt": trt.__version__}


EXPORTERS: dict[str, Callable[..., dict]] = {
    "onnx": export_onnx,
    "torchscript": export_torchscript,
    "tensorrt": export_tensorrt,
}


def check_formats(formats) -> tuple[str, ...]:
    fs = tuple(dict.fromkeys(str(f).lower() for f in formats))
    unknown = [f for f in fs if f not in EXPORTERS]
    if unknown or not fs:
        raise TrainInputError(f"unknown export format(s) {unknown or '(none)'}; known: {', '.join(EXPORTERS)}")
    if "tensorrt" in fs and not tensorrt_available():
        raise TrainInputError(TENSORRT_HINT)
    return fs


def metadata_from_checkpoint(ckpt: dict, source: dict) -> ModelMetadata:
    """The ``model.json`` contents for a checkpoint (normalisation, crop, thresholds, names)."""
    cfg = ckpt["config"]
    input_size = (int(ckpt["input_size"][0]), int(ckpt["input_size"][1]))
    src = tuple(int(v) for v in ckpt.get("src_size", input_size))
    pm: PixelMap = make_pixel_map(ckpt["crop"], src, input_size)
    ev = cfg.get("eval", {})
    return ModelMetadata(
        object=str(ckpt.get("object", "object")),
        keypoint_names=tuple(ckpt["keypoint_names"]),
        skeleton=tuple((int(a), int(b)) for a, b in ckpt["skeleton"]),
        input_size=input_size,
        pixel_map=pm,
        crop=ckpt["crop"],
        mean=tuple(ckpt["norm"]["mean"]),
        std=tuple(ckpt["norm"]["std"]),
        stride=int(ckpt["stride"]),
        cmap_threshold=float(ev.get("cmap_threshold", 0.1)),
        refine_window=int(ev.get("refine_window", 5)),
        refine=str(ev.get("refine", EvalConfig.refine)),
        upsample_channels=int(ckpt["upsample_channels"]),
        source={"softdrone_version": softdrone_version(), **source},
    )


def export_model(
    model: nn.Module, meta: ModelMetadata, out: pathlib.Path, formats, opts: ExportOptions, overwrite: bool = False
) -> tuple[dict[str, pathlib.Path], pathlib.Path, dict]:
    """Write the formats and ``model.json`` into ``out`` (atomically); (files, metadata path, per-format info)."""
    fs = check_formats(formats)
    if opts.precision not in PRECISIONS:
        raise TrainInputError(f"unknown precision '{opts.precision}'; known: {', '.join(PRECISIONS)}")
    if opts.precision != "fp32" and "onnx" not in fs:
        raise TrainInputError(f"--precision {opts.precision} is an ONNX storage: add --format onnx")
    if opts.precision == "int8" and opts.calibration is None:
        raise TrainInputError(
            "--precision int8 needs --calibration DATASET (a COCO dataset of the object: "
            "its training images calibrate, its validation images measure the accuracy cost)"
        )
    splits = None
    if opts.calibration is not None:  # bad data fails before anything is written
        from .data import load_dataset

        splits = load_dataset(opts.calibration)
        if tuple(splits[0].keypoint_names) != tuple(meta.keypoint_names):
            raise TrainInputError(
                f"--calibration {opts.calibration}: keypoints {list(splits[0].keypoint_names)} "
                f"differ from the model's {list(meta.keypoint_names)}"
            )
    model = model.eval().cpu()
    w, h = meta.input_size
    example = torch.from_numpy(np.random.default_rng(0).standard_normal((1, 3, h, w)).astype(np.float32))
    info: dict = {}
    extra_files: dict[str, str] = {}
    with atomic_output_dir(out, overwrite) as tmp:
        for f in ("onnx", "torchscript", "tensorrt"):
            if f not in fs:
                continue
            target = tmp / FORMAT_FILES[f]
            if f == "tensorrt":
                info[f] = export_tensorrt(model, example, target, opts, tmp / FORMAT_FILES["onnx"])
            elif f == "onnx" and opts.precision != "fp32":
                fp32 = tmp / "model_fp32.onnx"
                info[f] = {
                    **EXPORTERS[f](model, example, fp32, opts),
                    "compact": _compact(fp32, target, meta, opts, splits, example),
                }
                meta = replace(meta, precision=opts.precision, compact=info[f]["compact"])
                write_json(tmp / "compact.json", info[f]["compact"])
                if opts.keep_fp32:
                    extra_files["onnx_fp32"] = fp32.name
                else:
                    fp32.unlink()
            else:
                info[f] = EXPORTERS[f](model, example, target, opts)
        meta = meta.with_files(**{f: FORMAT_FILES[f] for f in fs}, **extra_files)
        save_metadata(tmp / METADATA_FILE, meta)
    files = {f: out / FORMAT_FILES[f] for f in fs}
    return files, out / METADATA_FILE, info


def _compact(
    fp32: pathlib.Path, dst: pathlib.Path, meta: ModelMetadata, opts: ExportOptions, splits, example: torch.Tensor
) -> dict:
    """Write the compact ONNX ``dst`` from ``fp32``; what it is and what it costs (for model.json)."""
    from .compact import (
        accuracy_cost,
        fp16_storage,
        max_cmap_difference,
        network_inputs,
        quantize_int8,
    )

    rec: dict = {"precision": opts.precision, "source_precision": "fp32"}
    if opts.precision == "fp16":
        fp16_storage(fp32, dst)
        rec["method"] = "FP16-stored weights, cast to FP32 at load (compute in FP32)"
    else:
        calib = network_inputs(splits[0], meta, CALIBRATION_IMAGES)
        quantize_int8(fp32, dst, calib)
        rec["method"] = (
            "onnxruntime.quantization.quantize_static: QDQ, per-channel INT8 weights, UINT8 "
            "activations, MinMax calibration"
        )
        rec["calibration"] = {"dataset": str(opts.calibration), "split": splits[0].source, "images": len(calib)}
    x = torch.cat([example, example.flip(-1)], 0).numpy()
    rec["max_abs_diff_cmap_vs_fp32"] = max_cmap_difference(fp32, dst, x)
    rec["bytes"] = {"fp32": fp32.stat().st_size, "compact": dst.stat().st_size}
    if opts.precision == "fp16" and not rec["max_abs_diff_cmap_vs_fp32"] <= FP16_CMAP_TOLERANCE:
        raise TrainError(
            f"FP16 export differs from FP32: max |cmap difference| {rec['max_abs_diff_cmap_vs_fp32']:.3g} "
            f"> {FP16_CMAP_TOLERANCE}"
        )
    if splits is not None:
        acc = accuracy_cost(fp32, dst, meta, splits[1], ACCURACY_IMAGES)
        rel = acc["median_error_rel"]
        acc["target"] = f"compact median error within {100 * INT8_MEDIAN_TOLERANCE:.0f} % of FP32's (issue 13)"
        acc["within_target"] = None if rel is None else bool(rel <= INT8_MEDIAN_TOLERANCE)
        rec["accuracy"] = acc
    else:
        rec["accuracy"] = None
        rec["note"] = "no --calibration dataset: accuracy cost not measured (only the cmap difference)"
    return rec
