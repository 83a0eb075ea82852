"""The grasp mission against PX4 SITL (SIH quadrotor), several flights per case: success rate, grasp errors at
closure, tracking in the approach, phase timings and the control-loop rate (issue 17).

Each flight starts a fresh PX4 with ``scripts/px4-sitl.sh start [--mocap]`` and flies
``softdrone fly mission``'s code path (:func:`fly.app.px4_flight.run_px4_mission`, default config, the virtual
target of issue 17 at 2 m east of take-off on the floor) with a different seed (observation point, oracle noise).

    PX4_SITL_DIR=.../build/px4_sitl_default .venv/bin/python benchmarks/bench_px4_sitl_missions.py --mocap \
        --flights 3 [--cases static:0.5,static:1.25,static:2,linear:0.5,turntable:0.5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from fly.app.px4_flight import run_px4_mission
from softdrone_core.flightlog import read_flight

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "px4-sitl.sh"
TARGET = [2.0, 0.0, 0.0, 0.0]


def _tracking_rms(folder: Path, start: str, end: str) -> list[float] | None:
    f = read_flight(folder)
    ev = {e.name: e.t_s for e in f.events}
    if start not in ev or end not in ev:
        return None
    od, sp = f.odometry, f.setpoints
    t = sp.t_s
    w = (t >= ev[start]) & (t < ev[end])
    if w.sum() < 10:
        return None
    p = np.stack([np.interp(t[w], od.t_s, od.positions_xyz[:, i]) for i in range(3)], 1)
    return [float(x) for x in np.sqrt(np.mean((p - sp.positions_xyz[w]) ** 2, axis=0))]


def fly_case(build: str, mocap: bool, motion: str, speed: float, seed: int) -> dict:
    mode = ["--mocap"] if mocap else []
    subprocess.run([str(SCRIPT), "start", *mode, build], check=True, capture_output=True)
    out = Path(tempfile.mkdtemp(prefix="px4-mission-")) / "f"
    try:
        res = run_px4_mission(
            "udpin:0.0.0.0:14540",
            target_pose=TARGET,
            speed=speed,
            target_motion=motion,
            allow_arm=True,
            out=out,
            seed=seed,
            say=lambda _: None,
        )
    finally:
        time.sleep(1.0)
        subprocess.run([str(SCRIPT), "stop", *mode, build], check=False, capture_output=True)
    meta = read_flight(out).metadata
    g = meta.get("grasp") or {}
    times = meta.get("times") or {}
    return {
        "motion": motion,
        "speed_m_s": speed,
        "seed": seed,
        "outcome": res.outcome,
        "reason": res.reason,
        "grasp_errors_m": g.get("errors_m"),
        "grasp_bounds_m": g.get("bounds_m"),
        "execute_tracking_rms_m": _tracking_rms(out, "execute", "hover"),
        "loop_rate_hz": (meta.get("control_loop") or {}).get("rate_hz"),
        "times": times,
        "log": str(out),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mocap", action="store_true", help="the external-pose set-up (scripts/px4-sitl.sh --mocap)")
    ap.add_argument("--flights", type=int, default=3, help="flights per case (seeds 0..N-1)")
    ap.add_argument("--cases", default="static:0.5,static:1.25,static:2,linear:0.5,turntable:0.5")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    build = os.environ.get("PX4_SITL_DIR")
    if not build:
        raise SystemExit("bench_px4_sitl_missions: set PX4_SITL_DIR to a PX4 build folder")
    cases = [(c.split(":")[0], float(c.split(":")[1])) for c in args.cases.split(",")]
    rows = []
    for motion, speed in cases:
        for seed in range(args.flights):
            r = fly_case(build, args.mocap, motion, speed, seed)
            rows.append(r)
            errs = r["grasp_errors_m"]
            e = "" if errs is None else " errors (cm) " + ", ".join(f"{100 * x:+.1f}" for x in errs)
            print(f"{motion:9s} {speed:4.2f} m/s seed {seed}: {r['outcome']}{e} {r['reason']}", flush=True)
    print(f"\nmachine: {platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}")
    print(f"{'case':16s} {'success':>8s} {'lateral |e| cm (mean)':>22s} {'exec RMS x/y/z m':>22s}")
    for motion, speed in cases:
        rs = [r for r in rows if r["motion"] == motion and r["speed_m_s"] == speed]
        ok = sum(r["outcome"] == "success" for r in rs)
        lat = [abs(r["grasp_errors_m"][1]) * 100 for r in rs if r["grasp_errors_m"]]
        rms = np.array([r["execute_tracking_rms_m"] for r in rs if r["execute_tracking_rms_m"]])
        print(
            f"{motion + ' ' + str(speed):16s} {ok:>4d}/{len(rs):<3d} {np.mean(lat) if lat else float('nan'):22.1f} "
            f"{' / '.join(f'{x:.3f}' for x in rms.mean(0)) if rms.size else '-':>22s}"
        )
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "machine": platform.platform()}, indent=1))


if __name__ == "__main__":
    main()
