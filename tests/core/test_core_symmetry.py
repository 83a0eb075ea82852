"""Symmetric objects: canonical keypoint labels, equivalent poses and errors up to the symmetry."""

import math

import numpy as np
import pytest

from softdrone_core.camera import PinholeCamera
from softdrone_core.coco import keypoint_annotation
from softdrone_core.objects import load_object
from softdrone_core.render import look_at
from softdrone_core.symmetry import (
    applied_turn,
    canonical_annotation,
    canonical_choice,
    keypoint_permutation,
    nearest_equivalent,
    symmetric_rotation_error,
)
from softdrone_core.transforms import SE3

MEDKIT = load_object("medkit")
CAM = PinholeCamera(640, 480, 600.0, 600.0, 319.5, 239.5)


def _annotation(obj, T_cam_object):
    uv, in_front = CAM.project(T_cam_object @ obj.keypoints_m)
    vis = np.where(in_front, 2, 0)
    return keypoint_annotation(1, 1, uv, vis, CAM.width, CAM.height, T_cam_object)


def _camera_at(eye, target=(0.0, 0.0, 0.035)) -> SE3:
    """T_cam_object for a camera at ``eye`` (object frame = world here) looking at ``target``."""
    return look_at(np.asarray(eye, float), np.asarray(target, float)).inverse()


def test_half_turn_pairs_the_corners_and_leaves_the_handle_unpaired():
    ((angle, perm),) = MEDKIT.symmetries
    assert angle == pytest.approx(math.pi)
    name = MEDKIT.keypoint_names
    pairs = {name[i]: (name[j] if j >= 0 else None) for i, j in enumerate(perm)}
    assert pairs["bottom_front_left"] == "bottom_back_right" and pairs["top_back_left"] == "top_front_right"
    assert pairs["cross_center"] == "cross_center" and pairs["handle_center"] is None
    assert load_object("bottle").symmetries == ()  # its red cap tells the ends apart
    assert keypoint_permutation(np.array([[1.0, 0, 0], [0, 1.0, 0]]), math.pi) == (-1, -1)


def test_the_same_image_gets_the_same_labels_whichever_end_is_the_front():
    """A camera behind the object and a camera in front of it turned by half a turn see the same picture:
    the canonical labels must be the same, which the true-pose labels are not."""
    T_front = _camera_at([1.2, 0.3, 0.6])  # camera on the object's +x side
    T_back = T_front @ SE3.from_yaw(math.pi)  # the object turned by half a turn: camera now on its -x side
    a_front, a_back = _annotation(MEDKIT, T_front), _annotation(MEDKIT, T_back)
    kp = lambda a: np.array(a["keypoints"], float).reshape(-1, 3)  # noqa: E731
    corners = [MEDKIT.index(n) for n in MEDKIT.keypoint_names if n.startswith(("top_", "bottom_"))]
    assert not np.allclose(kp(a_front)[corners, :2], kp(a_back)[corners, :2], atol=1.0)  # true labels differ
    c_front, c_back = canonical_annotation(MEDKIT, a_front), canonical_annotation(MEDKIT, a_back)
    assert c_front["symmetry_yaw_deg"] == 0.0 and c_back["symmetry_yaw_deg"] == pytest.approx(180.0)
    assert np.allclose(kp(c_front)[corners], kp(c_back)[corners], atol=1e-6)
    assert np.allclose(c_back["T_cam_object"], T_front.matrix(), atol=1e-6)
    h = MEDKIT.index("handle_center")
    assert kp(c_front)[h, 2] == 2 and kp(c_back)[h, 2] == 0  # seen from behind, the handle is not labelled
    assert canonical_annotation(MEDKIT, c_back) is c_back  # never turned twice
    assert applied_turn(MEDKIT, c_back) == 1 and applied_turn(MEDKIT, c_front) == 0
    assert canonical_choice(MEDKIT, T_back) == 1
    bottle = load_object("bottle")
    a = _annotation(bottle, T_back)
    assert canonical_annotation(bottle, a) is a


def test_nearest_equivalent_and_errors_up_to_the_symmetry():
    T_true = SE3.from_yaw(0.3, [1.0, 2.0, 0.0])
    T_turned = T_true @ SE3.from_yaw(math.pi + math.radians(2.0))
    T, k = nearest_equivalent(MEDKIT, T_turned, T_true)
    assert k == 1 and math.degrees(T_true.distance_to(T)[1]) == pytest.approx(2.0, abs=1e-6)
    rot, yaw = symmetric_rotation_error(MEDKIT, T_turned.R, T_true.R)
    assert math.degrees(rot) == pytest.approx(2.0, abs=1e-6) and math.degrees(yaw) == pytest.approx(2.0, abs=1e-6)
    rot_b, _ = symmetric_rotation_error(load_object("bottle"), T_turned.R, T_true.R)
    assert math.degrees(rot_b) == pytest.approx(178.0, abs=1e-6)  # no symmetry: the half turn is an error
