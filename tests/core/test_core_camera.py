import cv2
import numpy as np
import pytest

from softdrone_core.camera import PinholeCamera, PixelMap, load_camera, load_drone
from softdrone_core.frames import R_FLU_OPTICAL
from softdrone_core.transforms import SE3

DIST = (-0.12, 0.05, 0.001, -0.0007, -0.01)


@pytest.fixture
def cam():
    return PinholeCamera(1280, 720, 637.08, 636.94, 646.66, 374.53, DIST)


def test_project_matches_cv2_with_distortion(cam, rng):
    p = np.c_[rng.uniform(-0.8, 0.8, (50, 2)), rng.uniform(0.5, 3.0, 50)]
    uv, front = cam.project(p)
    ref, _ = cv2.projectPoints(p.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.dist)
    assert front.all()
    assert np.abs(uv - ref.reshape(-1, 2)).max() < 1e-9


def test_backproject_inverts_project(cam, rng):
    p = np.c_[rng.uniform(-0.5, 0.5, (50, 2)), rng.uniform(0.5, 3.0, 50)]
    uv, _ = cam.project(p)
    back = cam.backproject(uv, p[:, 2])
    assert np.abs(back - p).max() < 1e-6


def test_backproject_inverts_a_strongly_distorted_lens_out_to_the_corners(rng):
    # a wide lens (k1 -0.35): OpenCV's default 5 undistortion iterations are off by > 1 px in the corners
    wide = PinholeCamera(1280, 720, 600.0, 600.0, 640.0, 360.0, (-0.35, 0.15, 0.001, -0.001, -0.03))
    xy = rng.uniform([-1.0, -0.55], [1.0, 0.55], (500, 2))
    p = np.c_[xy, np.ones(len(xy))]
    uv, _ = wide.project(p)
    assert np.abs(wide.undistort_px(uv) - xy).max() * wide.fx < 1e-3  # px


def test_points_behind_camera_are_nan(cam):
    uv, front = cam.project(np.array([[0, 0, -1.0], [0, 0, 1.0]]))
    assert not front[0] and np.isnan(uv[0]).all() and front[1]


def test_world_projection_uses_pose():
    cam = PinholeCamera(640, 480, 500, 500, 319.5, 239.5)
    T_world_cam = SE3(np.eye(3), [1.0, 0, 0])
    uv, _ = cam.project_world(T_world_cam, np.array([[1.0, 0, 2.0]]))
    assert np.allclose(uv, [[319.5, 239.5]])


def test_pixel_map_crop_resize_matches_camera_projection(rng):
    cam = load_camera("d455_color")
    pm = PixelMap.bottom_half(1280, 720, (912, 256))
    small = pm.apply_camera(cam)
    p = np.c_[rng.uniform(-0.5, 0.5, (20, 2)), rng.uniform(0.8, 2.0, 20)]
    uv_full, _ = cam.project(p)
    uv_small, _ = small.project(p)
    assert np.allclose(pm.forward(uv_full), uv_small, atol=1e-9)
    assert np.allclose(pm.inverse(pm.forward(uv_full)), uv_full, atol=1e-9)
    img = np.zeros((720, 1280, 3), np.uint8)
    assert pm.apply_image(img).shape == (256, 912, 3)
    assert PixelMap.from_dict(pm.to_dict()) == pm


def test_d455_defaults_from_the_paper():
    cam = load_camera("d455_color")
    assert (cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy) == (1280, 720, 637.08, 636.94, 646.66, 374.53)


def test_front_camera_mount_looks_forward_and_35deg_down():
    drone = load_drone()
    T = drone.cameras["front"].T_body_camera
    optical_axis_body = T.R @ np.array([0, 0, 1.0])
    assert np.allclose(T.t, [0.08, 0, 0])
    assert np.degrees(np.arcsin(-optical_axis_body[2])) == pytest.approx(35.0)
    assert optical_axis_body[0] > 0
    rear = drone.cameras["rear"].T_body_camera
    assert (rear.R @ [0, 0, 1.0])[0] < 0 and np.allclose(rear.t, [-0.08, 0, 0])
    # image x (right) of the level forward camera is body -y (right)
    assert np.allclose(R_FLU_OPTICAL @ [1, 0, 0], [0, -1, 0])
    assert drone.gripper.effective_longitudinal_length_m == 0.234


def test_invalid_camera_rejected():
    with pytest.raises(ValueError, match="focal"):
        PinholeCamera(640, 480, -1, 500, 320, 240)
