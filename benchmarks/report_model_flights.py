"""Per-flight table of a vision campaign on the learned detector: outcome, in-flight keypoint error (912 scale),
detection rate, target pose error at planning (position m, yaw deg modulo the grasp's half turn), reason; then
the position / yaw medians per object and the campaign's flight rate.

    .venv/bin/python benchmarks/report_model_flights.py out/side_by_side/model3 [--wall-s 775]
"""

from __future__ import annotations

import argparse
import glob
import math
import pathlib
import statistics

import yaml


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=pathlib.Path)
    ap.add_argument("--wall-s", type=float, default=None, help="the campaign's wall time, for its flight rate")
    args = ap.parse_args()
    per_object: dict[str, list[tuple[float, float]]] = {}
    sim_s = 0.0
    for f in sorted(glob.glob(str(args.campaign / "flights" / "*" / "flight.yaml"))):
        y = yaml.safe_load(open(f))
        sim_s += float(y["times"]["t_end_s"])
        kp = y.get("keypoint_error") or {}
        tp, tt = y.get("target_at_plan"), y.get("target_true")
        pos = yaw = math.nan
        if tp and tt:
            pos = math.dist(tp["p_world"], tt["p_world"])
            yaw = (math.degrees(tp["yaw_rad"] - tt["yaw_rad"]) + 90.0) % 180.0 - 90.0
            per_object.setdefault(y["object"], []).append((pos, abs(yaw)))
        print(
            f"{y['object']:7s} {y['speed_m_s']:4.2f} {y['seed']:3d} {y['outcome'][:7]:7s} "
            f"kp912 {kp.get('median_px_at_912') or math.nan:6.1f} det {kp.get('detection_rate') or 0:4.2f} "
            f"pos {pos:6.3f} yaw {yaw:6.1f} | {y['reason'][:100]}"
        )
    for o, v in sorted(per_object.items()):
        print(
            f"{o}: {len(v)} planned, position median {statistics.median(p for p, _ in v):.3f} m, "
            f"|yaw| median {statistics.median(a for _, a in v):.1f} deg"
        )
    if args.wall_s:
        print(f"{sim_s:.0f} simulated s in {args.wall_s:.0f} wall s: {sim_s / args.wall_s:.2f}x real time")


if __name__ == "__main__":
    main()
