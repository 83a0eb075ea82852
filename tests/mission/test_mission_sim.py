"""Whole simulated missions: flight log contents, faults, CLI, campaign table and resume."""

import numpy as np
import pytest

from fly.app.campaign import run_campaign, run_sim
from softdrone_core import flightlog as fl
from softdrone_core.errors import FlightInputError


def _names(flight):
    return [e.name for e in flight.events]


def test_mocap_mission_grasps_the_medkit_and_logs_every_topic(tmp_path):
    res = run_sim("medkit", 0.5, "mocap", seed=3, out=tmp_path / "f")
    assert res.success and res.reason == "" and res.log_dir == tmp_path / "f"
    f = fl.read_flight(res.log_dir)
    m = f.metadata
    assert m["outcome"] == "success" and m["object"] == "medkit" and m["mode"] == "mocap" and m["seed"] == 3
    assert m["perception"] is None  # no camera in mocap mode
    errs, bounds = np.abs(m["grasp"]["errors_m"]), np.array(m["grasp"]["bounds_m"])
    assert np.all(errs <= bounds) and m["vehicle"]["refused_setpoints"] == 0
    names = _names(f)
    for a, b in [("takeoff", "converged"), ("converged", "plan"), ("plan", "grasp_close"), ("grasp_close", "landed")]:
        assert names.index(a) < names.index(b)
    assert f.gripper.states == ("observation", "pre_grasp", "closed")
    for track in (f.odometry, f.ground_truth, f.setpoints, f.target_estimate, f.target_ground_truth):
        assert len(track) > 100
    # the gripper closed within a few cm of the planned grasp point (true position)
    t_c = m["times"]["t_closed_s"]
    i = int(np.argmin(np.abs(f.ground_truth.t_s - t_c)))
    assert np.linalg.norm(f.ground_truth.positions_xyz[i] - m["grasp"]["grasp_point_world"]) < 0.06
    # the drone took the object with it: after closing, the true target pose follows the drone
    j = int(np.argmin(np.abs(f.target_ground_truth.t_s - (t_c + 1.0))))
    k = int(np.argmin(np.abs(f.ground_truth.t_s - (t_c + 1.0))))
    assert np.linalg.norm(f.target_ground_truth.positions_xyz[j] - f.ground_truth.positions_xyz[k]) < 0.3


def test_vision_mission_with_oracle_keypoints_succeeds_and_logs_measurements(tmp_path):
    res = run_sim("medkit", 0.5, "vision", keypoints="oracle", seed=1, out=tmp_path / "f")
    assert res.success, res.reason
    f = fl.read_flight(res.log_dir)
    assert len(f.target_measurements) > 20 and f.metadata["camera_frames"] > 20
    perc = f.metadata["perception"]  # frames per status, as the estimator saw them
    assert perc["frames"] == f.metadata["camera_frames"] == sum(perc["statuses"].values())
    assert perc["statuses"]["ok"] + perc["statuses"].get("reset", 0) >= len(f.target_measurements) - 1
    # the plan used the perception estimate, a few cm from the truth (not the prior). The truth as the vehicle sees
    # it: shifted by the vehicle's own estimate error at the plan (the VIO drift since take-off, which the target
    # measurement carries too; issue 14 made that drift realistic, ~5-10 cm after a transit)
    ev = f.first_event("plan")
    drift = np.array(
        [
            np.interp(ev.t_s, f.odometry.t_s, f.odometry.positions_xyz[:, i])
            - np.interp(ev.t_s, f.ground_truth.t_s, f.ground_truth.positions_xyz[:, i])
            for i in range(3)
        ]
    )
    seen = np.array(f.metadata["target_true"]["p_world"]) + drift
    assert np.linalg.norm(np.array(ev.data["target_p_world"]) - seen) < 0.05


def test_target_never_visible_aborts_cleanly_and_lands(tmp_path):
    res = run_sim("medkit", 0.5, "vision", seed=0, out=tmp_path / "f", faults={"target_hidden": True})
    assert not res.success and res.reason.startswith("target never seen")
    f = fl.read_flight(res.log_dir)
    assert f.metadata["mission"]["phase"] == "observe" and f.metadata["mission"]["landed"]
    abort = f.first_event("abort")
    assert abort is not None and abort.data["reason"] == res.reason
    assert _names(f)[-2:] == ["landed", "outcome"] and "grasp_close" not in _names(f)
    assert f.ground_truth.positions_xyz[-1][2] < 0.2  # back on the floor


def test_vehicle_estimate_stale_mid_approach_aborts(tmp_path):
    res = run_sim("medkit", 0.5, "mocap", seed=0, out=tmp_path / "f", faults={"estimate_freeze_within_m": 1.0})
    assert not res.success and res.reason.startswith("vehicle estimate stale")
    f = fl.read_flight(res.log_dir)
    assert f.metadata["mission"]["phase"] == "execute" and "grasp_close" not in _names(f)
    assert f.metadata["vehicle"]["crashed"] is False


def test_autopilot_failsafe_aborts_with_its_reason(tmp_path):
    res = run_sim("medkit", 0.5, "mocap", seed=0, out=tmp_path / "f", faults={"failsafe_at_s": 6.0})
    assert res.reason == "vehicle failsafe: autopilot failsafe"


def test_bad_inputs_are_refused_with_one_line(tmp_path):
    with pytest.raises(FlightInputError, match="mode: unknown 'lidar'; choose one of vision, mocap"):
        run_sim(mode="lidar", out=tmp_path / "x")
    with pytest.raises(FlightInputError, match="keypoints 'model': no shipped model .* give --model"):
        run_sim(keypoints="model", out=tmp_path / "x")
    with pytest.raises(FlightInputError, match="speed: expected a grasp speed"):
        run_sim(speed=-1.0, out=tmp_path / "x")
    (tmp_path / "exists").mkdir()
    with pytest.raises(Exception, match="output exists"):
        run_sim(out=tmp_path / "exists")


def test_cli_fly_sim_prints_the_outcome(cli, tmp_path):
    code, out, err = cli("fly", "sim", "--mode", "mocap", "--seed", "2", "--out", tmp_path / "f")
    assert code == 0 and out.splitlines()[0] == "success"
    code, out, err = cli(
        "fly", "sim", "--mode", "vision", "--out", tmp_path / "g", "--seed", "0", "--config", tmp_path / "nope.yaml"
    )
    assert code == 2 and "config file not found" in err


def test_campaign_writes_the_table_and_resumes(tmp_path):
    out = tmp_path / "c"
    res = run_campaign(["medkit"], [0.5, 3.0], trials=1, mode="mocap", out=out)
    assert res.flown_now == 2 and res.skipped == 0
    assert "| medkit |" in res.table_md and "0.5 m/s" in res.table_md and "3 m/s" in res.table_md
    assert sum(n for _, n in res.successes.values()) == 2
    assert (out / "summary.csv").read_text().count("\n") == 3
    again = run_campaign(["medkit"], [0.5, 3.0], trials=1, mode="mocap", out=out)
    assert again.flown_now == 0 and again.skipped == 2 and again.table_md == res.table_md
    with pytest.raises(FlightInputError, match="holds a campaign with other parameters"):
        run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=out)


def test_campaign_flies_every_trial_with_the_given_config_and_gripper_states(tmp_path):
    import shutil

    from softdrone_core.errors import ConfigError

    states = tmp_path / "states.yaml"
    shutil.copy("sample_data/gripper_states.yaml", states)
    cfg = tmp_path / "m.yaml"
    cfg.write_text("mission:\n  log_rate_hz: 25.0\n")
    out = tmp_path / "c"
    res = run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=out, config=cfg, gripper_states=states)
    assert res.flown_now == 1
    meta = fl.read_metadata(out / "flights" / "medkit_0.50mps_trial00")
    assert meta["gripper_states"] == str(states.resolve()) and meta["config"]["mission"]["log_rate_hz"] == 25.0
    # the same files resume; a changed gripper file would mix two set-ups in one table
    assert (
        run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=out, config=cfg, gripper_states=states).skipped == 1
    )
    states.write_text(states.read_text().replace("drum_radius_m: 0.01", "drum_radius_m: 0.011"))
    with pytest.raises(FlightInputError, match="other parameters"):
        run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=out, config=cfg, gripper_states=states)
    # a bad config is one error before any flight, not a table of failed flights
    cfg.write_text("mission:\n  log_rate_hz: fast\n")
    with pytest.raises(ConfigError, match="log_rate_hz"):
        run_campaign(["medkit"], [0.5], trials=1, mode="mocap", out=tmp_path / "d", config=cfg)
    assert not (tmp_path / "d").exists()
