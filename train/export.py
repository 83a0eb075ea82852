"""Export a checkpoint for the flight pipeline: ONNX, TorchScript, TensorRT, plus ``model.json``.

Exporters are a registry (``EXPORTERS``); each writes one file into the export
folder and returns its name. ONNX (opset 17, dynamic batch) is checked against
the torch model with ONNX Runtime (max |cmap difference| <= 1e-4). TensorRT is
built from the ONNX file with the ``tensorrt`` module where it is importable
(Jetson, GPU machines); elsewhere it fails with what to install. The metadata
(:class:`softdrone_core.keypoint_model.ModelMetadata`) is what
:class:`~softdrone_core.keypoint_model.KeypointModel` loads.
"""

from __future__ import annotations

import pathlib
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
from torch import nn

from softdrone_core.camera import PixelMap
from softdrone_core.errors import TrainError, TrainInputError
from softdrone_core.io import atomic_output_dir
from softdrone_core.keypoint_model import METADATA_FILE, ModelMetadata, make_pixel_map, save_metadata
from softdrone_core.version import softdrone_version

ONNX_OPSET = 17
ONNX_TOLERANCE = 1e-4   # issue: max |cmap(onnx) - cmap(torch)| <= 1e-4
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
    fp16: bool = False             # TensorRT only
    max_batch: int = 8             # TensorRT optimisation profile (dynamic batch 1..max_batch)
    verify: bool = True            # compare ONNX Runtime with torch
    workspace_mb: int = 1024       # TensorRT builder workspace


def export_onnx(model: nn.Module, example: torch.Tensor, path: pathlib.Path, opts: ExportOptions) -> dict:
    """ONNX, opset 17, dynamic batch; verified against torch with ONNX Runtime."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript-based exporter is deprecated but needs no onnxscript
        torch.onnx.export(_Outputs(model).eval(), (example,), str(path), input_names=["input"], output_names=["cmap", "paf"],
                          dynamic_axes={"input": {0: "batch"}, "cmap": {0: "batch"}, "paf": {0: "batch"}},
                          opset_version=ONNX_OPSET, do_constant_folding=True, dynamo=False)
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


TENSORRT_HINT = ("TensorRT export needs the 'tensorrt' Python module and an NVIDIA GPU: on a Jetson it comes with "
                 "JetPack; on a CUDA machine 'pip install tensorrt' (TensorRT >= 8.6). Export --format onnx here and "
                 "build the engine on the target, e.g. trtexec --onnx=model.onnx --saveEngine=model.engine --fp16")


def export_tensorrt(model: nn.Module, example: torch.Tensor, path: pathlib.Path, opts: ExportOptions,
                    onnx_path: pathlib.Path | None = None) -> dict:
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


EXPORTERS: dict[str, Callable[..., dict]] = {"onnx": export_onnx, "torchscript": export_torchscript,
                                             "tensorrt": export_tensorrt}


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
        object=str(ckpt.get("object", "object")), keypoint_names=tuple(ckpt["keypoint_names"]),
        skeleton=tuple((int(a), int(b)) for a, b in ckpt["skeleton"]), input_size=input_size, pixel_map=pm,
        crop=ckpt["crop"], mean=tuple(ckpt["norm"]["mean"]), std=tuple(ckpt["norm"]["std"]),
        stride=int(ckpt["stride"]), cmap_threshold=float(ev.get("cmap_threshold", 0.1)),
        refine_window=int(ev.get("refine_window", 5)), upsample_channels=int(ckpt["upsample_channels"]),
        source={"softdrone_version": softdrone_version(), **source},
    )


def export_model(model: nn.Module, meta: ModelMetadata, out: pathlib.Path, formats, opts: ExportOptions,
                 overwrite: bool = False) -> tuple[dict[str, pathlib.Path], pathlib.Path, dict]:
    """Write the formats and ``model.json`` into ``out`` (atomically); (files, metadata path, per-format info)."""
    fs = check_formats(formats)
    model = model.eval().cpu()
    w, h = meta.input_size
    example = torch.from_numpy(np.random.default_rng(0).standard_normal((1, 3, h, w)).astype(np.float32))
    info: dict = {}
    with atomic_output_dir(out, overwrite) as tmp:
        for f in ("onnx", "torchscript", "tensorrt"):
            if f not in fs:
                continue
            target = tmp / FORMAT_FILES[f]
            if f == "tensorrt":
                info[f] = export_tensorrt(model, example, target, opts, tmp / FORMAT_FILES["onnx"])
            else:
                info[f] = EXPORTERS[f](model, example, target, opts)
        meta = meta.with_files(**{f: FORMAT_FILES[f] for f in fs})
        save_metadata(tmp / METADATA_FILE, meta)
    files = {f: out / FORMAT_FILES[f] for f in fs}
    return files, out / METADATA_FILE, info
