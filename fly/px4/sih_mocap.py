"""Motion capture for PX4 SITL (SIH) made from the simulator's ground truth: the SITL stand-in for a mocap bridge.

On the real drone a motion-capture bridge sends the vehicle's pose to PX4, whose EKF2 fuses it instead of GPS
and baro. In SITL, SIH's true state plays the mocap system: PX4 streams it as HIL_STATE_QUATERNION (SIH's
``vehicle_global_position_groundtruth`` / attitude truth) on its GCS link (UDP 14550); :class:`SihTruthMocap`
reads it there and sends it back as ODOMETRY typed MAV_ESTIMATOR_TYPE_VISION in MAV_FRAME_LOCAL_NED from the
first sample (where PX4 booted) - the message EKF2 reads (``vehicle_visual_odometry``; ATT_POS_MOCAP reaches only
``vehicle_mocap_odometry``, which EKF2 does not read, ``mavlink_receiver.cpp``).

:data:`MOCAP_SETUP_PARAMS` are the EKF2 parameters PX4's "Using Vision or Motion Capture Systems" guide sets for
that: EKF2_EV_CTRL horizontal + vertical position + velocity + yaw, EKF2_HGT_REF vision, GPS and baro fusion
off, EKF2's noise model matched to mocap and to SIH's IMU, and PX4's position loop stiffened for the grasp (the
soft drone's tuning, see the comments). The bridge sends SIH's true velocity with the
pose, as a VIO (the paper's T265) or a mocap bridge that differentiates the pose does (``--no-velocity``: pose only).
``scripts/px4-sitl.sh start --mocap`` sets them in its own run folder and runs this bridge beside PX4
(``python -m fly.px4.sih_mocap``), so that ``softdrone fly mission --connect udpin:0.0.0.0:14540`` flies on
PX4's mocap-fed estimate exactly as on the real drone with a mocap bridge.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time

import numpy as np

# PX4 docs, "Using Vision or Motion Capture Systems" (EKF2 tuning/configuration); values as PX4 1.14+ enumerates them
MOCAP_SETUP_PARAMS = (
    ("EKF2_EV_CTRL", "15"),  # bits: 0 horizontal position, 1 vertical position, 2 velocity, 3 yaw
    ("EKF2_HGT_REF", "3"),  # height reference: vision
    ("EKF2_GPS_CTRL", "0"),  # no GPS fusion (indoor mocap)
    ("EKF2_BARO_CTRL", "0"),  # no baro fusion (height from mocap)
    # EKF2's noise model matched to what it fuses. Motion capture: a few mm and mrad (PX4's floor is 0.01; 0.02
    # leaves margin for the bridge's arrival-time stamping). SIH's armed IMU adds 0.5/1.7/1.4 m/s^2 and
    # 0.14/0.07/0.03 rad/s of white noise per sample (sih.cpp reconstruct_sensors_signals), 3-9x EKF2's defaults
    # (0.35, 0.015): the largest values PX4 allows. Measured on a 30 s offboard hover (issue 17, RESULTS.md):
    # true error about the setpoint x/y/z RMS 0.12/0.18/0.17 m with the defaults -> 0.04/0.10/0.03 m.
    ("EKF2_EVP_NOISE", "0.02"),
    ("EKF2_EVV_NOISE", "0.02"),
    ("EKF2_EVA_NOISE", "0.02"),
    ("EKF2_ACC_NOISE", "1.0"),
    ("EKF2_GYR_NOISE", "0.1"),
    # PX4's horizontal position loop stiffened for the grasp. Why: even the best estimator fed SIH's IMU noise
    # keeps a tilt error of ~0.56 deg in roll (0.22 in pitch): the tilt random walk of 0.14 rad/s gyro noise
    # balanced against 1.7 m/s^2 accelerometer noise over ~1.2 s (measured 0.7 / 0.22 deg below 0.5 Hz,
    # RESULTS.md). The vehicle then tilts g * 0.01 rad = 0.1 m/s^2 off what PX4 believes, a slow lateral
    # disturbance its cascade turns into an offset of about d / (K_v K_p): 6 cm with PX4's defaults (1.8, 0.95),
    # against a 5.1 cm lateral grasp bound (Supplementary Text S1). MPC_XY_P 2 is PX4's largest; measured in the
    # grasp's approach: lateral RMS 0.13-0.16 m -> 0.04 m (issue 17, RESULTS.md).
    ("MPC_XY_P", "2.0"),
    ("MPC_XY_VEL_P_ACC", "6.0"),
    ("MPC_XY_VEL_I_ACC", "6.0"),
    ("MPC_XY_VEL_D_ACC", "0.6"),
)

# SIH's airframe made the soft drone where the mission's defaults assume it: linear drag per unit mass
# 0.4 N s/m / 1.3 kg = 0.31 1/s (sample_data/sim.yaml vehicle; Px4Config.drag_feedforward_per_s) on SIH's 1-kg
# quadrotor (SIH's default SIH_KDV 1 N s/m is three times that). Set at every start by scripts/px4-sitl.sh.
SIH_AIRFRAME_PARAMS = (("SIH_KDV", "0.31"),)


def params_line(params) -> str:
    """``K=V K=V ...``: the form scripts/px4-sitl.sh reads."""
    return " ".join(f"{k}={v}" for k, v in params)


EARTH_RADIUS_M = 6371000.0  # spherical Earth: the local tangent over a few metres (SIH's own reference)
TRUTH_MSG_ID = 115  # HIL_STATE_QUATERNION
TRUTH_INTERVAL_US = 20000  # ask PX4 for the truth at 50 Hz (a mocap system's typical rate is 50-200 Hz)


def ned_from_geodetic(lat_deg: float, lon_deg: float, alt_m: float, ref: tuple[float, float, float]) -> np.ndarray:
    """Local NED (m) of a geodetic point relative to ``ref`` = (lat, lon, alt) on a spherical Earth (metres apart)."""
    n = math.radians(lat_deg - ref[0]) * EARTH_RADIUS_M
    e = math.radians(lon_deg - ref[1]) * EARTH_RADIUS_M * math.cos(math.radians(ref[0]))
    return np.array([n, e, -(alt_m - ref[2])])


class SihTruthMocap:
    """Reads SIH's truth on ``url`` (PX4's GCS link) and sends it to PX4 as vision ODOMETRY, in a thread.

    ``sent``: poses sent so far; ``last_truth_s``: monotonic time of the last truth sample (0 before any)."""

    def __init__(self, url: str = "udpin:0.0.0.0:14550", velocity: bool = True) -> None:
        from pymavlink import mavutil

        self.velocity = velocity

        self._mavutil = mavutil
        self.conn = mavutil.mavlink_connection(url, source_system=254, source_component=190)
        self._stop = threading.Event()
        self.sent = 0
        self.last_truth_s = 0.0
        self._thread = threading.Thread(target=self._run, name="sih-mocap", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        mav = self._mavutil.mavlink
        ref, last_hb, asked = None, 0.0, 0.0
        nan = math.nan
        while not self._stop.is_set():
            now = time.monotonic()
            if now - last_hb > 1.0:  # a GCS heartbeat: PX4 streams to a link it hears from
                self.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                last_hb = now
            if now - self.last_truth_s > 1.0 and now - asked > 2.0:  # (again after a PX4 restart)
                self.conn.mav.command_long_send(
                    1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, TRUTH_MSG_ID, TRUTH_INTERVAL_US, 0, 0, 0, 0, 0
                )
                asked = now
            msg = self.conn.recv_match(type="HIL_STATE_QUATERNION", blocking=True, timeout=0.2)
            if msg is None:
                continue
            self.last_truth_s = now
            lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
            ref = ref or (lat, lon, alt)
            p = ned_from_geodetic(lat, lon, alt, ref)
            # velocity (NED, cm/s in HIL_STATE_QUATERNION) only with ``velocity``: as a VIO or a mocap bridge
            # that differentiates the pose would send it
            v = [msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01] if self.velocity else [nan, nan, nan]
            # stamped on arrival (no TIMESYNC): PX4 then stamps it with its own clock on receipt
            self.conn.mav.odometry_send(
                int(now * 1e6),
                mav.MAV_FRAME_LOCAL_NED,
                mav.MAV_FRAME_LOCAL_NED if self.velocity else mav.MAV_FRAME_BODY_FRD,
                *map(float, p),
                [float(q) for q in msg.attitude_quaternion],
                *v,
                nan,
                nan,
                nan,
                [nan] * 21,
                [nan] * 21,
                0,
                mav.MAV_ESTIMATOR_TYPE_VISION,
                100,
            )
            self.sent += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Mocap for PX4 SITL (SIH) from its ground truth, until SIGTERM/SIGINT.")
    ap.add_argument("--url", default="udpin:0.0.0.0:14550", help="PX4's GCS link (it streams the truth there)")
    ap.add_argument("--no-velocity", dest="velocity", action="store_false", help="send the pose only, no velocity")
    args = ap.parse_args(argv)
    done = threading.Event()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: done.set())
    bridge = SihTruthMocap(args.url, velocity=args.velocity)
    print(f"sih-mocap: SIH truth on {args.url} -> PX4 as vision ODOMETRY", flush=True)
    last = 0
    while not done.wait(5.0):
        if bridge.sent == last:
            print("sih-mocap: no truth from PX4 in 5 s", file=sys.stderr, flush=True)
        last = bridge.sent
    bridge.close()
    print(f"sih-mocap: stopped after {bridge.sent} poses", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
