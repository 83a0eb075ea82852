"""Versioned training checkpoints (``softdrone.train.checkpoint/1``), written atomically.

A checkpoint holds the model, optimiser, lr scheduler and AMP scaler states,
the number of completed epochs, the resolved config, the dataset's category
(object name, keypoint names, skeleton, frame size) and the normalisation
statistics: everything export and evaluation need, so a checkpoint alone is a
complete model.
"""

from __future__ import annotations

import io
import pathlib
from typing import Any

import torch
from torch import nn

from softdrone_core.errors import TrainInputError
from softdrone_core.io import atomic_write_bytes

from .model import build_model

FORMAT = "softdrone.train.checkpoint/1"
CHECKPOINT_DIR = "checkpoints"
LAST, BEST = "last.pt", "best.pt"


def save_checkpoint(path: str | pathlib.Path, state: dict[str, Any]) -> pathlib.Path:
    """``torch.save`` to memory, then temp file + ``os.replace`` (never a half-written checkpoint)."""
    buf = io.BytesIO()
    torch.save({"format": FORMAT, **state}, buf)
    return atomic_write_bytes(path, buf.getvalue())


def resolve_checkpoint(path: str | pathlib.Path, which: str = "best") -> pathlib.Path:
    """A checkpoint file, or in a run dir ``checkpoints/best.pt`` (``which="last"``: ``last.pt``)."""
    p = pathlib.Path(path)
    if p.is_dir():
        name = {"best": BEST, "last": LAST}.get(which, which)
        for cand in (p / CHECKPOINT_DIR / name, p / name, p / CHECKPOINT_DIR / LAST):
            if cand.is_file():
                return cand
        raise TrainInputError(f"{p}: no checkpoint found (expected {CHECKPOINT_DIR}/{name}; is this a training run?)")
    if not p.is_file():
        raise TrainInputError(f"checkpoint not found: {p}")
    return p


def load_checkpoint(path: str | pathlib.Path, which: str = "best") -> tuple[dict[str, Any], pathlib.Path]:
    """Read and validate a checkpoint; another format or architecture is a clear error."""
    p = resolve_checkpoint(path, which)
    try:
        ckpt = torch.load(p, map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is bad input
        raise TrainInputError(f"{p}: not a torch checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        what = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise TrainInputError(f"{p}: not a softdrone training checkpoint (format {what!r}, expected '{FORMAT}')")
    from .model import ARCHITECTURES

    if ckpt.get("architecture") not in ARCHITECTURES:
        raise TrainInputError(
            f"{p}: checkpoint of architecture {ckpt.get('architecture')!r}; supported: {', '.join(ARCHITECTURES)}")
    return ckpt, p


def model_from_checkpoint(ckpt: dict[str, Any], source: str = "<checkpoint>") -> nn.Module:
    """Rebuild the network of a checkpoint and load its weights (mismatch -> clear error)."""
    model = build_model(ckpt["architecture"], int(ckpt["cmap_channels"]), int(ckpt["paf_channels"]),
                        int(ckpt["upsample_channels"]))
    load_weights(model, ckpt["model"], source)
    return model


def load_weights(model: nn.Module, state_dict: dict[str, torch.Tensor], source: str) -> None:
    own = model.state_dict()
    missing = sorted(set(own) - set(state_dict))
    unexpected = sorted(set(state_dict) - set(own))
    bad = [k for k in own if k in state_dict and tuple(own[k].shape) != tuple(state_dict[k].shape)]
    if missing or unexpected or bad:
        raise TrainInputError(
            f"{source}: weights do not fit the model ({len(missing)} missing e.g. {missing[:2]}, "
            f"{len(unexpected)} unexpected e.g. {unexpected[:2]}, {len(bad)} of another shape e.g. {bad[:2]})")
    model.load_state_dict(state_dict)
