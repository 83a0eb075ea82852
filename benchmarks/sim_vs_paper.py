"""Simulated campaigns against the paper: success per cell with binomial 90 % intervals, and error magnitudes.

Run: .venv/bin/python benchmarks/sim_vs_paper.py --trials 10 --jobs 2 --out out/sim_vs_paper
     (add a block of trials with --seed 10, 20, ...; every block under --out is tabulated)
     .venv/bin/python benchmarks/sim_vs_paper.py --sources model,oracle,mocap --trials 10 --out out/side_by_side
     (issue 13's side-by-side: vision on the shipped detector vs vision on oracle keypoints vs mocap)

Flies (or resumes) one `fly campaign` per target-pose source (model, oracle, mocap) over the static med-kit, box and
bottle at 0.5, 1.25, 2 and 3 m/s with the default, calibrated simulator (sample_data/sim.yaml),
then prints Markdown tables for benchmarks/RESULTS.md:

* success per cell, k/n with the Clopper-Pearson 90 % interval, beside the paper's count of 10
  flights (issue 14) and whether the paper's rate lies inside the interval;
* error magnitudes beside the paper's (issue 14, Fig. 4C-G, Tables S1-S3) with their ratio:
  VIO drift from the plan to the grasp (estimate - truth from the flight log) and, beside it, the
  ``analyze drift`` figure (evo SE(3) alignment over the 9 s before the grasp); position / velocity
  tracking error before the grasp (RMS of truth - setpoint over the 2 s before it); target pose
  error at the trajectory start (flight.yaml target_at_plan against the truth seen through the
  vehicle's estimate at the plan);
* the failure reasons per cell.

Success counts are predictions: nothing here is fitted (benchmarks/calibrate_sim.py fits only
error magnitudes).
"""

from __future__ import annotations

import argparse
import collections
import math
import pathlib
import re
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent

OBJECTS = ("medkit", "box", "bottle")
SPEEDS = (0.5, 1.25, 2.0, 3.0)
# paper success counts out of 10 flights (issue 14): {(mode, object, speed): k}
PAPER_SUCCESS = {
    ("vision", "medkit", 0.5): 9,
    ("vision", "box", 0.5): 6,
    ("vision", "bottle", 0.5): 10,
    ("vision", "bottle", 1.25): 10,
    ("vision", "bottle", 2.0): 7,
    ("vision", "bottle", 3.0): 3,
    ("mocap", "medkit", 0.5): 7,
    ("mocap", "box", 0.5): 8,
    ("mocap", "bottle", 0.5): 10,
    ("mocap", "bottle", 1.25): 9,
    ("mocap", "bottle", 2.0): 6,
    ("mocap", "bottle", 3.0): 4,
}
PAPER_N = 10
TRACKING_WINDOW_S = 2.0  # before the grasp (as the calibration's surrogate)


def clopper_pearson(k: int, n: int, level: float = 0.90) -> tuple[float, float]:
    """Exact binomial interval for k successes in n trials (two-sided, ``level``)."""
    from scipy.stats import beta

    a = (1.0 - level) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return lo, hi


def _speed_of(name: str) -> float:
    return float(re.search(r"_(\d+\.\d+)mps_", name).group(1))


# target-pose source -> (flight mode, keypoints, campaign folder prefix). "oracle" keeps the folder name of the
# blocks flown before the learned detector became the vision default (they flew oracle keypoints).
SOURCES = {
    "model": ("vision", "model", "campaign_model"),  # the shipped detector on rendered frames (issue 13)
    "oracle": ("vision", "oracle", "campaign_vision"),  # oracle keypoints + the calibrated detector errors
    "mocap": ("mocap", "auto", "campaign_mocap"),
}
SOURCE_ALIASES = {"vision": "oracle"}
PAPER_TARGET = "at most 5 cm translation, less than 10 deg rotation, yaw about 6 deg"  # paper, at the trajectory start


def fly(source: str, trials: int, jobs: int, out: pathlib.Path, seed: int) -> pathlib.Path:
    from fly.app.campaign import run_campaign

    mode, keypoints, prefix = SOURCES[source]
    folder = out / f"{prefix}_s{seed}"  # a block of trials; several blocks (--seed 0, 10, ...) add up
    t0 = time.perf_counter()
    res = run_campaign(OBJECTS, SPEEDS, trials=trials, mode=mode, keypoints=keypoints, jobs=jobs, out=folder, seed=seed)
    wall = time.perf_counter() - t0
    print(f"# {source}: campaign in {wall:.0f} s ({res.flown_now} flown now) -> {folder}", file=sys.stderr, flush=True)
    return folder


def _at(track, t: float) -> np.ndarray:
    """Position of ``track`` at ``t`` (linear interpolation)."""
    return np.array([np.interp(t, track.t_s, track.positions_xyz[:, i]) for i in range(3)])


def collect(folder: pathlib.Path) -> list[dict]:
    """Per flight: outcome, reason, VIO drift (since the plan, and evo-aligned via analyze), tracking before the
    grasp, and the target pose error at the plan in the vehicle's estimate frame."""
    from analyze.flight import analyze_flight
    from softdrone_core.errors import AnalyzeError, AnalyzeInputError
    from softdrone_core.flightlog import read_flight

    rows = []
    for f in sorted((folder / "flights").iterdir()):
        if not (f / "flight.yaml").is_file():
            continue
        fl = read_flight(f)
        md = fl.metadata
        row = {
            "name": f.name,
            "object": md["object"],
            "speed": float(md["speed_m_s"]),
            "mode": md["mode"],
            "success": md["outcome"] == "success",
            "reason": md.get("reason") or "",
        }
        times = md.get("times") or {}
        t_plan, t_grasp = times.get("t_plan_s"), times.get("t_grasp_s")
        have = len(fl.odometry) > 1 and len(fl.ground_truth) > 1
        if have and t_plan is not None:
            d_plan = _at(fl.odometry, t_plan) - _at(fl.ground_truth, t_plan)  # estimate error at the plan
            if t_grasp is not None:
                d_grasp = _at(fl.odometry, t_grasp) - _at(fl.ground_truth, t_grasp)
                row["drift_since_plan_m"] = float(np.linalg.norm(d_grasp - d_plan))
            tt, tp = md.get("target_true"), md.get("target_at_plan")
            if tt and tp:  # the target as the vehicle should have seen it: truth shifted by its estimate error
                row["target_pos_err_m"] = float(np.linalg.norm(np.subtract(tp["p_world"], tt["p_world"]) - d_plan))
                dyaw = math.degrees(float(tp["yaw_rad"]) - float(tt["yaw_rad"]))
                row["target_yaw_err_deg"] = (dyaw + 90.0) % 180.0 - 90.0  # the grasp is flown from either end
        try:
            a = analyze_flight(f)
        except (AnalyzeInputError, AnalyzeError) as exc:  # e.g. never reached the grasp: no drift/tracking
            row["analysis_error"] = str(exc)
            rows.append(row)
            continue
        if a.drift is not None:
            row["drift_aligned_m"] = a.drift.drift_at_grasp_norm_m
        tr = a.tracking.get("ground_truth")
        if tr is not None:
            sel = (tr.t_rel_s >= -TRACKING_WINDOW_S) & (tr.t_rel_s <= 0.0)
            if sel.any():
                e = tr.position_error_grasp_m[sel]
                row["track_pos_rms_m"] = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
                if len(tr.velocity_error_grasp_m_s):
                    ev = tr.velocity_error_grasp_m_s[sel]
                    row["track_vel_rms_m_s"] = float(np.sqrt(np.nanmean(np.sum(ev * ev, axis=1))))
        rows.append(row)
    return rows


def success_table(rows: list[dict], mode: str) -> tuple[str, list[tuple]]:
    cells = collections.defaultdict(list)
    for r in rows:
        cells[(r["object"], r["speed"])].append(r["success"])
    head = "| object | " + " | ".join(f"{v:g} m/s" for v in SPEEDS) + " |\n|---|" + "---|" * len(SPEEDS) + "\n"
    lines, verdicts = [], []
    for o in OBJECTS:
        cols = []
        for v in SPEEDS:
            s = cells.get((o, v), [])
            if not s:
                cols.append("-")
                continue
            k, n = int(sum(s)), len(s)
            lo, hi = clopper_pearson(k, n)
            txt = f"{k}/{n} [{lo:.2f}, {hi:.2f}]"
            p = PAPER_SUCCESS.get((mode, o, v))
            if p is not None:
                inside = lo <= p / PAPER_N <= hi
                verdicts.append((mode, o, v, k, n, lo, hi, p, inside))
                txt += f" (paper {p}/10 {'in' if inside else '**out**'})"
            cols.append(txt)
        lines.append(f"| {o} | " + " | ".join(cols) + " |")
    return head + "\n".join(lines) + "\n", verdicts


def _mean(rows, key, **where):
    vals = [r[key] for r in rows if key in r and all(r.get(k) == v for k, v in where.items())]
    return (float(np.mean(vals)), len(vals)) if vals else (math.nan, 0)


def magnitude_table(vision: list[dict], mocap: list[dict]) -> tuple[str, list[tuple]]:
    both = vision + mocap
    items = []
    for v, paper in ((0.5, 0.02), (3.0, 0.07)):
        m, n = _mean(vision, "drift_since_plan_m", speed=v)
        items.append((f"VIO drift plan -> grasp, {v:g} m/s (m, mean norm; calibrated)", paper, m, n))
    for v, paper in ((0.5, 0.02), (3.0, 0.07)):
        m, n = _mean(vision, "drift_aligned_m", speed=v)
        items.append((f"VIO drift at the grasp, evo-aligned 9 s, {v:g} m/s (m, mean norm)", paper, m, n))
    m, n = _mean(mocap, "track_pos_rms_m")
    items.append(("position tracking before the grasp, mocap (m, RMS truth - setpoint, 2 s)", 0.05, m, n))
    m, n = _mean(vision, "track_pos_rms_m")
    items.append(("position tracking before the grasp, vision (m, same; includes the VIO drift)", 0.05, m, n))
    m, n = _mean(both, "track_vel_rms_m_s")
    items.append(("velocity tracking before the grasp, both modes (m/s, RMS)", 0.05, m, n))
    pos = [r["target_pos_err_m"] for r in vision if "target_pos_err_m" in r]
    yaw = [r["target_yaw_err_deg"] for r in vision if "target_yaw_err_deg" in r]
    if pos:
        items.append(
            ("target position at the trajectory start (m, max; paper 'up to 5 cm')", 0.05, float(np.max(pos)), len(pos))
        )
        items.append(
            (
                "target position at the trajectory start (m, 90th percentile)",
                0.05,
                float(np.percentile(pos, 90)),
                len(pos),
            )
        )
    if yaw:
        items.append(
            ("target yaw at the trajectory start (deg, RMS)", 6.0, float(np.sqrt(np.mean(np.square(yaw)))), len(yaw))
        )
    head = "| quantity | paper | simulated | ratio | within x2 | flights |\n|---|---|---|---|---|---|\n"
    lines, out = [], []
    for name, paper, m, n in items:
        ratio = m / paper if n else math.nan
        ok = n > 0 and 0.5 <= ratio <= 2.0
        out.append((name, paper, m, ratio, ok))
        lines.append(f"| {name} | {paper:g} | {m:.3g} | {ratio:.2f} | {'yes' if ok else '**no**'} | {n} |")
    return head + "\n".join(lines) + "\n", out


def target_pose_table(rows_by_source: dict[str, list[dict]]) -> str:
    """Target pose error at the trajectory start per source (in the vehicle's estimate frame), beside the paper's
    "at most 5 cm translation, less than 10 degrees rotation, yaw about 6 degrees"."""
    head = (
        "| source | flights that planned | position median (m) | 90th pct | max | within 5 cm | |yaw| median (deg) "
        "| yaw RMS | under 10 deg |\n|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for source, rows in rows_by_source.items():
        pos = np.array([r["target_pos_err_m"] for r in rows if "target_pos_err_m" in r])
        yaw = np.abs([r["target_yaw_err_deg"] for r in rows if "target_yaw_err_deg" in r])
        if not len(pos):
            lines.append(f"| {source} | 0 | - | - | - | - | - | - | - |")
            continue
        lines.append(
            f"| {source} | {len(pos)} | {np.median(pos):.3f} | {np.percentile(pos, 90):.3f} | {pos.max():.3f} | "
            f"{np.mean(pos <= 0.05):.0%} | {np.median(yaw):.1f} | {np.sqrt(np.mean(yaw**2)):.1f} | "
            f"{np.mean(yaw < 10):.0%} |"
        )
    return head + "\n".join(lines) + "\n"


def reasons_table(rows: list[dict]) -> str:
    c = collections.Counter()
    for r in rows:
        if not r["success"]:
            reason = re.sub(r"[-+]?\d+\.\d+", "#", r["reason"])
            c[(r["object"], r["speed"], reason)] += 1
    if not c:
        return "_no failures_\n"
    lines = [f"| {o} | {v:g} | {reason} | {k} |" for (o, v, reason), k in sorted(c.items())]
    return "| object | speed | failure (numbers as #) | flights |\n|---|---|---|---|\n" + "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--sources",
        "--modes",
        default="oracle,mocap",
        help="comma-separated target-pose sources: model (the shipped detector), oracle (vision on oracle "
        "keypoints; alias vision), mocap",
    )
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "out" / "sim_vs_paper")
    ap.add_argument("--no-fly", action="store_true", help="only tabulate the blocks already flown under --out")
    a = ap.parse_args(argv)
    sources = [SOURCE_ALIASES.get(m, m) for m in a.sources.split(",") if m]
    unknown = [m for m in sources if m not in SOURCES]
    if unknown:
        ap.error(f"unknown source(s) {', '.join(unknown)}; known: {', '.join(SOURCES)}")
    rows = {}
    for source in sources:
        if not a.no_fly:
            fly(source, a.trials, a.jobs, a.out, a.seed)
        prefix = SOURCES[source][2]
        rows[source] = [r for folder in sorted(a.out.glob(f"{prefix}_s*")) for r in collect(folder)]
    n_cell = {m: collections.Counter((r["object"], r["speed"]) for r in rows[m]) for m in sources}
    sizes = sorted({n for c in n_cell.values() for n in c.values()})
    print(
        f"## Simulated campaigns vs the paper ({'/'.join(map(str, sizes))} trials per cell: every "
        f"<source>_s<seed> block under {a.out})\n"
    )
    for source in sources:
        mode = SOURCES[source][0]
        txt, verdicts = success_table(rows[source], mode)
        inside = sum(v[-1] for v in verdicts)
        missed = ", ".join(
            f"{o} {v:g} m/s (paper {p}/10, sim {k}/{n})" for m, o, v, k, n, lo, hi, p, ok in verdicts if not ok
        )
        print(
            f"### Success, {source} ({mode} mode; k/n [90 % Clopper-Pearson])\n\n{txt}\n"
            f"Paper cells inside the simulated 90 % interval: {inside} of {len(verdicts)}; outside: {missed or 'none'}\n"
        )
    print(f"### Target pose at the trajectory start (paper: {PAPER_TARGET})\n\n{target_pose_table(rows)}")
    mocap = rows.get("mocap", [])
    for source in [s for s in sources if SOURCES[s][0] == "vision"]:
        txt, _ = magnitude_table(rows[source], mocap)
        print(f"### Error magnitudes, vision on {source} keypoints\n\n{txt}")
    for source in sources:
        print(f"### Failures, {source}\n\n{reasons_table(rows[source])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
