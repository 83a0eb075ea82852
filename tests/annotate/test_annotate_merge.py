"""annotate merge: one COCO dataset over several objects, each keypoint named OBJECT/KEYPOINT."""

import json

import numpy as np
import pytest

from annotate.merge import merge_datasets
from annotate.synth import render_coco_dataset
from softdrone_core.coco import load_coco_keypoints
from softdrone_core.errors import AnnotateInputError
from softdrone_core.keypoint_model import model_objects, object_channels
from softdrone_core.objects import load_object


@pytest.fixture(scope="module")
def two_objects(tmp_path_factory):
    root = tmp_path_factory.mktemp("merge")
    a = render_coco_dataset(root / "medkit", object_name="medkit", frames=5, scenes=1, size=(96, 54), clutter=0)
    b = render_coco_dataset(root / "box", object_name="box", frames=5, scenes=1, size=(96, 54), clutter=0)
    return root, a, b


def test_merged_dataset_places_each_objects_keypoints_in_its_own_channels(two_objects):
    root, a, b = two_objects
    out = merge_datasets(root / "both", [a, b])
    medkit, box = load_object("medkit"), load_object("box")
    for split in ("train", "val"):
        merged = load_coco_keypoints(out / f"{split}.json")
        src = [load_coco_keypoints(d / f"{split}.json") for d in (a, b)]
        assert len(merged.samples) == sum(len(s.samples) for s in src)
        assert merged.keypoint_names == [f"medkit/{k}" for k in medkit.keypoint_names] + [
            f"box/{k}" for k in box.keypoint_names
        ]
        k0 = medkit.num_keypoints
        for m, s in zip(merged.samples, src[0].samples + src[1].samples):
            obj = m.annotation["object"]
            own = slice(0, k0) if obj == "medkit" else slice(k0, None)
            other = slice(k0, None) if obj == "medkit" else slice(0, k0)
            np.testing.assert_array_equal(m.visibility[own], s.visibility)
            np.testing.assert_allclose(m.uv_px[own], s.uv_px)
            assert (m.visibility[other] == 0).all()
            assert m.image_path.read_bytes() == s.image_path.read_bytes()
            assert m.depth_path.read_bytes() == s.depth_path.read_bytes()
    cat = json.loads((out / "train.json").read_text())["categories"][0]
    assert [o["first_channel"] for o in cat["objects"]] == [0, medkit.num_keypoints]
    assert len(cat["skeleton"]) == len(medkit.skeleton) + len(box.skeleton)
    assert max(max(e) for e in cat["skeleton"]) <= medkit.num_keypoints + box.num_keypoints  # 1-based


def test_flight_channels_of_a_merged_network_are_found_by_object_name(two_objects):
    root, a, b = two_objects
    names = load_coco_keypoints(merge_datasets(root / "both2", [a, b]) / "train.json").keypoint_names
    box = load_object("box")
    assert model_objects(names) == ["medkit", "box"]
    ch, missing = object_channels(names, "box", box.keypoint_names)
    assert missing == [] and [names[i] for i in ch] == [f"box/{k}" for k in box.keypoint_names]
    ch, missing = object_channels(names, "bottle", load_object("bottle").keypoint_names)
    assert ch == [] and "cap" in missing


def test_merge_refuses_the_same_object_twice_and_a_merged_input(two_objects):
    root, a, b = two_objects
    with pytest.raises(AnnotateInputError, match="object 'medkit' is in two"):
        merge_datasets(root / "twice", [a, a])
    both = merge_datasets(root / "both3", [a, b])
    with pytest.raises(AnnotateInputError, match="already a merged dataset"):
        merge_datasets(root / "again", [both, a])
    with pytest.raises(AnnotateInputError, match="not a COCO dataset folder"):
        merge_datasets(root / "bad", [a, root / "nothing"])
    assert not (root / "twice").exists() and not (root / "bad").exists()
