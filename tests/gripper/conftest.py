"""Fixtures for the gripper FEM tests: the shipped gripper config on a coarse mesh."""

import pytest

from fly.gripper.config import load_gripper_config

COARSE = {"mesh.n_along": 24, "mesh.n_thick": 3}


@pytest.fixture(scope="session")
def coarse_cfg():
    return load_gripper_config(overrides=COARSE)


@pytest.fixture(scope="session")
def coarse_states(coarse_cfg):
    from fly.gripper.optimize import optimize_gripper

    return optimize_gripper(coarse_cfg)
