"""Perception benchmarks: robust registration vs peers, and smoother update latency.

Run: ``.venv/bin/python benchmarks/bench_perception.py [--trials 200] [--gtsam-trials 40]``

1. Registration on issue 6's synthetic problems (CAD keypoints in a 30x20x10 cm
   box, object 1-2 m away, inlier noise 3 mm clipped at 10 mm, outliers uniform
   within 1 m; N = 7, 10, 20; outlier ratio 0-90 %; ``--trials`` per cell), the
   same problems for every method:
   - ours: ``fly.perception.registration.register`` (max clique + GNC-TLS + LS refit);
   - Open3D ``registration_ransac_based_on_correspondence`` (c = 10 mm, 3-point
     samples, default convergence criteria), alone and with a least-squares refit
     on its inliers;
   - gtsam's GNC optimiser (Levenberg-Marquardt inside) with the TLS loss over
     point-to-point factors (``ReferenceFrameFactorPoint3Pose3``, the points held
     by known-inlier priors), initialised at the identity;
   - the oracle: least squares on the true inliers (the accuracy reference).
   Success: rotation error < 2 deg and object position error in the camera frame
   < 5 mm. Prints success rates and median errors per cell, median times per N
   (wall clock and the thread's CPU time: on a shared machine the CPU time is the
   steadier figure), and the time ratio of each peer to ours. Each method runs
   over a cell's problems in its own pass (interleaving them per problem leaves
   every method with cold caches and doubles our time).
2. Smoother: ``TargetSmoother.add`` + ``estimate`` latency at 30 Hz with a 1 s lag
   (target at 0.3 m/s, 2 cm / 2 deg noise, 20 s).
3. ``--step``: the whole perception step of one flight frame, per stage (issue 13
   item 4): decode (JPEG 1280x720 colour + 16UC1 depth from the camera message),
   preprocess (bottom-half crop, resize, normalise), inference (ONNX Runtime,
   ``--threads`` intra-op threads, default 2 = the paper's 2-core budget), peak
   extraction (``parse_cmap`` + map back to the frame), back-projection with the
   aligned depth, registration (max clique + GNC-TLS) and the smoother; median
   and p90 of ``--repeats`` frames after warm-up, and the end-to-end rate
   (1 / sum of the stage medians). Networks: the flight input (456x128, 64 head
   channels) and the paper's 912x256 / 256 channels, each as FP32, FP16-stored and
   INT8 (ORT static QDQ, calibrated on rendered frames) ONNX. With ``--model DIR``
   (an exported model) that model is timed too and its keypoints feed the later
   stages; otherwise the networks are untrained (latency does not depend on the
   weights) and back-projection / registration / smoother run on the frame's
   true keypoints (an untrained network's peaks are noise). Rendered med-kit
   frame at 1.5 m; the machine and its load average are printed: on a shared
   machine the figures are upper bounds.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from fly.perception.registration import least_squares_pose, register
from fly.perception.smoother import TargetSmoother
from fly.perception.synthetic import (
    constant_velocity_target,
    is_success,
    make_problem,
    noisy_pose,
    oracle_pose,
    pose_errors,
)
from softdrone_core.transforms import SE3

C_M = 0.01  # inlier bound (paper: 10 mm)


def o3d_ransac(a: np.ndarray, b: np.ndarray, refit: bool) -> SE3 | None:
    import open3d as o3d

    reg = o3d.pipelines.registration
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(a))
    dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(b))
    corr = o3d.utility.Vector2iVector(np.stack([np.arange(len(a))] * 2, axis=1).astype(np.int32))
    res = reg.registration_ransac_based_on_correspondence(
        src, dst, corr, C_M, reg.TransformationEstimationPointToPoint(False), 3
    )
    inl = np.asarray(res.correspondence_set)
    if len(inl) < 3:
        return None
    T = SE3.from_matrix(np.asarray(res.transformation))
    if refit:
        T = least_squares_pose(a[inl[:, 0]], b[inl[:, 1]])
    return T


def gtsam_gnc(a: np.ndarray, b: np.ndarray) -> SE3 | None:
    import gtsam

    X = gtsam.symbol("x", 0)
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    values.insert(X, gtsam.Pose3())
    noise = gtsam.noiseModel.Isotropic.Sigma(3, C_M)
    tight = gtsam.noiseModel.Isotropic.Sigma(3, 1e-6)
    known = []
    for i in range(len(a)):
        g, loc = gtsam.symbol("g", i), gtsam.symbol("l", i)
        graph.add(gtsam.ReferenceFrameFactorPoint3Pose3(g, X, loc, noise))
        known += [graph.size(), graph.size() + 1]  # indices of the two priors added next
        graph.add(gtsam.PriorFactorPoint3(g, b[i], tight))
        graph.add(gtsam.PriorFactorPoint3(loc, a[i], tight))
        values.insert(g, b[i])
        values.insert(loc, a[i])
    params = gtsam.GncLMParams()
    params.setLossType(gtsam.GncLossType.TLS)
    params.setKnownInliers(known)
    opt = gtsam.GncLMOptimizer(graph, values, params)
    opt.setInlierCostThresholds(0.5)  # factor error 0.5 ||r / c||^2 <= 0.5  <=>  ||r|| <= c
    try:
        result = opt.optimize()
    except RuntimeError:
        return None
    # ReferenceFrameFactor's error is trans.transformFrom(global) - local: the pose is T_object_cam
    return SE3.from_gtsam(result.atPose3(X)).inverse()


def _solve(method: str, p) -> SE3 | None:
    if method == "oracle":
        return oracle_pose(p)
    if method == "ours":
        r = register(p.a_obj, p.b_cam)
        return r.T_cam_object if r.valid else None
    if method == "o3d_ransac":
        return o3d_ransac(p.a_obj, p.b_cam, refit=False)
    if method == "o3d_ransac+ls":
        return o3d_ransac(p.a_obj, p.b_cam, refit=True)
    return gtsam_gnc(p.a_obj, p.b_cam)


def bench_registration(trials: int, gtsam_trials: int) -> None:
    with_gtsam = gtsam_trials > 0
    methods = ["oracle", "ours", "o3d_ransac", "o3d_ransac+ls"] + (["gtsam_gnc_tls"] if with_gtsam else [])
    times: dict[tuple[str, int], list[float]] = {}
    cpu: dict[tuple[str, int], list[float]] = {}
    print(
        f"\n## Registration, {trials} trials per cell ({min(gtsam_trials, trials)} for gtsam GNC), "
        "success % and median rot deg / pos mm"
    )
    print(f"{'N':>3} {'out%':>4} " + " ".join(f"{m:>24}" for m in methods))
    worst_gap = 0.0
    for n in (7, 10, 20):
        for ratio in np.round(np.arange(0.0, 0.95, 0.1), 1):
            if n - round(ratio * n) < 3:
                continue
            rng = np.random.default_rng(2026 + 1000 * n + int(round(ratio * 100)))
            succ = {m: 0 for m in methods}
            errs: dict[str, list] = {m: [] for m in methods}
            problems = [make_problem(n, ratio, rng) for _ in range(trials)]
            for m in methods:  # one method at a time over the cell's problems (warm caches for each)
                for p in problems[: gtsam_trials if m == "gtsam_gnc_tls" else trials]:
                    c0, t0 = time.thread_time(), time.perf_counter()
                    T = _solve(m, p)
                    times.setdefault((m, n), []).append(time.perf_counter() - t0)
                    cpu.setdefault((m, n), []).append(time.thread_time() - c0)
                    e = pose_errors(T, p.T_cam_object) if T is not None else (np.inf, np.inf)
                    succ[m] += is_success(*e)
                    errs[m].append(e)
            cells = []
            for m in methods:
                med = np.median(errs[m], axis=0)
                cells.append(f"{100 * succ[m] / len(errs[m]):5.1f}% {med[0]:7.3f}/{1e3 * med[1]:7.2f}")
            worst_gap = max(worst_gap, (succ["oracle"] - succ["ours"]) / trials)
            print(f"{n:>3} {int(ratio * 100):>4} " + " ".join(f"{c:>24}" for c in cells))
    print(f"largest success gap ours vs oracle: {100 * worst_gap:.1f} points")
    for label, tab in (("wall", times), ("CPU (thread)", cpu)):
        print(f"\n## Registration {label} time per problem (median ms over all cells), ratio peer / ours")
        for n in (7, 10, 20):
            ours = np.median(tab[("ours", n)])
            parts = [f"ours {1e3 * ours:.3f} ms"]
            for m in methods:
                if m in ("ours", "oracle"):
                    continue
                t = np.median(tab[(m, n)])
                parts.append(f"{m} {1e3 * t:.3f} ms (x{t / ours:.1f})")
            print(f"N={n:>2}: " + ", ".join(parts))


def bench_smoother(seconds: float = 20.0) -> None:
    rng = np.random.default_rng(0)
    s = TargetSmoother()
    lat, cpu = [], []
    for i in range(int(seconds * 30)):
        t = i / 30.0
        meas = noisy_pose(constant_velocity_target(t), 0.02, np.radians(2), rng)
        c0, t0 = time.thread_time(), time.perf_counter()
        s.add(t, meas)
        s.estimate(t)
        lat.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    print("\n## Smoother update + estimate at 30 Hz, 1 s lag (target <= 5 ms)")
    for label, x in (("wall", lat), ("CPU (thread)", cpu)):
        x = np.array(x[30:]) * 1e3  # after the first second (the window is full)
        print(
            f"{label}: median {np.median(x):.2f} ms, p95 {np.percentile(x, 95):.2f} ms, max {x.max():.2f} ms "
            f"over {len(x)} updates"
        )


def _flight_frame():
    """A rendered 1280x720 med-kit frame at ~1.5 m (colour, depth, true keypoints, camera)."""
    from softdrone_core.camera import load_camera
    from softdrone_core.objects import load_object
    from softdrone_core.render import Renderer, look_at
    from softdrone_core.render_scene import tabletop_scene

    obj = load_object("medkit")
    rng = np.random.default_rng(7)
    scene = tabletop_scene(obj, rng, clutter=4)
    target = scene.T_world_object.t + np.array([0.0, 0.0, 0.05])
    # from above and behind, the object in the bottom half (as on the approach from the observation point)
    T_wc = look_at(target + np.array([-1.2, 0.0, 0.9]), target + np.array([0.0, 0.0, 0.35]))
    f = Renderer(scene).render(load_camera("d455_color"), T_wc, rng)
    return obj, f


def _networks(obj, sizes, calib_rgb, workdir, precisions):
    """Untrained exported networks: {(label, precision): (KeypointModel, bytes)}."""
    import torch

    from softdrone_core.keypoint_model import (
        KeypointModel,
        ModelMetadata,
        make_pixel_map,
    )
    from train.compact import fp16_storage, quantize_int8
    from train.export import ExportOptions, export_onnx
    from train.model import resnet18_baseline_att

    out = {}
    for (w, h), up in sizes:
        torch.manual_seed(0)
        net = resnet18_baseline_att(obj.num_keypoints, 2 * len(obj.skeleton), up).eval()
        meta = ModelMetadata(
            object=obj.name,
            keypoint_names=tuple(obj.keypoint_names),
            skeleton=tuple(tuple(s) for s in obj.skeleton),
            input_size=(w, h),
            pixel_map=make_pixel_map("bottom_half", (1280, 720), (w, h)),
            upsample_channels=up,
            files={"onnx": "model.onnx"},
        )
        base = workdir / f"{w}x{h}_{up}"
        base.mkdir(parents=True, exist_ok=True)
        fp32 = base / "fp32.onnx"
        export_onnx(net, torch.randn(1, 3, h, w), fp32, ExportOptions(verify=False))
        pre = KeypointModel(meta, lambda x: (x, x), "none")
        calib = [pre.preprocess(rgb)[0] for rgb in calib_rgb]
        paths = {"fp32": fp32}
        if "fp16" in precisions:
            fp16_storage(fp32, base / "fp16.onnx")
            paths["fp16"] = base / "fp16.onnx"
        if "int8" in precisions:
            quantize_int8(fp32, base / "int8.onnx", calib)
            paths["int8"] = base / "int8.onnx"
        label = f"{w}x{h}/{up}ch"
        for prec, p in paths.items():
            out[(label, prec)] = (meta, p, p.stat().st_size)
    return out


def bench_step(repeats: int, threads: int, model_dir: str | None, precisions, paper: bool) -> None:
    import tempfile

    import cv2

    from fly.perception.backproject import backproject_keypoints
    from softdrone_core.keypoint_model import KeypointModel, _onnx_runner, object_channels, parse_cmap

    obj, f = _flight_frame()
    _, jpg = cv2.imencode(".jpg", cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90])
    _, png = cv2.imencode(".png", f.depth_mm)  # compressedDepth-style PNG of the 16UC1 depth
    cam = f.camera
    sizes = [((456, 128), 64)] + ([((912, 256), 256)] if paper else [])
    rng = np.random.default_rng(1)
    calib = [
        np.clip(f.rgb.astype(np.int16) + rng.integers(-20, 21, (1, 1, 3)), 0, 255).astype(np.uint8) for _ in range(8)
    ]
    with tempfile.TemporaryDirectory() as td:
        import pathlib

        nets = _networks(obj, sizes, calib, pathlib.Path(td), precisions)
        models = {
            k: (KeypointModel(meta, _onnx_runner(p, meta, threads), "onnxruntime"), size)
            for k, (meta, p, size) in nets.items()
        }
        if model_dir:
            km = KeypointModel.load(model_dir, threads=threads)
            models[(f"model {model_dir}", km.meta.precision)] = (km, 0)
        true_uv = f.keypoints_uv_px.copy()
        true_uv[f.keypoints_vis < 2] = np.nan
        print(
            f"\n## Perception step per stage, ms (median / p90 of {repeats} frames; ONNX Runtime, "
            f"{threads} intra-op threads; load avg {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)"
        )
        print(
            "wall ms median/p90 per stage; total = sum of medians; Hz = 1000 / total; CPU = process CPU ms "
            "(all threads) per frame, cpuHz = 1000 / CPU: the rate on one otherwise idle core"
        )
        print(
            f"{'network':>22} {'prec':>5} {'MB':>6} "
            + " ".join(f"{s:>14}" for s in STAGES)
            + f" {'total':>7} {'Hz':>5} {'CPU':>6} {'cpuHz':>6}"
        )
        for (label, prec), (km, size) in models.items():
            t = {s: [] for s in STAGES}
            cpu = []
            smoother = TargetSmoother()
            for i in range(repeats + 3):
                c0 = time.process_time()
                c = [time.perf_counter()]
                rgb = cv2.cvtColor(cv2.imdecode(jpg, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
                depth = cv2.imdecode(png, cv2.IMREAD_UNCHANGED).astype(np.float32) * np.float32(1e-3)
                depth[depth == 0] = np.nan
                c.append(time.perf_counter())
                x, pm = km.preprocess(rgb)
                c.append(time.perf_counter())
                cmap, _ = km.infer(x[None])
                c.append(time.perf_counter())
                uv_net, _ = parse_cmap(
                    cmap[0],
                    km.meta.cmap_threshold,
                    km.meta.refine_window,
                    km.meta.stride,
                    km.meta.input_size,
                    km.meta.refine,
                )
                uv = pm.inverse(uv_net)
                if len(uv) != obj.num_keypoints:  # a network over several objects: this object's channels
                    ch, _ = object_channels(km.meta.keypoint_names, obj.name, obj.keypoint_names)
                    uv = uv[ch]
                c.append(time.perf_counter())
                if not label.startswith("model"):
                    uv = true_uv  # untrained network: the later stages run on the true keypoints
                pts = backproject_keypoints(cam, uv, depth_image_m=depth)
                c.append(time.perf_counter())
                reg = register(obj.keypoints_m, pts)
                c.append(time.perf_counter())
                if reg.valid:
                    smoother.add(i / 30.0, f.T_world_cam @ reg.T_cam_object, reg.covariance, reg.num_inliers)
                smoother.estimate(i / 30.0)
                c.append(time.perf_counter())
                if i >= 3:
                    cpu.append(1e3 * (time.process_time() - c0))
                    for s, a, b in zip(STAGES, c[:-1], c[1:]):
                        t[s].append(1e3 * (b - a))
            med = {s: float(np.median(v)) for s, v in t.items()}
            p90 = {s: float(np.percentile(v, 90)) for s, v in t.items()}
            total, cpu_ms = sum(med.values()), float(np.median(cpu))
            print(
                f"{label:>22} {prec:>5} {size / 1e6:6.1f} "
                + " ".join(f"{med[s]:6.2f}/{p90[s]:6.1f}" for s in STAGES)
                + f" {total:7.1f} {1e3 / total:5.1f} {cpu_ms:6.1f} {1e3 / cpu_ms:6.1f}"
            )
        print("(target: >= 14 Hz end to end, the paper's onboard rate on a Jetson; stages: " + ", ".join(STAGES) + ")")


STAGES = ("decode", "preprocess", "inference", "peaks", "backproject", "registration", "smoother")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument(
        "--gtsam-trials",
        type=int,
        default=40,
        help="trials per cell for gtsam GNC, the slowest peer (the first ones of each cell; 0 leaves it out)",
    )
    ap.add_argument("--step", action="store_true", help="only the per-stage perception step benchmark (section 3)")
    ap.add_argument("--no-step", action="store_true", help="leave the perception step benchmark out")
    ap.add_argument("--repeats", type=int, default=30, help="frames per network in the step benchmark")
    ap.add_argument("--threads", type=int, default=2, help="ONNX Runtime intra-op threads (2 cores)")
    ap.add_argument("--model", default=None, help="an exported model (model.json dir) to time as well")
    ap.add_argument("--precisions", default="fp32,fp16,int8")
    ap.add_argument("--no-paper", action="store_true", help="leave out the paper's 912x256/256-channel network")
    args = ap.parse_args()
    import gtsam  # noqa: F401  (import cost outside the timings)
    import open3d as o3d

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"# bench_perception on {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"python {platform.python_version()}, open3d {o3d.__version__}, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}, "
        f"load avg {load:.1f}"
    )
    if not args.step:
        bench_registration(args.trials, args.gtsam_trials)
        bench_smoother()
    if not args.no_step:
        bench_step(args.repeats, args.threads, args.model, tuple(args.precisions.split(",")), not args.no_paper)


if __name__ == "__main__":
    main()
