"""annotate run: board poses -> refined clicks -> keypoints in every frame -> COCO dataset (small analytic scenes)."""

import json
import pathlib
import shutil

import numpy as np
import pytest

from annotate.pipeline import run_annotate
from softdrone_core.camera import PixelMap
from softdrone_core.coco import load_coco_keypoints, oks_sigmas
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3
from tests.annotate.annotate_scene import (
    T_BOARD_OBJECT,
    canonical_mask,
    canonical_truth,
    labels_doc,
    write_scene_bag,
)

OBJ = load_object("medkit")
LABELLED = (1, 5, 9)  # three labelled frames, as the acceptance asks


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene")
    return write_scene_bag(d / "run1.bag", OBJ, n=12, no_board_frames=(11,))


@pytest.fixture(scope="module")
def labels(scene, tmp_path_factory):
    p = tmp_path_factory.mktemp("labels") / "labels.json"
    p.write_text(json.dumps(labels_doc(scene, OBJ, LABELLED, noise_px=1.0, seed=3)))
    return p


@pytest.fixture(scope="module")
def dataset(scene, labels, tmp_path_factory):
    return run_annotate([scene.path], "medkit", labels, tmp_path_factory.mktemp("out") / "ds", jobs=1)


def _samples(root: pathlib.Path):
    out = []
    for split in ("train", "val"):
        out += load_coco_keypoints(root / f"{split}.json").samples
    return out


def test_projected_keypoints_match_ground_truth_in_every_frame(scene, dataset):
    errs, hidden_v = [], []
    samples = _samples(dataset.dataset)
    assert len(samples) == 11  # 12 frames, one without a board
    for s in samples:
        i = s.image["frame_index"]
        ok = s.visibility > 0
        gt = canonical_truth(OBJ, s.annotation, scene.uv_gt[i])
        errs += list(np.linalg.norm(s.uv_px[ok] - gt[ok], axis=1))
        hidden_v += list(s.visibility[canonical_mask(OBJ, s.annotation, scene.hidden[i])])
        assert s.depth_path is not None and s.depth_path.exists()
    errs = np.array(errs)
    assert np.median(errs) <= 1.0 and np.percentile(errs, 95) <= 2.5
    assert len(hidden_v) >= 5 and np.mean(np.array(hidden_v) == 1) >= 0.9


def test_summary_counts_frames_rejections_and_visibility(dataset):
    s = json.loads((dataset.dataset / "summary.json").read_text())
    assert s == dataset.summary  # written as returned
    assert s["frames_read"] == 12 and s["board_found"] == 11 and s["rejected"]["not_found"] == 1
    # the med-kit is symmetric: every label follows the canonical pose (the CAD fit gives each frame's object pose)
    assert s["symmetry"]["symmetry_yaw_deg"] == [180.0] and s["symmetry"]["without_object_pose"] == 0
    assert s["labelled_frames"] == 3 and s["exported"]["total"] == 11
    assert s["visibility_mode"] == "depth" and s["visibility"]["1"] > 0 and s["visibility"]["2"] > 0
    assert s["board_reprojection_px"]["max"] <= 0.75
    assert set(s["keypoint_reprojection_rms_px"]["run1.bag"]) == set(OBJ.keypoint_names)
    assert s["split"]["mode"] == "by_time" and s["exported"]["val"] >= 1
    assert {"decode", "detect", "pnp", "project", "write"} <= set(s["timings_s"])
    assert (dataset.dataset / "contact_sheet.png").stat().st_size > 1000
    assert (dataset.dataset / "keypoints3d.json").exists() and (dataset.dataset / "config.yaml").exists()


def test_board_pose_per_annotation_matches_ground_truth(scene, dataset):
    for s in _samples(dataset.dataset):
        T = SE3.from_matrix(np.array(s.annotation["T_cam_board"]))
        gt = scene.T_cam_board[s.image["frame_index"]]
        assert np.linalg.norm(T.t - gt.t) < 0.003
        # the CAD fit gives the object pose too
        T_co = s.T_cam_object
        assert T_co is not None and np.linalg.norm(T_co.t - (gt @ T_BOARD_OBJECT).t) < 0.01


def test_pycocotools_loads_the_dataset_and_ground_truth_scores_ap_1(dataset):
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    gt = COCO(str(dataset.dataset / "train.json"))
    anns = gt.loadAnns(gt.getAnnIds())
    dets = gt.loadRes(
        [{"image_id": a["image_id"], "category_id": 1, "keypoints": a["keypoints"], "score": 1.0} for a in anns]
    )
    ev = COCOeval(gt, dets, iouType="keypoints")
    ev.params.kpt_oks_sigmas = oks_sigmas(OBJ.num_keypoints)
    ev.evaluate()
    ev.accumulate()
    ev.summarize()
    assert ev.stats[0] == pytest.approx(1.0)
    cat = gt.loadCats(1)[0]
    assert cat["keypoints"] == list(OBJ.keypoint_names) and min(min(e) for e in cat["skeleton"]) == 1


def test_two_workers_write_the_same_dataset_as_one(scene, labels, dataset, tmp_path):
    two = run_annotate([scene.path], "medkit", labels, tmp_path / "ds2", jobs=2)
    a = json.loads((dataset.dataset / "train.json").read_text())["annotations"]
    b = json.loads((two.dataset / "train.json").read_text())["annotations"]
    assert [x["keypoints"] for x in a] == [x["keypoints"] for x in b]


def test_bottom_half_crop_and_resize_move_keypoints_with_the_image(scene, labels, dataset, tmp_path):
    res = run_annotate(
        [scene.path],
        "medkit",
        labels,
        tmp_path / "crop",
        crop="bottom-half",
        resize=(456, 128),
        jobs=1,
        write_depth=False,
    )
    full = {s.image["frame_index"]: s for s in _samples(dataset.dataset)}
    pm = PixelMap.bottom_half(scene.camera.width, scene.camera.height, (456, 128))
    n = 0
    for s in _samples(res.dataset):
        assert (s.width, s.height) == (456, 128) and s.depth_path is None
        f = full[s.image["frame_index"]]
        both = (s.visibility > 0) & (f.visibility > 0)
        assert np.allclose(s.uv_px[both], pm.forward(f.uv_px[both]), atol=0.01)
        n += both.sum()
        assert s.image["camera"]["width"] == 456
    assert n > 0


def test_align_cad_projects_every_keypoint_and_reports_residuals(scene, tmp_path):
    # label only two frames, leaving some keypoints unclicked: the CAD fit fills them in
    doc = labels_doc(scene, OBJ, (2, 6), noise_px=0.5, seed=1)
    for fr in doc["frames"]:
        fr["keypoints"].pop("handle_center", None)
    lp = tmp_path / "l.json"
    lp.write_text(json.dumps(doc))
    res = run_annotate([scene.path], "medkit", lp, tmp_path / "cad", align_cad=True, jobs=1)
    fit = res.summary["bags"][0]["cad_fit"]
    assert fit["ok"] and fit["rms_m"] < 0.005 and fit["residuals_m"]["handle_center"] is None
    k = OBJ.index("handle_center")
    errs = [
        np.linalg.norm(s.uv_px[k] - canonical_truth(OBJ, s.annotation, scene.uv_gt[s.image["frame_index"]])[k])
        for s in _samples(res.dataset)
        if s.visibility[k] > 0
    ]
    assert len(errs) >= 5 and np.median(errs) < 2.0


def test_several_bags_merge_and_split_by_bag(scene, tmp_path):
    bags, labs = [], []
    for name in ("a.bag", "b.bag", "c.bag"):
        bags.append(shutil.copy(scene.path, tmp_path / name))
        lp = tmp_path / f"{name}.labels.json"
        lp.write_text(json.dumps(labels_doc(scene, OBJ, LABELLED, bag_name=name)))
        labs.append(lp)
    res = run_annotate(
        bags, "medkit", labs[::-1], tmp_path / "merged", jobs=1, val_fraction=0.34, seed=5, write_depth=False, every=3
    )
    sp = res.summary["split"]["bags"]
    assert sorted(sp.values()) == ["train", "train", "val"] and res.summary["split"]["mode"] == "by_bag"
    for split in ("train", "val"):
        doc = json.loads((res.dataset / f"{split}.json").read_text())
        assert {im["source"] for im in doc["images"]} == {b for b, s in sp.items() if s == split}
        ids = [im["id"] for im in doc["images"]]
        assert len(ids) == len(set(ids))


def test_labels_by_index_without_stamps_match_the_same_frames(scene, dataset, tmp_path):
    doc = labels_doc(scene, OBJ, LABELLED, noise_px=1.0, seed=3, by_stamp=False)
    lp = tmp_path / "l.json"
    lp.write_text(json.dumps(doc))
    res = run_annotate([scene.path], "medkit", lp, tmp_path / "idx", jobs=1, write_depth=False)
    assert res.summary["keypoint_reprojection_rms_px"] == dataset.summary["keypoint_reprojection_rms_px"]


@pytest.mark.parametrize("fmt, encoding", [("mcap", "jpeg"), ("sqlite3", "rgb8")])
def test_ros2_bags_and_jpeg_colour_work_the_same(tmp_path, fmt, encoding):
    scene = write_scene_bag(tmp_path / "r2", OBJ, n=4, fmt=fmt, encoding=encoding)
    lp = tmp_path / "l.json"
    lp.write_text(json.dumps(labels_doc(scene, OBJ, (0, 2, 3), noise_px=0.5, seed=2)))
    res = run_annotate([scene.path], "medkit", lp, tmp_path / "ds", jobs=1, write_depth=False)
    assert res.summary["board_found"] == 4 and res.summary["visibility_mode"] == "depth"
    errs = [
        np.linalg.norm(
            s.uv_px[s.visibility > 0]
            - canonical_truth(OBJ, s.annotation, scene.uv_gt[s.image["frame_index"]])[s.visibility > 0],
            axis=1,
        )
        for s in _samples(res.dataset)
    ]
    assert np.median(np.concatenate(errs)) < 1.5


def test_a_click_off_the_consensus_is_flagged_in_the_summary_and_left_out(scene, tmp_path):
    doc = labels_doc(scene, OBJ, (1, 3, 5, 9), noise_px=0.5, seed=4)
    u, v = doc["frames"][1]["keypoints"]["top_front_left"]
    doc["frames"][1]["keypoints"]["top_front_left"] = [u + 7.0, v - 5.0]  # a slip of the mouse
    lp = tmp_path / "l.json"
    lp.write_text(json.dumps(doc))
    res = run_annotate([scene.path], "medkit", lp, tmp_path / "ds", jobs=1, write_depth=False)
    flagged = res.summary["flagged_clicks"]
    assert [(f["keypoint"], f["click"]) for f in flagged] == [("top_front_left", 1)] and flagged[0]["residual_px"] > 3
    k = OBJ.index("top_front_left")
    errs = [
        np.linalg.norm(s.uv_px[k] - canonical_truth(OBJ, s.annotation, scene.uv_gt[s.image["frame_index"]])[k])
        for s in _samples(res.dataset)
        if s.visibility[k] > 0
    ]
    assert np.median(errs) < 1.0
