"""VIO drift: the estimate aligned to the reference (motion capture) with evo, as in the paper.

Paper (Fig. 4, Tables S1-S3): the VIO trajectory is aligned to motion capture with evo's
Umeyama SE(3) alignment over the 9 s before the grasp; the drift is the aligned error at
the grasp. Steps, each one evo's own code so that ``evo_ape tum ref.txt est.txt -a`` on the
files of :meth:`DriftResult.export_tum` gives the same numbers:

1. shift the estimate's stamps by the clock offset; crop both to ``[t_g - window, t_g]``;
2. associate by nearest stamp (``evo.core.sync.associate_trajectories``, ``max_diff``);
3. align the estimate to the reference (``PoseTrajectory3D.align``: Umeyama, no scale);
4. APE of the translation part (``evo.core.metrics.APE``), its statistics;
5. the error (estimate - reference, world) of every associated pose in the grasp frame;
   the drift at grasp is that of the associated pose closest to ``t_g``.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np

from softdrone_core.errors import AnalyzeInputError

from .trajectory import Trajectory

WINDOW_S = 9.0  # paper: alignment over the 9 s before the grasp
MAX_DIFF_S = 0.01  # evo_ape default --t_max_diff
STAT_NAMES = ("rmse", "mean", "median", "std", "min", "max", "sse")


@dataclass(frozen=True)
class DriftResult:
    """APE statistics (m) and the drift at grasp, per axis of the grasp frame (m)."""

    t_grasp_s: float
    window_s: float | None  # None: the whole overlap
    clock_offset_s: float
    max_diff_s: float
    n_poses: int
    ape: dict[str, float]  # evo's statistics of the translation APE (m)
    drift_at_grasp_grasp_m: np.ndarray  # (3,) longitudinal, lateral, vertical; estimate - reference
    drift_at_grasp_t_rel_s: float  # stamp of that pose relative to t_g (<= 0)
    t_rel_s: np.ndarray  # (N,) associated stamps - t_g
    errors_grasp_m: np.ndarray  # (N, 3)
    T_ref_est: np.ndarray  # (4, 4) the SE(3) alignment found by Umeyama
    ref_window: Trajectory  # the cropped inputs (exported as TUM for evo)
    est_window: Trajectory

    @property
    def drift_at_grasp_norm_m(self) -> float:
        return float(np.linalg.norm(self.drift_at_grasp_grasp_m))

    def export_tum(self, folder: str | pathlib.Path, overwrite: bool = False) -> tuple[pathlib.Path, pathlib.Path]:
        """Write the cropped reference and estimate as TUM files (``ref.txt``, ``est.txt``) for ``evo_ape``."""
        from evo.tools import file_interface

        from softdrone_core.io import check_output

        out = pathlib.Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        paths = (out / "ref.txt", out / "est.txt")
        for p, tr in zip(paths, (self.ref_window, self.est_window)):
            check_output(p, overwrite)
            file_interface.write_tum_trajectory_file(str(p), tr.to_evo())
        return paths

    def summary(self) -> dict:
        return {
            "t_grasp_s": self.t_grasp_s, "window_s": self.window_s, "clock_offset_s": self.clock_offset_s,
            "max_diff_s": self.max_diff_s, "n_poses": self.n_poses, "ape_m": dict(self.ape),
            "drift_at_grasp_m": dict(zip(("longitudinal", "lateral", "vertical"),
                                         (float(x) for x in self.drift_at_grasp_grasp_m))),
            "drift_at_grasp_norm_m": self.drift_at_grasp_norm_m,
            "drift_at_grasp_t_rel_s": self.drift_at_grasp_t_rel_s,
        }


def _crop(tr: Trajectory, lo: float, hi: float) -> Trajectory:
    keep = (tr.t_s >= lo) & (tr.t_s <= hi)
    return Trajectory(tr.name, tr.t_s[keep], tr.positions_xyz[keep], tr.orientations_quat_wxyz[keep],
                      tr.velocities_xyz[keep] if len(tr.velocities_xyz) == len(tr) else np.zeros((0, 3)))


def compute_drift(ref: Trajectory, est: Trajectory, t_grasp_s: float, R_world_grasp: np.ndarray | None = None, *,
                  window_s: float | None = WINDOW_S, max_diff_s: float = MAX_DIFF_S,
                  clock_offset_s: float = 0.0) -> DriftResult:
    """Align ``est`` to ``ref`` over ``[t_grasp_s - window_s, t_grasp_s]`` (evo Umeyama SE(3)) and measure the drift.

    ``R_world_grasp`` (3x3, columns = grasp axes in the reference's world) defaults to the identity
    (errors then in world axes). ``window_s=None`` uses the whole overlap up to ``t_grasp_s``.
    """
    from evo.core import metrics, sync
    from evo.core.geometry import GeometryException

    if window_s is not None and not (np.isfinite(window_s) and window_s > 0):
        raise AnalyzeInputError(f"drift window: expected a positive number of seconds or 'all', got {window_s}")
    R_wg = np.eye(3) if R_world_grasp is None else np.asarray(R_world_grasp, dtype=float)
    est_s = est.shifted(clock_offset_s)
    for name, tr in (("reference", ref), ("estimate", est_s)):
        if len(tr) == 0:
            raise AnalyzeInputError(f"drift: the {name} trajectory is empty")
    lo_ov, hi_ov = max(ref.t_s[0], est_s.t_s[0]), min(ref.t_s[-1], est_s.t_s[-1])
    if lo_ov > hi_ov:
        raise AnalyzeInputError(
            f"drift: no overlap in time between the reference [{ref.t_s[0]:.3f}, {ref.t_s[-1]:.3f}] s and the "
            f"estimate [{est_s.t_s[0]:.3f}, {est_s.t_s[-1]:.3f}] s (clock offset {clock_offset_s:+.3f} s; "
            "try --clock-offset auto)")
    hi = float(t_grasp_s)
    lo = -np.inf if window_s is None else hi - float(window_s)
    ref_w, est_w = _crop(ref, lo, hi), _crop(est_s, lo, hi)
    if len(ref_w) == 0 or len(est_w) == 0:
        raise AnalyzeInputError(f"drift: no poses of the {'reference' if len(ref_w) == 0 else 'estimate'} in the "
                                f"window [{lo:.3f}, {hi:.3f}] s (overlap is [{lo_ov:.3f}, {hi_ov:.3f}] s)")
    try:
        ref_a, est_a = sync.associate_trajectories(ref_w.to_evo(), est_w.to_evo(), max_diff=max_diff_s)
    except sync.SyncException as exc:
        raise AnalyzeInputError(f"drift: cannot associate estimate and reference poses within {max_diff_s} s "
                                f"(check the clocks: --clock-offset auto, or widen --max-diff): {exc}"
                                .replace("\n", " ")) from None
    if ref_a.num_poses < 3:
        raise AnalyzeInputError(f"drift: only {ref_a.num_poses} poses associated within {max_diff_s} s in the window "
                                "(need at least 3 for an SE(3) alignment)")
    try:
        r, t, _s = est_a.align(ref_a, correct_scale=False)
    except GeometryException:
        raise AnalyzeInputError("drift: the poses in the window lie on a line or a point, so the SE(3) alignment "
                                "is not defined; use a longer --window") from None
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = r, t
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref_a, est_a))
    stats = {k: float(v) for k, v in ape.get_all_statistics().items()}
    err_world = est_a.positions_xyz - ref_a.positions_xyz
    err_grasp = err_world @ R_wg
    t_rel = ref_a.timestamps - hi
    k = int(np.argmax(ref_a.timestamps))
    if not all(np.isfinite(v) for v in stats.values()) or not np.all(np.isfinite(err_grasp)):
        raise AnalyzeInputError("drift: the APE is not finite (NaN poses in the inputs)")
    return DriftResult(hi, window_s, float(clock_offset_s), float(max_diff_s), int(ref_a.num_poses), stats,
                       err_grasp[k].copy(), float(t_rel[k]), t_rel, err_grasp, T, ref_w, est_w)
