"""annotate synth's hand-held sweep: the camera turned up from the scene centre (data for a bottom-half detector)."""

import numpy as np
import pytest

from annotate.synth import sweep_poses
from softdrone_core.camera import load_camera


@pytest.mark.parametrize("tilt_deg", [0.0, 14.0])
def test_a_tilted_sweep_puts_the_scene_centre_below_the_image_centre_by_fy_tan_tilt(tilt_deg):
    cam = load_camera("d455_color").resize(640, 360)
    centre = np.array([0.3, -0.2, 0.75])
    rows = []
    for seed in range(3):
        for T_wc in sweep_poses(np.random.default_rng(seed), centre, 20, tilt_up_deg=tilt_deg):
            uv, in_front = cam.project(T_wc.inverse() @ centre[None, :])
            assert in_front.all()
            rows.append(uv[0, 1])
    # the hand shake (+-4 cm on the look point, +-8 deg roll) scatters it; the median sits where the tilt puts it
    expect = cam.cy + cam.fy * np.tan(np.radians(tilt_deg))
    assert np.median(rows) == pytest.approx(expect, abs=0.03 * cam.height)
    if tilt_deg:
        assert np.median(rows) > 0.68 * cam.height  # the bottom half, where the flight's crop looks
