"""sim-vehicle vs real PX4 SITL (SIH quadrotor) on the same recorded setpoint stream.

One recorded stream (home-relative: take-off to 1.2 m, hover, a 2 m min-jerk transit at 1 m/s like the
mission's moves, hover, the transit back, hover, land) is flown over MAVLink through the PX4 backend
(:class:`fly.px4.vehicle.Px4Vehicle`) against

* ``sim``: ``softdrone fly sim-vehicle`` in its own process (``--ekf-wander sih``: EKF2-like estimate error),
* ``px4``: PX4 SITL started with ``scripts/px4-sitl.sh`` from ``$PX4_SITL_DIR`` (a PX4 build folder),

and both give the same figures (``--mocap``: PX4's EKF2 fuses motion capture made from SIH's truth instead of
GPS + baro, in its own run folder, set up by ``scripts/px4-sitl.sh start --mocap``): tracking error |p_est - p_sp| (RMS, p95, max) over the whole stream and in
hover, phase timings (take-off: arming -> 80 % of the height; settle: end of a transit -> the estimate within
``--settle-tol`` of the setpoint and slower than ``--settle-speed`` for 1 s; landing: NAV_LAND -> PX4 reports
ON_GROUND), and, for PX4, its EKF2 error against SIH's truth from the ULog. It prints the agreement
(sim / PX4) per figure; the issue's target is within 30 %.

    PX4_SITL_DIR=.../PX4-Autopilot/build/px4_sitl_default .venv/bin/python benchmarks/bench_px4_sitl.py \
        [--runs 2] [--only sim|px4] [--json out.json] [--stream stream.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from fly.interfaces import Setpoint
from fly.planner.moves import plan_move
from fly.px4.vehicle import Px4Config, Px4Vehicle

ROOT = Path(__file__).resolve().parents[1]

RATE_HZ = 50.0
HEIGHT_M = 1.2


# ---------------------------------------------------------------------------------------------
# the recorded stream
# ---------------------------------------------------------------------------------------------
def make_stream(height_m: float = HEIGHT_M, transit_m: float = 2.0, speed_m_s: float = 1.0) -> dict:
    """Setpoints at 50 Hz after take-off, home-relative (world ENU from the take-off point), with phase marks."""
    rows, phases = [], []
    t = 0.0
    top = np.array([0.0, 0.0, height_m])

    def hold(p, dur, name):
        nonlocal t
        phases.append((name, t, t + dur))
        for k in range(round(dur * RATE_HZ)):
            rows.append([t + k / RATE_HZ, *p, 0, 0, 0, 0, 0, 0, 0.0])
        t += dur

    def move(p0, p1, name):
        nonlocal t
        mv = plan_move(t, p0, p1, 0.0, 0.0, speed_m_s)
        phases.append((name, t, mv.t_end_s))
        for k in range(round((mv.t_end_s - t) * RATE_HZ)):
            sp = mv.sample(t + k / RATE_HZ)
            rows.append([t + k / RATE_HZ, *sp.p_world, *sp.v_world, *sp.a_world, sp.yaw_rad])
        t = mv.t_end_s

    far = top + np.array([transit_m, 0.0, 0.0])
    hold(top, 4.0, "hover0")
    move(top, far, "transit1")
    hold(far, 8.0, "hover1")
    move(far, top, "transit2")
    hold(top, 8.0, "hover2")
    return {"rate_hz": RATE_HZ, "height_m": height_m, "rows": rows, "phases": phases}


# ---------------------------------------------------------------------------------------------
# one flight
# ---------------------------------------------------------------------------------------------
def fly_stream(url: str, stream: dict, settle_tol: float, settle_speed: float) -> dict:
    veh = Px4Vehicle(url, allow_arm=True, config=Px4Config())
    log = []  # (t, phase, p_sp, p_est, v_est)
    try:
        veh.connect(60)
        veh.engage_offboard()
        veh.arm()  # retried while the autopilot still boots
        t_arm = time.monotonic()
        veh.takeoff(stream["height_m"], timeout_s=30)  # waits for 80 % of the height
        takeoff_s = time.monotonic() - t_arm
        rows = np.array(stream["rows"])
        phases = stream["phases"]
        t0 = time.monotonic()
        for r in rows:  # deadline-paced at the stream's own stamps
            delay = t0 + r[0] - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            veh.send_setpoint(Setpoint(veh.now(), r[1:4], r[4:7], r[7:10], float(r[10])))
            st = veh.state()
            name = next((n for n, a, b in phases if a <= r[0] < b), phases[-1][0])
            log.append((time.monotonic() - t0, name, r[1:4].copy(), st.p_world.copy(), st.v_world.copy()))
            if not veh.health().link_ok:
                raise RuntimeError("link lost")
        t_land = time.monotonic()
        landed = veh.land(timeout_s=30)
        landing_s = time.monotonic() - t_land if landed else float("nan")
    finally:
        veh.close()
    return summarise(log, stream, takeoff_s, landing_s, settle_tol, settle_speed)


def settle_time(t, err, speed, t_from: float, tol: float, vtol: float, hold_s: float = 1.0) -> float:
    """Seconds after ``t_from`` until err <= tol and speed <= vtol hold for ``hold_s`` (nan: never)."""
    ok_since = None
    for ti, e, s in zip(t, err, speed):
        if ti < t_from:
            continue
        if e <= tol and s <= vtol:
            ok_since = ti if ok_since is None else ok_since
            if ti - ok_since >= hold_s:
                return ok_since - t_from
        else:
            ok_since = None
    return float("nan")


def summarise(log, stream, takeoff_s, landing_s, settle_tol, settle_speed) -> dict:
    t = np.array([r[0] for r in log])
    names = [r[1] for r in log]
    err = np.array([np.linalg.norm(r[3] - r[2]) for r in log])
    err_xy = np.array([np.linalg.norm((r[3] - r[2])[:2]) for r in log])
    speed = np.array([np.linalg.norm(r[4]) for r in log])
    hover = np.array([n.startswith("hover") for n in names]) & (t > 2.0)
    ends = {n: b for n, a, b in stream["phases"]}
    settles = [settle_time(t, err, speed, ends[m], settle_tol, settle_speed) for m in ("transit1", "transit2")]
    return {
        "takeoff_s": takeoff_s,
        "landing_s": landing_s,
        "settle_s": float(np.nanmean(settles)) if not all(np.isnan(settles)) else float("nan"),
        "settled": int(sum(not np.isnan(s) for s in settles)),
        "track_rms_m": float(np.sqrt(np.mean(err**2))),
        "track_p95_m": float(np.percentile(err, 95)),
        "track_max_m": float(err.max()),
        "hover_rms_xy_m": float(np.sqrt(np.mean(err_xy[hover] ** 2))),
        "hover_speed_rms_m_s": float(np.sqrt(np.mean(speed[hover] ** 2))),
        "samples": len(t),
    }


# ---------------------------------------------------------------------------------------------
# back ends
# ---------------------------------------------------------------------------------------------
def _port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def run_sim(stream, args, seed: int) -> dict:
    port = _port()
    code = "import sys; from softdrone_cli.main import run_cli; sys.exit(run_cli(sys.argv[1:]))"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-u",
            "-c",
            code,
            "fly",
            "sim-vehicle",
            "--listen",
            f"udpout:127.0.0.1:{port}",
            "--ekf-wander",
            args.wander,
            "--seed",
            str(seed),
            "--duration",
            "300",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        return fly_stream(f"udpin:127.0.0.1:{port}", stream, args.settle_tol, args.settle_speed)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


def run_px4(stream, args) -> dict:
    build = os.environ.get("PX4_SITL_DIR")
    if not build:
        raise SystemExit("bench_px4_sitl: set PX4_SITL_DIR to a PX4 build folder (../shared/px4-sitl/RECIPE.md)")
    script = ROOT / "scripts" / "px4-sitl.sh"
    env = dict(os.environ)
    mode = ["--mocap"] if args.mocap else []
    if args.mocap:  # its own run folder: the mocap set-up's parameters never touch the build's default rootfs
        env["PX4_SITL_RUN"] = str(args.mocap_run)
    # scripts/px4-sitl.sh's run folder (--mocap: set up there, parameters and the truth->mocap bridge)
    logdir = Path(env.get("PX4_SITL_RUN", Path(build) / "rootfs")) / "log"
    before = set(logdir.glob("*/*.ulg")) if logdir.exists() else set()
    subprocess.run([str(script), "start", *mode, build], check=True, env=env)
    try:
        res = fly_stream("udpin:0.0.0.0:14540", stream, args.settle_tol, args.settle_speed)
    finally:
        time.sleep(1.0)
        subprocess.run([str(script), "stop", *mode, build], check=False, env=env)
    new = sorted(set(logdir.glob("*/*.ulg")) - before, key=lambda p: p.stat().st_mtime)
    if new:
        res["ulog"] = str(new[-1])
        res.update(ekf_error_from_ulog(new[-1]))
    return res


def ekf_error_from_ulog(path) -> dict:
    """EKF2's local estimate against SIH's truth (vehicle_local_position_groundtruth), in the air and on the ground."""
    from pyulog import ULog

    u = ULog(str(path), ["vehicle_local_position", "vehicle_local_position_groundtruth", "vehicle_land_detected"])
    d = {x.name: x.data for x in u.data_list if x.multi_id == 0}
    lp, gt, ld = d["vehicle_local_position"], d["vehicle_local_position_groundtruth"], d["vehicle_land_detected"]
    t = lp["timestamp"].astype(float)
    landed = np.interp(t, ld["timestamp"].astype(float), ld["landed"].astype(float)) > 0.5
    out = {}
    for k in ("x", "y", "z", "vx", "vy", "vz"):
        e = lp[k] - np.interp(t, gt["timestamp"].astype(float), gt[k])
        out[f"ekf_{k}_air_mean"] = float(np.mean(e[~landed])) if np.any(~landed) else float("nan")
        out[f"ekf_{k}_air_std"] = float(np.std(e[~landed])) if np.any(~landed) else float("nan")
        out[f"ekf_{k}_ground_std"] = float(np.std(e[landed])) if np.any(landed) else float("nan")
    out["ekf_height_on_ground_at_boot_m"] = float(-lp["z"][0])
    out.update(tilt_error_from_ulog(path, landed_at=(ld["timestamp"].astype(float), ld["landed"].astype(float))))
    return out


def tilt_error_from_ulog(path, landed_at) -> dict:
    """EKF2's roll and pitch against SIH's true attitude in the air (:func:`analyze.px4_log.tilt_estimate_error_deg`)."""
    from pyulog import ULog

    from analyze.px4_log import tilt_estimate_error_deg

    u = ULog(str(path), ["vehicle_attitude", "vehicle_attitude_groundtruth"])
    d = {x.name: x.data for x in u.data_list if x.multi_id == 0}
    att = d["vehicle_attitude"]
    air = np.interp(att["timestamp"].astype(float), *landed_at) < 0.5
    return tilt_estimate_error_deg(att, d["vehicle_attitude_groundtruth"], air)


FIGURES = ("takeoff_s", "settle_s", "landing_s", "track_rms_m", "track_p95_m", "hover_rms_xy_m", "hover_speed_rms_m_s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--only", choices=("sim", "px4"))
    ap.add_argument("--wander", default="sih", help="sim-vehicle --ekf-wander profile")
    ap.add_argument("--settle-tol", type=float, default=0.15)
    ap.add_argument("--settle-speed", type=float, default=0.15)
    ap.add_argument("--stream", type=Path, help="replay this recorded stream (JSON of make_stream) instead")
    ap.add_argument("--mocap", action="store_true", help="PX4's EKF2 fuses mocap from SIH's truth (no GPS/baro)")
    ap.add_argument(
        "--mocap-run",
        type=Path,
        default=Path("/tmp/px4-sitl-mocap"),
        help="PX4 run folder for --mocap (its parameters)",
    )
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    stream = json.loads(args.stream.read_text()) if args.stream else make_stream()
    results: dict[str, list[dict]] = {"sim": [], "px4": []}
    for i in range(args.runs):
        for kind in ("px4", "sim"):
            if args.only and kind != args.only:
                continue
            r = run_px4(stream, args) if kind == "px4" else run_sim(stream, args, seed=i)
            results[kind].append(r)
            print(
                kind, i, json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}), flush=True
            )
    print(
        f"\nmachine: {platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}; "
        f"settle tol {args.settle_tol} m / {args.settle_speed} m/s; runs {args.runs}"
    )
    print(f"{'figure':22s} {'sim-vehicle':>12s} {'PX4 SITL':>12s} {'sim/PX4':>8s}")
    for f in FIGURES:
        s = np.nanmean([r[f] for r in results["sim"]]) if results["sim"] else float("nan")
        p = np.nanmean([r[f] for r in results["px4"]]) if results["px4"] else float("nan")
        print(f"{f:22s} {s:12.3f} {p:12.3f} {s / p if p else float('nan'):8.2f}")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "results": results,
                    "args": {k: str(v) for k, v in vars(args).items()},
                    "machine": platform.platform(),
                    "cpus": os.cpu_count(),
                },
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
