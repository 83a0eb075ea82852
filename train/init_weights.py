"""``train fit --init MODEL_OR_RUN``: the weights a fine-tuning run starts from, and what they must match.

The source may be a run dir (its ``checkpoints/best.pt``), a checkpoint file, or
an exported model (``model.json`` or its folder, e.g. a shipped model under
``sample_data/models/``; its weights are read back from ``model.onnx``, see
:mod:`train.onnx_weights`). This is trt_pose's transfer-learning path: the
network, its keypoint set and its normalisation come from the source; the
optimiser, the schedule and the epoch count start afresh.

Refused, with what differs: another architecture or head width, another keypoint
set or skeleton (names listed), and another input size unless ``allow_resize``
(the network is fully convolutional, so the weights load at any size, but the
object's apparent scale changes).
"""

from __future__ import annotations

import dataclasses
import pathlib
from dataclasses import dataclass

import torch

from softdrone_core.errors import InputError, TrainInputError

from .checkpoint import header, load_checkpoint
from .config import ModelConfig, TrainConfig
from .model import build_model


@dataclass(frozen=True)
class InitWeights:
    """Weights and the facts about them that a run must agree with."""

    source: str  # the file the weights came from
    kind: str  # "checkpoint" | "export"
    state_dict: dict
    architecture: str
    keypoint_names: tuple[str, ...]
    skeleton: tuple[tuple[int, int], ...]
    input_size: tuple[int, int]
    upsample_channels: int
    crop: str
    norm_mean: tuple[float, ...]
    norm_std: tuple[float, ...]


def _is_export(p: pathlib.Path) -> bool:
    return p.suffix == ".json" or (p.is_dir() and (p / "model.json").is_file() and not (p / "checkpoints").is_dir())


def load_init(path: str | pathlib.Path) -> InitWeights:
    """Read the weights of a run dir, checkpoint file or exported model (clear error for anything else)."""
    p = pathlib.Path(path)
    if not p.exists():
        raise TrainInputError(f"--init: {p} not found (a run dir, a checkpoint .pt, or an exported model.json)")
    if _is_export(p):
        return _from_export(p)
    ckpt, cp = load_checkpoint(p, "best")
    h = header(ckpt, str(cp))
    return InitWeights(
        str(cp),
        "checkpoint",
        dict(ckpt["model"]),
        h.architecture,
        h.keypoint_names,
        h.skeleton,
        h.input_size,
        h.upsample_channels,
        h.crop,
        h.norm_mean,
        h.norm_std,
    )


def _from_export(p: pathlib.Path) -> InitWeights:
    from softdrone_core.keypoint_model import load_metadata

    from .onnx_weights import state_dict_from_onnx

    try:
        meta, json_path = load_metadata(p)
    except InputError as exc:
        raise TrainInputError(f"--init: {exc}") from None
    rel = meta.files.get("onnx")
    onnx_path = json_path.parent / rel if rel else None
    if onnx_path is None or not onnx_path.is_file():
        raise TrainInputError(
            f"--init: {json_path} has no model.onnx beside it to read the weights from "
            f"(files: {', '.join(meta.files) or 'none'})"
        )
    model = build_model(meta.architecture, meta.cmap_channels, meta.paf_channels, meta.upsample_channels)
    sd = state_dict_from_onnx(model, onnx_path)
    return InitWeights(
        str(onnx_path),
        "export",
        sd,
        meta.architecture,
        meta.keypoint_names,
        meta.skeleton,
        meta.input_size,
        meta.upsample_channels,
        meta.crop,
        tuple(meta.mean),
        tuple(meta.std),
    )


def narrow_to_object(init: InitWeights, object_name: str, keypoint_names, skeleton) -> InitWeights:
    """A network over several objects (channels ``<object>/<keypoint>``, :mod:`annotate.merge`) narrowed to
    one object's keypoints and links, in the dataset's order: the rows of the 1x1 output convolutions are
    selected, everything else is kept. ``init`` itself when it already has the dataset's keypoints, or when
    it does not cover them all (:func:`reconcile` then names what differs)."""
    from softdrone_core.keypoint_model import object_channels

    names, links = tuple(keypoint_names), [tuple(s) for s in skeleton]
    if tuple(init.keypoint_names) == names:
        return init
    channels, missing = object_channels(init.keypoint_names, object_name, names)
    if missing:
        return init
    init_links = [tuple(s) for s in init.skeleton]
    try:
        link_rows = [init_links.index((channels[a], channels[b])) for a, b in links]
    except ValueError:
        return init  # a link the model does not have: reconcile refuses the other skeleton
    sd = dict(init.state_dict)
    for key in [k for k in sd if ".cmap_conv." in k]:
        sd[key] = sd[key][channels].clone()
    paf_rows = [r for j in link_rows for r in (2 * j, 2 * j + 1)]
    for key in [k for k in sd if ".paf_conv." in k]:
        sd[key] = sd[key][paf_rows].clone()
    if not links:  # a skeleton-free object: no paf branch
        sd = {k: v for k, v in sd.items() if ".paf_" not in k}
    return dataclasses.replace(
        init,
        source=f"{init.source} (channels of {object_name})",
        state_dict=sd,
        keypoint_names=names,
        skeleton=tuple(tuple(s) for s in links),
    )


def reconcile(cfg: TrainConfig, init: InitWeights, keypoint_names, skeleton, explicit: set[str]) -> TrainConfig:
    """``cfg`` with the init's network fields, or a clear error where they disagree.

    ``explicit``: the model fields the user set (option, ``--set`` or config file); the others are
    taken from the init source (its head width, crop and input size).
    """
    src = f"--init {init.source}"
    if cfg.model.pretrained:
        raise TrainInputError(
            f"{src}: --pretrained (ImageNet backbone) and --init both give the starting weights; pass one"
        )
    names, links = tuple(keypoint_names), tuple(tuple(s) for s in skeleton)
    if tuple(init.keypoint_names) != names:
        missing = [n for n in names if n not in init.keypoint_names]
        extra = [n for n in init.keypoint_names if n not in names]
        what = (
            (f"the dataset's keypoints {', '.join(missing)} are not in the model" if missing else "")
            + ("; " if missing and extra else "")
            + (f"the model's keypoints {', '.join(extra)} are not in the dataset" if extra else "")
        )
        raise TrainInputError(
            f"{src}: another keypoint set ({what or 'same names in another order'}); "
            f"model: {list(init.keypoint_names)}, dataset: {list(names)}"
        )
    if tuple(tuple(s) for s in init.skeleton) != links:
        raise TrainInputError(
            f"{src}: another skeleton (model {[list(s) for s in init.skeleton]}, dataset {[list(s) for s in links]})"
        )
    m = cfg.model
    if m.architecture != init.architecture:
        raise TrainInputError(f"{src}: architecture {init.architecture!r}, the run asks {m.architecture!r}")
    if "upsample_channels" in explicit and m.upsample_channels != init.upsample_channels:
        raise TrainInputError(
            f"{src}: head width upsample_channels {init.upsample_channels}, the run asks "
            f"{m.upsample_channels} (leave it out to take the model's)"
        )
    size = tuple(m.input_size) if "input_size" in explicit else tuple(init.input_size)
    if size != tuple(init.input_size) and not cfg.allow_resize:
        raise TrainInputError(
            f"{src}: trained at input size {init.input_size[0]}x{init.input_size[1]}, the run asks "
            f"{size[0]}x{size[1]} (pass --allow-resize to fine-tune at the new size)"
        )
    crop = m.crop if "crop" in explicit else init.crop
    if crop != init.crop:
        raise TrainInputError(f"{src}: crop {init.crop!r}, the run asks {crop!r}")
    return dataclasses.replace(
        cfg,
        model=dataclasses.replace(m, upsample_channels=init.upsample_channels, input_size=size, crop=crop),
        init=init.source,
    )


def explicit_model_fields(cfg: TrainConfig, options: dict) -> set[str]:
    """Model fields the user set: given as an option, or different from the default (config file / --set)."""
    default = ModelConfig()
    out = {k for k in ("input_size", "upsample_channels", "crop") if options.get(k) is not None}
    out |= {f.name for f in dataclasses.fields(ModelConfig) if getattr(cfg.model, f.name) != getattr(default, f.name)}
    return out


def load_into(model: torch.nn.Module, init: InitWeights) -> None:
    from .checkpoint import load_weights

    load_weights(model, init.state_dict, f"--init {init.source}")
