"""TargetEstimator: oracle keypoints through back-projection, registration, odometry and the smoother."""

import numpy as np
import pytest

from fly.interfaces import TargetTracker
from fly.perception.estimator import EstimatorConfig, TargetEstimator
from fly.perception.keypoint_sources import OracleConfig, OracleKeypointSource
from fly.perception.synthetic import constant_velocity_target
from fly.perception.types import CameraFrame
from softdrone_core.camera import PinholeCamera, mount_transform
from softdrone_core.objects import load_object
from softdrone_core.transforms import SE3

CAM = PinholeCamera(640, 480, 600.0, 600.0, 319.5, 239.5)
T_BODY_CAMERA = mount_transform([0.1, 0.0, -0.05], 0.0, 30.0)


def _body_pose(t, target):
    """A drone 1.5 m behind and 0.8 m above the target, following it, yawed towards it."""
    p_obj = target(t).t
    return SE3.from_yaw(0.0, p_obj + [-1.5, 0.0, 0.8])


def _run(source, seconds=3.0, depth_image=False, config=None):
    obj = load_object("medkit")
    est = TargetEstimator(obj, source, T_BODY_CAMERA, config)
    out = []
    for i in range(int(seconds * 30)):
        t = i / 30
        T_wb = _body_pose(t, constant_velocity_target)
        depth = None
        if depth_image:  # a flat plane 1 m too far: only used to check it is read
            depth = np.full((CAM.height, CAM.width), 2.7, np.float32)
        e = est.update(CameraFrame(t, CAM, depth_m=depth), T_wb)
        out.append((t, e, est.last_record))
    return out


def _oracle(**kw):
    return OracleKeypointSource(load_object("medkit"), OracleConfig(**kw), T_world_object_fn=constant_velocity_target)


def test_estimator_is_a_target_tracker():
    assert isinstance(TargetEstimator(load_object("medkit"), _oracle()), TargetTracker)


def test_estimator_tracks_a_moving_target_seen_by_a_moving_drone():
    out = _run(_oracle(pixel_sigma_px=1.0, depth_sigma_m=0.005, dropout_prob=0.1, outlier_prob=0.1, seed=5))
    assert out[0][2].status == "reset" and all(r.status in ("ok", "gated") for _, _, r in out[1:])
    late = [(t, e) for t, e, _ in out if t >= 2.0]
    pos_err = [np.linalg.norm(e.T_world_object.t - constant_velocity_target(t).t) for t, e in late]
    vel_err = [np.linalg.norm(e.v_world - [0.3, 0, 0]) for _, e in late]
    assert np.median(pos_err) < 0.02 and np.sqrt(np.mean(np.square(vel_err))) < 0.05
    assert all(e.valid and e.num_inliers >= 3 for _, e in late)


def test_prediction_extrapolates_the_motion():
    obj = load_object("medkit")
    est = TargetEstimator(obj, _oracle(pixel_sigma_px=0.5, depth_sigma_m=0.002), T_BODY_CAMERA)
    assert est.predict(0.0) is None
    for i in range(90):
        est.update(CameraFrame(i / 30, CAM), _body_pose(i / 30, constant_velocity_target))
    p = est.predict(3.2)
    assert p.stamp_s == pytest.approx(3.2)
    assert np.linalg.norm(p.T_world_object.t - constant_velocity_target(3.2).t) < 0.03
    assert p.age_s == pytest.approx(3.2 - 89 / 30)
    est.reset()
    assert est.predict(3.2) is None


def test_frames_without_keypoints_keep_the_last_estimate_and_age_it():
    obj = load_object("medkit")
    est = TargetEstimator(obj, _oracle(), T_BODY_CAMERA)
    est.update(CameraFrame(0.0, CAM), _body_pose(0.0, constant_velocity_target))
    away = SE3.from_yaw(np.pi, _body_pose(0.0, constant_velocity_target).t)  # looking away
    e = est.update(CameraFrame(1.0, CAM), away)
    assert est.last_record.status == "no_keypoints" and not e.valid and e.age_s == pytest.approx(1.0)


def test_depth_image_wins_over_oracle_depths_unless_disabled():
    # the fixed 10 mm bound: with 3-sigma depth-noise bounds at 2.7 m (44 mm) part of a flat plane fits the med-kit
    rec_img = _run(
        _oracle(pixel_sigma_px=0.0, depth_sigma_m=0.0),
        0.1,
        depth_image=True,
        config=EstimatorConfig(depth_sigma_k_per_m=None),
    )[0][2]
    assert rec_img.status == "registration_invalid"  # a flat plane is not the object
    obj = load_object("medkit")
    est = TargetEstimator(
        obj, _oracle(pixel_sigma_px=0.0, depth_sigma_m=0.0), T_BODY_CAMERA, EstimatorConfig(use_depth_image=False)
    )
    est.update(CameraFrame(0.0, CAM, depth_m=np.full((480, 640), 2.7)), _body_pose(0.0, constant_velocity_target))
    assert est.last_record.status == "reset"


def test_make_estimator_builds_the_oracle_without_a_model():
    from fly.perception.estimator import make_estimator

    est = make_estimator(
        "medkit",
        T_BODY_CAMERA,
        T_world_object_fn=constant_velocity_target,
        oracle=OracleConfig(pixel_sigma_px=0.0, depth_sigma_m=0.0),
    )
    e = est.update(CameraFrame(0.0, CAM), _body_pose(0.0, constant_velocity_target))
    assert np.linalg.norm(e.T_world_object.t - constant_velocity_target(0.0).t) < 1e-6


def test_estimator_config_loads_nested_sections_and_names_bad_fields():
    from softdrone_core.config import from_dict
    from softdrone_core.errors import ConfigError

    cfg = from_dict({"smoother": {"lag_s": 2.0}, "registration": {"noise_bound_m": 0.02}}, EstimatorConfig)
    assert cfg.smoother.lag_s == 2.0 and cfg.registration.noise_bound_m == 0.02
    with pytest.raises(ConfigError, match="unknown field 'smoother.lag'"):
        from_dict({"smoother": {"lag": 2.0}}, EstimatorConfig, source="fly.yaml")
    with pytest.raises(ConfigError, match="lag_s must be > 0"):
        from_dict({"smoother": {"lag_s": -1.0}}, EstimatorConfig, source="fly.yaml")


def test_depth_noise_bounds_grow_with_range_and_never_undercut_the_fixed_bound():
    from fly.perception.estimator import depth_noise_bounds
    from fly.perception.registration import RegistrationConfig
    from softdrone_core.render import DepthNoise

    assert EstimatorConfig().depth_sigma_k_per_m == DepthNoise().sigma_k_per_m  # the sensor model the renderer draws
    c, s = depth_noise_bounds(np.array([0.5, 2.7, np.nan]), RegistrationConfig(), 0.002, 3.0)
    assert c[0] == pytest.approx(0.01) and s[0] == pytest.approx(0.003)  # near: the paper's c and sigma
    assert c[1] == pytest.approx(3 * 0.002 * 2.7**2) and s[1] == pytest.approx(0.002 * 2.7**2)
    assert np.isnan(c[2])


@pytest.fixture
def registered(monkeypatch):
    """What the estimator hands the registration: ``{"bounds": per-point bounds or None, "z": point depths}``."""
    import fly.perception.estimator as E

    seen = {}
    real = E.register

    def spy(a, b, cfg, bounds=None, sigmas=None):
        seen["bounds"], seen["z"] = bounds, b[:, 2]
        return real(a, b, cfg, bounds, sigmas)

    monkeypatch.setattr(E, "register", spy)
    return seen


@pytest.mark.parametrize("depth_image,k", [(True, 0.002), (True, None), (False, 0.002)])
def test_per_point_bounds_only_for_points_from_a_depth_image(registered, depth_image, k):
    seen = registered
    obj = load_object("medkit")
    est = TargetEstimator(
        obj, _oracle(pixel_sigma_px=0.0, depth_sigma_m=0.0), T_BODY_CAMERA, EstimatorConfig(depth_sigma_k_per_m=k)
    )
    depth = np.full((480, 640), 2.7, np.float32) if depth_image else None
    est.update(CameraFrame(0.0, CAM, depth_m=depth), _body_pose(0.0, constant_velocity_target))
    if depth_image and k is not None:
        ok = np.isfinite(seen["z"])
        np.testing.assert_allclose(seen["bounds"][ok], np.maximum(0.01, 3 * k * seen["z"][ok] ** 2))
    else:  # per-keypoint depths (or no model): the fixed c, as before
        assert seen["bounds"] is None


class _HalfTurnedEveryOtherFrame:
    """The oracle, with every other frame labelled in the half-turned pose (as a detector labels a symmetric
    object in its canonical pose when the camera passes the object's side)."""

    name = "half-turned"

    def __init__(self, obj, source):
        self.obj, self.source, self.n = obj, source, 0
        self.perm = np.array(load_object("medkit").symmetries[0][1])

    def detect(self, frame, T_world_camera=None):
        from dataclasses import replace

        kp = self.source.detect(frame, T_world_camera=T_world_camera)
        self.n += 1
        if self.n % 2:
            return kp

        def take(a):
            if a is None:
                return None
            paired = (self.perm >= 0).reshape((-1,) + (1,) * (a.ndim - 1))
            return np.where(paired, a[np.maximum(self.perm, 0)], np.nan)

        return replace(
            kp, uv_px=take(kp.uv_px), confidence=np.nan_to_num(take(kp.confidence)), depth_m=take(kp.depth_m)
        )


@pytest.mark.parametrize("symmetric", [True, False])
def test_a_symmetric_objects_half_turned_measurements_join_the_track(symmetric):
    """With the med-kit's declared symmetry the half-turned frames resolve to the track's pose and every one is
    used; for an object that declares none the smoother's gate throws half the frames away (what the
    resolution prevents)."""
    from dataclasses import replace

    obj = load_object("medkit")
    if not symmetric:
        obj = replace(obj, symmetries=())
    src = _HalfTurnedEveryOtherFrame(obj, _oracle(pixel_sigma_px=0.5, depth_sigma_m=0.002, seed=2))
    est = TargetEstimator(obj, src, T_BODY_CAMERA)
    yaw_err, status = [], []
    for i in range(60):
        t = i / 30
        e = est.update(CameraFrame(t, CAM), _body_pose(t, constant_velocity_target))
        status.append(est.last_record.status)
        if t >= 1.0:
            yaw_err.append(abs(np.degrees(e.T_world_object.yaw() - constant_velocity_target(t).yaw())))
    assert max(yaw_err) < 3.0
    if symmetric:
        assert status[0] == "reset" and all(s == "ok" for s in status[1:])
    else:
        assert status.count("gated") >= 25


def test_a_keypoint_pixel_error_widens_each_points_bound_by_its_sideways_error():
    """sigma_xy = z sigma_px / f joins the depth sigma: bound max(c, 3 hypot(k z^2, z sigma_px / f))."""
    from fly.perception.estimator import depth_noise_bounds
    from fly.perception.registration import RegistrationConfig

    z = np.array([0.5, 1.5, 3.0])
    rad = 8.0 / 640.0  # 8 px at f = 640 px
    c, s = depth_noise_bounds(z, RegistrationConfig(), 0.002, 3.0, rad)
    expect = np.hypot(0.002 * z**2, rad * z)
    np.testing.assert_allclose(s, np.maximum(0.003, expect))
    np.testing.assert_allclose(c, np.maximum(0.01, 3 * expect))
    assert c[1] == pytest.approx(3 * np.hypot(0.0045, 0.01875))  # 5.8 cm at 1.5 m: 8 px dwarfs the depth noise
    with pytest.raises(ValueError, match="keypoint_sigma_px_at_912"):
        EstimatorConfig(keypoint_sigma_px_at_912=0.0)


def test_the_estimator_passes_the_keypoint_pixel_error_in_this_cameras_pixels(registered):
    seen = registered
    cfg = EstimatorConfig(keypoint_sigma_px_at_912=9.12)  # 9.12 px at 912 = 6.4 px in the 640 px camera
    est = TargetEstimator(load_object("medkit"), _oracle(pixel_sigma_px=0.0, depth_sigma_m=0.0), T_BODY_CAMERA, cfg)
    est.update(
        CameraFrame(0.0, CAM, depth_m=np.full((480, 640), 2.7, np.float32)), _body_pose(0.0, constant_velocity_target)
    )
    ok = np.isfinite(seen["z"])
    z = seen["z"][ok]
    np.testing.assert_allclose(seen["bounds"][ok], np.maximum(0.01, 3 * np.hypot(0.002 * z**2, z * 6.4 / CAM.fx)))


def test_a_stated_pixel_error_widens_the_bounds_of_points_with_the_sources_own_depths(registered):
    """Without a depth image (the simulator's oracle gives its depths) the pixel term alone: max(c, 3 z sigma / f)."""
    seen = registered
    cfg = EstimatorConfig(keypoint_sigma_px_at_912=9.12)  # 6.4 px in the 640 px camera
    est = TargetEstimator(load_object("medkit"), _oracle(pixel_sigma_px=0.0, depth_sigma_m=0.0), T_BODY_CAMERA, cfg)
    est.update(CameraFrame(0.0, CAM), _body_pose(0.0, constant_velocity_target))
    ok = np.isfinite(seen["z"])
    np.testing.assert_allclose(seen["bounds"][ok], np.maximum(0.01, 3 * seen["z"][ok] * 6.4 / CAM.fx))


def test_the_calibrated_oracle_registers_most_frames_when_its_error_is_stated():
    """sample_data/sim.yaml's oracle carries the shipped detector's errors (~8 px per axis at 1280 px): at
    2.5 m that moves a point ~3 cm sideways, past the paper's 10 mm bound, and most frames failed to register
    (measured in flights: three in four). Told the oracle's error, as a flight's resolved config tells it,
    the registration keeps nearly every frame."""
    from fly.sim.config import load_default_sim_config
    from fly.sim.detector import make_oracle_source
    from softdrone_core.camera import load_drone

    det = load_default_sim_config().detector
    mount = load_drone().cameras["front"]
    obj = load_object("bottle")
    T_world_obj = SE3.from_yaw(0.3, [0.0, 0.0, 0.75])
    T_world_body = SE3.from_yaw(0.3, [-2.0, 0.0, 2.1])  # the observation point: 2 m back, 1.35 m above
    T_cam_obj = (T_world_body @ mount.T_body_camera).inverse() @ T_world_obj

    def valid_share(config):
        est = TargetEstimator(obj, make_oracle_source(obj, det, np.random.default_rng(3)), mount.T_body_camera, config)
        ok = 0
        for k in range(90):
            est.update(CameraFrame(k / 30, mount.camera, truth=T_cam_obj), T_world_body)
            ok += est.last_record.status in ("ok", "reset", "gated")
        return ok / 90

    told = valid_share(EstimatorConfig(keypoint_sigma_px_at_912=det.keypoint_sigma_px_at_912()))
    untold = valid_share(EstimatorConfig())
    assert told >= 0.9, (told, untold)
    assert untold < 0.6, (told, untold)


class _MostlyElsewhere:
    """The oracle's exact keypoints, of which all but ``keep`` are scattered onto other things: 20-60 px away and
    0.2-0.6 m deeper, each its own way (the detector's keypoints on the table beside a small, far target)."""

    def __init__(self, keep: int):
        self.inner, self.keep = _oracle(pixel_sigma_px=0.0, depth_sigma_m=0.0), keep
        rng = np.random.default_rng(2)
        n = 10 - keep
        ang = rng.uniform(0, 2 * np.pi, n)
        self.duv = rng.uniform(20, 60, n)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        self.dz = rng.uniform(0.2, 0.6, n)

    def detect(self, frame, T_world_camera=None):
        kp = self.inner.detect(frame, T_world_camera)
        uv, depth = kp.uv_px.copy(), kp.depth_m.copy()
        uv[self.keep :] += self.duv
        depth[self.keep :] += self.dz
        return type(kp)(uv, kp.confidence, depth)


@pytest.mark.parametrize("keep, status", [(4, "registration_invalid"), (6, "reset")])
def test_with_widened_bounds_a_pose_needs_half_the_detected_keypoints(keep, status):
    """Told the detector's pixel error (5.7 px at 912: bounds of ~3 cm at 2 m), a pose that four of ten keypoints
    agree on is refused, six of ten is a measurement; without the pixel term (the paper's 10 mm bound) the four
    still make a pose, as they do with the rule off."""
    told = EstimatorConfig(keypoint_sigma_px_at_912=5.66)
    rec = _run(_MostlyElsewhere(keep), 0.05, config=told)[0][2]
    assert rec.status == status and rec.num_detected == 10
    assert _run(_MostlyElsewhere(keep), 0.05, config=EstimatorConfig())[0][2].status == "reset"
    off = EstimatorConfig(keypoint_sigma_px_at_912=5.66, min_inlier_share=0.0)
    assert _run(_MostlyElsewhere(keep), 0.05, config=off)[0][2].status == "reset"


def test_the_estimator_counts_its_frames_by_status_and_the_consensus_refusals():
    est = TargetEstimator(
        load_object("medkit"), _MostlyElsewhere(4), T_BODY_CAMERA, EstimatorConfig(keypoint_sigma_px_at_912=5.66)
    )
    for i in range(3):
        est.update(CameraFrame(i / 30, CAM), _body_pose(i / 30, constant_velocity_target))
    away = SE3.from_yaw(np.pi, _body_pose(0.1, constant_velocity_target).t)
    est.update(CameraFrame(0.1, CAM), away)
    assert est.status_summary() == {
        "frames": 4,
        "statuses": {"no_keypoints": 1, "registration_invalid": 3},
        "no_consensus": 3,
    }
    est.reset()
    assert est.status_summary() == {"frames": 0, "statuses": {}, "no_consensus": 0}
