"""The training run: outputs, resume, overwrite rules, bad input."""

import csv

import pytest
import torch

from softdrone_core.errors import InputError, TrainInputError
from train.api import resolve_config, run_fit
from train.checkpoint import load_checkpoint


def _rows(run):
    with (run / "metrics.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_fit_writes_checkpoints_metrics_curve_and_resolved_config(tiny_run):
    for name in ("config.yaml", "metrics.csv", "loss.png", "checkpoints/last.pt", "checkpoints/best.pt"):
        assert (tiny_run / name).is_file(), name
    rows = _rows(tiny_run)
    assert [int(r["epoch"]) for r in rows] == [0, 1]
    assert float(rows[1]["train_loss"]) > 0 and float(rows[1]["images_per_s"]) > 0
    ckpt, _ = load_checkpoint(tiny_run)
    assert ckpt["epoch"] == 1 and ckpt["keypoint_names"] == ["a", "b", "c"]
    assert ckpt["config"]["model"]["input_size"] == [64, 64] and ckpt["config"]["model"]["upsample_channels"] == 8
    assert "upsample_channels: 8" in (tiny_run / "config.yaml").read_text()


def test_only_last_checkpoint_carries_the_optimizer_state(tiny_run):
    assert "optimizer" in load_checkpoint(tiny_run, "last")[0]
    best, _ = load_checkpoint(tiny_run, "best")
    assert "optimizer" not in best and "model" in best and "config" in best


def test_resume_continues_after_the_last_epoch(blob_dataset, tmp_path, tiny):
    run = tmp_path / "run"
    run_fit(blob_dataset, run, progress=False, **tiny)
    first = load_checkpoint(run, "last")[0]
    res = run_fit(blob_dataset, run, epochs=2, resume=True, progress=False)
    assert res.epochs_completed == 2
    assert [int(r["epoch"]) for r in _rows(run)] == [0, 1, 2]
    last = load_checkpoint(run, "last")[0]
    assert last["epoch"] == 2 and last["config"]["model"]["upsample_channels"] == 8
    assert not torch.equal(first["model"]["1.cmap_conv.weight"], last["model"]["1.cmap_conv.weight"])
    with pytest.raises(TrainInputError, match="already completed 2 of 2 epochs"):
        run_fit(blob_dataset, run, resume=True, progress=False)


@pytest.mark.slow
def test_seeded_runs_repeat(blob_dataset, tmp_path, tiny):
    a = run_fit(blob_dataset, tmp_path / "a", progress=False, **tiny)
    b = run_fit(blob_dataset, tmp_path / "b", progress=False, **tiny)
    assert a.final_val_loss == pytest.approx(b.final_val_loss, rel=1e-5)


def test_resume_without_checkpoint_is_a_clear_error(blob_dataset, tmp_path):
    with pytest.raises(TrainInputError, match="no checkpoint to resume from"):
        run_fit(blob_dataset, tmp_path / "none", resume=True)


def test_existing_run_needs_overwrite(tiny_run, blob_dataset, tiny):
    with pytest.raises(InputError, match="output exists"):
        run_fit(blob_dataset, tiny_run, progress=False, **tiny)


def test_time_budget_stops_after_a_checkpoint(blob_dataset, tmp_path, tiny):
    res = run_fit(blob_dataset, tmp_path / "t", max_minutes=1e-4, progress=False, **{**tiny, "epochs": 50})
    assert res.stopped_by_time and res.epochs_completed == 1
    assert res.last_checkpoint.is_file()


def test_config_rejects_unknown_keys_and_bad_values(tmp_path):
    (tmp_path / "t.yaml").write_text("model:\n  upsample_chanels: 64\n")
    with pytest.raises(InputError, match="unknown field 'model.upsample_chanels'"):
        resolve_config(tmp_path / "t.yaml")
    with pytest.raises(InputError, match="epochs must be >= 1"):
        resolve_config(epochs=0)
    cfg = resolve_config(overrides={"model.input_size": [456, 128]}, upsample_channels=64, stdev=0.075)
    assert cfg.model.input_size == (456, 128) and cfg.model.upsample_channels == 64
    assert cfg.targets.stdev == 0.075 and cfg.epochs == 75 and cfg.lr == 1e-3  # paper / trt_pose defaults kept


def test_bad_dataset_leaves_no_run_dir(tmp_path):
    (tmp_path / "ds").mkdir()
    with pytest.raises(TrainInputError, match="no train.json"):
        run_fit(tmp_path / "ds", tmp_path / "run")
    assert not (tmp_path / "run").exists()
