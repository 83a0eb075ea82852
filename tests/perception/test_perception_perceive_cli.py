"""`softdrone fly perceive`: replay a rendered bag with oracle keypoints; outputs, errors vs distance, bad input."""

import csv
import json

import numpy as np
import pytest

from fly.perception.replay import PoseTrack, load_ground_truth
from softdrone_core.errors import FlightInputError
from softdrone_core.flightlog import read_flight
from softdrone_core.transforms import SE3


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    from annotate.synth import run_synth

    return run_synth(tmp_path_factory.mktemp("synth") / "out", frames=8, size=(424, 240), seed=3, clutter=2)


def test_perceive_with_oracle_writes_estimates_overlays_and_errors(cli, synth, tmp_path):
    out = tmp_path / "perc"
    code, stdout, err = cli("fly", "perceive", synth.bag, "--object", "medkit", "--oracle", synth.sidecar,
                            "--out", out, "--overlay-every", "2")
    assert code == 0, err
    assert "processing rate" in stdout and "distance (m)" in stdout
    rows = list(csv.DictReader(open(out / "estimates.csv")))
    assert len(rows) == 8
    assert sum(r["status"] in ("ok", "reset") for r in rows) >= 6
    assert len(list((out / "overlays").glob("*.png"))) == 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["topics"]["pose"] == "/synth/camera_pose" and summary["processing_rate_hz"] > 0
    errs = list(csv.DictReader(open(out / "errors.csv")))
    meas = [float(r["meas_t_err_m"]) for r in errs if r["meas_t_err_m"]]
    assert np.median(meas) < 0.02
    assert summary["errors_vs_distance"] and all(b["frames"] > 0 for b in summary["errors_vs_distance"])
    flight = read_flight(out / "flight")
    assert len(flight.target_estimate.t_s) == 8 and len(flight.target_ground_truth.t_s) == 8
    assert len(flight.target_measurements.t_s) == sum(bool(r["meas_x"]) for r in rows)


def test_perceive_refuses_to_overwrite(cli, synth, tmp_path):
    out = tmp_path / "perc"
    out.mkdir()
    code, _, err = cli("fly", "perceive", synth.bag, "--oracle", synth.sidecar, "--out", out)
    assert code == 2 and "exists" in err


def test_perceive_needs_a_model_or_the_oracle(cli, synth, tmp_path):
    code, _, err = cli("fly", "perceive", synth.bag, "--out", tmp_path / "p")
    assert code == 2 and "--model" in err and "--oracle" in err


def test_perceive_rejects_a_sidecar_for_another_object(cli, synth, tmp_path):
    code, _, err = cli("fly", "perceive", synth.bag, "--object", "box", "--oracle", synth.sidecar, "--out", tmp_path / "p")
    assert code == 2 and "medkit" in err


def test_perceive_reports_a_missing_bag(cli, tmp_path):
    code, _, err = cli("fly", "perceive", tmp_path / "nope.bag", "--oracle", tmp_path / "t.json", "--out", tmp_path / "p")
    assert code == 2 and "not found" in err


def test_ground_truth_rejects_other_json(tmp_path):
    p = tmp_path / "truth.json"
    p.write_text(json.dumps({"schema": "other"}))
    with pytest.raises(FlightInputError, match="softdrone.synth/1"):
        load_ground_truth(p)


def test_pose_track_interpolates_and_refuses_gaps():
    track = PoseTrack(np.array([0, 10, 1_000_000_000]),
                      [SE3.identity(), SE3.from_yaw(0.2, [1.0, 0, 0]), SE3.identity()], "/odom", "body")
    mid = track.at(5)
    assert np.allclose(mid.t, [0.5, 0, 0]) and mid.yaw() == pytest.approx(0.1)
    assert track.at(500_000_000) is None and track.at(-1) is None and track.at(10) is not None
