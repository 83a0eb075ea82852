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


@pytest.fixture
def coarse_config_file(tmp_path):
    """Factory: the shipped config on the coarse mesh, with ``edit(raw_dict)`` applied, as a YAML file."""
    import yaml

    from fly.gripper.config import default_gripper_config_path

    def make(edit=None, name="gripper.yaml"):
        doc = yaml.safe_load(default_gripper_config_path().read_text())
        doc["mesh"] = {"n_along": COARSE["mesh.n_along"], "n_thick": COARSE["mesh.n_thick"]}
        if edit:
            edit(doc)
        p = tmp_path / name
        p.write_text(yaml.safe_dump(doc))
        return p

    return make
