"""The synthetic camera: Open3D raycasting renderer (CPU, headless) for RGB + aligned depth + ground truth.

One renderer serves ``annotate synth`` (sample bags), training-data generation and
the flight simulator's camera. A :class:`Scene` is a plain value (board, table,
ground, target object, clutter, occluders, lighting); :class:`Renderer` builds the
ray-casting acceleration structure (BVH) once and then renders any number of
frames from any camera pose. The target object lives in its own BVH in its
object frame, so ``T_world_object`` may change every frame (moving targets)
without a rebuild: rays are moved into the object frame instead.

Frames and units (see :mod:`softdrone_core.frames`): world ENU, camera optical,
board as OpenCV (origin at the first inner corner, x along the columns, y along
the rows, z into the board), object frame as the object model. Depth is the
optical z (metres internally, ``depth_mm`` uint16 millimetres with 0 = invalid,
as a RealSense ``16UC1`` stream). Pixel (u, v) is the centre of a pixel
(OpenCV convention); the ray through it is exact, so projected ground truth and
the image agree (the checkerboard is analytically box-filtered over each pixel's
footprint, so its corners are sub-pixel exact).

Usage::

    r = Renderer(scene)
    frame = r.render(camera, T_world_cam, rng)          # RenderedFrame
    # or, caching the Renderer per scene object:
    frame = render(scene, camera, T_world_cam, rng)
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .board import Board  # the checkerboard, defined once (frames and margin there)
from .camera import PinholeCamera
from .objects import ObjectModel
from .render_materials import (
    Material,
    NoiseTexture,
    Textures,
    board_albedo,
    box_mesh,
    lathe_mesh,
    object_material,
    object_mesh,
)
from .transforms import SE3, interpolate

# Per-pixel class labels of RenderedFrame.labels.
LABEL_NONE, LABEL_GROUND, LABEL_TABLE, LABEL_BOARD, LABEL_OBJECT, LABEL_CLUTTER, LABEL_OCCLUDER = range(7)


# ---------------------------------------------------------------------------
# scene description (plain values)
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Table:
    """A table: top of ``size_m`` (x, y) at ``height_m``; ``T_world_table`` is the top-surface centre, z up."""

    T_world_table: SE3 = field(default_factory=SE3.identity)
    size_m: tuple[float, float] = (1.4, 0.9)
    height_m: float = 0.75
    top_thickness_m: float = 0.03


@dataclass(frozen=True)
class Prop:
    """Clutter or an occluder: a box or an upright cylinder (z axis), origin at its bottom centre.

    ``size_m``: (sx, sy, sz) for a box, (diameter, diameter, height) for a cylinder.
    ``color_rgb``: albedo in [0, 1].
    """

    shape: str  # "box" | "cylinder"
    size_m: tuple[float, float, float]
    T_world_prop: SE3
    color_rgb: tuple[float, float, float] = (0.5, 0.5, 0.5)
    stripes: bool = False


@dataclass(frozen=True)
class Lighting:
    """A directional light (sun/ceiling) plus ambient; colour gain, exposure and shadows.

    ``lamp_world``: optional point light (a desk lamp, no shadows) for uneven
    lighting; irradiance ``lamp_intensity / d^2`` (d in m) times the cosine term.
    """

    direction_world: tuple[float, float, float] = (0.3, 0.2, -1.0)  # direction the light travels
    intensity: float = 0.75
    ambient: float = 0.35
    color_gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    exposure: float = 1.0
    specular: float = 0.15
    shadows: bool = True
    vignetting: float = 0.25  # relative brightness loss in the image corners
    lamp_world: tuple[float, float, float] | None = None
    lamp_intensity: float = 0.0


@dataclass(frozen=True)
class DepthNoise:
    """Depth sensor model (RealSense D455-like active stereo).

    ``sigma_z = sigma_k_per_m * z^2`` (m): stereo depth RMS grows with the square of
    range (z^2 * subpixel / (f * baseline); D455: baseline 95 mm, ~0.08 px subpixel
    at f ~ 430 px gives ~0.002 m at 1 m). Holes: at depth discontinuities larger
    than ``edge_jump_m + edge_jump_rel * z`` (stereo shadow / flying pixels), random
    speckle dropouts, and outside the camera's [depth_min_m, depth_max_m].
    """

    sigma_k_per_m: float = 0.002
    corr_px: float = 1.5  # noise is spatially correlated over the stereo matching window (Gaussian, px)
    edge_jump_m: float = 0.02
    edge_jump_rel: float = 0.03
    edge_hole_px: int = 1  # holes are dilated by up to this many pixels (random per edge pixel)
    dropout_prob: float = 0.002


@dataclass(frozen=True)
class Scene:
    """Everything the renderer draws. Any part may be left out (``None`` / empty)."""

    obj: ObjectModel | None = None
    T_world_object: SE3 = field(default_factory=SE3.identity)
    board: Board | None = None
    table: Table | None = None
    ground: bool = True
    clutter: tuple[Prop, ...] = ()
    occluders: tuple[Prop, ...] = ()
    lighting: Lighting = field(default_factory=Lighting)
    depth_noise: DepthNoise = field(default_factory=DepthNoise)
    background_rgb: tuple[float, float, float] = (0.55, 0.6, 0.66)
    texture_seed: int = 0
    floor_tint: tuple[float, float, float] = (1.0, 1.0, 1.0)  # albedo gains (domain randomisation)
    table_rgb: tuple[float, float, float] | None = None  # None: wood; else a matte top of this albedo


@dataclass
class RenderedFrame:
    """One rendered camera frame and its ground truth.

    ``rgb`` uint8 (H, W, 3); ``depth_mm`` uint16 (H, W), 0 = invalid, with sensor
    noise; ``depth_true_m`` float32 noise-free optical z (NaN where nothing is hit);
    ``labels`` uint8 class per pixel (LABEL_*). Keypoints: ``keypoints_uv_px`` (K, 2)
    (NaN behind the camera), ``keypoints_vis`` (K,) COCO visibility (0 outside the
    image or behind the camera, 1 inside but occluded, 2 visible),
    ``keypoints_occluder`` (K,) "" | "object" (self-occlusion) | "scene",
    ``keypoints_p_cam`` (K, 3) in the optical frame, m.
    """

    rgb: np.ndarray
    depth_mm: np.ndarray
    depth_true_m: np.ndarray
    labels: np.ndarray
    camera: PinholeCamera
    T_world_cam: SE3
    T_world_object: SE3 | None
    keypoints_uv_px: np.ndarray
    keypoints_vis: np.ndarray
    keypoints_occluder: np.ndarray
    keypoints_p_cam: np.ndarray

    @property
    def depth_m(self) -> np.ndarray:
        """Noisy depth in metres, NaN where invalid."""
        d = self.depth_mm.astype(np.float32) * np.float32(0.001)
        d[self.depth_mm == 0] = np.nan
        return d


# ---------------------------------------------------------------------------
# renderer
# ---------------------------------------------------------------------------
@dataclass
class _Part:
    label: int
    T_local_world: SE3
    albedo: Callable[[np.ndarray, np.ndarray, Any], np.ndarray]  # (p_local, n_local, unused) -> (N, 3)


def _part_albedo(material: Material) -> Callable[[np.ndarray, np.ndarray, Any], np.ndarray]:
    """A material as a part's albedo function (whose third argument is unused)."""

    def albedo(p: np.ndarray, n: np.ndarray, _unused: Any) -> np.ndarray:
        return material(p, n)

    return albedo


def _cylinder_mesh(diameter: float, height: float, segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Upright cylinder (z axis), origin at the bottom centre."""
    v, f = lathe_mesh(
        np.array([[0.0, 0.0], [0.0, diameter / 2], [height, diameter / 2], [height, 0.0]]), segments=segments
    )
    # lathe_mesh revolves about y; rotate y -> z
    return v[:, [0, 2, 1]] * np.array([1, -1, 1], np.float32), f


def _transform_mesh(v: np.ndarray, T: SE3) -> np.ndarray:
    return (v.astype(float) @ T.R.T + T.t).astype(np.float32)


class Renderer:
    """Ray-casting renderer of one :class:`Scene` (BVH built once; frames rendered on demand).

    ``threads``: ray-casting threads (0 = all cores; set 1 in parallel worker processes).
    """

    def __init__(self, scene: Scene, threads: int = 0):
        import open3d as o3d

        self.scene = scene
        self.threads = int(threads)
        self._o3d = o3d
        self._static = o3d.t.geometry.RaycastingScene()
        self._parts: dict[int, _Part] = {}
        rng = np.random.default_rng(scene.texture_seed)
        self._tex = Textures(NoiseTexture(rng))
        self._build_static()
        self._object: Any = None  # open3d RaycastingScene of the object alone
        self._object_albedo: Material | None = None
        if scene.obj is not None:
            self._object = o3d.t.geometry.RaycastingScene()
            v, f = object_mesh(scene.obj)
            # open3d's stubs miss Tensor's ndarray constructor (pybind11 overload)
            self._object.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(f))  # type: ignore[call-overload]
            self._object_albedo = object_material(scene.obj, self._tex.noise)
        self._ray_cache: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    # ---- scene build ----------------------------------------------------
    def _add(self, v: np.ndarray, f: np.ndarray, T_world_local: SE3, part: _Part) -> None:
        o3d = self._o3d
        gid = self._static.add_triangles(o3d.core.Tensor(_transform_mesh(v, T_world_local)), o3d.core.Tensor(f))
        self._parts[int(gid)] = part

    def _build_static(self) -> None:
        sc, tex = self.scene, self._tex
        if sc.ground:
            v, f = box_mesh((60.0, 60.0, 0.2), (0.0, 0.0, -0.1))
            tint = np.asarray(sc.floor_tint, np.float32)
            self._add(v, f, SE3.identity(), _Part(LABEL_GROUND, SE3.identity(), lambda p, n, m: tex.floor(p, n) * tint))
        if sc.table is not None:
            t = sc.table
            T_wt = t.T_world_table
            inv = T_wt.inverse()
            v, f = box_mesh((t.size_m[0], t.size_m[1], t.top_thickness_m), (0.0, 0.0, -t.top_thickness_m / 2))
            top: Material = tex.matte(np.asarray(sc.table_rgb), False) if sc.table_rgb is not None else tex.wood
            self._add(v, f, T_wt, _Part(LABEL_TABLE, inv, _part_albedo(top)))
            leg = 0.05
            legs = tex.matte(np.array([0.25, 0.22, 0.2]), False)
            for sx in (-1, 1):
                for sy in (-1, 1):
                    c = (
                        sx * (t.size_m[0] / 2 - 2 * leg),
                        sy * (t.size_m[1] / 2 - 2 * leg),
                        -(t.height_m + t.top_thickness_m) / 2,
                    )
                    v, f = box_mesh((leg, leg, t.height_m - t.top_thickness_m), c)
                    self._add(v, f, T_wt, _Part(LABEL_TABLE, inv, _part_albedo(legs)))
        if sc.board is not None:
            b = sc.board
            x0, x1, y0, y1 = b.extent_board()
            v, f = box_mesh((x1 - x0, y1 - y0, b.thickness_m), ((x0 + x1) / 2, (y0 + y1) / 2, b.thickness_m / 2))
            self._add(v, f, b.T_world_board, _Part(LABEL_BOARD, b.T_world_board.inverse(), self._board_albedo))
        for label, props in ((LABEL_CLUTTER, sc.clutter), (LABEL_OCCLUDER, sc.occluders)):
            for pr in props:
                if pr.shape == "cylinder":
                    v, f = _cylinder_mesh(pr.size_m[0], pr.size_m[2])
                elif pr.shape == "box":
                    v, f = box_mesh(pr.size_m, (0.0, 0.0, pr.size_m[2] / 2))
                else:
                    raise ValueError(f"prop shape must be 'box' or 'cylinder', got {pr.shape!r}")
                fn = tex.matte(np.asarray(pr.color_rgb), pr.stripes)
                self._add(v, f, pr.T_world_prop, _Part(label, pr.T_world_prop.inverse(), _part_albedo(fn)))

    def _board_albedo(self, p: np.ndarray, n: np.ndarray, m: np.ndarray) -> np.ndarray:
        b = self.scene.board
        assert b is not None  # only the board's part calls this
        alb = board_albedo(p[:, :2], self._footprint, b.cols, b.rows, b.square_m, np.asarray(b.paper_white, np.float32))
        side = n[:, 2] > -0.9  # edges and back of the slab: plain white
        alb[side] = 0.8
        return alb

    # ---- rays -----------------------------------------------------------
    def _rays_cam(self, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-pixel ray directions (H*W, 3) in the optical frame with z = 1 (so t_hit = depth), and d/du, d/dv."""
        key = (camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy, tuple(camera.distortion))
        hit = self._ray_cache.get(key)
        if hit is None:
            H, W = camera.height, camera.width
            v, u = np.mgrid[0:H, 0:W].astype(np.float64)
            uv = np.stack([u.ravel(), v.ravel()], axis=1)
            if camera.has_distortion:
                # iterate to convergence so that projecting a ray lands back on its pixel centre (< 1e-3 px)
                import cv2

                crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
                xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), camera.K, camera.dist, None, None, None, crit)
                xy = xy.reshape(H, W, 2).astype(np.float64)
            else:
                xy = camera.undistort_px(uv).reshape(H, W, 2)
            d = np.concatenate([xy, np.ones((H, W, 1))], axis=2)
            du = np.gradient(d, axis=1)
            dv = np.gradient(d, axis=0)
            d32, du32, dv32 = (a.reshape(-1, 3).astype(np.float32) for a in (d, du, dv))
            hit = (d32, du32, dv32)
            if len(self._ray_cache) > 4:
                self._ray_cache.clear()
            self._ray_cache[key] = hit
        return hit

    def _cast(self, scene, origin: np.ndarray, dirs: np.ndarray) -> dict:
        o3d = self._o3d
        rays = np.empty((len(dirs), 6), np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = dirs
        res = scene.cast_rays(o3d.core.Tensor(rays), nthreads=self.threads)
        return {k: v.numpy() for k, v in res.items()}

    def _occluded(self, scene, p: np.ndarray, dirs: np.ndarray, tfar: float = np.inf) -> np.ndarray:
        o3d = self._o3d
        rays = np.concatenate([p, dirs], axis=1).astype(np.float32)
        return (
            scene.test_occlusions(o3d.core.Tensor(rays), tnear=0.0, tfar=tfar, nthreads=self.threads)
            .numpy()
            .astype(bool)
        )

    # ---- ground truth ---------------------------------------------------
    def keypoints(
        self, camera: PinholeCamera, T_world_cam: SE3, T_world_object: SE3 | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """True keypoints: (uv_px (K, 2), vis (K,), occluder (K,) str, p_cam (K, 3)).

        vis: 0 behind the camera or outside the image, 1 inside but hidden (by the
        object itself or by other geometry, >= 3 mm in front of the keypoint), 2 visible.
        """
        obj = self.scene.obj
        if obj is None:
            z = np.zeros((0, 2))
            return z, np.zeros(0, int), np.zeros(0, "<U6"), np.zeros((0, 3))
        T_wo = T_world_object or self.scene.T_world_object
        p_world = T_wo @ obj.keypoints_m
        p_cam = T_world_cam.inverse() @ p_world
        uv, front = camera.project(p_cam)
        inside = front & camera.in_image(uv)
        vis = np.where(inside, 2, 0).astype(int)
        occ = np.full(len(p_cam), "", dtype="<U6")
        if np.any(inside):
            o = T_world_cam.t
            d = (p_world - o)[inside]
            dist = np.linalg.norm(d, axis=1)
            u = d / dist[:, None]
            margin = 0.003
            t_scene = self._cast(self._static, o, u)["t_hit"]
            T_ow = T_wo.inverse()
            t_obj = self._cast(self._object, T_ow @ o, T_ow.rotate(u))["t_hit"]
            by_obj = t_obj < dist - margin
            by_scene = t_scene < dist - margin
            idx = np.flatnonzero(inside)
            hidden = by_obj | by_scene
            vis[idx[hidden]] = 1
            occ[idx[by_scene & (~by_obj | (t_scene < t_obj))]] = "scene"
            occ[idx[by_obj & (~by_scene | (t_obj <= t_scene))]] = "object"
        return uv, vis, occ, p_cam

    # ---- rendering ------------------------------------------------------
    def render(
        self,
        camera: PinholeCamera,
        T_world_cam: SE3,
        rng: np.random.Generator | None = None,
        noise: bool = True,
        T_world_object: SE3 | None = None,
        lighting: Lighting | None = None,
        blur_from: SE3 | None = None,
        blur_samples: int = 5,
        noise_gain: float = 1.0,
        rows: tuple[int, int] | None = None,
    ) -> RenderedFrame:
        """Render one frame from ``T_world_cam`` (optical frame in the world).

        ``T_world_object`` overrides the scene's object pose for this frame (moving
        targets). ``lighting`` overrides the scene's lighting (per-frame variation).
        ``noise``: image noise and the depth noise model; ``False`` gives the exact
        rendering (depth quantised to mm only). ``blur_from``: camera pose at shutter
        open; the colour image averages ``blur_samples`` poses from there to
        ``T_world_cam`` (motion blur); depth and ground truth are at ``T_world_cam``.
        ``noise_gain`` scales the colour sensor noise (domain randomisation: darker or cheaper sensors).
        ``rows`` = (v0, v1): trace only image rows v0 <= v < v1 (a consumer that reads a band, such as a
        bottom-half detector); the other rows are black, with no depth and no labels. The frame keeps the full
        size and the ground truth is for the full image.
        """
        rng = rng if rng is not None else np.random.default_rng(0)
        light = lighting or self.scene.lighting
        T_wo = T_world_object or self.scene.T_world_object
        for name, T in (("T_world_cam", T_world_cam), ("T_world_object", T_wo), ("blur_from", blur_from)):
            if T is not None and not (np.all(np.isfinite(T.R)) and np.all(np.isfinite(T.t))):
                raise ValueError(f"render: {name} is not finite ({T.t})")
        H, W = camera.height, camera.width
        v0, v1 = (0, H) if rows is None else (max(0, int(rows[0])), min(H, int(rows[1])))
        if v1 <= v0:
            raise ValueError(f"render: rows {rows} hold no row of the {W}x{H} image")
        band = camera.crop(0, v0, W, v1 - v0) if (v0, v1) != (0, H) else camera  # exact: shifts cy only
        rgb_lin, z, labels = self._shade(band, T_world_cam, T_wo, light)
        if blur_from is not None and blur_samples > 1:
            acc = rgb_lin.copy()
            for s in np.linspace(0.0, 1.0, blur_samples)[:-1]:
                acc += self._shade(band, interpolate(blur_from, T_world_cam, float(s)), T_wo, light)[0]
            rgb_lin = acc / blur_samples
        img = rgb_lin.reshape(v1 - v0, W, 3)
        img = img * _vignette(camera, light.vignetting)[v0:v1, :, None]
        if noise:
            # sensor noise: shot (~sqrt of signal) + read noise, in [0, 1] display units
            sigma = (0.004 + 0.012 * np.sqrt(np.clip(img, 0, 1))) * np.float32(noise_gain)
            img = img + rng.standard_normal(img.shape, dtype=np.float32) * sigma
        rgb_band = np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)
        depth_band = z.reshape(v1 - v0, W)
        depth_mm_band = depth_to_mm(depth_band, band, self.scene.depth_noise if noise else None, rng)
        if band is camera:
            rgb, depth_true, depth_mm, lab = rgb_band, depth_band, depth_mm_band, labels.reshape(H, W)
        else:
            rgb = np.zeros((H, W, 3), np.uint8)
            depth_true = np.full((H, W), np.nan, np.float32)
            depth_mm = np.zeros((H, W), depth_mm_band.dtype)
            lab = np.zeros((H, W), labels.dtype)
            rgb[v0:v1], depth_true[v0:v1], depth_mm[v0:v1] = rgb_band, depth_band, depth_mm_band
            lab[v0:v1] = labels.reshape(v1 - v0, W)
        uv, vis, occ, p_cam = self.keypoints(camera, T_world_cam, T_wo)
        return RenderedFrame(
            rgb,
            depth_mm,
            depth_true,
            lab,
            camera,
            T_world_cam,
            T_wo if self.scene.obj is not None else None,
            uv,
            vis,
            occ,
            p_cam,
        )

    def _shade(
        self, camera: PinholeCamera, T_world_cam: SE3, T_world_object: SE3, light: Lighting
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Colour (H*W, 3) float32 in [0, 1] display units, optical z (H*W,) with NaN misses, labels (H*W,).

        Only pixels that hit something are shaded (compact arrays); parts are
        grouped by geometry id so every material sees just its own pixels.
        """
        d_cam, du_cam, dv_cam = self._rays_cam(camera)
        R = T_world_cam.R.astype(np.float32)
        o = T_world_cam.t.astype(np.float32)
        d_w = d_cam @ R.T
        res = self._cast(self._static, o, d_w)
        t = res["t_hit"]
        gid = res["geometry_ids"]
        T_ow = T_world_object.inverse()
        obj_hit = np.zeros(len(t), bool)
        if self._object is not None:
            ro = self._cast(
                self._object, (T_ow @ o.astype(float)).astype(np.float32), d_w @ T_ow.R.T.astype(np.float32)
            )
            t_o = ro["t_hit"]
            obj_hit = t_o < t
            t = np.where(obj_hit, t_o, t)
        idx = np.flatnonzero(np.isfinite(t))
        th, dh = t[idx], d_w[idx]
        p_w = o[None, :] + th[:, None] * dh
        n = len(idx)
        albedo = np.empty((n, 3), np.float32)
        normals = np.empty((n, 3), np.float32)
        lab = np.zeros(n, np.uint8)
        is_obj = obj_hit[idx]
        # static parts, grouped by geometry id
        s_idx = np.flatnonzero(~is_obj)
        g = gid[idx[s_idx]]
        order = np.argsort(g, kind="stable")
        s_idx, g = s_idx[order], g[order]
        ids, starts = np.unique(g, return_index=True)
        n_static = res["primitive_normals"]
        for gi, a0, a1 in zip(ids, starts, list(starts[1:]) + [len(g)]):
            part = self._parts.get(int(gi))
            if part is None:
                continue
            k = s_idx[a0:a1]
            Tl = part.T_local_world
            p_l = p_w[k] @ Tl.R.T.astype(np.float32) + Tl.t.astype(np.float32)
            n_w = n_static[idx[k]]
            n_l = n_w @ Tl.R.T.astype(np.float32)
            if part.label == LABEL_BOARD:
                self._footprint = self._board_footprint(dh[k], du_cam[idx[k]] @ R.T, dv_cam[idx[k]] @ R.T, th[k])
            albedo[k] = part.albedo(p_l, n_l, None)
            lab[k] = part.label
            normals[k] = n_w
        o_idx = np.flatnonzero(is_obj)
        if len(o_idx):
            p_o = p_w[o_idx] @ T_ow.R.T.astype(np.float32) + T_ow.t.astype(np.float32)
            n_obj = ro["primitive_normals"][idx[o_idx]]
            obj, obj_albedo = self.scene.obj, self._object_albedo
            assert obj is not None and obj_albedo is not None  # object hits exist only with an object
            if obj.shape == "cylinder":
                n_obj = _smooth_cylinder_normals(obj, p_o, n_obj)
            albedo[o_idx] = obj_albedo(p_o, n_obj)
            lab[o_idx] = LABEL_OBJECT
            normals[o_idx] = n_obj @ T_world_object.R.T.astype(np.float32)
        # shading: ambient + Lambert directional + Blinn-Phong highlight, optional hard shadows
        L = -np.asarray(light.direction_world, np.float32)
        L /= np.linalg.norm(L)
        flip = np.einsum("ij,ij->i", normals, dh) > 0  # back faces: shade the side the camera sees
        normals[flip] = -normals[flip]
        ndl = np.clip(normals @ L, 0.0, None)
        if light.shadows:
            lit = np.flatnonzero(ndl > 0)
            if len(lit):
                ps = p_w[lit] + 1e-3 * normals[lit]
                sh = self._occluded(self._static, ps, np.broadcast_to(L, ps.shape))
                if self._object is not None:
                    sh |= self._occluded(
                        self._object,
                        ps @ T_ow.R.T.astype(np.float32) + T_ow.t.astype(np.float32),
                        np.broadcast_to(T_ow.rotate(L).astype(np.float32), ps.shape),
                    )
                ndl[lit[sh]] = 0.0
        shade = light.ambient + light.intensity * ndl
        if light.lamp_world is not None and light.lamp_intensity > 0:
            to_lamp = np.asarray(light.lamp_world, np.float32)[None, :] - p_w
            d2 = np.maximum(np.einsum("ij,ij->i", to_lamp, to_lamp), np.float32(1e-4))
            cos = np.clip(np.einsum("ij,ij->i", normals, to_lamp) / np.sqrt(d2), 0.0, None)
            shade = shade + np.float32(light.lamp_intensity) * cos / d2
        gain = np.asarray(light.color_gain, np.float32) * np.float32(light.exposure)
        rgb = np.empty((len(t), 3), np.float32)
        rgb[:] = np.asarray(self.scene.background_rgb, np.float32) * gain
        col = albedo * shade[:, None]
        if light.specular > 0:
            h = L[None, :] - dh / np.linalg.norm(dh, axis=1, keepdims=True)
            h /= np.linalg.norm(h, axis=1, keepdims=True)
            spec = light.specular * np.clip(np.einsum("ij,ij->i", normals, h), 0, 1) ** 32 * (ndl > 0)
            col += spec[:, None]
        rgb[idx] = col * gain
        z = np.full(len(t), np.nan, np.float32)
        z[idx] = th  # ray z component is 1 in the optical frame, so t is the optical depth
        labels = np.zeros(len(t), np.uint8)
        labels[idx] = lab
        return rgb, z, labels

    def _board_footprint(self, d_w: np.ndarray, du_w: np.ndarray, dv_w: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Per-pixel footprint (N, 2) on the board plane in board x/y (m), via ray differentials (Igehy 1999)."""
        b = self.scene.board
        assert b is not None  # board hits exist only with a board
        n = b.T_world_board.R[:, 2].astype(np.float32)
        Rbw = b.T_world_board.R.T.astype(np.float32)
        nd = d_w @ n
        nd = np.where(np.abs(nd) < 1e-6, np.float32(1e-6), nd)
        out = np.zeros((len(t), 2), np.float32)
        for dd in (du_w, dv_w):
            dt = -t * (dd @ n) / nd
            dp = t[:, None] * dd + dt[:, None] * d_w
            out += np.abs(dp @ Rbw.T)[:, :2]
        return out


def _smooth_cylinder_normals(obj: ObjectModel, p_o: np.ndarray, n_o: np.ndarray) -> np.ndarray:
    """Replace the faceted side normals of the bottle (axis along y) with the radial normal."""
    side = np.abs(n_o[:, 1]) < 0.7
    if not np.any(side):
        return n_o
    cz = obj.dimensions_m[0] / 2.0
    r = np.stack([p_o[side, 0], np.zeros(int(side.sum()), np.float32), p_o[side, 2] - np.float32(cz)], axis=1)
    rn = np.linalg.norm(r, axis=1, keepdims=True)
    out = n_o.copy()
    out[side] = np.where(rn > 1e-6, r / np.maximum(rn, 1e-6), n_o[side])
    return out


def _vignette(camera: PinholeCamera, strength: float) -> np.ndarray:
    H, W = camera.height, camera.width
    y, x = np.ogrid[0:H, 0:W]
    r2 = ((x - camera.cx) / (W / 2)) ** 2 + ((y - camera.cy) / (H / 2)) ** 2
    return (1.0 - strength * np.clip(r2 / 2.0, 0, 1)).astype(np.float32)


def depth_to_mm(
    depth_true_m: np.ndarray, camera: PinholeCamera, model: DepthNoise | None, rng: np.random.Generator
) -> np.ndarray:
    """Noise-free depth (H, W) m, NaN = nothing -> sensor depth uint16 mm (0 invalid).

    Without a model, depth is only quantised and limited to the camera's range.
    """
    z = np.asarray(depth_true_m, dtype=np.float32)
    valid = np.isfinite(z) & (z >= camera.depth_min_m) & (z <= camera.depth_max_m)
    zz = np.where(np.isfinite(z), z, 0.0).astype(np.float32)
    if model is not None:
        # holes at depth discontinuities (any 4-neighbour differs by more than the threshold)
        thr = model.edge_jump_m + model.edge_jump_rel * zz
        big = np.where(np.isfinite(z), z, 1e3)
        edge = np.zeros(z.shape, bool)
        for axis in (0, 1):
            jump = np.abs(np.diff(big, axis=axis))
            lim = np.minimum(np.delete(thr, -1, axis=axis), np.delete(thr, 0, axis=axis))
            e = jump > lim
            if axis == 0:
                edge[:-1] |= e
                edge[1:] |= e
            else:
                edge[:, :-1] |= e
                edge[:, 1:] |= e
        if model.edge_hole_px > 0 and np.any(edge):
            import cv2

            grown = cv2.dilate(edge.astype(np.uint8), np.ones((2 * model.edge_hole_px + 1,) * 2, np.uint8)).astype(bool)
            edge |= grown & (rng.random(z.shape, dtype=np.float32) < 0.5)
        valid &= ~edge
        valid &= rng.random(z.shape, dtype=np.float32) >= model.dropout_prob
        zz = zz + _unit_noise(rng, z.shape, model.corr_px) * (model.sigma_k_per_m * zz * zz)
    mm = np.clip(np.rint(zz * 1000.0), 0, 65535).astype(np.uint16)
    mm[~valid] = 0
    return mm


def _unit_noise(rng: np.random.Generator, shape: tuple[int, int], corr_px: float) -> np.ndarray:
    """Zero-mean, unit-variance Gaussian noise, spatially correlated by a Gaussian of ``corr_px``."""
    w = rng.standard_normal(shape, dtype=np.float32)
    if corr_px <= 0:
        return w
    import cv2

    k = cv2.getGaussianKernel(int(2 * np.ceil(3 * corr_px) + 1), corr_px).astype(np.float64)
    g = cv2.sepFilter2D(w, -1, k, k, borderType=cv2.BORDER_REFLECT)
    return g / np.float32(np.sum(k**2))  # separable kernel: L2 norm of the 2-D kernel = sum(k^2)


def depth_sigma_m(z_m: np.ndarray | float, model: DepthNoise = DepthNoise()) -> np.ndarray:
    """Standard deviation (m) of the depth noise at range ``z_m`` (before mm quantisation)."""
    z = np.asarray(z_m, dtype=float)
    return model.sigma_k_per_m * z * z


_RENDERERS: dict[int, tuple[weakref.ref, Renderer]] = {}


def renderer_for(scene: Scene) -> Renderer:
    """The cached :class:`Renderer` of ``scene`` (built on first use, kept while the scene lives)."""
    key = id(scene)
    hit = _RENDERERS.get(key)
    if hit is not None and hit[0]() is scene:
        return hit[1]
    for k in [k for k, (ref, _) in _RENDERERS.items() if ref() is None]:
        del _RENDERERS[k]
    r = Renderer(scene)
    _RENDERERS[key] = (weakref.ref(scene), r)
    return r


def render(
    scene: Scene,
    camera: PinholeCamera,
    T_world_cam: SE3,
    rng: np.random.Generator | None = None,
    noise: bool = True,
    **kwargs,
) -> RenderedFrame:
    """Render ``scene`` from ``T_world_cam``; see :meth:`Renderer.render` for ``kwargs``."""
    return renderer_for(scene).render(camera, T_world_cam, rng, noise=noise, **kwargs)


def look_at(eye_world, target_world, up_world=(0.0, 0.0, 1.0)) -> SE3:
    """T_world_cam of an optical-frame camera at ``eye_world`` looking at ``target_world`` (image up ~ ``up_world``)."""
    eye = np.asarray(eye_world, float)
    z = np.asarray(target_world, float) - eye
    z /= np.linalg.norm(z)
    up = np.asarray(up_world, float)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return SE3(np.stack([x, y, z], axis=1), eye)


__all__ = [
    "Board",
    "Table",
    "Prop",
    "Lighting",
    "DepthNoise",
    "Scene",
    "RenderedFrame",
    "Renderer",
    "render",
    "renderer_for",
    "look_at",
    "depth_to_mm",
    "depth_sigma_m",
    "LABEL_NONE",
    "LABEL_GROUND",
    "LABEL_TABLE",
    "LABEL_BOARD",
    "LABEL_OBJECT",
    "LABEL_CLUTTER",
    "LABEL_OCCLUDER",
]
