import textwrap
from dataclasses import dataclass, field
from enum import Enum
from typing import Literal, Optional

import numpy as np
import pytest

from softdrone_core.config import dump_config, from_dict, load_config
from softdrone_core.errors import ConfigError
from softdrone_core.objects import builtin_object_names, load_object, object_from_dict


class Mode(Enum):
    VISION = "vision"
    MOCAP = "mocap"


@dataclass(frozen=True)
class Inner:
    sigma_m: float = 0.2
    names: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Outer:
    lag_s: float
    mode: Mode = Mode.VISION
    kind: Literal["a", "b"] = "a"
    inner: Inner = Inner()
    size: tuple[int, int] = (912, 256)
    opt: Optional[int] = None


def test_valid_config_loads_with_types(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(
        textwrap.dedent("""
        lag_s: 1
        mode: mocap
        inner: {sigma_m: 0.1, names: [x, y]}
        size: [456, 128]
    """)
    )
    cfg = load_config(f, Outer)
    assert cfg.lag_s == 1.0 and isinstance(cfg.lag_s, float)
    assert cfg.mode is Mode.MOCAP and cfg.inner.names == ["x", "y"] and cfg.size == (456, 128)
    assert "lag_s: 1.0" in dump_config(cfg)


def test_unknown_key_names_file_and_field(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("lag_s: 1\ninner: {sigmaa_m: 0.1}\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: unknown field 'inner\.sigmaa_m'; known fields: names, sigma_m"):
        load_config(f, Outer)


def test_wrong_type_names_field_and_expectation():
    with pytest.raises(ConfigError, match=r"<x>: field 'inner\.sigma_m': expected float, got 'big'"):
        from_dict({"lag_s": 1, "inner": {"sigma_m": "big"}}, Outer, source="<x>")
    with pytest.raises(ConfigError, match=r"field 'mode': expected one of 'vision', 'mocap'"):
        from_dict({"lag_s": 1, "mode": "gps"}, Outer)
    with pytest.raises(ConfigError, match=r"field 'size': expected a list of 2 values"):
        from_dict({"lag_s": 1, "size": [1, 2, 3]}, Outer)
    with pytest.raises(ConfigError, match=r"field 'lag_s': expected float, got True"):
        from_dict({"lag_s": True}, Outer)


def test_missing_required_field():
    with pytest.raises(ConfigError, match=r"missing required field 'lag_s'"):
        from_dict({}, Outer)


def test_missing_and_invalid_yaml_file(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        load_config(tmp_path / "nope.yaml", Outer)
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad, Outer)


def test_builtin_objects_match_the_paper():
    assert builtin_object_names() == ["bottle", "box", "medkit"]
    expect = {"medkit": (10, 0.148), "box": (10, 0.115), "bottle": (7, 0.060)}
    for name, (k, m) in expect.items():
        obj = load_object(name)
        assert obj.num_keypoints == k and obj.mass_kg == m
        assert obj.keypoints_m.shape == (k, 3)
        assert np.isclose(np.linalg.norm(obj.grasp_axis), 1.0)
        assert all(0 <= a < k and 0 <= b < k for a, b in obj.skeleton)
        # keypoints lie within the bounding box
        l1, l2, h = obj.dimensions_m
        assert np.all(np.abs(obj.keypoints_m[:, 0]) <= l1 / 2 + 1e-9)
        assert np.all(np.abs(obj.keypoints_m[:, 1]) <= l2 / 2 + 1e-9)


def _obj(**over):
    d = {
        "name": "t",
        "mass_kg": 0.1,
        "shape": "box",
        "dimensions_m": [0.1, 0.1, 0.1],
        "grasp_axis": [1, 0, 0],
        "keypoints": [{"name": n, "p_m": [0.01 * i, 0, 0]} for i, n in enumerate("abc")],
        "skeleton": [["a", "b"]],
    }
    d.update(over)
    return d


def test_object_validation_errors():
    with pytest.raises(ConfigError, match="unknown keypoint 'z'"):
        object_from_dict(_obj(skeleton=[["a", "z"]]))
    with pytest.raises(ConfigError, match="duplicate keypoint names"):
        object_from_dict(_obj(keypoints=[{"name": "a", "p_m": [0, 0, 0]}] * 3))
    with pytest.raises(ConfigError, match="field 'mass_kg': expected a positive mass"):
        object_from_dict(_obj(mass_kg=0))
    with pytest.raises(ConfigError, match="field 'shape': expected one of 'box', 'cylinder'"):
        object_from_dict(_obj(shape="sphere"))
    with pytest.raises(ConfigError, match="metres"):
        object_from_dict(_obj(keypoints=[{"name": n, "p_m": [100.0, 0, 0]} for n in "abc"]))
    with pytest.raises(ConfigError, match="unknown object 'drone'; built-in objects: bottle, box, medkit"):
        load_object("drone")
    with pytest.raises(ConfigError, match="has no keypoint 'nose'"):
        load_object("medkit").index("nose")


def test_overrides_on_a_non_mapping_file_are_a_config_error_naming_the_file(tmp_path):
    p = tmp_path / "list.yaml"
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"list\.yaml: top level: expected a mapping, got list"):
        load_config(p, Inner, overrides={"a": 1})
    q = tmp_path / "scalar_section.yaml"
    q.write_text("smoother: 3\n")
    with pytest.raises(ConfigError, match=r"scalar_section\.yaml: field 'smoother': expected a mapping"):
        load_config(q, Inner, overrides={"smoother.lag_s": 2})


def test_an_object_file_with_an_impossible_symmetry_is_refused():
    with pytest.raises(ConfigError, match=r"symmetry_yaw_deg\[0\].*only under 180"):
        object_from_dict(_obj(dimensions_m=[0.1, 0.2, 0.1], symmetry_yaw_deg=[90]), "t.yaml")
    with pytest.raises(ConfigError, match="fewer than 3 keypoints"):
        object_from_dict(_obj(symmetry_yaw_deg=[180]), "t.yaml")
    with pytest.raises(ConfigError, match=r"expected an angle in \(0, 360\)"):
        object_from_dict(_obj(symmetry_yaw_deg=[360]), "t.yaml")
