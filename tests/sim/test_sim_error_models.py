"""The simulator's error sources against their closed forms or golden values (issue 14).

VIO drift (OU velocity bias integrated into a position random walk, speed-dependent, plus a
per-flight scale error), Dryden-type gusts acting through the drag, the actuation delay, the
detector's persistent keypoint error, per-object seeding and the calibrated default config.
"""

import math

import numpy as np
import pytest

from fly.interfaces import Setpoint as VehicleSetpoint
from fly.sim import (
    DetectorErrorConfig,
    EstimateConfig,
    Gust,
    SimConfig,
    SimWorld,
    VehicleConfig,
    VioEstimate,
    WindConfig,
    flight_seed_sequence,
    gust_autocorrelation,
    load_default_sim_config,
    vio_drift_variance,
)
from fly.sim.config import default_sim_config_path
from fly.sim.detector import PersistentErrorSource, make_oracle_source
from fly.sim.quadrotor import Quadrotor
from softdrone_core.config import to_dict
from softdrone_core.errors import ConfigError
from softdrone_core.objects import load_object

G = 9.81


def _quiet_vio(**kw) -> EstimateConfig:
    return EstimateConfig(mode="vio", vio_position_noise_m=0.0, vio_velocity_noise_m_s=0.0, **kw)


# ---------------------------------------------------------------- VIO
def test_vio_drift_variance_at_hover_matches_the_ou_closed_form():
    sigma, tau, T, dt = 0.01, 2.0, 6.0, 0.005
    cfg = _quiet_vio(vio_bias_sigma_m_s=sigma, vio_bias_sigma_per_speed=0.0, vio_bias_time_constant_s=tau)
    drifts = []
    for seed in range(500):
        e = VioEstimate(cfg, np.random.default_rng(seed))
        for _ in range(int(T / dt)):
            e.update(dt, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        drifts.append(e.drift)
    var = np.var(np.array(drifts), axis=0)  # 3 axes x 500 flights
    expected = vio_drift_variance(sigma, tau, T)
    assert expected == pytest.approx(sigma**2 * tau**2 * (2 * 3 - 3 + 4 * math.exp(-3) - math.exp(-6)))
    np.testing.assert_allclose(var, expected, rtol=0.2)
    assert np.mean(var) == pytest.approx(expected, rel=0.1)


def test_vio_drift_variance_closed_form_limits():
    # short times: b ~ random walk, Var d ~ (2 sigma^2 / tau) t^3 / 3; long times: Var d ~ 2 sigma^2 tau t
    s, tau = 0.02, 2.0
    assert vio_drift_variance(s, tau, 0.01) == pytest.approx(2 * s * s / tau * 0.01**3 / 3, rel=0.01)
    assert vio_drift_variance(s, tau, 2000.0) == pytest.approx(2 * s * s * tau * 2000.0, rel=0.01)


def test_vio_drift_scales_with_sigma_0_plus_sigma_v_times_speed():
    """Common random numbers: the same seed at speed v drifts exactly (s0 + sv v) / s0 times the hover drift."""
    s0, sv, v = 0.002, 0.004, 2.5
    cfg = _quiet_vio(vio_bias_sigma_m_s=s0, vio_bias_sigma_per_speed=sv)
    hover, moving = VioEstimate(cfg, np.random.default_rng(4)), VioEstimate(cfg, np.random.default_rng(4))
    for _ in range(900):
        hover.update(0.01, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        moving.update(0.01, (0.0, 0.0, 1.0), (v, 0.0, 0.0))  # position held: no scale term anyway
    np.testing.assert_allclose(moving.drift, np.multiply(hover.drift, (s0 + sv * v) / s0), rtol=1e-9)


def test_vio_scale_error_drifts_in_proportion_to_the_displacement():
    cfg = _quiet_vio(vio_bias_sigma_m_s=0.0, vio_bias_sigma_per_speed=0.0, vio_scale_error_sigma=0.01)
    e = VioEstimate(cfg, np.random.default_rng(11))
    p0 = np.array([1.0, -2.0, 1.5])
    for k in range(301):
        p = p0 + np.array([0.02, 0.01, -0.001]) * k
        p_est, v_est, _ = e.update(0.01, tuple(p), (2.0, 1.0, -0.1))
    np.testing.assert_allclose(np.subtract(p_est, p), np.multiply(e.scale, p - p0), atol=1e-12)
    np.testing.assert_allclose(np.subtract(v_est, (2.0, 1.0, -0.1)), np.multiply(e.scale, (2.0, 1.0, -0.1)), atol=1e-12)
    scales = np.array([VioEstimate(cfg, np.random.default_rng(s)).scale for s in range(400)])
    assert scales.std() == pytest.approx(0.01, rel=0.1)


def test_vio_without_a_scale_error_repeats_the_old_stream():
    """Off by default, the scale error draws nothing: seeded flights without it are unchanged."""
    a = VioEstimate(EstimateConfig(mode="vio"), np.random.default_rng(3))
    b = VioEstimate(EstimateConfig(mode="vio", vio_scale_error_sigma=0.0), np.random.default_rng(3))
    assert a.scale == (0.0, 0.0, 0.0)
    for _ in range(20):
        assert a.update(0.01, (0, 0, 1), (1, 0, 0)) == b.update(0.01, (0, 0, 1), (1, 0, 0))


# ---------------------------------------------------------------- wind
def test_gusts_have_the_configured_std_and_exponential_autocorrelation():
    tau, dt = 0.5, 0.01
    g = Gust(WindConfig(gust_sigma_m_s=(1.0, 0.5, 0.25), gust_time_constant_s=tau), np.random.default_rng(0))
    u = np.array([g.update(dt) for _ in range(200_000)])
    np.testing.assert_allclose(u.std(axis=0), [1.0, 0.5, 0.25], rtol=0.05)
    lag = int(tau / dt)
    x = u[:, 0] - u[:, 0].mean()
    rho = float(np.mean(x[:-lag] * x[lag:]) / np.var(x))
    assert rho == pytest.approx(gust_autocorrelation(tau, tau), abs=0.03)
    assert gust_autocorrelation(tau, tau) == pytest.approx(math.exp(-1.0))


def test_wind_pushes_a_hovering_body_with_the_drag_of_the_air_relative_velocity():
    cfg = VehicleConfig(ground_effect=False, drag_linear_n_s_m=0.4, drag_quadratic_n_s2_m2=0.03)
    q = Quadrotor(cfg, p_world=(0, 0, 3.0))
    q.on_ground = False
    hover = cfg.mass_kg * G
    q.thrusts = [hover / 4] * 4
    q.wind_m_s = (2.0, 0.0, 0.0)
    q.step(0.002, hover, 0.0, 0.0, 0.0)
    force = 0.4 * 2.0 + 0.03 * 2.0 * 2.0  # c1 u + c2 |u| u
    assert q.v[0] / 0.002 == pytest.approx(force / cfg.mass_kg, rel=1e-9)


def test_seeded_world_without_wind_is_unchanged_by_the_wind_model():
    a = SimWorld(SimConfig(), np.random.default_rng(5), (0, 0, 1.0), airborne=True)
    b = SimWorld(
        SimConfig(wind=WindConfig(gust_sigma_m_s=(0.0, 0.0, 0.0))), np.random.default_rng(5), (0, 0, 1.0), airborne=True
    )
    assert a.wind is None and b.wind is None
    for w in (a, b):
        w.set_setpoint(VehicleSetpoint(0.0, [1.0, 0.0, 1.0]))
        w.advance(1.0)
    assert a.body.p == b.body.p


# ---------------------------------------------------------------- delay
def test_actuation_delay_applies_the_controller_output_n_steps_late():
    cfg = SimConfig(vehicle=VehicleConfig(actuation_delay_s=0.02))  # 10 physics steps at 500 Hz
    w = SimWorld(cfg, np.random.default_rng(0), (0, 0, 1.0), airborne=True)
    computed, applied = [], []
    step = w.body.step

    def record(dt, f, mx, my, mz, motors_on=True):
        applied.append((f, mx, my, mz))
        return step(dt, f, mx, my, mz, motors_on)

    w.body.step = record
    w.set_setpoint(VehicleSetpoint(0.0, [0.5, 0.0, 1.2]))
    for _ in range(60):
        w.step()
        computed.append(w._cmd)
    assert applied[10:] == computed[:-10]
    assert applied[:10] == [(0.0, 0.0, 0.0, 0.0)] * 10  # nothing had been computed 20 ms before arming


def test_actuation_delay_is_validated():
    with pytest.raises(ConfigError, match="actuation_delay_s"):
        VehicleConfig(actuation_delay_s=-0.01)


# ---------------------------------------------------------------- detector
def test_persistent_keypoint_error_is_the_same_offset_in_every_frame():
    from fly.perception.types import CameraFrame
    from softdrone_core.camera import load_drone
    from softdrone_core.transforms import SE3

    obj = load_object("medkit")
    cam = load_drone().cameras["front"].camera
    T_cam_obj = SE3(np.eye(3), (0.0, 0.0, 2.0)) @ SE3.from_yaw(0.3)
    cfg = DetectorErrorConfig(pixel_sigma_px=0.0, depth_sigma_m=0.0, keypoint_bias_px=4.0, depth_scale_sigma=0.02)
    src = make_oracle_source(obj, cfg, np.random.default_rng(1))
    assert isinstance(src, PersistentErrorSource)
    clean = make_oracle_source(
        obj, DetectorErrorConfig(pixel_sigma_px=0.0, depth_sigma_m=0.0), np.random.default_rng(1)
    )
    frames = [src.detect(CameraFrame(0.1 * k, cam, truth=T_cam_obj)) for k in range(3)]
    ref = clean.detect(CameraFrame(0.0, cam, truth=T_cam_obj))
    seen = np.isfinite(ref.uv_px[:, 0])
    assert seen.sum() >= 4
    for f in frames:
        np.testing.assert_allclose(f.uv_px[seen] - ref.uv_px[seen], src.bias_px[seen], atol=1e-9)
        np.testing.assert_allclose(f.depth_m[seen], ref.depth_m[seen] * src.depth_scale, rtol=1e-12)
    biases = np.concatenate(
        [PersistentErrorSource(clean, cfg, 50, np.random.default_rng(s)).bias_px for s in range(20)]
    )
    assert biases.std() == pytest.approx(4.0, rel=0.1)


def test_default_detector_errors_leave_the_plain_oracle():
    src = make_oracle_source(load_object("box"), DetectorErrorConfig(), np.random.default_rng(0))
    assert not isinstance(src, PersistentErrorSource) and src.config.pixel_sigma_px == 1.0


# ---------------------------------------------------------------- seeding
def test_objects_draw_independent_streams_from_the_same_trial_seed():
    draws = {
        name: np.random.default_rng(flight_seed_sequence(3, name).spawn(7)[1]).standard_normal(4)
        for name in ("medkit", "box", "bottle")
    }
    assert not np.allclose(draws["medkit"], draws["box"]) and not np.allclose(draws["box"], draws["bottle"])
    again = np.random.default_rng(flight_seed_sequence(3, "box").spawn(7)[1]).standard_normal(4)
    np.testing.assert_array_equal(again, draws["box"])


# ---------------------------------------------------------------- sim.yaml
def test_calibrated_sim_yaml_loads_and_turns_the_error_sources_on():
    cfg = load_default_sim_config()
    assert default_sim_config_path().name == "sim.yaml"
    assert cfg.calibration["script"] == "benchmarks/calibrate_sim.py"
    assert min(cfg.wind.gust_sigma_m_s) > 0 and cfg.detector.keypoint_bias_px > 0
    assert cfg.estimate.vio_scale_error_sigma > 0 and cfg.vehicle.actuation_delay_s > 0
    fitted = cfg.calibration["fitted"]
    assert cfg.estimate.vio_bias_sigma_m_s == pytest.approx(fitted["vio_bias_sigma_m_s"])
    assert cfg.wind.gust_sigma_m_s[0] == pytest.approx(fitted["gust_sigma_m_s"])
    measured = cfg.calibration["detector_measured"]  # the oracle's errors: measured on the shipped detector (issue 14)
    assert measured["flights"] > 0 and "keypoint_bias_px" not in fitted
    for k in ("pixel_sigma_px", "keypoint_bias_px", "outlier_prob", "dropout_prob"):
        assert getattr(cfg.detector, k) == pytest.approx(measured[k]), k
    assert to_dict(cfg)["calibration"] == cfg.calibration  # recorded with the config in flight.yaml


def test_overrides_merge_over_the_calibrated_file_field_by_field(tmp_path):
    base = load_default_sim_config()
    cfg = load_default_sim_config({"wind": {"gust_time_constant_s": 0.5}, "estimate": {"mode": "vio"}})
    assert cfg.wind.gust_time_constant_s == 0.5
    assert cfg.wind.gust_sigma_m_s == base.wind.gust_sigma_m_s  # the rest of the section stays calibrated
    assert cfg.vehicle == base.vehicle
    with pytest.raises(ConfigError, match=r"wind\.gust_sigma"):
        load_default_sim_config({"wind": {"gust_sigma": 1.0}})
    bad = tmp_path / "sim.yaml"
    bad.write_text("vehicle: {thrust_to_weight: 0.5}\n")
    with pytest.raises(ConfigError, match="thrust_to_weight"):
        load_default_sim_config(path=bad)


def test_every_flight_config_starts_from_sim_yaml_and_records_its_calibration():
    from fly.app.config import load_flight_config

    base = load_default_sim_config()
    cfg = load_flight_config(sets={"sim.wind.gust_time_constant_s": 0.5})
    assert cfg.sim.wind.gust_time_constant_s == 0.5 and cfg.sim.wind.gust_sigma_m_s == base.wind.gust_sigma_m_s
    assert cfg.sim.detector == base.detector and cfg.sim.estimate == base.estimate
    assert to_dict(cfg)["sim"]["calibration"]["script"] == "benchmarks/calibrate_sim.py"  # -> flight.yaml
