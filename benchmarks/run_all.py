"""Run every benchmark in this folder, one after the other, and print their output (``make bench``).

    .venv/bin/python benchmarks/run_all.py [--only render,planner] [--list]

Each benchmark prints its own absolute figures (labelled with the machine) and its ratio
against a baseline measured in the same process; see benchmarks/README.md. Benchmarks that
need an argument (e.g. a campaign folder) run with their defaults.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
NEEDS_PX4_SITL = {"bench_px4_sitl", "bench_px4_sitl_missions"}  # fly a real PX4 SITL build ($PX4_SITL_DIR)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="", help="comma-separated names (render, planner, ...)")
    ap.add_argument("--list", action="store_true")
    a = ap.parse_args()
    scripts = sorted(HERE.glob("bench_*.py"))
    if a.only:
        wanted = {w.strip() for w in a.only.split(",") if w.strip()}
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in wanted]
    if a.list:
        print("\n".join(s.stem.removeprefix("bench_") for s in scripts))
        return 0
    print(
        f"machine: {platform.platform()}, {platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    failed = []
    for s in scripts:
        print(f"\n=== {s.stem} ===", flush=True)
        if s.stem in NEEDS_PX4_SITL and not os.environ.get("PX4_SITL_DIR"):
            print(f"--- {s.stem}: skipped, PX4_SITL_DIR is not set (a PX4 SITL build: ../shared/px4-sitl/RECIPE.md)")
            continue
        t0 = time.perf_counter()
        # as modules from the repository root: bench_analyze imports the tests' synthetic log writers (tests.analyze)
        rc = subprocess.call([sys.executable, "-m", f"benchmarks.{s.stem}"], env=env, cwd=HERE.parent)
        print(f"--- {s.stem}: exit {rc}, {time.perf_counter() - t0:.0f} s", flush=True)
        if rc:
            failed.append(s.stem)
    if failed:
        print(f"\nfailed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
