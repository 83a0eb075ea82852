"""A simulated flight runs the mission's pre-flight check that a PX4 flight runs before arming: a plan that
leaves the geofence is refused on the ground (it used to climb and abort in the air at the fence)."""

from __future__ import annotations

import numpy as np

from fly.app.campaign import run_sim
from softdrone_core import flightlog as fl


def test_a_flight_whose_observation_box_leaves_the_geofence_is_refused_before_arming(tmp_path):
    res = run_sim(
        "medkit", 0.5, "mocap", seed=0, out=tmp_path / "f", sets={"mission.geofence.max_m": [20.0, 20.0, 1.8]}
    )
    assert not res.success
    assert res.reason.startswith("pre-flight check failed: observation point") and res.reason.endswith("not arming")
    f = fl.read_flight(res.log_dir)
    names = [e.name for e in f.events]
    assert "preflight" in names and "takeoff" not in names
    assert f.metadata["mission"]["phase"] == "preflight"
    if len(f.ground_truth):
        assert float(np.max(f.ground_truth.positions_xyz[:, 2])) < 0.05  # never left the ground
    assert f.metadata["outcome"] == "failure" and f.metadata["mission"]["landed"] is True


def test_the_same_flight_inside_the_geofence_is_not_refused(tmp_path):
    res = run_sim("medkit", 0.5, "mocap", seed=0, out=tmp_path / "f")
    assert res.success, res.reason
