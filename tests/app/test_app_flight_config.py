"""Issue 15, delivers 3-5: one FlightConfig recorded in every flight and re-flown from it, perception settings
reachable by --set, and the gripper's S1 geometry shared by the simulator's verdict and analyze."""

from __future__ import annotations

import dataclasses
import pathlib
import shutil

import numpy as np
import pytest
import yaml

from analyze.flight import analyze_flight
from fly.app.campaign import run_sim
from fly.app.config import FlightConfig, load_flight_config
from softdrone_core.errors import ConfigError
from softdrone_core.flight_metadata import FlightMetadata, read_flight_metadata
from softdrone_core.flightlog import read_flight
from softdrone_core.paths import sample_data_dir

TIMING = {"wall_time_s", "mission_wall_s", "mission_cpu_s"}  # wall-clock measurements, not the flight


def _tracks(path: pathlib.Path) -> dict[str, np.ndarray]:
    f = read_flight(path)
    out = {}
    for name, v in vars(f).items():
        if dataclasses.is_dataclass(v):
            out.update({f"{name}.{k}": a for k, a in vars(v).items() if isinstance(a, np.ndarray)})
    return out


@pytest.mark.slow
def test_a_flight_is_re_flown_from_its_own_folder_bit_for_bit(cli, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    code, _, err = cli(
        "fly",
        "sim",
        "--object",
        "box",
        "--speed",
        "1.25",
        "--seed",
        "7",
        "--out",
        a,
        "--set",
        "perception.smoother.lag_s=0.8",
        "--set",
        "perception.registration.noise_bound_m=0.012",
    )
    assert code in (0, 1), err
    code2, _, err2 = cli("fly", "sim", "--config", a / "flight.yaml", "--out", b)
    assert code2 == code, err2
    ma, mb = (yaml.safe_load((p / "flight.yaml").read_text()) for p in (a, b))
    assert ma["config"]["perception"]["smoother"]["lag_s"] == 0.8 and ma["config"]["flight"]["seed"] == 7
    assert {k: v for k, v in ma.items() if k not in TIMING} == {k: v for k, v in mb.items() if k not in TIMING}
    ta, tb = _tracks(a), _tracks(b)
    assert ta.keys() == tb.keys() and len(ta["odometry.t_s"]) > 100
    for k in ta:  # every logged sample identical (the MCAP chunking follows the wall clock, the content does not)
        assert np.array_equal(ta[k], tb[k], equal_nan=True), k
    assert read_flight(a).events == read_flight(b).events


def test_the_recorded_config_is_the_whole_resolved_config(tmp_path):
    cfg = load_flight_config(sets={"perception.detector.min_confidence": 0.2, "flight.seed": 4})
    assert cfg.gripper.dimensions is not None  # resolved from drone.yaml, so the record alone reproduces it
    p = tmp_path / "flight.yaml"
    p.write_text(
        yaml.safe_dump(
            {
                "schema": "softdrone.flight/1",
                "config": dataclasses.asdict(cfg) | {"gripper": {**dataclasses.asdict(cfg.gripper), "states": None}},
            }
        )
    )
    back = load_flight_config(p)
    assert back.perception.detector.min_confidence == 0.2 and back.flight.seed == 4 and back == cfg


@pytest.mark.parametrize(
    "command",
    [
        ["fly", "sim", "--out", "f"],
        ["fly", "campaign", "--objects", "medkit", "--speeds", "0.5", "--trials", "1", "--out", "c"],
        ["fly", "mission", "--connect", "udpin:127.0.0.1:1", "--target-pose", "2,0,0.75,0", "--out", "m"],
        ["fly", "perceive", "BAG", "--oracle", "TRUTH", "--out", "p"],
    ],
)
def test_a_misspelt_set_key_lists_the_known_ones(cli, tmp_path, command):
    bag = sample_data_dir() / "bags"
    cmd = [
        str(bag)
        if c == "BAG"
        else str(tmp_path / "truth.json")
        if c == "TRUTH"
        else str(tmp_path / c)
        if c in ("f", "c", "m", "p")
        else c
        for c in command
    ]
    code, out, err = cli(*cmd, "--set", "perception.smoother.lagg_s=2")
    assert code == 2, out + err
    assert "unknown field 'perception.smoother.lagg_s'" in err and "lag_s" in err and "meas_sigma_t_m" in err


def test_perception_settings_reach_the_estimator():
    from fly.app.sim_flight import _tracker
    from softdrone_core.camera import load_drone
    from softdrone_core.objects import load_object

    cfg = load_flight_config(
        sets={
            "perception.smoother.lag_s": 2.5,
            "perception.registration.noise_bound_m": 0.02,
            "perception.smoother.meas_sigma_t_m": 0.1,
        }
    )
    est, _ = _tracker(cfg, load_object("medkit"), load_drone().cameras["front"].T_body_camera, np.random.default_rng(0))
    assert est.config.smoother.lag_s == 2.5 and est.config.smoother.meas_sigma_t_m == 0.1
    assert est.config.registration.noise_bound_m == 0.02
    with pytest.raises(ConfigError, match="expected SECTION.KEY=VALUE with a section of flight, mission, perception"):
        load_flight_config(sets={"perceptoin.smoother.lag_s": 2.5})


def _agree(flight: pathlib.Path) -> tuple[FlightMetadata, np.ndarray]:
    """The simulator's verdict and analyze's bounds for one flight: analyze reads the gripper the flight recorded."""
    meta = read_flight_metadata(flight)
    a = analyze_flight(flight)
    sim_bounds = np.asarray(meta.grasp.bounds_m)
    # the simulator measures the footprint along the gripper's axes, so a few degrees of relative yaw move its
    # longitudinal/lateral bounds by millimetres; the gripper's dimensions are the same numbers on both sides
    np.testing.assert_allclose(sim_bounds, a.bounds.as_array(), atol=0.004)
    inside = bool(np.all(np.abs(meta.grasp.errors_m) <= a.bounds.as_array()))
    assert meta.grasp.within_bounds == inside
    return meta, a.bounds.as_array()


@pytest.mark.slow
def test_a_gripper_edit_moves_the_sim_verdict_and_analyze_bounds_together(tmp_path, monkeypatch):
    base = tmp_path / "base"
    assert run_sim("medkit", 0.5, "mocap", seed=1, out=base).success
    meta0, bounds0 = _agree(base)
    lat = abs(meta0.grasp.errors_m[1])
    # narrow the lateral clearance to half the lateral error this flight makes: the same flight now misses
    width = 0.20 - lat  # medkit l2 = 0.20 m: bound (l2 - W) / 2 = lat / 2
    sample = tmp_path / "sample_data"  # drone.yaml edited, everything else the shipped sample data
    sample.mkdir()
    for item in sample_data_dir().iterdir():
        if item.name != "drone.yaml":
            (sample / item.name).symlink_to(item)
    drone = yaml.safe_load((sample_data_dir() / "drone.yaml").read_text())
    drone["gripper"]["lateral_interior_width_m"] = width
    (sample / "drone.yaml").write_text(yaml.safe_dump(drone))
    monkeypatch.setenv("SOFTDRONE_SAMPLE_DATA", str(sample))
    edited = tmp_path / "edited"
    res = run_sim("medkit", 0.5, "mocap", seed=1, out=edited)
    assert not res.success and res.reason.startswith("grasp missed: lateral error"), res.reason
    meta1, bounds1 = _agree(edited)
    assert meta1.gripper.lateral_interior_width_m == pytest.approx(width)
    assert bounds1[1] == pytest.approx(lat / 2, abs=1e-9) and bounds1[0] == bounds0[0]
    assert meta1.grasp.errors_m == meta0.grasp.errors_m  # the same flight to the closure; only the verdict moved
    # the same edit through the flight config instead of drone.yaml
    monkeypatch.delenv("SOFTDRONE_SAMPLE_DATA")
    via_set = tmp_path / "set"
    res2 = run_sim(
        "medkit",
        0.5,
        "mocap",
        seed=1,
        out=via_set,
        sets={"gripper.dimensions": {**dataclasses.asdict(meta0.gripper), "lateral_interior_width_m": width}},
    )
    assert res2.reason == res.reason
    assert _agree(via_set)[1] == pytest.approx(bounds1)


def test_a_version_1_flight_yaml_is_read_with_its_old_keys():
    old = {
        "schema": "softdrone.flight/1",
        "object": "box",
        "speed_m_s": 2.0,
        "mode": "px4",
        "outcome": "success",
        "target_motion": {"kind": "turntable"},
        "vehicle_backend": "Px4Vehicle",
        "gripper_dimensions": {
            "effective_longitudinal_length_m": 0.3,
            "lateral_interior_width_m": 0.1,
            "vertical_span_m": 0.2,
        },
        "times": {"t_grasp_s": 12.5},
    }
    m = FlightMetadata.from_dict(old)
    assert (m.metadata_version, m.backend, m.target_motion, m.times.t_grasp_s) == (1, "px4", "turntable", 12.5)
    assert m.gripper.effective_longitudinal_length_m == 0.3 and m.success
    assert FlightMetadata.from_dict(m.to_dict()).gripper == m.gripper


def test_flight_config_defaults_are_the_flights_defaults():
    c = FlightConfig()
    assert (c.flight.object, c.flight.speed_m_s, c.flight.mode, c.flight.keypoints) == (
        "medkit",
        0.5,
        "vision",
        "auto",  # the shipped detector where one covers the object (tests/app/test_app_default_detector.py)
    )
    assert c.perception.registration.noise_bound_m == 0.01  # paper: c = 10 mm
    assert c.camera.rate_hz == 30.0 and shutil.which  # D455 at 30 fps


@pytest.mark.slow
def test_campaign_set_overrides_reach_every_flight_and_are_part_of_its_identity(tmp_path):
    from fly.app.campaign import run_campaign
    from softdrone_core.errors import FlightInputError

    out = tmp_path / "c"
    run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=out, sets={"mission.log_rate_hz": 25.0})
    assert yaml.safe_load((out / "campaign.yaml").read_text())["sets"] == {"mission.log_rate_hz": 25.0}
    meta = yaml.safe_load((out / "flights" / "medkit_0.50mps_trial00" / "flight.yaml").read_text())
    assert meta["config"]["mission"]["log_rate_hz"] == 25.0
    assert (
        run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=out, sets={"mission.log_rate_hz": 25.0}).skipped
        == 1
    )  # the same campaign resumes
    with pytest.raises(FlightInputError, match="other parameters"):
        run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=out, sets={"mission.log_rate_hz": 20.0})


def test_the_consensus_share_reaches_the_estimator_and_a_bad_one_is_refused():
    cfg = load_flight_config(sets={"perception.min_inlier_share": 0.6})
    assert cfg.perception.estimator().min_inlier_share == 0.6
    assert load_flight_config().perception.estimator().min_inlier_share == 0.5
    with pytest.raises(ConfigError, match=r"perception: min_inlier_share must be in \[0, 1\), got 1.5"):
        load_flight_config(sets={"perception.min_inlier_share": 1.5})
