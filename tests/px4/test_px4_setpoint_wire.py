"""What the PX4 backend puts on the wire (issue 17): the full feed-forward PX4's offboard mode honours
(position + velocity + acceleration + yaw + yaw rate, nothing masked), in PX4's local NED frame shifted by
the home position, so the mission's world frame starts at the take-off point whatever PX4's local origin."""

from __future__ import annotations

import time

import numpy as np
import pytest

from fly.interfaces import Setpoint
from fly.px4 import protocol as P
from fly.px4.protocol import mavlink
from fly.px4.vehicle import ConfigLimitError, Px4Config, Px4Vehicle, drag_feedforward
from tests.px4.conftest import free_udp_port
from tests.px4.fake_autopilot import HOME_NED, FakeAutopilot


@pytest.fixture
def vehicle_and_fake():
    port = free_udp_port()
    veh = Px4Vehicle(f"udpin:127.0.0.1:{port}", config=Px4Config())
    fake = FakeAutopilot(port)
    veh.connect(10)
    end = time.monotonic() + 5
    while veh.home_source != "PX4's home position" and time.monotonic() < end:
        time.sleep(0.05)
    yield veh, fake
    veh.close()
    fake.close()


def test_the_estimate_is_in_the_home_frame_whatever_the_local_origin(vehicle_and_fake):
    veh, _ = vehicle_and_fake
    st = veh.state()
    # on the ground at PX4's home: world (0, 0, body height), not the local (-2, 1, 0.7) ENU
    np.testing.assert_allclose(st.p_world, [0.0, 0.0, Px4Config().body_height_on_ground_m], atol=1e-9)
    height, speed, ref = veh.ground_estimate()
    assert abs(height) < 1e-9 and speed == 0.0 and ref == "PX4's home position"


def test_setpoints_carry_position_velocity_acceleration_yaw_and_yaw_rate_in_px4_local_ned(vehicle_and_fake):
    veh, fake = vehicle_and_fake
    bh = Px4Config().body_height_on_ground_m
    sp = Setpoint(veh.now(), [1.0, 2.0, 1.0 + bh], [0.5, -0.2, 0.1], [0.3, 0.1, -0.2], yaw_rad=0.4, yaw_rate=0.25)
    veh.send_setpoint(sp)
    t_sent = time.monotonic()
    end = t_sent + 3
    got = None
    while time.monotonic() < end and got is None:
        got = next((m for m in reversed(fake.setpoints) if abs(m.yaw_rate + 0.25) < 1e-6), None)
        time.sleep(0.02)
    assert got is not None, fake.setpoints[-1:]
    assert got.type_mask == 0 and got.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED  # nothing ignored, not "force"
    # ENU (1, 2, 1) above the take-off point = NED (2, 1, -1) from home, + home in PX4's local frame
    np.testing.assert_allclose([got.x, got.y, got.z], np.array([2.0, 1.0, -1.0]) + HOME_NED, atol=1e-5)
    np.testing.assert_allclose([got.vx, got.vy, got.vz], [-0.2, 0.5, -0.1], atol=1e-6)
    # acceleration feed-forward: the trajectory's plus the drag at its velocity (k v, k = drag_feedforward_per_s)
    k = Px4Config().drag_feedforward_per_s
    a_enu = np.array([0.3, 0.1, -0.2]) + k * np.array([0.5, -0.2, 0.1])
    np.testing.assert_allclose([got.afx, got.afy, got.afz], [a_enu[1], a_enu[0], -a_enu[2]], atol=1e-6)
    assert abs(got.yaw - P.yaw_ned(0.4)) < 1e-6 and abs(got.yaw_rate + 0.25) < 1e-6  # NED yaw rate: about down


def test_the_stream_continuity_clock_restarts_after_a_gap(vehicle_and_fake):
    """OFFBOARD is asked for only after an unbroken stream (issue 17: a 267 ms gap under load got it refused): the
    backend measures how long its stream has run without a gap above max_stream_gap_s, not how many it sent."""
    veh, _ = vehicle_and_fake
    time.sleep(0.8)
    assert veh.stream_continuous_s() > 0.5  # streaming since connect
    with veh._lock:  # the setpoint thread cannot send for 0.3 s: a gap PX4 would see
        time.sleep(0.3)
    time.sleep(0.05)
    assert veh.stream_continuous_s() < 0.2 < Px4Config().stream_before_offboard_s
    time.sleep(0.5)
    assert 0.4 < veh.stream_continuous_s() < 1.0  # counting again from the end of the gap


def test_drag_feedforward_adds_the_drag_at_the_setpoint_velocity_and_zero_turns_it_off():
    """PX4's cascade has no drag model: at 0.9 m/s on SIH's default airframe (1 N s/m on 1 kg) its velocity loop
    held 0.5 m/s of error (0.4-0.6 m of lag, issue 17). The backend sends a + k v so the feed-forward covers it."""
    a, v = np.array([0.2, -0.1, 0.0]), np.array([2.0, 0.0, -0.5])
    np.testing.assert_allclose(drag_feedforward(a, v, 0.31), [0.82, -0.1, -0.155])
    np.testing.assert_allclose(drag_feedforward(a, v, 0.0), a)
    with pytest.raises(ConfigLimitError, match="drag_feedforward_per_s"):
        Px4Config(drag_feedforward_per_s=-0.1)
