"""The training loop: one process, or many under ``torchrun`` (DistributedDataParallel).

As trt_pose: Adam (lr 1e-3), MultiStepLR (/10 steps), loss = masked MSE of the
cmap + masked MSE of the paf. Seeded; AMP on CUDA; ``DistributedSampler`` for
the train split (also with one process, so a resumed run sees the same order);
validation loss summed over all ranks; only rank 0 logs and writes the run dir::

    RUN/config.yaml       the resolved TrainConfig
    RUN/metrics.csv       epoch, lr, train_loss, val_loss, seconds, images_per_s (epoch 0: before training)
    RUN/loss.png          the loss curves
    RUN/checkpoints/      last.pt (every epoch, with optimizer state for --resume), best.pt (lowest val loss)
                          and epoch_NNN.pt (every N epochs): weights only

``--resume`` restarts after the last completed epoch (at most one epoch lost).
A time budget (``max_minutes``) ends training early, after a validation and a
checkpoint, with the same decision on every rank.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
import os
import pathlib
import shutil
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from softdrone_core.config import dump_config, to_dict
from softdrone_core.errors import OutputExistsError, TrainError, TrainInputError
from softdrone_core.io import atomic_write_text
from softdrone_core.keypoint_model import IMAGENET_MEAN, IMAGENET_STD, parse_cmap
from softdrone_core.progress import ProgressBar
from softdrone_core.version import softdrone_version

from .checkpoint import (
    BEST,
    CHECKPOINT_DIR,
    LAST,
    CheckpointHeader,
    load_checkpoint,
    load_weights,
    save_checkpoint,
)
from .config import TrainConfig
from .data import (
    EpochSampler,
    KeypointDataset,
    KeypointSplit,
    dataset_statistics,
    load_dataset,
)
from .model import STRIDE, build_model, load_pretrained
from .targets import masked_mse

log = logging.getLogger("softdrone.train")
METRIC_FIELDS = (
    "epoch",
    "lr",
    "train_loss",
    "val_loss",
    "val_detection_rate",
    "val_median_px",
    "val_pck",
    "seconds",
    "images_per_s",
)


@dataclass(frozen=True)
class FitResult:
    """What a training run produced (paths in the run dir) and its honest figures."""

    run_dir: pathlib.Path
    best_checkpoint: pathlib.Path
    last_checkpoint: pathlib.Path
    metrics_csv: pathlib.Path
    loss_png: pathlib.Path | None
    config_yaml: pathlib.Path
    epochs_completed: int
    initial_val_loss: float
    best_val_loss: float
    final_val_loss: float
    stopped_by_time: bool
    train_images_per_s: float
    seconds: float
    final_val_metrics: dict  # val_detection_rate, val_median_px, val_pck of the last epoch (912x256 scale)
    initial_val_metrics: dict = dataclasses.field(default_factory=dict)  # the same before training (epoch 0)


# ---------------------------------------------------------------------------
@dataclass
class _Dist:
    world: int = 1
    rank: int = 0
    local_rank: int = 0
    owns_group: bool = False

    @property
    def main(self) -> bool:
        return self.rank == 0


def _init_distributed(cfg: TrainConfig) -> _Dist:
    """From torchrun's environment (WORLD_SIZE, RANK, LOCAL_RANK); one process otherwise."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return _Dist()
    import torch.distributed as dist

    d = _Dist(world, int(os.environ.get("RANK", "0")), int(os.environ.get("LOCAL_RANK", "0")))
    if not dist.is_initialized():
        backend = cfg.ddp_backend
        if backend == "auto":
            backend = "nccl" if torch.cuda.is_available() and cfg.device != "cpu" else "gloo"
        dist.init_process_group(backend)
        d.owns_group = True
    return d


def _device(cfg: TrainConfig, d: _Dist) -> torch.device:
    if cfg.device == "cuda" and not torch.cuda.is_available():
        raise TrainInputError("device 'cuda' requested but torch sees no CUDA GPU (use device: auto or cpu)")
    if cfg.device != "cpu" and torch.cuda.is_available():
        torch.cuda.set_device(d.local_rank)
        return torch.device("cuda", d.local_rank)
    return torch.device("cpu")


def _all_reduce(values: list[float], d: _Dist, device: torch.device) -> list[float]:
    if d.world <= 1:
        return values
    import torch.distributed as dist

    t = torch.tensor(values, dtype=torch.float64, device=device)
    dist.all_reduce(t)
    return t.tolist()


def _barrier(d: _Dist) -> None:
    if d.world > 1:
        import torch.distributed as dist

        dist.barrier()


# ---------------------------------------------------------------------------
def prepare_run_dir(out: pathlib.Path, resume: bool, overwrite: bool) -> None:
    """Refuse an existing run without ``overwrite``/``resume``; ``overwrite`` starts it afresh."""
    if resume:
        if not (out / CHECKPOINT_DIR / LAST).is_file():
            raise TrainInputError(f"--resume: no checkpoint to resume from ({out / CHECKPOINT_DIR / LAST} not found)")
        return
    if out.exists():
        if not overwrite:
            raise OutputExistsError(f"output exists: {out} (pass --overwrite to replace it, or --resume to continue)")
        shutil.rmtree(out) if out.is_dir() else out.unlink()
    (out / CHECKPOINT_DIR).mkdir(parents=True, exist_ok=True)


def _read_metrics(path: pathlib.Path, upto_epoch: int) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    with path.open() as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh) if int(float(r["epoch"])) <= upto_epoch]


def _write_metrics(path: pathlib.Path, rows: list[dict[str, Any]]) -> None:
    lines = [",".join(METRIC_FIELDS)]
    for r in rows:
        lines.append(
            ",".join(f"{r.get(k, float('nan')):.6g}" if k != "epoch" else str(int(r[k])) for k in METRIC_FIELDS)
        )
    atomic_write_text(path, "\n".join(lines) + "\n")


def plot_losses(rows: list[dict[str, Any]], path: pathlib.Path) -> pathlib.Path | None:
    """loss.png: train and validation loss per epoch (log scale)."""
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ep = [r["epoch"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    tr = [(e, r["train_loss"]) for e, r in zip(ep, rows) if np.isfinite(r["train_loss"])]
    if tr:
        ax.plot(*zip(*tr), "o-", label="train")
    ax.plot(ep, [r["val_loss"] for r in rows], "s-", label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("masked MSE (cmap + paf)")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)
    return path


# ---------------------------------------------------------------------------
def make_datasets(
    train: KeypointSplit,
    val: KeypointSplit,
    cfg: TrainConfig,
    norm: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
):
    """(train dataset (augmented), val dataset, (mean, std)) for ``cfg``."""
    if cfg.max_train_images:
        train = dataclasses.replace(train, images=train.images[: cfg.max_train_images])
    if cfg.max_val_images:
        val = dataclasses.replace(val, images=val.images[: cfg.max_val_images])
    kw = dict(
        input_size=cfg.model.input_size,
        crop=cfg.model.crop,
        stride=STRIDE,
        stdev=cfg.targets.stdev,
        cache_max_mb=cfg.cache_max_mb,
        mask_unlabelled=cfg.targets.mask_unlabelled,
    )
    mean, std = norm if norm is not None else (IMAGENET_MEAN, IMAGENET_STD)
    train_ds = KeypointDataset(train, mean=mean, std=std, augment=cfg.augment, seed=cfg.seed, **kw)
    if norm is None and cfg.normalize == "dataset":
        mean, std = dataset_statistics(train_ds)
        train_ds.mean, train_ds.std = mean, std
    val_ds = KeypointDataset(val, mean=mean, std=std, augment=None, seed=cfg.seed, **kw)
    return train_ds, val_ds, (tuple(mean), tuple(std))


def _loader(ds: KeypointDataset, cfg: TrainConfig, d: _Dist, shuffle: bool, device: torch.device):
    from torch.utils.data import DataLoader, DistributedSampler

    sampler = EpochSampler(
        DistributedSampler(ds, num_replicas=d.world, rank=d.rank, shuffle=shuffle, seed=cfg.seed, drop_last=False),
        len(ds),
    )
    # persistent workers keep their image cache between epochs; the epoch travels in the index
    return DataLoader(
        ds,
        batch_size=cfg.batch_size,
        sampler=sampler,
        num_workers=cfg.workers,
        pin_memory=device.type == "cuda",
        persistent_workers=cfg.workers > 0,
        drop_last=False,
    ), sampler


def _loss(model: nn.Module, batch, device: torch.device, amp: bool, channels_last: bool, peak_weight: float = 0.0):
    """(loss, batch size, predicted cmap). ``peak_weight``: the cmap term's foreground weight (TargetConfig)."""
    x, cmap_t, paf_t, mask = (b.to(device, non_blocking=True) for b in batch[:4])
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    with torch.autocast(device_type=device.type, dtype=torch.float16, enabled=amp):
        cmap, paf = model(x)
    cmap_mask = mask * (1.0 + peak_weight * cmap_t) if peak_weight else mask
    loss = masked_mse(cmap.float(), cmap_t, cmap_mask) + masked_mse(paf.float(), paf_t, mask)  # trt_pose
    return loss, int(x.shape[0]), cmap


def _validate(
    model: nn.Module, loader, ds: KeypointDataset, cfg: TrainConfig, d: _Dist, device: torch.device, amp: bool
) -> dict[str, float]:
    """Validation loss and keypoint metrics (as ``train eval``, at the reference scale, on network pixels)."""
    ev = cfg.eval
    scale = np.array(ev.reference_size, float) / np.array(ds.input_size, float)  # same crop: only the scale differs
    model.eval()
    tot, n, n_gt, n_hit, n_pck = 0.0, 0, 0, 0, 0
    errors: list[float] = []
    with torch.no_grad():
        for batch in loader:
            loss, b, cmap = _loss(model, batch, device, amp, cfg.channels_last, cfg.targets.peak_weight)
            tot += float(loss) * b
            n += b
            cm = cmap.float().cpu().numpy()
            for k, i in enumerate(batch[4].tolist()):
                gt = ds.keypoints_net(int(i))
                if not len(gt):
                    continue
                gt = gt[int(np.argmax(np.isfinite(gt[..., 0]).sum(axis=1)))]
                uv, _ = parse_cmap(cm[k], ev.cmap_threshold, ev.refine_window, STRIDE, ds.input_size, ev.refine)
                has_gt = np.isfinite(gt[:, 0])
                hit = has_gt & np.isfinite(uv[:, 0])
                e = np.linalg.norm((uv[hit] - gt[hit]) * scale, axis=1)
                n_gt += int(has_gt.sum())
                n_hit += int(hit.sum())
                n_pck += int((e <= ev.pck_px).sum())
                errors += e.tolist()
    tot, n, n_gt, n_hit, n_pck = _all_reduce([tot, float(n), float(n_gt), float(n_hit), float(n_pck)], d, device)
    if d.world > 1:
        import torch.distributed as dist

        parts: list = [None] * d.world
        dist.all_gather_object(parts, errors)
        errors = [e for p in parts for e in p]
    model.train()
    return {
        "val_loss": tot / max(n, 1.0),
        "val_detection_rate": n_hit / n_gt if n_gt else float("nan"),
        "val_median_px": float(np.median(errors)) if errors else float("nan"),
        "val_pck": n_pck / n_gt if n_gt else float("nan"),
    }


def fit(
    dataset: str | pathlib.Path,
    out: str | pathlib.Path,
    cfg: TrainConfig,
    resume: bool = False,
    overwrite: bool = False,
    max_minutes: float | None = None,
    progress: bool = True,
    explicit: set[str] | None = None,
) -> FitResult:
    """Train on ``dataset`` into run dir ``out``; see the module docstring for the outputs.

    ``cfg.init`` starts from earlier weights (:mod:`train.init_weights`); ``explicit`` names the model
    fields the user set (the others are taken from the init source). A failure before the first
    checkpoint removes the run dir it created, so a rerun is not blocked by an empty run.
    """
    t_start = time.monotonic()
    deadline = t_start + 60.0 * max_minutes if max_minutes else None
    out = pathlib.Path(out)
    d = _init_distributed(cfg)
    try:
        return _fit(dataset, out, cfg, resume, overwrite, deadline, progress, d, t_start, explicit or set())
    finally:
        if d.owns_group:
            import torch.distributed as dist

            dist.destroy_process_group()


def _fit(
    dataset,
    out: pathlib.Path,
    cfg: TrainConfig,
    resume: bool,
    overwrite: bool,
    deadline: float | None,
    progress: bool,
    d: _Dist,
    t_start: float,
    explicit: set[str],
) -> FitResult:
    train_split, val_split = load_dataset(dataset)  # bad data fails before the run dir is touched
    init = None
    if cfg.init and not resume:  # a refused --init fails before the run dir is touched too
        from .init_weights import load_init, narrow_to_object, reconcile

        init = narrow_to_object(
            load_init(cfg.init), train_split.object_name, train_split.keypoint_names, train_split.skeleton
        )
        cfg = reconcile(cfg, init, train_split.keypoint_names, train_split.skeleton, explicit)
    if not resume and out.exists() and not overwrite:
        raise OutputExistsError(f"output exists: {out} (pass --overwrite to replace it, or --resume to continue)")
    _barrier(d)  # every rank has looked before rank 0 creates the run dir (else a late rank sees it and refuses)
    if d.main:
        prepare_run_dir(out, resume, overwrite)
    _barrier(d)
    try:
        return _train(train_split, val_split, dataset, out, cfg, resume, deadline, progress, d, t_start, init)
    except BaseException:
        if d.main and not resume and not (out / CHECKPOINT_DIR / LAST).is_file():
            shutil.rmtree(out, ignore_errors=True)  # nothing to resume: leave no run dir that blocks the rerun
        raise


def _train(
    train_split,
    val_split,
    dataset,
    out: pathlib.Path,
    cfg: TrainConfig,
    resume: bool,
    deadline: float | None,
    progress: bool,
    d: _Dist,
    t_start: float,
    init,
) -> FitResult:
    ckpt = None
    if resume:
        ckpt, _ = load_checkpoint(out / CHECKPOINT_DIR / LAST)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed + d.rank)
    np.random.seed(cfg.seed + d.rank)
    device = _device(cfg, d)
    amp = bool(cfg.amp and device.type == "cuda")

    names, skeleton = train_split.keypoint_names, train_split.skeleton
    norm = (tuple(ckpt["norm"]["mean"]), tuple(ckpt["norm"]["std"])) if ckpt else None
    if init is not None:
        norm = (tuple(init.norm_mean), tuple(init.norm_std))  # the features the weights were trained on
    if ckpt and list(ckpt["keypoint_names"]) != list(names):
        raise TrainInputError(
            f"{dataset}: keypoints {list(names)} differ from the resumed run's {ckpt['keypoint_names']}"
        )
    train_ds, val_ds, (mean, std) = make_datasets(train_split, val_split, cfg, norm)

    model = build_model(cfg.model.architecture, len(names), 2 * len(skeleton), cfg.model.upsample_channels)
    if cfg.model.pretrained and not ckpt and init is None:
        load_pretrained(model, cfg.model.pretrained)
    if init is not None and not ckpt:
        from .init_weights import load_into

        load_into(model, init)
    if ckpt:
        load_weights(model, ckpt["model"], str(out / CHECKPOINT_DIR / LAST))
    model.to(device)
    if cfg.channels_last:
        model = model.to(memory_format=torch.channels_last)
    net: nn.Module = model
    if d.world > 1:
        net = nn.parallel.DistributedDataParallel(model, device_ids=[d.local_rank] if device.type == "cuda" else None)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.MultiStepLR(opt, milestones=list(cfg.lr_steps), gamma=cfg.lr_gamma)
    scaler = torch.amp.GradScaler(device.type, enabled=amp)
    start_epoch, best = 0, float("inf")
    if ckpt:
        opt.load_state_dict(ckpt["optimizer"])
        sched.load_state_dict(ckpt["scheduler"])
        if ckpt.get("scaler"):
            scaler.load_state_dict(ckpt["scaler"])
        start_epoch, best = int(ckpt["epoch"]), float(ckpt["best_val_loss"])

    train_loader, train_sampler = _loader(train_ds, cfg, d, True, device)
    val_loader, _ = _loader(val_ds, cfg, d, False, device)
    metrics_csv, config_yaml = out / "metrics.csv", out / "config.yaml"
    rows = _read_metrics(metrics_csv, start_epoch) if d.main else []
    if d.main:
        atomic_write_text(config_yaml, dump_config(cfg))
    if not ckpt:
        v0 = _validate(net, val_loader, val_ds, cfg, d, device, amp)
        rows.append({"epoch": 0, "lr": cfg.lr, "train_loss": float("nan"), **v0, "seconds": 0.0, "images_per_s": 0.0})
    head = CheckpointHeader(
        architecture=cfg.model.architecture,
        cmap_channels=len(names),
        paf_channels=2 * len(skeleton),
        upsample_channels=cfg.model.upsample_channels,
        input_size=tuple(cfg.model.input_size),
        crop=cfg.model.crop,
        stride=STRIDE,
        keypoint_names=tuple(names),
        skeleton=tuple(tuple(s) for s in skeleton),
        object=train_split.object_name,
        src_size=tuple(train_split.common_size),
        norm_mean=tuple(mean),
        norm_std=tuple(std),
        softdrone_version=softdrone_version(),
        init=cfg.init,
    )
    state_common = {"config": to_dict(cfg)}
    stopped_by_time, epoch = False, start_epoch
    images_total, train_seconds = 0, 0.0
    for epoch in range(start_epoch + 1, cfg.epochs + 1):
        t0 = time.monotonic()
        train_sampler.set_epoch(epoch)
        net.train()
        loss_sum, seen = 0.0, 0
        with (
            ProgressBar(f"epoch {epoch}/{cfg.epochs}", total=len(train_loader))
            if (progress and d.main)
            else _NoBar() as bar
        ):
            for batch in train_loader:
                loss, b, _ = _loss(net, batch, device, amp, cfg.channels_last, cfg.targets.peak_weight)
                if not torch.isfinite(loss):
                    raise TrainError(f"epoch {epoch}: loss is {float(loss)} (diverged; lower lr or check the data)")
                opt.zero_grad(set_to_none=True)
                scaler.scale(loss).backward()
                scaler.step(opt)
                scaler.update()
                loss_sum += float(loss.detach()) * b
                seen += b
                bar.update(1, loss=loss_sum / max(seen, 1))
                late = deadline is not None and time.monotonic() > deadline
                if _all_reduce([1.0 if late else 0.0], d, device)[0] > 0:
                    stopped_by_time = True
                    break
        sched.step()
        dt = time.monotonic() - t0
        tl, n = _all_reduce([loss_sum, float(seen)], d, device)
        images_total += int(n)
        train_seconds += dt
        vm = _validate(net, val_loader, val_ds, cfg, d, device, amp)
        v = vm["val_loss"]
        rows.append(
            {
                "epoch": epoch,
                "lr": opt.param_groups[0]["lr"],
                "train_loss": tl / max(n, 1.0),
                **vm,
                "seconds": dt,
                "images_per_s": n / max(dt, 1e-9),
            }
        )
        if d.main:
            state = {
                **state_common,
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "scaler": scaler.state_dict() if amp else None,
            }
            h = dataclasses.replace(head, epoch=epoch, val_loss=v, best_val_loss=min(best, v))
            ck = out / CHECKPOINT_DIR
            save_checkpoint(ck / LAST, state, h)
            # only last.pt carries the optimizer (for --resume): the others are a third of the size
            weights = {k: val for k, val in state.items() if k not in ("optimizer", "scheduler", "scaler")}
            if v < best:
                save_checkpoint(ck / BEST, weights, h)
            if epoch % cfg.checkpoint_every == 0:
                save_checkpoint(ck / f"epoch_{epoch:03d}.pt", weights, h)
            _write_metrics(metrics_csv, rows)
            med = vm["val_median_px"]
            log.info(
                "epoch %d/%d: train loss %.4g, val loss %.4g, val median %s, detection rate %.2f, %.1f img/s",
                epoch,
                cfg.epochs,
                rows[-1]["train_loss"],
                v,
                f"{med:.1f} px" if math.isfinite(med) else "- (nothing detected)",
                vm["val_detection_rate"],
                rows[-1]["images_per_s"],
            )
        best = min(best, v)
        if stopped_by_time:
            log.info("time budget reached after %d epoch(s)", epoch)
            break
    _barrier(d)
    loss_png = None
    if d.main:
        _write_metrics(metrics_csv, rows)
        loss_png = plot_losses(rows, out / "loss.png")
    return FitResult(
        run_dir=out,
        best_checkpoint=out / CHECKPOINT_DIR / BEST,
        last_checkpoint=out / CHECKPOINT_DIR / LAST,
        metrics_csv=metrics_csv,
        loss_png=loss_png,
        config_yaml=config_yaml,
        epochs_completed=epoch,
        initial_val_loss=float(rows[0]["val_loss"]) if rows else float("nan"),
        best_val_loss=best,
        final_val_loss=float(rows[-1]["val_loss"]) if rows else float("nan"),
        stopped_by_time=stopped_by_time,
        train_images_per_s=images_total / max(train_seconds, 1e-9),
        seconds=time.monotonic() - t_start,
        final_val_metrics={k: float(rows[-1][k]) for k in ("val_detection_rate", "val_median_px", "val_pck")}
        if rows
        else {},
        initial_val_metrics={k: float(rows[0][k]) for k in ("val_detection_rate", "val_median_px", "val_pck")}
        if rows
        else {},
    )


class _NoBar:
    def __enter__(self) -> _NoBar:
        return self

    def update(self, *a, **k) -> None:
        pass

    def __exit__(self, *exc) -> None:
        pass
