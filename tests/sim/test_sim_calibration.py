"""benchmarks/calibrate_sim.py: the fit recovers known parameters from the error magnitudes they produce."""

import importlib.util
import pathlib
from dataclasses import replace

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cal():
    spec = importlib.util.spec_from_file_location("calibrate_sim", ROOT / "benchmarks" / "calibrate_sim.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_vio_fit_recovers_sigma_0_and_sigma_v_from_synthetic_drift_magnitudes(cal):
    sim = cal.fixed_base()
    sim = replace(sim, estimate=replace(sim.estimate, vio_scale_error_sigma=0.0))  # the free parameters alone
    truth = (0.004, 0.006)
    seeds = range(3)
    kw = {"hover_s": 3.0, "dt": 0.01}
    synthetic = cal.vio_drift_magnitudes(cal.with_vio(sim, *truth).estimate, (0.5, 3.0), seeds, **kw)
    assert synthetic[3.0] > synthetic[0.5] > 0  # the drift grows with speed

    speeds = (0.5, 3.0)
    import numpy as np

    def measure(x):
        d = cal.vio_drift_magnitudes(cal.with_vio(sim, *x).estimate, speeds, seeds, **kw)
        return [d[v] for v in speeds]

    x = cal.fit_log(
        measure,
        np.array([synthetic[v] for v in speeds]),
        np.array([0.002, 0.002]),
        np.array([1e-5, 1e-5]),
        np.array([0.5, 0.5]),
    )
    np.testing.assert_allclose(x, truth, rtol=0.05)


def test_gust_fit_recovers_the_gust_intensity_from_a_synthetic_tracking_error(cal):
    sim = cal.fixed_base()
    seeds, speeds = range(1), (1.25,)
    target = cal.tracking_magnitudes(cal.with_gust(sim, 0.8), speeds=speeds, seeds=seeds)["position_rms_m"]
    import numpy as np

    x = cal.fit_log(
        lambda x: [cal.tracking_magnitudes(cal.with_gust(sim, x[0]), speeds=speeds, seeds=seeds)["position_rms_m"]],
        np.array([target]),
        np.array([0.3]),
        np.array([1e-3]),
        np.array([10.0]),
    )
    assert x[0] == pytest.approx(0.8, rel=0.05)


def test_fit_log_solves_a_known_power_law(cal):
    import numpy as np

    a, b = 0.03, 2.0
    x = cal.fit_log(
        lambda x: [a * x[0] ** 1.5, b * x[0] * x[1]],
        np.array([a * 8.0, b * 2.0 * 0.7]),
        np.array([1.0, 1.0]),
        np.array([1e-3, 1e-3]),
        np.array([100.0, 100.0]),
    )
    np.testing.assert_allclose(x, [4.0, 0.35], rtol=1e-3)


def test_the_oracle_error_model_fitted_to_detector_flights_recovers_the_errors_that_made_them():
    """Flights "on a detector" whose errors are the oracle's own (white 2.5 px, persistent 6 px, 4 % outliers,
    10 % dropouts at 1280 px), scored by the in-flight meter at a 424 px camera, give those parameters back."""
    from fly.perception.keypoint_error import ScoredSource
    from fly.perception.types import CameraFrame
    from fly.sim.config import DetectorErrorConfig
    from fly.sim.detector import fit_detector_errors, make_oracle_source
    from softdrone_core.camera import load_camera
    from softdrone_core.objects import load_object
    from softdrone_core.transforms import SE3

    truth = DetectorErrorConfig(pixel_sigma_px=2.5, keypoint_bias_px=6.0, outlier_prob=0.04, dropout_prob=0.1)
    obj = load_object("medkit")
    cam = load_camera("d455_color").resize(424, 240)
    blocks = []
    for flight in range(40):
        rng = np.random.default_rng(flight)
        scored = ScoredSource(make_oracle_source(obj, truth, rng), obj)
        T_cam_obj = SE3.from_rotvec([0.3, 0.2, float(rng.uniform(-3, 3))], [0.0, 0.05, 1.6])
        for k in range(40):
            scored.detect(CameraFrame(k / 15, cam, truth=T_cam_obj))
        blocks.append(scored.meter.summary())
    fit = fit_detector_errors(blocks)
    assert fit["flights"] == 40 and fit["keypoint_tracks"] > 300
    assert fit["pixel_sigma_px"] == pytest.approx(2.5, rel=0.1)
    assert fit["keypoint_bias_px"] == pytest.approx(6.0, rel=0.15)
    assert fit["outlier_prob"] == pytest.approx(0.04, abs=0.015)
    assert fit["dropout_prob"] == pytest.approx(0.1, abs=0.02)
    with pytest.raises(ValueError, match="no flight"):
        fit_detector_errors([{"median_px": 3.0}])
