"""Fixtures of the renderer tests: one small seeded scene and a small rendered bag, shared per module."""

import numpy as np
import pytest

from softdrone_core.camera import load_camera
from softdrone_core.objects import load_object


@pytest.fixture(scope="module")
def small_camera():
    """The D455 colour camera scaled to 320x180 (keeps every test fast)."""
    return load_camera("d455_color").resize(320, 180)


@pytest.fixture(scope="module")
def tabletop(small_camera):
    from softdrone_core.render import Renderer
    from softdrone_core.render_scene import tabletop_scene

    scene = tabletop_scene(load_object("medkit"), np.random.default_rng(7), occluder=True)
    return scene, Renderer(scene)


@pytest.fixture(scope="module")
def synth_ros1(tmp_path_factory):
    """An uncompressed ROS 1 synth bag (8 frames, 320x180) with its sidecar."""
    from annotate.synth import run_synth

    out = tmp_path_factory.mktemp("synth") / "run"
    return run_synth(out, frames=8, seed=3, fmt="ros1", size=(320, 180), distance_m=(0.6, 1.2))
