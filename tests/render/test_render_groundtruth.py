"""The renderer's images agree with its ground truth: keypoints, depth, board corners, occlusion."""

import cv2
import numpy as np
import pytest

from softdrone_core.camera import load_camera
from softdrone_core.objects import load_object
from softdrone_core.render import (
    LABEL_BOARD,
    LABEL_OBJECT,
    LABEL_OCCLUDER,
    DepthNoise,
    Renderer,
    Scene,
    depth_sigma_m,
    look_at,
)
from softdrone_core.render_scene import scene_look_target
from softdrone_core.transforms import SE3


def _board_view(scene, height_m=0.9):
    b = scene.board
    ctr = (b.T_world_board @ b.corners_board()).mean(axis=0)
    return look_at(ctr + np.array([0.15, -0.45, height_m]), ctr), ctr


def test_board_pixels_depth_equals_plane_distance_within_noise_model(tabletop, small_camera):
    scene, r = tabletop
    T_wc, _ = _board_view(scene)
    f = r.render(small_camera, T_wc, np.random.default_rng(0))
    m = (f.labels == LABEL_BOARD) & (f.depth_mm > 0)
    assert m.sum() > 2000
    # true optical z of the board's printed plane along each pixel ray, from the poses alone
    v, u = np.nonzero(m)
    rays = small_camera.rays(np.stack([u, v], axis=1).astype(float))
    T_cb = T_wc.inverse() @ scene.board.T_world_board
    n_c = T_cb.R[:, 2]
    z_true = (n_c @ T_cb.t) / (rays @ n_c) * rays[:, 2]
    res = f.depth_mm[m] / 1000.0 - z_true
    sigma = depth_sigma_m(z_true, scene.depth_noise)
    assert np.mean(np.abs(res) <= 4 * sigma + 0.0006) > 0.995
    # the noise is really there and has the modelled size
    assert 0.7 < np.std(res) / np.sqrt(np.mean(sigma**2) + 0.0003**2 / 3) < 1.3


def test_noise_off_gives_exact_quantised_depth_and_holes_only_out_of_range(tabletop, small_camera):
    scene, r = tabletop
    T_wc, _ = _board_view(scene)
    f = r.render(small_camera, T_wc, noise=False)
    z = f.depth_true_m
    ok = np.isfinite(z) & (z >= small_camera.depth_min_m) & (z <= small_camera.depth_max_m)
    assert np.array_equal(f.depth_mm > 0, ok)
    assert np.abs(f.depth_mm[ok] / 1000.0 - z[ok]).max() <= 0.0005 + 1e-6


def test_depth_holes_appear_at_depth_edges(tabletop, small_camera):
    scene, r = tabletop
    T_wc = look_at(scene_look_target(scene) + [0.0, -0.7, 0.6], scene_look_target(scene))
    f = r.render(small_camera, T_wc, np.random.default_rng(1))
    z = np.nan_to_num(f.depth_true_m, nan=100.0)
    m = scene.depth_noise
    thr = 1.5 * (m.edge_jump_m + m.edge_jump_rel * np.minimum(z, 10.0))
    jump = np.zeros(z.shape, bool)
    jump[:, 1:] |= np.abs(np.diff(z, axis=1)) > thr[:, 1:]
    jump[1:, :] |= np.abs(np.diff(z, axis=0)) > thr[1:, :]
    inside = np.isfinite(f.depth_true_m) & (f.depth_true_m < small_camera.depth_max_m)
    assert jump.sum() > 50
    assert np.mean(f.depth_mm[jump & inside] == 0) > 0.8  # edges are holes
    assert np.mean(f.depth_mm[~jump & inside] == 0) < 0.05  # elsewhere rare dropouts only


def test_checkerboard_corners_are_detected_at_their_projected_pixels(tabletop):
    scene, r = tabletop
    cam = load_camera("d455_color").resize(640, 360)
    T_wc, _ = _board_view(scene, 0.8)
    f = r.render(cam, T_wc, np.random.default_rng(2))
    gray = cv2.cvtColor(f.rgb, cv2.COLOR_RGB2GRAY)
    ok, c = cv2.findChessboardCorners(gray, (scene.board.cols, scene.board.rows))
    assert ok
    c = cv2.cornerSubPix(gray, c, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4))
    c = c.reshape(-1, 2)
    uv, _ = cam.project_world(T_wc, scene.board.T_world_board @ scene.board.corners_board())
    err = min(np.linalg.norm(c - uv, axis=1).mean(), np.linalg.norm(c[::-1] - uv, axis=1).mean())
    assert err < 0.15


def test_visible_keypoints_lie_on_the_rendered_object_surface(tabletop, small_camera):
    scene, r = tabletop
    tgt = scene.T_world_object.t
    T_wc = look_at(tgt + [-0.3, -0.5, 0.5], tgt)
    f = r.render(small_camera, T_wc, noise=False)
    vis = f.keypoints_vis == 2
    assert vis.sum() >= 5
    for (u, v), z in zip(f.keypoints_uv_px[vis], f.keypoints_p_cam[vis, 2]):
        iu, iv = int(round(u)), int(round(v))
        patch = f.depth_true_m[max(iv - 1, 0) : iv + 2, max(iu - 1, 0) : iu + 2]
        assert np.nanmin(np.abs(patch - z)) < 0.01
        assert (f.labels[max(iv - 1, 0) : iv + 2, max(iu - 1, 0) : iu + 2] == LABEL_OBJECT).any()


def test_keypoints_hidden_by_the_occluder_get_v1_and_the_occluder_in_front(tabletop, small_camera):
    scene, r = tabletop
    assert scene.occluders
    p_occ = scene.occluders[0].T_world_prop.t
    tgt = scene.T_world_object.t + [0, 0, 0.04]
    eye = tgt + 2.2 * (p_occ - tgt) * [1, 1, 0] + [0, 0, 0.2]  # low, behind the occluder
    T_wc = look_at(eye, tgt)
    f = r.render(small_camera, T_wc, noise=False)
    hidden = (f.keypoints_vis == 1) & (f.keypoints_occluder == "scene")
    assert hidden.sum() >= 2
    for (u, v), z in zip(f.keypoints_uv_px[hidden], f.keypoints_p_cam[hidden, 2]):
        iu, iv = int(round(u)), int(round(v))
        if 0 <= iu < small_camera.width and 0 <= iv < small_camera.height:
            assert f.depth_true_m[iv, iu] < z - 0.003
            assert f.labels[iv, iu] != LABEL_OBJECT
    assert (f.labels == LABEL_OCCLUDER).any()


def test_object_pose_override_moves_keypoints_and_object_pixels(tabletop, small_camera):
    scene, r = tabletop
    tgt = scene.T_world_object.t
    T_wc = look_at(tgt + [0.0, -0.6, 0.6], tgt)
    f0 = r.render(small_camera, T_wc, noise=False)
    T_moved = SE3(scene.T_world_object.R, scene.T_world_object.t + [0.06, 0.0, 0.0])
    f1 = r.render(small_camera, T_wc, noise=False, T_world_object=T_moved)
    uv_expect, _ = small_camera.project_world(T_wc, T_moved @ scene.obj.keypoints_m)
    assert np.allclose(f1.keypoints_uv_px, uv_expect, atol=1e-9)
    u0 = np.nonzero(f0.labels == LABEL_OBJECT)[1].mean()
    u1 = np.nonzero(f1.labels == LABEL_OBJECT)[1].mean()
    assert u1 - u0 > 5  # world +x is image right when looking along +y


def test_motion_blur_softens_the_image(tabletop, small_camera):
    scene, r = tabletop
    T_wc, _ = _board_view(scene)
    sharp = r.render(small_camera, T_wc, noise=False)
    blurred = r.render(small_camera, T_wc, noise=False, blur_from=T_wc @ SE3.from_rotvec([0, 0.03, 0]))

    def energy(img):
        g = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(float)
        return np.mean(np.abs(np.diff(g, axis=1)))

    assert energy(blurred.rgb) < 0.8 * energy(sharp.rgb)
    assert np.array_equal(blurred.depth_mm, sharp.depth_mm)


@pytest.mark.parametrize("name", ["bottle", "box"])
def test_other_targets_render_with_keypoints_on_their_surface(name, small_camera):
    obj = load_object(name)
    scene = Scene(obj=obj, T_world_object=SE3.from_yaw(0.4, (0.0, 0.0, 0.0)), ground=True)
    r = Renderer(scene)
    T_wc = look_at([0.5, -0.4, 0.5], [0.0, 0.0, 0.05])
    f = r.render(small_camera, T_wc, noise=False)
    assert (f.labels == LABEL_OBJECT).sum() > 200
    assert (f.keypoints_vis == 2).sum() >= 3


def test_depth_sigma_grows_with_the_square_of_range():
    m = DepthNoise()
    assert depth_sigma_m(2.0, m) == pytest.approx(4 * depth_sigma_m(1.0, m))
    assert 0.001 <= depth_sigma_m(1.0, m) <= 0.004  # D455: about 2 mm at 1 m


def test_render_function_reuses_one_renderer_per_scene(small_camera):
    from softdrone_core.render import render, renderer_for

    scene = Scene(obj=load_object("medkit"), ground=True)
    r1 = renderer_for(scene)
    f = render(scene, small_camera, look_at([0.4, -0.4, 0.4], [0, 0, 0.03]), np.random.default_rng(0))
    assert renderer_for(scene) is r1
    assert f.rgb.shape == (180, 320, 3) and f.rgb.dtype == np.uint8
    assert f.depth_mm.shape == (180, 320) and f.depth_mm.dtype == np.uint16
    assert renderer_for(Scene(obj=load_object("medkit"))) is not r1


def test_non_finite_camera_pose_is_refused(small_camera):
    r = Renderer(Scene(ground=True))
    bad = SE3(np.eye(3), [np.nan, 0.0, 1.0])
    with pytest.raises(ValueError, match="T_world_cam is not finite"):
        r.render(small_camera, bad)


def test_distorted_camera_rays_project_back_onto_their_pixels():
    from dataclasses import replace

    cam = replace(load_camera("d455_color").resize(160, 90), distortion=(-0.12, 0.05, 0.001, -0.001, 0.0))
    r = Renderer(Scene(ground=True))
    d_cam = r._rays_cam(cam)[0]
    v, u = np.mgrid[0:90, 0:160]
    uv, _ = cam.project(d_cam.astype(float))
    assert np.abs(uv - np.stack([u.ravel(), v.ravel()], axis=1)).max() < 1e-3


def test_lamp_lights_the_table_unevenly(small_camera):
    from dataclasses import replace

    from softdrone_core.render import LABEL_TABLE, Lighting, Table

    base = Lighting(shadows=False, vignetting=0.0, specular=0.0)
    scene = Scene(table=Table(SE3(np.eye(3), (0, 0, 0.75))), ground=True, lighting=base)
    r = Renderer(scene)
    T_wc = look_at([0.0, -0.9, 1.6], [0.0, 0.0, 0.75])
    f0 = r.render(small_camera, T_wc, noise=False)
    f1 = r.render(
        small_camera, T_wc, noise=False, lighting=replace(base, lamp_world=(-0.5, 0.0, 1.0), lamp_intensity=0.05)
    )
    gain = f1.rgb.astype(float).mean(axis=2) - f0.rgb.astype(float).mean(axis=2)
    table = f0.labels == LABEL_TABLE
    u = np.nonzero(table)[1]
    left = gain[table][u < np.percentile(u, 25)].mean()
    right = gain[table][u > np.percentile(u, 75)].mean()
    assert left > 2 * right > 0  # the lamp hangs over the left end of the table


def test_a_row_band_render_equals_the_full_render_in_its_rows_and_is_empty_elsewhere(tabletop, small_camera):
    scene, r = tabletop
    T_wc = look_at(scene_look_target(scene) + [0.0, -0.7, 0.6], scene_look_target(scene))
    full = r.render(small_camera, T_wc, noise=False)
    v0, v1 = 85, 180  # a bottom-half detector's crop, widened by a depth window
    band = r.render(small_camera, T_wc, noise=False, rows=(v0, v1))
    assert band.rgb.shape == full.rgb.shape and band.depth_mm.shape == full.depth_mm.shape
    np.testing.assert_array_equal(band.depth_mm[v0:v1], full.depth_mm[v0:v1])
    np.testing.assert_array_equal(band.labels[v0:v1], full.labels[v0:v1])
    assert np.abs(band.rgb[v0:v1].astype(int) - full.rgb[v0:v1]).max() <= 1  # the board's filter width at the band edge
    assert (full.depth_mm[:v0] > 0).any() and not (band.depth_mm[:v0] > 0).any()
    assert not band.rgb[:v0].any() and np.isnan(band.depth_true_m[:v0]).all()
    np.testing.assert_array_equal(band.keypoints_uv_px, full.keypoints_uv_px)  # truth is for the whole image
    with pytest.raises(ValueError, match="no row"):
        r.render(small_camera, T_wc, rows=(200, 300))
