"""EKF2's tilt error against a true attitude from a ULog's topics (analyze.px4_log.tilt_estimate_error_deg)."""

from __future__ import annotations

import numpy as np
import pytest

from analyze.px4_log import roll_pitch_deg, tilt_estimate_error_deg


def _att(t_us, roll_rad, pitch_rad):
    cr, sr, cp, sp = np.cos(roll_rad / 2), np.sin(roll_rad / 2), np.cos(pitch_rad / 2), np.sin(pitch_rad / 2)
    return {"timestamp": t_us, "q[0]": cr * cp, "q[1]": sr * cp, "q[2]": cr * sp, "q[3]": -sr * sp}


def test_roll_pitch_of_a_quaternion_are_recovered():
    a = _att(np.zeros(1), np.array([0.1]), np.array([-0.2]))
    r, p = roll_pitch_deg(*(a[f"q[{i}]"] for i in range(4)))
    assert r[0] == pytest.approx(np.degrees(0.1), abs=1e-9) and p[0] == pytest.approx(np.degrees(-0.2), abs=1e-9)


def test_the_slow_part_of_the_tilt_error_is_told_from_fast_jitter():
    t = np.arange(0, 60e6, 4e3)  # 250 Hz, 60 s
    s = t / 1e6
    slow = np.radians(1.0) * np.sin(2 * np.pi * 0.05 * s)  # 1 deg at 0.05 Hz: std 0.707 deg
    fast = np.radians(1.0) * np.sin(2 * np.pi * 10.0 * s)  # 1 deg at 10 Hz: filtered away
    truth = _att(t, np.zeros_like(s), np.zeros_like(s))
    est = _att(t, slow + fast, 0.5 * slow)
    out = tilt_estimate_error_deg(est, truth, np.ones(len(t), bool))
    assert out["ekf_roll_err_below_0.5hz_deg_std"] == pytest.approx(np.sqrt(0.5), rel=0.02)
    assert out["ekf_roll_err_deg_std"] == pytest.approx(1.0, rel=0.02)  # both parts
    assert out["ekf_pitch_err_below_0.5hz_deg_std"] == pytest.approx(0.5 * np.sqrt(0.5), rel=0.02)
    assert tilt_estimate_error_deg(est, truth, np.zeros(len(t), bool)) == {}
