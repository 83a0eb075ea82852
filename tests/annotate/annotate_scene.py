"""A tiny analytic scene for the annotate tests: checkerboard plane + one box, ray cast with numpy.

Not the project renderer (``annotate synth``): just enough to give exact
ground truth (board pose, keypoints, depth) and realistic-looking board
images for detection tests, fast. Colour is supersampled 2x (anti-aliased
edges); depth is the z of the first hit (m), NaN where nothing is hit.
Board frame as :mod:`annotate.board`: origin at the first inner corner, x along
cols, y along rows, z into the board; the printed face looks towards -z.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from annotate.board import Board
from softdrone_core.camera import PinholeCamera
from softdrone_core.transforms import SE3


@dataclass(frozen=True)
class Box:
    """Axis-aligned box in the board frame: centre of its face on the board (z=0) and size (m)."""

    centre_xy_m: tuple[float, float]
    size_m: tuple[float, float, float]  # x, y extent on the board, height (towards -z)
    rgb: tuple[int, int, int] = (200, 30, 30)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        cx, cy = self.centre_xy_m
        sx, sy, h = self.size_m
        return np.array([cx - sx / 2, cy - sy / 2, -h]), np.array([cx + sx / 2, cy + sy / 2, 0.0])

    def corners_m(self) -> np.ndarray:
        lo, hi = self.bounds()
        return np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])


def look_at_board(
    board: Board,
    distance_m: float,
    yaw_deg: float = 0.0,
    tilt_deg: float = 25.0,
    roll_deg: float = 0.0,
    target_xy_m: tuple[float, float] | None = None,
) -> SE3:
    """T_cam_board of a camera ``distance_m`` from a board point, tilted ``tilt_deg`` off the normal."""
    tx, ty = (
        target_xy_m
        if target_xy_m is not None
        else ((board.cols - 1) * board.square_m / 2, (board.rows - 1) * board.square_m / 2)
    )
    target = np.array([tx, ty, 0.0])
    yaw, tilt = np.radians(yaw_deg), np.radians(tilt_deg)
    # camera centre on the printed side (-z), offset by the tilt in the direction of yaw
    d = np.array([np.sin(tilt) * np.cos(yaw), np.sin(tilt) * np.sin(yaw), -np.cos(tilt)])
    c = target + distance_m * d
    z = (target - c) / np.linalg.norm(target - c)
    up = np.array([0.0, -1.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R_board_cam = np.stack([x, y, z], axis=1)
    T_board_cam = SE3(R_board_cam, c) @ SE3.from_rotvec([0.0, 0.0, np.radians(roll_deg)])
    return T_board_cam.inverse()


def render(
    camera: PinholeCamera,
    board: Board,
    T_cam_board: SE3,
    box: Box | None = None,
    occluder: Box | None = None,
    ss: int = 2,
    background: int = 110,
) -> tuple[np.ndarray, np.ndarray]:
    """(rgb uint8 (H, W, 3), depth_m float32 (H, W)) of the board (+ box, + an occluder box)."""
    W, H = camera.width * ss, camera.height * ss
    u, v = np.meshgrid((np.arange(W) + 0.5) / ss - 0.5, (np.arange(H) + 0.5) / ss - 0.5)
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    rays_cam = np.concatenate([camera.undistort_px(uv), np.ones((len(uv), 1))], axis=1)  # z = 1
    T_board_cam = T_cam_board.inverse()
    o = T_board_cam.t
    d = rays_cam @ T_board_cam.R.T
    # board plane z = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s_board = -o[2] / d[:, 2]
    p = o + s_board[:, None] * d
    q = p[:, :2] / board.square_m
    on_board = (s_board > 0) & (q[:, 0] >= -1) & (q[:, 0] <= board.cols) & (q[:, 1] >= -1) & (q[:, 1] <= board.rows)
    white = (np.floor(q[:, 0]).astype(int) + np.floor(q[:, 1]).astype(int)) % 2 == 0  # square [0, s]^2 white
    margin = (q[:, 0] >= -1.6) & (q[:, 0] <= board.cols + 0.6) & (q[:, 1] >= -1.6) & (q[:, 1] <= board.rows + 0.6)
    col = np.full((len(uv), 3), float(background))
    col[(s_board > 0) & margin] = 235.0
    col[on_board & white] = 235.0
    col[on_board & ~white] = 20.0
    depth = np.where((s_board > 0) & margin, s_board, np.inf)  # ray z = 1 in the camera: s is depth
    for b in (box, occluder):
        if b is None:
            continue
        lo, hi = b.bounds()
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (lo - o) / d, (hi - o) / d
        tn = np.nanmax(np.minimum(t0, t1), axis=1)
        tf = np.nanmin(np.maximum(t0, t1), axis=1)
        hit = (tn <= tf) & (tn > 0) & (tn < depth)
        depth[hit] = tn[hit]
        # shade faces differently so edges are visible
        pn = o + tn[hit, None] * d[hit]
        face = np.argmin(np.minimum(np.abs(pn - lo), np.abs(pn - hi)), axis=1)
        shade = np.array([0.75, 0.9, 1.0])[face]
        col[hit] = np.array(b.rgb, float)[None] * shade[:, None]
    rgb = col.reshape(H, W, 3).astype(np.float32)
    rgb = cv2.resize(rgb, (camera.width, camera.height), interpolation=cv2.INTER_AREA) if ss > 1 else rgb
    dep = depth.reshape(H, W)[ss // 2 :: ss, ss // 2 :: ss].astype(np.float32)
    dep[~np.isfinite(dep)] = np.nan
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8), dep


def degrade(
    rgb: np.ndarray,
    blur_px: int = 0,
    noise_sigma: float = 0.0,
    gamma: float = 1.0,
    vignette: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """Real-photo effects: horizontal motion blur, Gaussian noise, gamma, uneven light (0..1)."""
    img = rgb.astype(np.float32) / 255.0
    if vignette > 0:
        h, w = img.shape[:2]
        yy, xx = np.mgrid[0:h, 0:w]
        g = 1.0 - vignette * ((xx / w) * 0.8 + (yy / h) * 0.4)  # a light gradient across the frame
        img *= g[..., None]
    if gamma != 1.0:
        img = np.power(np.clip(img, 0, 1), gamma)
    if blur_px > 1:
        k = np.zeros((blur_px, blur_px), np.float32)
        k[blur_px // 2, :] = 1.0 / blur_px
        img = cv2.filter2D(img, -1, k)
    if noise_sigma > 0:
        img += np.random.default_rng(seed).normal(0, noise_sigma / 255.0, img.shape).astype(np.float32)
    return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)


# ---------------------------------------------------------------------------
# a whole bag with ground truth
# ---------------------------------------------------------------------------
COLOR, DEPTH, INFO = "/cam/color/image_raw", "/cam/aligned_depth_to_color/image_raw", "/cam/color/camera_info"
T0_NS = 1_700_000_000_000_000_000
# medkit on the table beside the board: object z up = -board z, x along board x
T_BOARD_OBJECT = SE3(np.diag([1.0, -1.0, -1.0]), [0.50, 0.24, 0.0])
TEST_CAMERA = PinholeCamera(640, 360, 400.0, 400.0, 319.5, 179.5, name="test")


def medkit_box() -> Box:
    return Box((0.50, 0.24), (0.13, 0.20, 0.07))


@dataclass
class SceneBag:
    path: object
    camera: PinholeCamera
    board: Board
    T_cam_board: list  # per frame, SE3 or None (no board in view)
    keypoints_board: np.ndarray  # (K, 3) ground truth in the board frame
    stamps_ns: list
    hidden: np.ndarray  # (frames, K) bool: keypoint behind something (ground-truth depth test)
    uv_gt: np.ndarray  # (frames, K, 2) projected ground truth


def sweep_poses(board: Board, n: int, yaw0: float = -40.0, yaw1: float = 60.0, distance_m: float = 1.0) -> list[SE3]:
    target = (0.36, 0.24)
    return [
        look_at_board(board, distance_m, yaw, 38.0 + 6.0 * np.sin(k), 8.0 * np.cos(k), target_xy_m=target)
        for k, yaw in enumerate(np.linspace(yaw0, yaw1, n))
    ]


def write_scene_bag(
    path,
    obj,
    n: int = 12,
    fmt: str = "ros1",
    occluder: Box | None = None,
    encoding: str = "rgb8",
    no_board_frames: tuple[int, ...] = (),
    camera: PinholeCamera = TEST_CAMERA,
    board: Board = Board(8, 13, 0.04),
    with_depth: bool = True,
    with_info: bool = True,
    poses: list[SE3] | None = None,
    depth_offset_ns: int = 2_000_000,
    ss: int = 1,
) -> SceneBag:
    """Render ``n`` frames of the board + medkit box and write them into a bag with ground truth."""
    from softdrone_core import bag_read as br
    from tests.annotate import annotate_bagutil as bagutil

    ts, r1 = bagutil.store(fmt), fmt == "ros1"
    kps = T_BOARD_OBJECT @ obj.keypoints_m
    poses = poses or sweep_poses(board, n)
    msgs, Ts, stamps, hidden, uvs = [], [], [], [], []
    for i, T in enumerate(poses):
        t = T0_NS + i * 33_333_333
        if i in no_board_frames:  # camera turned away: looks at empty floor
            T = SE3.from_rotvec([np.pi / 2, 0.0, 0.0]) @ T
            rgb, dep = (
                np.full((camera.height, camera.width, 3), 90, np.uint8),
                np.full((camera.height, camera.width), 2.0, np.float32),
            )
            Ts.append(None)
        else:
            rgb, dep = render(camera, board, T, medkit_box(), occluder, ss=ss)
            Ts.append(T)
        p_cam = T @ kps
        uv, _ = camera.project(p_cam)
        h = np.zeros(len(kps), bool)
        for k, (u, v) in enumerate(uv):
            if np.isfinite(u) and camera.in_image(np.array([[u, v]]))[0]:
                d = dep[int(round(v)), int(round(u))]
                h[k] = np.isfinite(d) and d < p_cam[k, 2] - 0.015
        hidden.append(h)
        uvs.append(uv)
        stamps.append(t)
        if encoding == "jpeg":
            msgs.append(
                (
                    COLOR,
                    br.COMPRESSED,
                    t,
                    bagutil.compressed_msg(ts, t, bagutil.jpeg(rgb), "rgb8; jpeg compressed bgr8", r1),
                )
            )
        elif encoding == "rgb8":
            msgs.append((COLOR, br.IMAGE, t, bagutil.image_msg(ts, t, rgb, "rgb8", r1)))
        else:
            msgs.append((COLOR, br.IMAGE, t, bagutil.image_msg(ts, t, rgb[..., 0].copy(), encoding, r1)))
        if with_depth:
            mm = br.depth_m_to_mm(dep)
            msgs.append(
                (DEPTH, br.IMAGE, t + depth_offset_ns, bagutil.image_msg(ts, t + depth_offset_ns, mm, "16UC1", r1))
            )
        if with_info:
            msgs.append((INFO, br.CAMERA_INFO, t, bagutil.camera_info_msg(ts, t, camera, r1)))
    bagutil.write_bag(path, msgs, fmt)
    return SceneBag(path, camera, board, Ts, kps, stamps, np.array(hidden), np.array(uvs))


def labels_doc(
    scene: SceneBag,
    obj,
    frames: tuple[int, ...],
    noise_px: float = 1.0,
    seed: int = 0,
    bag_name: str | None = None,
    by_stamp: bool = True,
) -> dict:
    """Simulated clicks: ground-truth pixels of the visible keypoints + uniform noise of +-noise_px."""
    rng = np.random.default_rng(seed)
    out = []
    for i in frames:
        kp = {}
        for k, name in enumerate(obj.keypoint_names):
            uv = scene.uv_gt[i, k]
            if np.isfinite(uv).all() and scene.camera.in_image(uv[None], 3)[0] and not scene.hidden[i, k]:
                kp[name] = [float(x) for x in uv + rng.uniform(-noise_px, noise_px, 2)]
        fr = {"frame": i, "keypoints": kp}
        if by_stamp:
            fr["stamp_ns"] = int(scene.stamps_ns[i])
        out.append(fr)
    import pathlib

    return {
        "schema": "softdrone.labels/1",
        "object": obj.name,
        "bag": bag_name or pathlib.Path(scene.path).name,
        "frames": out,
    }


def canonical_truth(obj, annotation: dict, uv_gt: np.ndarray) -> np.ndarray:
    """The true pixels (K, 2) relabelled as the dataset labels them: a symmetric object's labels follow the
    canonical equivalent pose (softdrone_core.symmetry); NaN for an unpaired keypoint in a turned view."""
    from softdrone_core.symmetry import applied_turn, relabel

    uv, _ = relabel(obj, applied_turn(obj, annotation), np.asarray(uv_gt, float), np.ones(len(uv_gt), int))
    return uv


def canonical_mask(obj, annotation: dict, mask: np.ndarray) -> np.ndarray:
    """A per-keypoint boolean mask relabelled like :func:`canonical_truth`."""
    from softdrone_core.symmetry import applied_turn, relabel

    m = np.asarray(mask, bool)
    _, vis = relabel(obj, applied_turn(obj, annotation), np.zeros((len(m), 2)), m.astype(int))
    return vis > 0
