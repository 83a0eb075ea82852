"""Training configuration (``train.yaml``): frozen dataclasses, unknown keys rejected.

Defaults follow the paper (912x256 input: the bottom half of a 1280x720 frame,
75 epochs) and trt_pose (``resnet18_baseline_att``, 256 upsample channels, Adam
lr 1e-3 with /10 steps, cmap stdev 0.025, threshold 0.1, refine window 5).
CPU runs lower ``model.input_size`` (e.g. [456, 128]) and
``model.upsample_channels`` (e.g. 64): plain options of the same model code.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field, fields
from typing import Any, Literal

from softdrone_core.config import from_dict, read_yaml
from softdrone_core.errors import ConfigError
from softdrone_core.keypoint_model import ARCHITECTURE


def _check_finite(obj: Any) -> None:
    """Every float field (and float in a tuple field) must be finite: a NaN lr or sigma trains nothing."""
    for f in fields(obj):
        v = getattr(obj, f.name)
        vals = v if isinstance(v, tuple) else (v,)
        for x in vals:
            if isinstance(x, float) and not math.isfinite(x):
                raise ValueError(f"{f.name} must be a finite number, got {v!r}")


@dataclass(frozen=True)
class ModelConfig:
    architecture: str = ARCHITECTURE  # paper: trt_pose resnet18_baseline_att
    upsample_channels: int = 256  # trt_pose default
    input_size: tuple[int, int] = (912, 256)  # paper: bottom half of 1280x720 resized to 912x256
    crop: Literal["bottom_half", "full"] = "bottom_half"  # paper: bottom half of the frame
    pretrained: str | None = None  # torchvision resnet18 state_dict (.pth) on disk

    def __post_init__(self) -> None:
        _check_finite(self)
        if self.upsample_channels < 1:
            raise ValueError(f"upsample_channels must be positive, got {self.upsample_channels}")
        if min(self.input_size) < 32:
            raise ValueError(f"input_size must be at least 32x32, got {list(self.input_size)}")


@dataclass(frozen=True)
class AugmentConfig:
    """The paper's augmentations: rotation, translation, scale, brightness/contrast.

    The paper names the kinds, not the magnitudes: these ranges are ours.
    """

    enabled: bool = True
    rotation_deg: float = 15.0
    translation_frac: float = 0.1  # of the input width/height
    scale_range: tuple[float, float] = (0.8, 1.2)
    brightness: float = 0.2  # +- fraction of full scale
    contrast: float = 0.2  # +- gain around 1

    def __post_init__(self) -> None:
        _check_finite(self)
        if not 0 < self.scale_range[0] <= self.scale_range[1]:
            raise ValueError(f"scale_range must be 0 < min <= max, got {list(self.scale_range)}")


@dataclass(frozen=True)
class TargetConfig:
    stdev: float = 0.025  # trt_pose: gaussian sigma = stdev x target height
    mask_unlabelled: bool = True  # mask annotations without keypoints (trt_pose)
    # cmap loss weight 1 + peak_weight * target (0: trt_pose's plain MSE). The all-zero map is a deep minimum of
    # the plain MSE when the peaks cover < 1 % of the map (a CPU run from scratch, no ImageNet backbone); a
    # foreground weight of 10 is the weighted loss map of Wang et al., "Adaptive Wing Loss", ICCV 2019
    peak_weight: float = 0.0

    def __post_init__(self) -> None:
        _check_finite(self)
        if self.stdev <= 0:
            raise ValueError(f"stdev must be positive, got {self.stdev}")
        if self.peak_weight < 0:
            raise ValueError(f"peak_weight must be >= 0, got {self.peak_weight}")


@dataclass(frozen=True)
class EvalConfig:
    cmap_threshold: float = 0.1  # trt_pose default
    refine_window: int = 5  # trt_pose default
    # sub-pixel refinement (softdrone_core.keypoint_model.parse_cmap): DARK's Taylor step on the smoothed log map
    # (Zhang et al., CVPR 2020); "centroid" is trt_pose's. Held-out median 6.7 -> 6.1 px (benchmarks/RESULTS.md)
    refine: Literal["taylor", "centroid"] = "taylor"
    pck_px: float = 5.0  # PCK threshold at the reference scale
    reference_size: tuple[int, int] = (912, 256)  # errors are reported at this network scale (paper)
    oks_sigma: float = 0.05  # COCO OKS per-keypoint sigma (pycocotools AP); COCO humans use 0.025-0.107
    distance_bins_m: tuple[float, ...] = (0.0, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0)

    def __post_init__(self) -> None:
        _check_finite(self)


@dataclass(frozen=True)
class TrainConfig:
    model: ModelConfig = field(default_factory=ModelConfig)
    augment: AugmentConfig = field(default_factory=AugmentConfig)
    targets: TargetConfig = field(default_factory=TargetConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    epochs: int = 75  # paper
    batch_size: int = 16
    lr: float = 1e-3  # trt_pose
    lr_steps: tuple[int, ...] = (50, 65)  # epochs where lr /= 10 (trt_pose schedule shape)
    lr_gamma: float = 0.1
    weight_decay: float = 0.0
    workers: int = 2
    seed: int = 0
    amp: bool = True  # CUDA only
    channels_last: bool = False  # NHWC memory format (faster on some GPUs/CPUs)
    device: Literal["auto", "cpu", "cuda"] = "auto"
    threads: int | None = None  # torch CPU threads (None: torch default)
    checkpoint_every: int = 5  # epochs; last.pt is written every epoch
    normalize: Literal["imagenet", "dataset"] = "imagenet"
    cache_max_mb: int = 2048  # keep resized images in memory below this size
    max_train_images: int | None = None
    max_val_images: int | None = None
    ddp_backend: Literal["auto", "nccl", "gloo"] = "auto"
    init: str | None = None  # fine-tune from: a run dir, checkpoint, or exported model.json
    allow_resize: bool = False  # init weights trained at another input size may be used

    def __post_init__(self) -> None:
        _check_finite(self)
        for name in ("epochs", "batch_size", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.lr <= 0:
            raise ValueError(f"lr must be positive, got {self.lr}")
        if self.lr_gamma <= 0 or self.weight_decay < 0:
            raise ValueError(
                f"lr_gamma must be positive and weight_decay >= 0, got {self.lr_gamma} and {self.weight_decay}"
            )
        if self.workers < 0:
            raise ValueError(f"workers must be >= 0, got {self.workers}")


def load_train_config(path: str | pathlib.Path | None = None, overrides: dict | None = None) -> TrainConfig:
    """The config file (or defaults) with dotted-key ``overrides``; unknown keys are an error naming the file.

    A file whose top level is not a mapping, or an override below a field that is not a
    section, is refused naming the file (or the option) before anything is merged.
    """
    source = str(path) if path is not None else "<defaults>"
    data = read_yaml(path) if path is not None else {}
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: top level: expected a mapping of TrainConfig fields, got {type(data).__name__}")
    return from_dict(merge_overrides(data, overrides or {}, source), TrainConfig, source=source)


def merge_overrides(data: dict, overrides: dict, source: str = "<config>") -> dict:
    """A copy of ``data`` with dotted-key overrides (``{"model.input_size": [456, 128]}``) applied."""
    import copy

    out = copy.deepcopy(data)
    for key, value in overrides.items():
        node, parts = out, str(key).split(".")
        for i, part in enumerate(parts[:-1]):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                where = ".".join(parts[: i + 1])
                raise ConfigError(
                    f"{source}: cannot set '{key}': '{where}' is {type(node).__name__} {node!r}, not a section"
                )
        node[parts[-1]] = value
    return out
