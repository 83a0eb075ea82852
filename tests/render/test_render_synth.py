"""`annotate synth`: bag + sidecar ground truth, COCO export, simulated clicks, CLI behaviour."""

import json

import numpy as np
import pytest

from annotate.synth import frame_truth, labels_from_sidecar, load_sidecar, run_synth, sweep_poses
from softdrone_core import bag_read
from softdrone_core.coco import load_coco_keypoints
from softdrone_core.errors import AnnotateInputError
from softdrone_core.objects import load_object
from tests.render.render_checks import board_plane_depth_residuals, reprojection_errors, within_noise_model


def test_sidecar_keypoints_reproject_from_its_poses_within_0_01_px(synth_ros1):
    doc = load_sidecar(synth_ros1.sidecar)
    assert doc["bag"] == synth_ros1.bag.name and len(doc["frames"]) == synth_ros1.frames
    err = reprojection_errors(doc)
    assert len(err) >= 5 * synth_ros1.frames
    assert err.max() < 0.01


def test_bag_camera_info_is_the_sidecar_camera(synth_ros1):
    doc = load_sidecar(synth_ros1.sidecar)
    cam = bag_read.read_camera_info(synth_ros1.bag, synth_ros1.topics.camera_info)
    c = doc["camera"]
    assert np.allclose(cam.K, [[c["fx"], 0, c["cx"]], [0, c["fy"], c["cy"]], [0, 0, 1]])
    assert (cam.width, cam.height) == (c["width"], c["height"]) == (320, 180)


def test_bag_depth_on_the_board_plane_matches_the_true_distance(synth_ros1):
    doc = load_sidecar(synth_ros1.sidecar)
    stamps = {fr["stamp_ns"]: fr for fr in doc["frames"]}
    ok_frac = []
    for color, depth in bag_read.iter_synced(synth_ros1.bag, synth_ros1.topics.color, synth_ros1.topics.depth):
        res, z = board_plane_depth_residuals(doc, stamps[color.stamp_ns], depth.decode())
        if len(res) > 500:
            ok_frac.append(np.mean(within_noise_model(res, z)))
    assert len(ok_frac) >= synth_ros1.frames // 2
    assert np.median(ok_frac) > 0.98


def test_sweep_stays_within_the_distance_range_and_moves_smoothly(rng):
    target = np.array([0.0, 0.0, 0.8])
    poses = sweep_poses(rng, target, 60, (0.5, 2.0))
    d = np.array([np.linalg.norm(T.t - target) for T in poses])
    assert d.min() > 0.4 and d.max() < 2.1 and d.max() - d.min() > 0.8
    steps = np.array([np.linalg.norm(a.t - b.t) for a, b in zip(poses, poses[1:])])
    assert steps.max() < 4 * np.median(steps) + 0.01
    # every camera looks at the scene (optical axis within 15 deg of the target direction)
    for T in poses:
        to_t = (target - T.t) / np.linalg.norm(target - T.t)
        assert to_t @ T.R[:, 2] > np.cos(np.radians(15))


def test_occluder_hides_keypoints_with_v1(tmp_path):
    res = run_synth(tmp_path / "occ", frames=10, seed=5, size=(160, 90), occluder=True, fmt="mcap", clutter=0)
    doc = load_sidecar(res.sidecar)
    occ = [o for fr in doc["frames"] for o, v in zip(fr["occluder"], fr["visibility"]) if v == 1]
    assert doc["occluder"] is True
    assert "scene" in occ and "object" in occ  # hidden by the occluder, and self-occluded back corners
    assert all(v in (0, 1, 2) for fr in doc["frames"] for v in fr["visibility"])
    assert len(list(bag_read.iter_raw_images(res.bag, res.topics.color))) == 10


def test_coco_export_holds_the_ground_truth(tmp_path):
    res = run_synth(
        tmp_path / "s",
        frames=5,
        seed=1,
        size=(160, 90),
        fmt="sqlite3",
        compressed=True,
        coco_dir=tmp_path / "coco",
        val_every=5,
    )
    doc = load_sidecar(res.sidecar)
    train = load_coco_keypoints(res.coco / "train.json")
    val = load_coco_keypoints(res.coco / "val.json")
    assert len(train.samples) == 4 and len(val.samples) == 1
    assert train.keypoint_names == doc["keypoint_names"]
    s = train.samples[0]
    fr = doc["frames"][s.image["frame_index"]]
    # the med-kit is symmetric: the COCO labels are the truth relabelled for the canonical pose
    obj = load_object("medkit")
    uv_c, vis_c = frame_truth(obj, fr, s.annotation)
    for k in range(obj.num_keypoints):
        assert s.visibility[k] == vis_c[k]
        if vis_c[k] > 0:
            assert np.allclose(s.uv_px[k], uv_c[k], atol=1e-3)
    assert s.depth_path.exists() and s.T_cam_object is not None
    assert json.loads((res.coco / "summary.json").read_text())["counts"] == {"train": 4, "val": 1}


def test_labels_from_sidecar_simulates_clicks_on_visible_keypoints(synth_ros1):
    doc = load_sidecar(synth_ros1.sidecar)
    labels = labels_from_sidecar(synth_ros1.sidecar, [0, 3], click_noise_px=1.0, seed=2)
    assert labels["schema"] == "softdrone.labels/1"
    assert labels["object"] == "medkit" and labels["bag"] == synth_ros1.bag.name
    assert [f["frame"] for f in labels["frames"]] == [0, 3]
    for lf in labels["frames"]:
        fr = doc["frames"][lf["frame"]]
        assert lf["stamp_ns"] == fr["stamp_ns"]
        for name, uv, v in zip(doc["keypoint_names"], fr["keypoints_uv_px"], fr["visibility"]):
            got = lf["keypoints"][name]
            if v == 2:
                assert np.all(np.abs(np.array(got) - uv) <= 1.0)
            else:
                assert got is None
    with pytest.raises(AnnotateInputError, match="frame 99"):
        labels_from_sidecar(synth_ros1.sidecar, [99])


def test_cli_refuses_existing_output_without_overwrite(cli, tmp_path):
    out = tmp_path / "run"
    args = ["annotate", "synth", out, "--frames", "2", "--size", "64x36", "--seed", "1"]
    code, stdout, _ = cli(*args)
    assert code == 0 and "truth.json" in stdout.replace("\n", "")
    before = (out / "truth.json").read_text()
    code, _, err = cli(*args, "--seed", "2")
    assert code == 2 and "output exists" in err and "--overwrite" in err
    assert (out / "truth.json").read_text() == before
    code, _, _ = cli(*args, "--seed", "2", "--overwrite")
    assert code == 0 and (out / "truth.json").read_text() != before


@pytest.mark.parametrize(
    "bad, match",
    [
        (["--format", "db3"], "ros1, sqlite3, mcap"),
        (["--board", "8"], "COLSxROWS"),
        (["--size", "640"], "WIDTHxHEIGHT"),
        (["--frames", "0"], "at least 1"),
        (["--object", "teapot"], "unknown object"),
    ],
)
def test_cli_bad_options_exit_2_with_one_line(cli, tmp_path, bad, match):
    code, _, err = cli("annotate", "synth", tmp_path / "x", "--size", "64x36", *bad)
    assert code == 2 and match in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_render_coco_dataset_spreads_frames_over_several_scenes(tmp_path):
    from annotate.synth import render_coco_dataset

    out = render_coco_dataset(tmp_path / "ds", frames=6, scenes=3, seed=4, size=(96, 54), clutter=1)
    train = load_coco_keypoints(out / "train.json")
    val = load_coco_keypoints(out / "val.json")
    assert len(train.samples) + len(val.samples) == 6 and len(val.samples) == 1
    scene_ids = sorted(s.annotation["scene"] for s in train.samples + val.samples)
    assert scene_ids == [0, 0, 1, 1, 2, 2]
    assert json.loads((out / "summary.json").read_text())["scenes"] == 3
    with pytest.raises(Exception, match="output exists"):
        render_coco_dataset(out, frames=1, scenes=1, size=(96, 54))
