"""The shipped detector (sample_data/models, built by `make models`): it detects each object on freshly
rendered held-out frames within its stated error, its INT8 form matches its own weights computed in FP32,
and fine-tuning from it starts far below a random initialisation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from annotate.domain_randomization import DomainRandomization
from annotate.synth import render_coco_dataset
from softdrone_core.coco import load_coco_keypoints
from softdrone_core.keypoint_model import KeypointModel, make_pixel_map, model_objects, object_channels
from softdrone_core.objects import load_object

FRAMES = 6  # per object; seed 7 (the build renders seed 0): frames no model has seen


@pytest.fixture(scope="module")
def held_out(tmp_path_factory):
    """Held-out frames per object, rendered the way the build's test set is (role test, 1280x720), other seed."""
    root = tmp_path_factory.mktemp("heldout")
    return {
        o: render_coco_dataset(
            root / o,
            object_name=o,
            frames=FRAMES,
            scenes=3,
            seed=7,
            size=(1280, 720),
            randomize=DomainRandomization(),
            role="test",
        )
        for o in ("medkit", "box", "bottle")
    }


def _errors_at_912(model: KeypointModel, ds, obj, detect=None):
    """Per labelled keypoint: error at the 912x256 reference scale (NaN where not detected)."""
    ch, missing = object_channels(model.keypoint_names, obj.name, obj.keypoint_names)
    assert not missing, missing
    out = []
    for s in load_coco_keypoints(ds / "val.json").samples:
        import cv2

        rgb = cv2.cvtColor(cv2.imread(str(s.image_path)), cv2.COLOR_BGR2RGB)
        uv, _ = (detect or model.detect)(rgb)
        ref = make_pixel_map(model.meta.crop, (s.width, s.height), (912, 256))
        pm = make_pixel_map(model.meta.crop, (s.width, s.height), model.meta.input_size)
        gt = s.uv_px.copy()
        g = pm.forward(gt)
        inside = (g[:, 0] >= -0.5) & (g[:, 0] <= model.meta.input_size[0] - 0.5) & (g[:, 1] >= -0.5)
        inside &= g[:, 1] <= model.meta.input_size[1] - 0.5
        gt[~inside] = np.nan
        e = np.linalg.norm(ref.forward(uv[ch]) - ref.forward(gt), axis=1)
        out += [x for x, lab in zip(e, np.isfinite(gt).all(1)) if lab]
    return np.array(out)


def test_each_shipped_object_is_detected_on_fresh_held_out_frames_within_its_stated_error(shipped_models, held_out):
    for path in shipped_models:
        stated = json.loads((path.parent / "eval.json").read_text())
        model = KeypointModel.load(path)
        objects = model_objects(model.keypoint_names) or [model.meta.object]
        assert set(objects) >= {"medkit", "box", "bottle"} or len(shipped_models) > 1
        for name in objects:
            if name not in held_out:
                continue
            st = stated["per_object"][name] if "per_object" in stated else stated
            e = _errors_at_912(model, held_out[name], load_object(name))
            rate = np.isfinite(e).mean()
            med = float(np.nanmedian(e))
            # a few frames scatter about the 360-frame figure: the bound leaves room for that, not for a model
            # that does not detect (a random network: rate ~0, median tens of px)
            assert rate >= st["detection_rate"] - 0.15, (name, rate, st["detection_rate"])
            assert med <= 2.0 * st["median_error_px"] + 1.0, (name, med, st["median_error_px"])


def test_the_int8_model_matches_its_own_weights_computed_in_fp32(shipped_models, held_out):
    """INT8 activations against FP32 arithmetic on the same (dequantised) weights: the quantisation of the
    activations costs at most a pixel at the 912 scale in the median keypoint."""
    import torch

    from train.model import build_model
    from train.onnx_weights import state_dict_from_onnx

    for path in shipped_models:
        model = KeypointModel.load(path)
        if model.meta.precision != "int8":
            continue
        meta = model.meta
        net = build_model(meta.architecture, meta.cmap_channels, meta.paf_channels, meta.upsample_channels).eval()
        net.load_state_dict(state_dict_from_onnx(net, path.parent / meta.files["onnx"]))

        def fp32_detect(rgb, meta=meta, net=net, model=model):
            from softdrone_core.keypoint_model import parse_cmap

            x, pm = model.preprocess(rgb)
            with torch.no_grad():
                cmap, _ = net(torch.from_numpy(x[None]))
            uv, conf = parse_cmap(
                cmap[0].numpy(), meta.cmap_threshold, meta.refine_window, meta.stride, meta.input_size, meta.refine
            )
            return pm.inverse(uv), conf

        obj = load_object("medkit")
        e_int8 = _errors_at_912(model, held_out["medkit"], obj)
        e_fp32 = _errors_at_912(model, held_out["medkit"], obj, detect=fp32_detect)
        assert abs(np.nanmedian(e_int8) - np.nanmedian(e_fp32)) <= max(1.0, 0.1 * np.nanmedian(e_fp32))
        assert abs(np.isfinite(e_int8).mean() - np.isfinite(e_fp32).mean()) <= 0.1


@pytest.mark.slow
def test_fine_tuning_from_the_shipped_model_starts_far_below_a_random_init(shipped_models, tmp_path):
    from softdrone_core.shipped_models import shipped_model_for
    from train.api import run_fit

    obj = load_object("medkit")
    src = shipped_model_for(obj.name, obj.keypoint_names)
    assert src is not None
    ds = render_coco_dataset(
        tmp_path / "ds", object_name="medkit", frames=20, scenes=4, seed=11, size=(640, 360),
        randomize=DomainRandomization(),
    )  # fmt: skip
    opts = dict(
        epochs=1,
        batch_size=4,
        workers=0,
        progress=False,
        stdev=0.1,
        overrides={"max_train_images": 4, "targets.peak_weight": 10.0},
    )
    ft = run_fit(ds, tmp_path / "ft", init=src, **opts)
    rnd = run_fit(ds, tmp_path / "rnd", input_size=tuple(KeypointModel.load(src).meta.input_size),
                  upsample_channels=KeypointModel.load(src).meta.upsample_channels, seed=0, **opts)  # fmt: skip
    assert ft.initial_val_loss <= 0.5 * rnd.initial_val_loss
    assert ft.initial_val_metrics["val_detection_rate"] >= 0.8 > rnd.initial_val_metrics["val_detection_rate"]
