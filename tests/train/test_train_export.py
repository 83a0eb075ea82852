"""Export to ONNX / TorchScript with model.json, read back by the flight runtime (KeypointModel)."""

import json

import numpy as np
import pytest
import torch

from softdrone_core.errors import InputError, TrainInputError
from softdrone_core.keypoint_model import KeypointModel, load_metadata
from train.api import run_export
from train.checkpoint import load_checkpoint, model_from_checkpoint
from train.data import read_rgb
from train.export import tensorrt_available


@pytest.fixture(scope="module")
def exported(tiny_run, tmp_path_factory):
    return run_export(tiny_run, tmp_path_factory.mktemp("export") / "model", formats=("onnx", "torchscript"))


def test_export_writes_files_and_metadata_the_runtime_reads(exported, tiny_run):
    meta, path = load_metadata(exported.out_dir)
    assert path == exported.metadata_json
    assert meta.keypoint_names == ("a", "b", "c") and meta.skeleton == ((0, 1), (1, 2))
    assert meta.input_size == (64, 64) and meta.crop == "bottom_half" and meta.stride == 4
    assert meta.pixel_map.src_size == (256, 256) and meta.pixel_map.crop_xywh == (0, 128, 256, 128)
    assert meta.cmap_threshold == 0.1 and meta.refine_window == 5 and meta.upsample_channels == 8
    assert meta.refine == "taylor"  # the run's eval refinement (its default), what its errors were measured with
    assert meta.files == {"onnx": "model.onnx", "torchscript": "model.ts"}
    ckpt, _ = load_checkpoint(tiny_run)
    assert list(meta.mean) == ckpt["norm"]["mean"] and list(meta.std) == ckpt["norm"]["std"]
    doc = json.loads(exported.metadata_json.read_text())
    assert doc["schema"] == "softdrone.model/1" and doc["source"]["epoch"] == 1
    from softdrone_core.version import softdrone_version

    assert doc["source"]["softdrone_version"] == softdrone_version()


def test_onnx_matches_torch_within_1e_4_with_dynamic_batch(exported, tiny_run):
    assert exported.info["onnx"]["opset"] >= 17
    assert exported.info["onnx"]["max_abs_diff_cmap"] <= 1e-4
    ckpt, _ = load_checkpoint(tiny_run)
    model = model_from_checkpoint(ckpt).eval()
    km = KeypointModel.load(exported.out_dir, backend="onnxruntime", threads=1)
    x = np.random.default_rng(0).standard_normal((3, 3, 64, 64)).astype(np.float32)
    cmap, paf = km.infer(x)
    with torch.no_grad():
        ref_cmap, ref_paf = model(torch.from_numpy(x))
    assert cmap.shape == (3, 3, 16, 16) and paf.shape == (3, 4, 16, 16)
    assert np.abs(cmap - ref_cmap.numpy()).max() <= 1e-4
    assert np.abs(paf - ref_paf.numpy()).max() <= 1e-4


def test_onnxruntime_and_torchscript_backends_detect_the_same_keypoints(exported, blob_dataset):
    rgb = read_rgb(sorted((blob_dataset / "images" / "val").iterdir())[0])
    a = KeypointModel.load(exported.out_dir, backend="onnxruntime").detect(rgb)
    b = KeypointModel.load(exported.out_dir, backend="torch").detect(rgb)
    assert np.array_equal(np.isnan(a[0]), np.isnan(b[0]))
    assert np.allclose(a[1], b[1], atol=1e-4)
    assert np.allclose(a[0], b[0], atol=1e-2, equal_nan=True)


def test_export_refuses_existing_output_and_unknown_format(exported, tiny_run):
    with pytest.raises(InputError, match="output exists"):
        run_export(tiny_run, exported.out_dir)
    with pytest.raises(TrainInputError, match="unknown export format"):
        run_export(tiny_run, exported.out_dir.parent / "x", formats=("caffe",))


@pytest.mark.skipif(tensorrt_available(), reason="tensorrt is installed here")
def test_tensorrt_without_the_module_says_what_to_install(tiny_run, tmp_path):
    with pytest.raises(TrainInputError, match="needs the 'tensorrt' Python module"):
        run_export(tiny_run, tmp_path / "trt", formats=("onnx", "tensorrt"))
    assert not (tmp_path / "trt").exists()


def test_checkpoint_of_another_kind_is_refused(tmp_path, tiny_run):
    torch.save({"state_dict": {}}, tmp_path / "trt_pose.pth")
    with pytest.raises(TrainInputError, match="not a softdrone training checkpoint"):
        run_export(tmp_path / "trt_pose.pth", tmp_path / "out")
    ckpt, _ = load_checkpoint(tiny_run)
    ckpt = {**ckpt, "optimizer": None}  # smaller files
    torch.save({**ckpt, "architecture": "densenet121_baseline_att"}, tmp_path / "dense.pt")
    with pytest.raises(TrainInputError, match="architecture 'densenet121_baseline_att'"):
        run_export(tmp_path / "dense.pt", tmp_path / "out")
    torch.save({**ckpt, "cmap_channels": 5}, tmp_path / "c5.pt")
    with pytest.raises(TrainInputError, match="weights do not fit the model"):
        run_export(tmp_path / "c5.pt", tmp_path / "out")


def test_runtime_finds_the_export_inside_a_run_dir_and_refuses_unknown_backends(tiny_run, tmp_path):
    run_export(tiny_run, tiny_run / "export", formats=("onnx",), overwrite=True)
    km = KeypointModel.load(tiny_run)
    assert km.keypoint_names == ("a", "b", "c") and km.backend == "onnxruntime"
    with pytest.raises(InputError, match="unknown keypoint-model backend 'caffe'"):
        KeypointModel.load(tiny_run, backend="caffe")
    with pytest.raises(InputError, match="no tensorrt file for backend 'tensorrt'"):
        KeypointModel.load(tiny_run, backend="tensorrt")
    with pytest.raises(InputError, match="model metadata not found"):
        KeypointModel.load(tmp_path)


def test_detect_reports_missing_keypoints_as_nan_in_original_pixels(exported):
    km = KeypointModel.load(exported.out_dir)
    uv, conf = km.detect(np.full((256, 256, 3), 128, np.uint8))
    assert uv.shape == (3, 2) and conf.shape == (3,)
    found = conf > km.meta.cmap_threshold
    assert np.isnan(uv[~found]).all() and np.isfinite(uv[found]).all()
    assert (uv[found, 1] >= 127.5).all()  # bottom-half crop: detections map back into the bottom half


def test_a_skeleton_free_model_exports_an_empty_paf(tmp_path):
    import onnxruntime as ort

    from train.export import ExportOptions, export_onnx
    from train.model import resnet18_baseline_att

    model = resnet18_baseline_att(3, 0, 8).eval()
    info = export_onnx(model, torch.randn(1, 3, 64, 64), tmp_path / "m.onnx", ExportOptions())
    assert info["max_abs_diff_cmap"] <= 1e-4
    cmap, paf = ort.InferenceSession(str(tmp_path / "m.onnx")).run(
        None, {"input": np.zeros((2, 3, 64, 64), np.float32)}
    )
    assert cmap.shape == (2, 3, 16, 16) and paf.shape == (2, 0, 16, 16)
