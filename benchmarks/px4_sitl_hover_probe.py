"""How still does PX4 SITL (SIH quadrotor) hold an offboard hover, and why not stiller? (issue 17)

Starts PX4 with ``scripts/px4-sitl.sh`` in its own run folder (``--run``; ``--mocap``: the mocap set-up),
optionally sets PX4 parameters there first (``--param NAME=VALUE``, saved, PX4 restarted so they hold from
boot), streams one fixed offboard setpoint (``--height`` m above the start, 50 Hz, position only), arms, hovers
``--hover-s`` seconds, lands, and reads the ULog PX4 wrote:

* true position about the setpoint (SIH's ``vehicle_local_position_groundtruth`` against the setpoint),
  EKF2's estimate about the setpoint and about the truth, per axis (RMS / std, m), true and estimated speed;
* EKF2's roll / pitch against SIH's true attitude (deg; total std and the part below 0.5 Hz, which the position
  loop feels as a lateral disturbance g * error).

The window starts ``--skip-s`` after the vehicle passed 1 m of height. PX4's NED axes: x north, y east.

    PX4_SITL_DIR=.../build/px4_sitl_default .venv/bin/python benchmarks/px4_sitl_hover_probe.py --mocap \
        --run /tmp/probe-defaults
    ... --mocap --run /tmp/probe-stock --param MPC_XY_P=0.95 --param MPC_XY_VEL_P_ACC=1.8 (PX4's defaults)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "px4-sitl.sh"


def _px4(build: Path, run: Path, mocap: bool, what: str) -> None:
    env = {**os.environ, "PX4_SITL_RUN": str(run)}
    subprocess.run([str(SCRIPT), what, *(["--mocap"] if mocap else []), str(build)], check=what == "start", env=env)


def fly_hover(build: Path, run: Path, mocap: bool, params: list[tuple[str, str]], height_m: float, hover_s: float):
    from pymavlink import mavutil

    if params:  # set, save, restart: the parameters hold from boot
        _px4(build, run, mocap, "start")
        for k, v in params:
            subprocess.run([str(build / "bin" / "px4-param"), "set", k, v], check=True, cwd=run, capture_output=True)
        subprocess.run([str(build / "bin" / "px4-param"), "save"], check=True, cwd=run)
        time.sleep(1.0)
        _px4(build, run, mocap, "stop")
    before = set(run.glob("log/*/*.ulg"))
    _px4(build, run, mocap, "start")
    m = mavutil.mavlink_connection("udpin:0.0.0.0:14540", source_system=245)
    stop = threading.Event()
    try:
        if m.wait_heartbeat(timeout=20) is None:
            raise SystemExit("px4_sitl_hover_probe: no heartbeat from PX4")
        mask = 0b100111111000  # position only, yaw ignored

        def stream():
            while not stop.is_set():
                m.mav.set_position_target_local_ned_send(
                    0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, mask, 0, 0, -height_m, 0, 0, 0, 0, 0, 0, 0, 0
                )
                time.sleep(0.02)

        threading.Thread(target=stream, daemon=True).start()
        time.sleep(1.5)  # PX4 wants a stream before OFFBOARD
        armed = False
        for _ in range(40):
            m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)  # OFFBOARD
            m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
            if hb is not None and hb.get_srcSystem() == 1 and hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                armed = True
                break
        if not armed:
            raise SystemExit("px4_sitl_hover_probe: PX4 did not arm in OFFBOARD")
        time.sleep(hover_s + 8.0)  # climb + hover
        nan = float("nan")
        m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, nan, nan, nan, nan)
        time.sleep(12.0)
    finally:
        stop.set()
        m.close()
        time.sleep(1.0)
        _px4(build, run, mocap, "stop")
    new = sorted(set(run.glob("log/*/*.ulg")) - before, key=lambda p: p.stat().st_mtime)
    if not new:
        raise SystemExit(f"px4_sitl_hover_probe: no new ULog under {run}/log")
    return new[-1]


def hover_figures(ulog: Path, height_m: float, skip_s: float, window_s: float) -> dict:
    from pyulog import ULog

    from analyze.px4_log import tilt_estimate_error_deg

    u = ULog(str(ulog))
    d = {x.name: x.data for x in u.data_list if x.multi_id == 0}
    est, gt = d["vehicle_local_position"], d["vehicle_local_position_groundtruth"]
    t = est["timestamp"].astype(float)

    def at(src, key, tt=None):
        return np.interp(t if tt is None else tt, src["timestamp"].astype(float), src[key])

    up = np.where(-at(gt, "z") > min(1.0, 0.8 * height_m))[0]
    if up.size == 0:
        raise SystemExit(f"{ulog}: the vehicle never climbed")
    t0 = t[up[0]] + skip_s * 1e6
    w = (t >= t0) & (t <= t0 + window_s * 1e6)
    sp = {"x": 0.0, "y": 0.0, "z": -height_m}  # the setpoint streamed (PX4 local NED)
    out: dict = {"ulog": str(ulog), "window_s": float((t[w][-1] - t[w][0]) / 1e6)}
    for k in "xyz":
        g, e = at(gt, k)[w], est[k][w]
        out[f"truth_about_sp_{k}_rms_m"] = float(np.sqrt(np.mean((g - sp[k]) ** 2)))
        out[f"est_about_sp_{k}_rms_m"] = float(np.sqrt(np.mean((e - sp[k]) ** 2)))
        out[f"est_about_truth_{k}_std_m"] = float(np.std(e - g))
    for k in ("vx", "vy"):
        out[f"truth_{k}_rms_m_s"] = float(np.sqrt(np.mean(at(gt, k)[w] ** 2)))
        out[f"est_{k}_rms_m_s"] = float(np.sqrt(np.mean(est[k][w] ** 2)))
    att = d["vehicle_attitude"]
    ta = att["timestamp"].astype(float)
    in_window = (ta >= t0) & (ta <= t0 + window_s * 1e6)
    out.update(tilt_estimate_error_deg(att, d["vehicle_attitude_groundtruth"], in_window))
    shown = ("MPC_XY_P", "MPC_XY_VEL_P_ACC", "MPC_XY_VEL_I_ACC", "MPC_XY_VEL_D_ACC", "EKF2_EV_CTRL", "EKF2_GPS_CTRL")
    shown += ("EKF2_EVP_NOISE", "EKF2_ACC_NOISE", "EKF2_GYR_NOISE", "SIH_KDV")
    out["params"] = {k: float(u.initial_parameters[k]) for k in shown if k in u.initial_parameters}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, required=True, help="PX4 run folder (its parameters and ULogs)")
    ap.add_argument("--mocap", action="store_true", help="the mocap set-up (scripts/px4-sitl.sh start --mocap)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="PX4 parameter (repeat)")
    ap.add_argument("--height", type=float, default=1.5)
    ap.add_argument("--hover-s", type=float, default=40.0)
    ap.add_argument("--skip-s", type=float, default=8.0, help="from 1 m of height to the window's start")
    ap.add_argument("--window-s", type=float, default=30.0)
    ap.add_argument("--ulog", type=Path, help="only read this ULog (no flight)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    if args.ulog is None:
        build = os.environ.get("PX4_SITL_DIR")
        if not build:
            raise SystemExit("px4_sitl_hover_probe: set PX4_SITL_DIR to a PX4 build folder")
        params = [tuple(p.split("=", 1)) for p in args.param]
        args.run.mkdir(parents=True, exist_ok=True)
        ulog = fly_hover(Path(build).resolve(), args.run.resolve(), args.mocap, params, args.height, args.hover_s)
    else:
        ulog = args.ulog
    res = hover_figures(ulog, args.height, args.skip_s, args.window_s)
    res["machine"] = f"{platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}"
    print(json.dumps(res, indent=1))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
