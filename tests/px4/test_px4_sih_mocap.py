"""The SITL mocap bridge (fly/px4/sih_mocap.py): SIH's truth (HIL_STATE_QUATERNION) comes back to PX4 as ODOMETRY
typed VISION in local NED from the first sample, which is what EKF2 fuses (not ATT_POS_MOCAP)."""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from pymavlink import mavutil

from fly.px4.sih_mocap import MOCAP_SETUP_PARAMS, SihTruthMocap, ned_from_geodetic


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_geodetic_offsets_become_local_ned_metres():
    ref = (47.397742, 8.545594, 488.0)  # SIH's default home
    p = ned_from_geodetic(ref[0] + 1e-5, ref[1], ref[2] + 1.5, ref)
    assert p == pytest.approx([1.1119, 0.0, -1.5], abs=1e-3)  # 1e-5 deg of latitude = 1.11 m north; 1.5 m up
    p = ned_from_geodetic(ref[0], ref[1] + 1e-5, ref[2], ref)
    assert p[1] == pytest.approx(1.1119 * math.cos(math.radians(ref[0])), abs=1e-3) and p[0] == 0.0


@pytest.mark.parametrize("velocity", [True, False])
def test_truth_is_sent_back_as_vision_odometry_from_the_first_sample(velocity):
    port = _free_port()
    bridge = SihTruthMocap(f"udpin:127.0.0.1:{port}", velocity=velocity)
    px4 = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
    mav = mavutil.mavlink
    q = [math.cos(0.2), 0.0, 0.0, math.sin(0.2)]  # NED/FRD attitude as PX4 sends it
    lat0, lon0, alt0 = 473977420, 85455940, 488000
    got = []
    try:
        end = time.monotonic() + 5.0
        k = 0
        while time.monotonic() < end and len(got) < 5:
            # the vehicle climbs 1 mm per sample and sits 1e-6 deg north after the first
            px4.mav.hil_state_quaternion_send(
                int(time.monotonic() * 1e6),
                q,
                0,
                0,
                0,
                lat0 + (10 if k else 0),
                lon0,
                alt0 + k,
                120,
                -30,
                -50,
                0,
                0,
                0,
                0,
                0,
            )  # moving at 1.2 m/s north, 0.3 m/s west, 0.5 m/s up (cm/s in NED)
            k += 1
            m = px4.recv_match(type="ODOMETRY", blocking=True, timeout=0.05)
            if m is not None:
                got.append(m)
    finally:
        bridge.close()
        px4.close()
    assert len(got) >= 3 and bridge.sent >= 3
    m = got[-1]
    assert m.estimator_type == mav.MAV_ESTIMATOR_TYPE_VISION and m.frame_id == mav.MAV_FRAME_LOCAL_NED
    assert np.allclose(m.q, q, atol=1e-6)
    assert m.x == pytest.approx(0.1112, abs=1e-3) and m.y == pytest.approx(0.0, abs=1e-6)
    assert m.z < 0.0  # climbed: up is -z in NED
    if velocity:  # the true velocity, in local NED (child frame), as EKF2_EV_CTRL's velocity bit fuses it
        assert m.child_frame_id == mav.MAV_FRAME_LOCAL_NED
        assert (m.vx, m.vy, m.vz) == pytest.approx((1.2, -0.3, -0.5), abs=1e-6)
    else:
        assert all(math.isnan(v) for v in (m.vx, m.vy, m.vz))  # a pose, no twist


def test_ekf2_mocap_parameters_fuse_vision_position_height_and_yaw_without_gps_or_baro():
    p = dict(MOCAP_SETUP_PARAMS)
    assert int(p["EKF2_EV_CTRL"]) == 0b1111  # horizontal position, vertical position, velocity, yaw
    # EKF2's noise model no tighter than SIH's IMU allows: PX4's largest accelerometer / gyro noise
    assert float(p["EKF2_ACC_NOISE"]) == 1.0 and float(p["EKF2_GYR_NOISE"]) == 0.1
    # the grasp's position tuning within PX4's ranges (MPC_XY_P <= 2), stiffer than PX4's defaults (0.95, 1.8)
    assert 0.95 < float(p["MPC_XY_P"]) <= 2.0 and float(p["MPC_XY_VEL_P_ACC"]) > 1.8
    assert p["EKF2_HGT_REF"] == "3" and p["EKF2_GPS_CTRL"] == "0" and p["EKF2_BARO_CTRL"] == "0"
