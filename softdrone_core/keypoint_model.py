"""Keypoint-model metadata (schema ``softdrone.model/1``) and the inference runtime.

``softdrone train export`` writes the network (``model.onnx``, ``model.ts``
TorchScript, ``model.engine`` TensorRT) and beside it ``model.json``; the
flight stage reads only these files, through :class:`KeypointModel`, and never
imports the ``train`` package. This module needs numpy + cv2 and, depending
on the backend, onnxruntime or torch.

``model.json`` fields::

    schema            "softdrone.model/1"
    architecture      "resnet18_baseline_att" (trt_pose)
    object            object name (e.g. "medkit"; "medkit+box+bottle" for one network over several)
    keypoint_names    [C names], the cmap channel order ("<object>/<keypoint>" for a network
                      over several objects: see object_channels)
    skeleton          [[a, b], ...] 0-based links; the paf has 2 channels per link
    input_size        [W, H] of the network input (e.g. [912, 256])
    crop              "bottom_half" | "full": rule for images of another size
    pixel_map         PixelMap.to_dict(): crop + resize from the ORIGINAL camera
                      frame (src_size) to the network input (dst_size)
    mean, std         per-channel RGB normalisation of the [0, 1] image
    stride            4: network input pixels per cmap pixel
    cmap_threshold    0.1: minimum peak value of a detection (trt_pose default)
    refine_window     5: side of the sub-pixel refinement window (cmap pixels)
    refine            "taylor" | "centroid": the sub-pixel refinement (parse_cmap); a
                      model.json without it was evaluated with "centroid" and keeps it
    upsample_channels head width (256 in the paper configuration)
    cmap_channels, paf_channels
    files             {"onnx": "model.onnx", "torchscript": "model.ts",
                       "tensorrt": "model.engine"} (only the ones exported),
                      relative to the JSON's folder
    onnx_input, onnx_outputs  tensor names ("input"; "cmap", "paf")
    source            {"run": ..., "checkpoint": ..., "epoch": ...} (provenance)
    precision         "fp32" | "fp16" (FP16-stored weights) | "int8" (QDQ) of model.onnx
    compact           for a compact model: method, calibration, and the measured
                      accuracy cost against the FP32 export (train.export)

Pixel conventions are those of :mod:`softdrone_core.camera` (0-based, (0, 0) at
the centre of the top-left pixel). A cmap pixel ``(j, i)`` covers network input
pixels ``stride*j .. stride*j + stride - 1``; its centre is at input pixel
``(j + 0.5) * stride - 0.5`` (trt_pose's normalised ``(j + 0.5) / W`` convention).
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np

from .camera import PixelMap
from .errors import InputError
from .io import read_json, write_json

SCHEMA = "softdrone.model/1"
ARCHITECTURE = "resnet18_baseline_att"
IMAGENET_MEAN = (0.485, 0.456, 0.406)  # trt_pose / torchvision ImageNet statistics
IMAGENET_STD = (0.229, 0.224, 0.225)
CROPS = ("bottom_half", "full")
METADATA_FILE = "model.json"
OBJECT_SEPARATOR = "/"  # a network over several objects names its channels "<object>/<keypoint>"


def object_channels(model_names, object_name: str, object_keypoints) -> tuple[list[int], list[str]]:
    """The cmap channel of each of the object's keypoints, in the object's order, and the ones missing.

    A channel named ``<object>/<keypoint>`` (a network over several objects, :mod:`annotate.merge`)
    is preferred to a bare ``<keypoint>`` (a single-object network); ``missing`` lists the object's
    keypoints that have neither (``channels`` then omits them).
    """
    index = {n: i for i, n in enumerate(model_names)}
    channels, missing = [], []
    for k in object_keypoints:
        i = index.get(f"{object_name}{OBJECT_SEPARATOR}{k}", index.get(k))
        if i is None:
            missing.append(k)
        else:
            channels.append(i)
    return channels, missing


def model_objects(model_names) -> list[str]:
    """The objects a network over several objects covers, in channel order (``[]`` for a single-object one)."""
    out: list[str] = []
    for n in model_names:
        if OBJECT_SEPARATOR in n and (o := n.split(OBJECT_SEPARATOR, 1)[0]) not in out:
            out.append(o)
    return out


def make_pixel_map(crop: str, src_size: tuple[int, int], input_size: tuple[int, int]) -> PixelMap:
    """The crop rule (``bottom_half`` as the paper, or ``full``) for an image of ``src_size``."""
    w, h = int(src_size[0]), int(src_size[1])
    dst = (int(input_size[0]), int(input_size[1]))
    if crop == "bottom_half":
        return PixelMap.bottom_half(w, h, dst)
    if crop == "full":
        return PixelMap((w, h), (0, 0, w, h), dst)
    raise InputError(f"unknown crop '{crop}'; known: {', '.join(CROPS)}")


@dataclass(frozen=True)
class ModelMetadata:
    """The contents of ``model.json`` (see the module docstring)."""

    object: str
    keypoint_names: tuple[str, ...]
    skeleton: tuple[tuple[int, int], ...]
    input_size: tuple[int, int]
    pixel_map: PixelMap
    crop: str = "bottom_half"
    mean: tuple[float, float, float] = IMAGENET_MEAN
    std: tuple[float, float, float] = IMAGENET_STD
    stride: int = 4
    cmap_threshold: float = 0.1  # trt_pose default
    refine_window: int = 5  # trt_pose default
    refine: str = "centroid"  # the refinement its stated errors were measured with (older files: trt_pose's)
    upsample_channels: int = 256
    files: dict[str, str] = field(default_factory=dict)
    architecture: str = ARCHITECTURE
    onnx_input: str = "input"
    onnx_outputs: tuple[str, str] = ("cmap", "paf")
    source: dict[str, Any] = field(default_factory=dict)
    precision: str = "fp32"
    compact: dict[str, Any] = field(default_factory=dict)
    schema: str = SCHEMA

    @property
    def cmap_channels(self) -> int:
        return len(self.keypoint_names)

    @property
    def paf_channels(self) -> int:
        return 2 * len(self.skeleton)

    def to_dict(self) -> dict:
        return {
            "schema": self.schema,
            "architecture": self.architecture,
            "object": self.object,
            "keypoint_names": list(self.keypoint_names),
            "skeleton": [list(s) for s in self.skeleton],
            "input_size": list(self.input_size),
            "crop": self.crop,
            "pixel_map": self.pixel_map.to_dict(),
            "mean": list(self.mean),
            "std": list(self.std),
            "stride": self.stride,
            "cmap_threshold": self.cmap_threshold,
            "refine_window": self.refine_window,
            "refine": self.refine,
            "upsample_channels": self.upsample_channels,
            "cmap_channels": self.cmap_channels,
            "paf_channels": self.paf_channels,
            "files": dict(self.files),
            "onnx_input": self.onnx_input,
            "onnx_outputs": list(self.onnx_outputs),
            "source": dict(self.source),
            "precision": self.precision,
            "compact": dict(self.compact),
        }

    @staticmethod
    def from_dict(d: dict, source: str = "<model.json>") -> ModelMetadata:
        if d.get("schema") != SCHEMA:
            raise InputError(f"{source}: expected schema '{SCHEMA}', got {d.get('schema')!r}")
        if d.get("architecture") != ARCHITECTURE:
            raise InputError(f"{source}: unsupported architecture {d.get('architecture')!r}; expected '{ARCHITECTURE}'")
        try:
            return ModelMetadata(
                object=str(d["object"]),
                keypoint_names=tuple(d["keypoint_names"]),
                skeleton=tuple((int(a), int(b)) for a, b in d["skeleton"]),
                input_size=(int(d["input_size"][0]), int(d["input_size"][1])),
                pixel_map=PixelMap.from_dict(d["pixel_map"]),
                crop=str(d.get("crop", "bottom_half")),
                mean=tuple(float(x) for x in d["mean"]),  # type: ignore[arg-type]
                std=tuple(float(x) for x in d["std"]),  # type: ignore[arg-type]
                stride=int(d["stride"]),
                cmap_threshold=float(d["cmap_threshold"]),
                refine_window=int(d["refine_window"]),
                refine=check_refine(str(d.get("refine", "centroid")), f"{source}: refine"),
                upsample_channels=int(d.get("upsample_channels", 256)),
                files={str(k): str(v) for k, v in d.get("files", {}).items()},
                onnx_input=str(d.get("onnx_input", "input")),
                onnx_outputs=tuple(d.get("onnx_outputs", ("cmap", "paf"))),
                source=dict(d.get("source", {})),
                precision=str(d.get("precision", "fp32")),
                compact=dict(d.get("compact") or {}),
            )
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise InputError(f"{source}: bad model metadata: {type(exc).__name__}: {exc}") from None

    def with_files(self, **files: str) -> ModelMetadata:
        return replace(self, files={**self.files, **files})

    def pixel_map_for(self, width: int, height: int) -> PixelMap:
        """The stored pixel map, or the crop rule applied to an image of another size."""
        if tuple(self.pixel_map.src_size) == (width, height):
            return self.pixel_map
        return make_pixel_map(self.crop, (width, height), self.input_size)


def save_metadata(path: str | pathlib.Path, meta: ModelMetadata) -> pathlib.Path:
    return write_json(path, meta.to_dict())


def load_metadata(path: str | pathlib.Path) -> tuple[ModelMetadata, pathlib.Path]:
    """Read ``model.json`` (or a run dir holding one); returns (metadata, path of the JSON)."""
    p = resolve_metadata_path(path)
    return ModelMetadata.from_dict(read_json(p, InputError, "model metadata"), str(p)), p


def resolve_metadata_path(path: str | pathlib.Path) -> pathlib.Path:
    p = pathlib.Path(path)
    if p.is_dir():  # an export dir, or a run dir with the default export/ inside
        p = (
            p / METADATA_FILE
            if (p / METADATA_FILE).is_file() or not (p / "export" / METADATA_FILE).is_file()
            else p / "export" / METADATA_FILE
        )
    if not p.is_file():
        raise InputError(
            f"{p}: model metadata not found (export the run first: softdrone train export RUN --format onnx)"
        )
    return p


# ---------------------------------------------------------------------------
def normalize_image(rgb_net: np.ndarray, mean, std) -> np.ndarray:
    """uint8 HxWx3 RGB (network size) -> float32 (3, H, W), ``(x / 255 - mean) / std``."""
    x = rgb_net.astype(np.float32) * (1.0 / 255.0)
    y: np.ndarray = (x - np.asarray(mean, dtype=np.float32)) / np.asarray(std, dtype=np.float32)
    return np.ascontiguousarray(y.transpose(2, 0, 1))


REFINES = ("taylor", "centroid")


def check_refine(name: str, where: str = "refine") -> str:
    if name not in REFINES:
        raise InputError(f"{where}: unknown sub-pixel refinement {name!r}; known: {', '.join(REFINES)}")
    return name


def _centroid(w: np.ndarray, i0: int, j0: int) -> tuple[float, float] | None:
    """Centroid (j, i) of the non-negative window ``w`` whose top-left cell is (i0, j0); None if it is all zero."""
    w = np.clip(w, 0.0, None).astype(float)
    tot = w.sum()
    if tot <= 0:
        return None
    j = float((w.sum(axis=0) * np.arange(j0, j0 + w.shape[1])).sum() / tot)
    i = float((w.sum(axis=1) * np.arange(i0, i0 + w.shape[0])).sum() / tot)
    return j, i


def _taylor_offset(c: np.ndarray, i: int, j: int, window: int) -> tuple[float, float] | None:
    """DARK's sub-pixel offset (dj, di) of the maximum at (i, j) of one channel ``c`` (H, W): the map smoothed
    with a ``window`` x ``window`` Gaussian (so that the network's ripples do not pick the step), then a
    Newton step on its logarithm, -H^-1 g, with central differences at the maximum (Zhang et al., "Distribution-
    Aware Coordinate Representation for Human Pose Estimation", CVPR 2020). Exact for a Gaussian peak, which is
    what the network is trained to draw (:func:`train.targets.generate_cmap`). Where the smoothing would reach
    past the map's edge (its reflection there would pull the peak towards the edge: 0.85 cell for a peak 1.15
    cells in) the step is taken on the map itself. None where it does not apply: the maximum on the map's
    border, a Hessian that is not negative definite, or a step beyond one cell."""
    H, W = c.shape
    if not (1 <= i < H - 1 and 1 <= j < W - 1):
        return None
    h = max(int(window) // 2, 1)
    r = h + 1  # the blurred 3x3 neighbourhood depends on this patch
    if r <= i < H - r and r <= j < W - r:
        k = 2 * h + 1
        patch = np.asarray(cv2.GaussianBlur(c[i - r : i + r + 1, j - r : j + r + 1].astype(np.float32), (k, k), 0))
        a = b = r
    else:
        patch, a, b = c[i - 1 : i + 2, j - 1 : j + 2], 1, 1
    L = np.log(np.clip(patch, 1e-10, None).astype(float))
    dx = 0.5 * (L[a, b + 1] - L[a, b - 1])
    dy = 0.5 * (L[a + 1, b] - L[a - 1, b])
    dxx = L[a, b + 1] - 2.0 * L[a, b] + L[a, b - 1]
    dyy = L[a + 1, b] - 2.0 * L[a, b] + L[a - 1, b]
    dxy = 0.25 * (L[a + 1, b + 1] - L[a + 1, b - 1] - L[a - 1, b + 1] + L[a - 1, b - 1])
    det = dxx * dyy - dxy * dxy
    if not (dxx < 0 and det > 1e-12):
        return None
    oj = -(dyy * dx - dxy * dy) / det
    oi = -(dxx * dy - dxy * dx) / det
    if not (abs(oj) <= 1.0 and abs(oi) <= 1.0 and np.isfinite(oj) and np.isfinite(oi)):
        return None
    return float(oj), float(oi)


def parse_cmap(
    cmap: np.ndarray,
    threshold: float = 0.1,
    window: int = 5,
    stride: int = 4,
    input_size: tuple[int, int] | None = None,
    refine: str = "centroid",
) -> tuple[np.ndarray, np.ndarray]:
    """Best peak per channel, refined to sub-pixel; (uv_net (C, 2) NaN when missing, confidence (C,)).

    As trt_pose: the channel maximum must exceed ``threshold``. ``refine`` "centroid" (trt_pose's) takes the
    centroid of the (non-negative) cmap values in a ``window`` x ``window`` neighbourhood (truncated at the
    border, not reflected); it is pulled towards the maximum's cell centre when the peak is wider than the
    window (the shipped detector's: a fifth of the way out on the held-out set), so "taylor" (DARK,
    :func:`_taylor_offset`) takes the peak of the smoothed log map instead, falling back to the centroid where
    that does not apply. Held-out median at 912x256 with the shipped detector: 6.7 px centroid, 6.1 taylor
    (benchmarks/RESULTS.md). Coordinates are network-input pixels (``stride`` input pixels per cmap pixel).
    The confidence is the peak value (also for channels below the threshold); a missing keypoint is NaN,
    never a fake (0, 0). With ``input_size`` (W, H), a peak outside the network input (the map overhangs it
    when W or H is not a multiple of 32, e.g. 912) is missing too.
    """
    check_refine(refine)
    c = np.asarray(cmap, dtype=np.float32)
    if c.ndim != 3:
        raise ValueError(f"cmap must be (C, H, W), got shape {c.shape}")
    C, H, W = c.shape
    flat = c.reshape(C, -1)
    idx = np.argmax(flat, axis=1)
    conf = flat[np.arange(C), idx].astype(float)
    uv = np.full((C, 2), np.nan)
    r = max(int(window) // 2, 0)
    for k in np.nonzero(conf > threshold)[0]:
        i, j = divmod(int(idx[k]), W)
        off = _taylor_offset(c[k], i, j, window) if refine == "taylor" else None
        if off is not None:
            jj, ii = j + off[0], i + off[1]
        else:
            i0, i1, j0, j1 = max(i - r, 0), min(i + r + 1, H), max(j - r, 0), min(j + r + 1, W)
            jj, ii = _centroid(c[k, i0:i1, j0:j1], i0, j0) or (float(j), float(i))
        uv[k] = ((jj + 0.5) * stride - 0.5, (ii + 0.5) * stride - 0.5)
    if input_size is not None:
        w_in, h_in = input_size
        outside = ~((uv[:, 0] <= w_in - 0.5) & (uv[:, 1] <= h_in - 0.5))  # NaN compares False: stays missing
        uv[outside] = np.nan
    return uv, conf


MAX_ASPECT_CHANGE = 0.05  # ours: the detector sees the object's shape as in training within 5 %
MAX_UPSAMPLE = 1.5  # ours: a crop enlarged more than 1.5x (e.g. 424x240 for 912x256) is a camera that cannot
# supply the input; the sim's 424x240 render feeds a 456x128 model at 1.08x


def check_frame_size(meta: ModelMetadata, width: int, height: int) -> PixelMap:
    """See :meth:`KeypointModel.check_frame_size`.

    The camera the model was exported for always fits. Another camera must give a crop of the training
    crop's aspect (the network learnt the object's shape as that crop, resized, showed it) and must not need
    enlarging by more than ``MAX_UPSAMPLE`` (or than the training frames were).
    """
    if tuple(meta.pixel_map.src_size) == (int(width), int(height)):
        return meta.pixel_map
    if int(width) < 1 or int(height) < 2:
        raise InputError(f"camera frame {width}x{height} is empty")
    pm = make_pixel_map(meta.crop, (int(width), int(height)), meta.input_size)
    cw, ch = pm.crop_xywh[2], pm.crop_xywh[3]
    tw, th = meta.pixel_map.crop_xywh[2], meta.pixel_map.crop_xywh[3]
    iw, ih = meta.input_size
    what = f"the {width}x{height} camera gives a {cw}x{ch} {meta.crop.replace('_', ' ')} crop"
    up, up_train = max(iw / cw, ih / ch), max(iw / tw, ih / th)
    if up > max(MAX_UPSAMPLE, up_train * 1.01):
        raise InputError(
            f"model '{meta.object}' needs a {iw}x{ih} network input; {what}, which would be enlarged "
            f"{up:.2f}x (at most {max(MAX_UPSAMPLE, up_train):.2f}x): use a camera of at least "
            f"{int(np.ceil(iw / MAX_UPSAMPLE))}x{int(np.ceil(ih / MAX_UPSAMPLE)) * (2 if meta.crop == 'bottom_half' else 1)}, "
            f"or a model trained at a lower input size"
        )
    if abs(np.log((cw / ch) / (tw / th))) > np.log1p(MAX_ASPECT_CHANGE):
        raise InputError(
            f"model '{meta.object}' was trained on {tw}x{th} crops (aspect {tw / th:.2f}); {what} "
            f"(aspect {cw / ch:.2f}), which it would see squashed (train or export the model for this "
            f"camera)"
        )
    return pm


# ---------------------------------------------------------------------------
BACKENDS = ("onnxruntime", "torch", "tensorrt")


def _onnx_runner(
    path: pathlib.Path, meta: ModelMetadata, threads: int | None
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    try:
        import onnxruntime as ort
    except ImportError:
        raise InputError("backend 'onnxruntime' needs the onnxruntime package (pip install onnxruntime)") from None
    opts = ort.SessionOptions()
    if threads:
        opts.intra_op_num_threads = int(threads)
    providers = [p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in ort.get_available_providers()]
    try:
        sess = ort.InferenceSession(str(path), sess_options=opts, providers=providers)
    except Exception as exc:  # noqa: BLE001 - corrupt, truncated or foreign files are bad input
        raise InputError(f"{path}: not a loadable ONNX model ({_first_line(exc)})") from None
    names = list(meta.onnx_outputs)
    _check_onnx_signature(path, sess, meta)

    def run(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cmap, paf = sess.run(names, {meta.onnx_input: x})
        return cmap, paf

    return run


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0][:200]}" if text else type(exc).__name__


def _check_onnx_signature(path: pathlib.Path, sess, meta: ModelMetadata) -> None:
    """The ONNX file's tensor names and fixed sizes agree with model.json (another model's file is refused)."""
    ins = {i.name: i.shape for i in sess.get_inputs()}
    outs = {o.name: o.shape for o in sess.get_outputs()}
    if meta.onnx_input not in ins or any(n not in outs for n in meta.onnx_outputs):
        raise InputError(
            f"{path}: tensors {list(ins)} -> {list(outs)} are not model.json's "
            f"{meta.onnx_input} -> {list(meta.onnx_outputs)}"
        )
    shape = ins[meta.onnx_input]
    w, h = meta.input_size
    if len(shape) != 4 or any(isinstance(a, int) and a != b for a, b in zip(shape[1:], (3, h, w))):
        raise InputError(f"{path}: the network takes input {shape}, model.json says [N, 3, {h}, {w}]")
    c = outs[meta.onnx_outputs[0]]
    if len(c) == 4 and isinstance(c[1], int) and c[1] != meta.cmap_channels:
        raise InputError(
            f"{path}: the network has {c[1]} keypoint channels, model.json names "
            f"{meta.cmap_channels} ({', '.join(meta.keypoint_names)})"
        )


def _torch_runner(
    path: pathlib.Path, meta: ModelMetadata, threads: int | None
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    import torch

    if threads:
        torch.set_num_threads(int(threads))
    dev = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        module = torch.jit.load(str(path), map_location=dev).eval()
    except Exception as exc:  # noqa: BLE001 - corrupt, truncated or foreign files are bad input
        raise InputError(f"{path}: not a loadable TorchScript model ({_first_line(exc)})") from None

    def run(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with torch.inference_mode():
            cmap, paf = module(torch.from_numpy(x).to(dev))
        return cmap.float().cpu().numpy(), paf.float().cpu().numpy()

    return run


def _tensorrt_runner(
    path: pathlib.Path, meta: ModelMetadata, threads: int | None
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """A serialized TensorRT (>= 10) engine, buffers as torch CUDA tensors (Jetson / GPU machines)."""
    try:
        import tensorrt as trt
        import torch
    except ImportError:
        raise InputError(
            "backend 'tensorrt' needs the tensorrt and torch (CUDA) packages (JetPack on a Jetson)"
        ) from None
    if not torch.cuda.is_available():
        raise InputError("backend 'tensorrt' needs a CUDA GPU")
    logger = trt.Logger(trt.Logger.WARNING)
    engine = trt.Runtime(logger).deserialize_cuda_engine(path.read_bytes())
    if engine is None:
        raise InputError(f"{path}: not a TensorRT engine for this TensorRT version / GPU (rebuild it on the target)")
    ctx = engine.create_execution_context()
    stream = torch.cuda.Stream()
    dtypes = {trt.float32: torch.float32, trt.float16: torch.float16}

    def run(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xin = torch.from_numpy(x).cuda()
        ctx.set_input_shape(meta.onnx_input, tuple(xin.shape))
        ctx.set_tensor_address(meta.onnx_input, xin.data_ptr())
        outs = []
        for name in meta.onnx_outputs:
            t = torch.empty(
                tuple(ctx.get_tensor_shape(name)), dtype=dtypes[engine.get_tensor_dtype(name)], device="cuda"
            )
            ctx.set_tensor_address(name, t.data_ptr())
            outs.append(t)
        ctx.execute_async_v3(stream.cuda_stream)
        stream.synchronize()
        return outs[0].float().cpu().numpy(), outs[1].float().cpu().numpy()

    return run


_RUNNERS = {
    "onnxruntime": ("onnx", _onnx_runner),
    "torch": ("torchscript", _torch_runner),
    "tensorrt": ("tensorrt", _tensorrt_runner),
}


class KeypointModel:
    """An exported detector: ``KeypointModel.load(run_dir).detect(rgb) -> (uv_px, confidence)``."""

    def __init__(
        self, meta: ModelMetadata, runner: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], backend: str
    ):
        self.meta = meta
        self.backend = backend
        self._run = runner

    @staticmethod
    def load(path: str | pathlib.Path, backend: str = "onnxruntime", threads: int | None = None) -> KeypointModel:
        """Load from ``model.json`` or an export dir; ``backend``: onnxruntime (model.onnx), torch (TorchScript)
        or tensorrt (model.engine, on a GPU / Jetson with the tensorrt module)."""
        if backend not in _RUNNERS:
            raise InputError(f"unknown keypoint-model backend '{backend}'; known: {', '.join(BACKENDS)}")
        meta, json_path = load_metadata(path)
        kind, make = _RUNNERS[backend]
        rel = meta.files.get(kind)
        if rel and not (json_path.parent / rel).is_file():
            raise InputError(
                f"{json_path}: its {kind} weights {json_path.parent / rel} are missing "
                f"(copy the whole export folder, or export again: softdrone train export RUN)"
            )
        if not rel:
            raise InputError(
                f"{json_path}: no {kind} file for backend '{backend}' (have: {', '.join(meta.files) or 'none'}); "
                f"run: softdrone train export RUN --format {'onnx' if kind == 'onnx' else kind}"
            )
        return KeypointModel(meta, make(json_path.parent / rel, meta, threads), backend)

    @property
    def keypoint_names(self) -> tuple[str, ...]:
        return self.meta.keypoint_names

    def check_frame_size(self, width: int, height: int) -> PixelMap:
        """The pixel map for a camera of ``width`` x ``height``, or a clear error if that camera cannot supply
        the network's input: its crop would have to be upsampled, or squashed by more than 5 % in aspect."""
        return check_frame_size(self.meta, width, height)

    def preprocess(self, rgb: np.ndarray) -> tuple[np.ndarray, PixelMap]:
        """Full camera frame (uint8 HxWx3 RGB) -> network tensor (3, h, w) float32 and its pixel map."""
        img = np.asarray(rgb)
        if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
            raise InputError(f"detect expects a uint8 HxWx3 RGB image, got {img.dtype} {img.shape}")
        pm = self.meta.pixel_map_for(img.shape[1], img.shape[0])
        return normalize_image(pm.apply_image(img, cv2.INTER_AREA), self.meta.mean, self.meta.std), pm

    def infer(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw network outputs for a batch (N, 3, h, w) float32 -> (cmap (N, C, h/4, w/4), paf)."""
        return self._run(np.ascontiguousarray(x, dtype=np.float32))

    def detect(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Keypoints in ORIGINAL image pixels (K, 2), NaN where missing, and confidence (K,)."""
        x, pm = self.preprocess(rgb)
        cmap, _ = self.infer(x[None])
        uv_net, conf = parse_cmap(
            cmap[0],
            self.meta.cmap_threshold,
            self.meta.refine_window,
            self.meta.stride,
            self.meta.input_size,
            self.meta.refine,
        )
        return pm.inverse(uv_net), conf
