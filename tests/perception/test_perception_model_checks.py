"""Bad keypoint models are refused with one line before any flight (issue 13 "Bad input"): another object's
keypoints, a corrupt or truncated ONNX, missing weights, an input size the flight camera cannot supply."""

import json
import shutil

import numpy as np
import pytest

from fly.perception.keypoint_sources import create_source
from fly.perception.types import CameraFrame
from softdrone_core.camera import PinholeCamera
from softdrone_core.errors import FlightInputError, InputError
from softdrone_core.keypoint_model import (
    KeypointModel,
    ModelMetadata,
    check_frame_size,
    make_pixel_map,
    save_metadata,
)
from softdrone_core.objects import load_object

torch = pytest.importorskip("torch")


@pytest.fixture(scope="module")
def onnx_model(tmp_path_factory):
    """A tiny exported medkit-keypoint network at 160x64 for a 320x240 camera (untrained: only loading matters)."""
    from train.export import ExportOptions, export_onnx
    from train.model import resnet18_baseline_att

    obj = load_object("medkit")
    d = tmp_path_factory.mktemp("model")
    net = resnet18_baseline_att(obj.num_keypoints, 2 * len(obj.skeleton), 8).eval()
    export_onnx(net, torch.randn(1, 3, 64, 160), d / "model.onnx", ExportOptions(verify=False))
    meta = ModelMetadata(
        object="medkit",
        keypoint_names=tuple(obj.keypoint_names),
        skeleton=tuple(tuple(s) for s in obj.skeleton),
        input_size=(160, 64),
        pixel_map=make_pixel_map("bottom_half", (320, 240), (160, 64)),
        upsample_channels=8,
        files={"onnx": "model.onnx"},
    )
    save_metadata(d / "model.json", meta)
    return d


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_a_model_for_another_object_names_the_missing_keypoints(onnx_model, cli, tmp_path):
    with pytest.raises(FlightInputError, match="lacks keypoints of object 'box': ") as e:
        create_source("model", load_object("box"), path=onnx_model)
    assert len(str(e.value).splitlines()) == 1
    missing = [n for n in load_object("box").keypoint_names if n not in load_object("medkit").keypoint_names]
    assert all(n in str(e.value) for n in missing)


@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_a_corrupt_or_truncated_onnx_is_refused_in_one_line(onnx_model, tmp_path, damage):
    d = _copy(onnx_model, tmp_path / "m")
    data = (d / "model.onnx").read_bytes()
    (d / "model.onnx").write_bytes(data[: len(data) // 3] if damage == "truncated" else b"not an onnx file" * 10)
    with pytest.raises(FlightInputError, match="not a loadable ONNX model") as e:
        create_source("model", load_object("medkit"), path=d)
    assert len(str(e.value).splitlines()) == 1 and "model.onnx" in str(e.value)


def test_an_onnx_of_another_network_than_model_json_says_is_refused(onnx_model, tmp_path):
    d = _copy(onnx_model, tmp_path / "m")
    doc = json.loads((d / "model.json").read_text())
    doc["input_size"] = [320, 128]
    (d / "model.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"takes input .*model.json says \[N, 3, 128, 320\]"):
        KeypointModel.load(d)


def test_a_model_json_whose_weights_are_missing_says_so(onnx_model, tmp_path):
    d = _copy(onnx_model, tmp_path / "m")
    (d / "model.onnx").unlink()
    with pytest.raises(FlightInputError, match="its onnx weights .*model.onnx are missing"):
        create_source("model", load_object("medkit"), path=d)


def test_a_camera_that_cannot_supply_the_input_is_refused_when_the_source_is_built(onnx_model):
    obj = load_object("medkit")
    with pytest.raises(FlightInputError, match=r"enlarged 2.67x \(at most 1.50x\)"):
        create_source("model", obj, path=onnx_model, camera_size=(64, 48))  # 64x24 crop for 160x64
    with pytest.raises(FlightInputError, match="squashed"):
        create_source("model", obj, path=onnx_model, camera_size=(640, 640))  # 640x320 crop: aspect 2.0 vs 2.67
    src = create_source("model", obj, path=onnx_model, camera_size=(320, 240))  # the camera it was exported for
    big = create_source("model", obj, path=onnx_model, camera_size=(640, 480))  # same aspect, downscaled
    near = create_source("model", obj, path=onnx_model, camera_size=(128, 96))  # enlarged 1.33x: still supplied
    assert src is not None and big is not None and near is not None
    small = PinholeCamera(64, 48, 50.0, 50.0, 31.5, 23.5)
    with pytest.raises(FlightInputError, match="enlarged"):  # an unchecked camera: refused on its first frame
        src.detect(CameraFrame(0.0, small, rgb=np.zeros((48, 64, 3), np.uint8)))


def test_check_frame_size_keeps_the_paper_cameras(onnx_model):
    from softdrone_core.keypoint_model import load_metadata

    meta, _ = load_metadata(onnx_model)
    paper = ModelMetadata(
        **{
            **meta.__dict__,
            "input_size": (912, 256),
            "pixel_map": make_pixel_map("bottom_half", (1280, 720), (912, 256)),
        }
    )
    assert check_frame_size(paper, 1280, 720).dst_size == (912, 256)
    assert check_frame_size(paper, 848, 480).crop_xywh == (0, 240, 848, 240)  # D455 848x480: 1.08x
    for w, h in ((424, 240), (640, 480)):  # 2.15x enlarged; a 4:3 frame's crop is squashed
        with pytest.raises(InputError):
            check_frame_size(paper, w, h)
    flight = ModelMetadata(**{**paper.__dict__, "input_size": (456, 128)})
    assert check_frame_size(flight, 424, 240).crop_xywh == (0, 120, 424, 120)  # the sim's render size: 1.08x


def test_a_model_json_keeps_the_refinement_its_errors_were_measured_with(onnx_model, tmp_path):
    """An older model.json (no "refine") was evaluated with trt_pose's centroid and keeps it; an unknown one is
    refused naming the field."""
    d = _copy(onnx_model, tmp_path / "m")
    doc = json.loads((d / "model.json").read_text())
    assert doc["refine"] == "centroid"  # written back as it was read
    del doc["refine"]
    (d / "model.json").write_text(json.dumps(doc))
    assert KeypointModel.load(d).meta.refine == "centroid"
    doc["refine"] = "dark"
    (d / "model.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"model.json: refine: unknown sub-pixel refinement 'dark'") as e:
        KeypointModel.load(d)
    assert len(str(e.value).splitlines()) == 1
