"""Acceptance of issue 3 on a bag from the project renderer (annotate synth) with known ground truth."""

import json

import numpy as np
import pytest

from annotate.pipeline import run_annotate
from annotate.synth import frame_truth, labels_from_sidecar, run_synth
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3
from tests.annotate.annotate_scene import canonical_mask

OBJ = load_object("medkit")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    d = tmp_path_factory.mktemp("synth") / "syn"
    # seed 1 sweeps the side of the table where the occluder stands (keypoints hidden behind it)
    run_synth(d, frames=16, seed=1, occluder=True, size=(960, 540))
    return d, json.loads((d / "truth.json").read_text())


def test_three_labelled_frames_give_accurate_keypoints_board_poses_and_occlusions(synth, tmp_path):
    d, truth = synth
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps(labels_from_sidecar(d / "truth.json", [3, 8, 13], click_noise_px=1.0, seed=1)))
    res = run_annotate([d / truth["bag"]], "medkit", labels, tmp_path / "ds", jobs=1)
    T_world_board = SE3.from_matrix(np.array(truth["T_world_board"]))
    errs, t_err_at_1m, hidden_v = [], [], []
    n_images = 0
    for split in ("train", "val"):
        coco = json.loads((res.dataset / f"{split}.json").read_text())
        for im, ann in zip(coco["images"], coco["annotations"]):
            n_images += 1
            fr = truth["frames"][im["frame_index"]]
            k = np.array(ann["keypoints"], float).reshape(-1, 3)
            uv_true, _ = frame_truth(OBJ, fr, ann)  # a symmetric object's labels follow the canonical pose
            scene_hidden = np.array(
                [v == 1 and o == "scene" for v, o in zip(fr["visibility"], fr["occluder"], strict=True)]
            )
            scene_hidden = canonical_mask(OBJ, ann, scene_hidden)
            for j, uv in enumerate(uv_true):
                if k[j, 2] > 0 and np.isfinite(uv).all():
                    errs.append(np.linalg.norm(k[j, :2] - uv))
                if scene_hidden[j]:
                    hidden_v.append(k[j, 2])
            T_cam_board = SE3.from_matrix(np.array(fr["T_world_cam"])).inverse() @ T_world_board
            t_err_at_1m.append(
                np.linalg.norm(np.array(ann["T_cam_board"])[:3, 3] - T_cam_board.t) / np.linalg.norm(T_cam_board.t)
            )
    assert n_images >= 10 and n_images == res.summary["board_found"]
    errs = np.array(errs)
    assert np.median(errs) <= 1.0 and np.percentile(errs, 95) <= 2.5
    assert np.median(t_err_at_1m) <= 0.002
    assert len(hidden_v) >= 10 and np.mean(np.array(hidden_v) == 1) >= 0.9
