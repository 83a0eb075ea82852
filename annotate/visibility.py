"""COCO visibility of projected keypoints: 0 outside the image, 1 occluded, 2 visible.

Occlusion comes from the depth image: a keypoint is occluded (v=1, position still
known) when most of the valid depth around its projection is clearly in front of
the keypoint's expected depth. Without valid depth there, geometry alone decides
(v=2 inside the image) and the decision is counted as geometric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softdrone_core.camera import PinholeCamera

MARGIN_PX = 2.0            # a keypoint this close to the border counts as outside (its mark is cut off)
WINDOW_PX = 5              # depth window around the projected pixel
OCCLUSION_MIN_M = 0.02     # "clearly in front": at least 2 cm ...
OCCLUSION_REL = 0.02       # ... or 2 % of the range (stereo depth noise grows with range)
OCCLUDED_FRACTION = 0.5    # share of valid window pixels in front that makes a keypoint occluded


@dataclass(frozen=True)
class VisibilitySettings:
    margin_px: float = MARGIN_PX
    window_px: int = WINDOW_PX
    occlusion_min_m: float = OCCLUSION_MIN_M
    occlusion_rel: float = OCCLUSION_REL
    occluded_fraction: float = OCCLUDED_FRACTION


def keypoint_visibility(uv_px: np.ndarray, z_m: np.ndarray, depth_m: np.ndarray | None, camera: PinholeCamera,
                        settings: VisibilitySettings = VisibilitySettings()) -> tuple[np.ndarray, np.ndarray]:
    """(v (K,) in {0, 1, 2}, by_depth (K,) bool: decided with depth) for pixels of ``camera``'s image."""
    uv = np.asarray(uv_px, float)
    z = np.asarray(z_m, float)
    K = len(uv)
    v = np.zeros(K, int)
    by_depth = np.zeros(K, bool)
    inside = camera.in_image(uv, settings.margin_px) & np.isfinite(z)
    v[inside] = 2
    if depth_m is None:
        return v, by_depth
    h, w = depth_m.shape[:2]
    r = max(0, settings.window_px // 2)
    for k in np.flatnonzero(inside):
        cu, cv = int(round(uv[k, 0])), int(round(uv[k, 1]))
        patch = depth_m[max(0, cv - r) : min(h, cv + r + 1), max(0, cu - r) : min(w, cu + r + 1)]
        vals = patch[np.isfinite(patch) & (patch > 0)]
        if vals.size == 0:
            continue
        by_depth[k] = True
        tol = max(settings.occlusion_min_m, settings.occlusion_rel * z[k])
        if np.mean(vals < z[k] - tol) >= settings.occluded_fraction:
            v[k] = 1
    return v, by_depth
