"""Clock offsets between two logs, estimated by correlating their speed profiles.

Speed ``|v(t)|`` does not depend on the world frame of either source, so a VIO
trajectory and motion capture (or a ULog and a bag) can be correlated before any
alignment. The offset ``dt`` is the value to *add* to the second source's stamps
so that both share the first source's clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softdrone_core.errors import AnalyzeInputError

from .trajectory import Trajectory

GRID_HZ = 100.0  # resampling rate of the speed profiles (ours; finer than 100 Hz gains nothing at VIO rates)


@dataclass(frozen=True)
class ClockOffset:
    offset_s: float  # add to the second source's stamps
    correlation: float  # normalised cross-correlation at the peak (1 = identical profiles)


def _speed_profile(traj: Trajectory, grid: np.ndarray) -> np.ndarray:
    speed = np.linalg.norm(traj.velocities(), axis=1)
    return np.interp(grid, traj.t_s, speed)


def estimate_clock_offset(ref: Trajectory, other: Trajectory, max_offset_s: float | None = None) -> ClockOffset:
    """Offset to add to ``other``'s stamps so its motion lines up with ``ref``'s.

    Any offset is searched (the clocks may differ by hours: a ULog counts from boot, a bag from the
    epoch) unless ``max_offset_s`` bounds it; an offset must leave the two overlapping by at least a
    quarter of the shorter log.
    """
    from scipy.signal import correlate, correlation_lags

    if len(ref) < 3 or len(other) < 3:
        raise AnalyzeInputError("clock offset: both trajectories need at least 3 poses")
    dt = 1.0 / GRID_HZ
    g_ref = ref.t_s[0] + np.arange(int((ref.t_s[-1] - ref.t_s[0]) / dt)) * dt
    g_oth = other.t_s[0] + np.arange(int((other.t_s[-1] - other.t_s[0]) / dt)) * dt
    if len(g_ref) < 10 or len(g_oth) < 10:
        raise AnalyzeInputError("clock offset: the trajectories are shorter than 0.1 s")
    a = _speed_profile(ref, g_ref)
    b = _speed_profile(other, g_oth)
    a = a - a.mean()
    b = b - b.mean()
    if np.std(a) < 1e-9 or np.std(b) < 1e-9:
        raise AnalyzeInputError("clock offset: a trajectory does not move (no speed profile to correlate)")
    corr = correlate(a, b, mode="full", method="auto")  # lag k: a[n + k] ~ b[n]
    lags = correlation_lags(len(a), len(b), mode="full")
    # lag k means other's sample n sits at ref time g_ref[0] + (n + k) dt
    offsets = (g_ref[0] - g_oth[0]) + lags * dt
    # the raw (biased) correlation: larger overlaps win ties, so a partial match at the edge or one
    # period of a repetitive motion away does not beat the full match
    overlap = np.minimum(len(a), lags + len(b)) - np.maximum(0, lags)
    ok = overlap >= 0.25 * min(len(a), len(b))
    if max_offset_s is not None:
        ok &= np.abs(offsets) <= max_offset_s
    if not ok.any():
        raise AnalyzeInputError(f"clock offset: no overlap of the two trajectories within +-{max_offset_s} s")
    score = np.where(ok, corr, -np.inf)
    k = int(np.argmax(score))
    off = offsets[k]
    if 0 < k < len(score) - 1 and np.isfinite(score[k - 1]) and np.isfinite(score[k + 1]):
        y0, y1, y2 = score[k - 1], score[k], score[k + 1]
        denom = y0 - 2.0 * y1 + y2
        if abs(denom) > 1e-12:  # parabolic peak: sub-sample offset
            off += 0.5 * (y0 - y2) / denom * dt
    shifted = other.shifted(off)
    lo, hi = max(ref.t_s[0], shifted.t_s[0]), min(ref.t_s[-1], shifted.t_s[-1])
    g = lo + np.arange(max(int((hi - lo) / dt), 0)) * dt
    rho = float(np.corrcoef(_speed_profile(ref, g), _speed_profile(shifted, g))[0, 1]) if len(g) > 2 else float("nan")
    return ClockOffset(float(off), rho)
