"""Renderer throughput: frames/s of softdrone_core.render at 1280x720, 640x360 and 424x240 (the flight camera).

Run: ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_render.py [--frames 8] [--threads 0]``

For each resolution it renders the tabletop scene (med-kit, checkerboard, clutter,
occluder) along a camera sweep and reports wall-clock and process-CPU time per
frame for:

* ``raycast only`` - the baseline: Open3D ``RaycastingScene.cast_rays`` of the
  static scene and of the object (what any raycasting renderer must pay);
* ``no shadows``   - full shading and sensor noise without shadow rays;
* ``full``         - shadows, shading, image and depth noise, ground-truth keypoints;
* ``full + blur``  - ``full`` with 5-sample motion blur;
* ``bottom band``  - ``full`` tracing only the rows a bottom-half detector reads (``render(rows=)``, the
  half plus the 3-row depth window: what a rendered flight on the shipped detector renders).

The ratio ``full / raycast only`` is the overhead of our numpy shading. Also the
one-off scene build (BVH) time. Open3D uses all cores for ray casting unless
``--threads`` limits it; the machine's load average is printed because on a
shared machine wall time is inflated.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from softdrone_core.camera import load_camera
from softdrone_core.objects import load_object
from softdrone_core.render import Renderer, look_at
from softdrone_core.render_scene import scene_look_target, tabletop_scene
from softdrone_core.transforms import SE3


def _timed(fn, poses) -> tuple[float, float]:
    """Median (wall, cpu) seconds per call of fn(pose)."""
    walls, cpus = [], []
    for T in poses:
        w0, c0 = time.perf_counter(), time.process_time()
        fn(T)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return float(np.median(walls)), float(np.median(cpus))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=8, help="frames per configuration")
    ap.add_argument("--threads", type=int, default=0, help="Open3D ray-casting threads (0 = all cores)")
    args = ap.parse_args()

    import open3d as o3d

    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f}; python {platform.python_version()}, open3d {o3d.__version__}, "
        f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}"
    )
    rng = np.random.default_rng(0)
    scene = tabletop_scene(load_object("medkit"), rng, occluder=True)
    w0 = time.perf_counter()
    r = Renderer(scene, threads=args.threads)
    print(f"scene build (BVH of {len(r._parts)} static parts + object): {1000 * (time.perf_counter() - w0):.0f} ms")
    tgt = scene_look_target(scene)
    poses = []
    for k in range(args.frames):
        a = np.radians(60 + 60 * k / max(args.frames - 1, 1))
        poses.append(look_at(tgt + [1.0 * np.cos(a), -1.0 * np.sin(a), 0.8], tgt))

    for W, H in ((1280, 720), (640, 360), (424, 240)):
        cam = load_camera("d455_color").resize(W, H)
        r.render(cam, poses[0], rng)  # warm the per-camera ray cache
        d_cam = r._rays_cam(cam)[0]

        def raycast(T: SE3) -> None:
            o = T.t.astype(np.float32)
            d_w = d_cam @ T.R.T.astype(np.float32)
            r._cast(r._static, o, d_w)
            T_ow = scene.T_world_object.inverse()
            r._cast(r._object, (T_ow @ T.t).astype(np.float32), d_w @ T_ow.R.T.astype(np.float32))

        no_shadow = scene.lighting.__class__(**{**scene.lighting.__dict__, "shadows": False})
        rows = [
            ("raycast only", lambda T: raycast(T)),
            ("no shadows", lambda T: r.render(cam, T, rng, lighting=no_shadow)),
            ("full", lambda T: r.render(cam, T, rng)),
            ("full + blur", lambda T: r.render(cam, T, rng, blur_from=T @ SE3.from_rotvec([0, 0.02, 0]))),
            ("bottom band", lambda T: r.render(cam, T, rng, rows=(H // 2 - 3, H))),
        ]
        base = None
        print(f"\n{W}x{H} ({args.frames} frames each; median per frame)")
        print(f"  {'mode':<14}{'wall ms':>9}{'cpu ms':>9}{'frames/s':>10}{'x raycast':>11}")
        for name, fn in rows:
            wall, cpu = _timed(fn, poses)
            base = base or wall
            print(f"  {name:<14}{1000 * wall:>9.1f}{1000 * cpu:>9.1f}{1 / wall:>10.2f}{wall / base:>11.2f}")


if __name__ == "__main__":
    main()
