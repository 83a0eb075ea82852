"""The flight log stores target covariances in ROS order and world axes, whatever the object's attitude."""

from __future__ import annotations

import numpy as np

from fly.mission.recorder import MissionRecorder
from fly.perception.types import TargetEstimate
from softdrone_core.flightlog import FlightLogWriter, read_flight
from softdrone_core.transforms import SE3


def test_target_covariance_is_logged_translation_first_in_world_axes(tmp_path):
    T = SE3.from_yaw(np.pi / 2, (1.0, 2.0, 0.75))      # object x axis points along world y
    cov = np.diag([0.01, 0.02, 0.03, 1e-4, 4e-4, 9e-4])  # rotation first, object axes: sigma_x 1 cm, sigma_y 2 cm
    est = TargetEstimate(0.5, T, np.zeros(3), np.zeros(3), cov, cov, 7, True, 0.0)
    with FlightLogWriter(tmp_path / "f") as w:
        MissionRecorder(w).target(0.5, est)
        w.finish({"outcome": "success"})
    logged = np.asarray(read_flight(tmp_path / "f").target_estimate.covariances[0]).reshape(6, 6)
    # the object's x (1 cm) is world y; its y (2 cm) is world x
    assert np.allclose(np.diag(logged)[:3], [4e-4, 1e-4, 9e-4])
    assert np.allclose(np.diag(logged)[3:], [0.02, 0.01, 0.03])
