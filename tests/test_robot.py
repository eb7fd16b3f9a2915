"""Robots: loading every kind, planning joints, configuration conversion, validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cspace_ompl.errors import ConfigError, ConfigurationError, UnknownRobot
from cspace_ompl.robot import CONTINUOUS, PRISMATIC, REVOLUTE, load_robot


def test_planar_2r_is_a_pinocchio_model_with_continuous_joints():
    r = load_robot("configs/robots/planar_2r.yaml")
    assert r.n == 2 and r.model.nq == 4 and r.model.nv == 2
    assert all(j.kind == CONTINUOUS for j in r.planning_joints)
    assert r.wraps.all()
    q = r.to_pin([math.pi / 2, 0.0])
    np.testing.assert_allclose(q, [0.0, 1.0, 1.0, 0.0], atol=1e-12)
    tips = [M.translation for M in r.geometry_placements([math.pi / 2, 0.0])]
    np.testing.assert_allclose(tips[1], [0.0, 1.35, 0.0], atol=1e-12)  # centre of link 2


def test_planar_3r_revolute_and_disk_prismatic():
    r3 = load_robot("configs/robots/planar_3r.yaml")
    assert [j.kind for j in r3.planning_joints] == [REVOLUTE] * 3 and not r3.wraps.any()
    d = load_robot("configs/robots/disk.yaml")
    assert [j.kind for j in d.planning_joints] == [PRISMATIC] * 2
    np.testing.assert_allclose(d.lower, [0, 0]) and np.testing.assert_allclose(d.upper, [10, 10])
    np.testing.assert_allclose(d.geometry_placements([3.0, 4.0])[0].translation, [3, 4, 0])


def test_panda_defaults_and_self_collision_pairs():
    r = load_robot("panda_collision")
    assert r.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    iq = r.model.idx_qs[r.model.getJointId("panda_finger_joint1")]
    assert r.q_fixed[iq] == pytest.approx(0.04)
    assert len(r.self_pairs) > 0
    off = load_robot("panda_collision", self_collision=False)
    assert off.self_pairs == ()


def test_joint_subset_and_fixed_values():
    r = load_robot("panda_collision", joints=["panda_joint2", "panda_joint4"],
                   fixed={"panda_joint1": 0.3})
    assert r.n == 2
    assert r.q_fixed[r.model.idx_qs[r.model.getJointId("panda_joint1")]] == pytest.approx(0.3)


def test_kinova_continuous_joints_wrap():
    r = load_robot("kinova")
    assert r.wraps.any()
    d = r.difference(np.full(r.n, 3.1), np.full(r.n, -3.1))
    assert np.all(np.abs(d[r.wraps] - (2 * math.pi - 6.2)) < 1e-12)


def test_wrap_and_difference():
    r = load_robot("configs/robots/planar_2r.yaml")
    np.testing.assert_allclose(r.wrap([3.5, -3.5]), [3.5 - 2 * math.pi, -3.5 + 2 * math.pi])
    np.testing.assert_allclose(r.difference([3.0, 0.0], [-3.0, 0.5]), [2 * math.pi - 6.0, 0.5])


def test_configuration_validation():
    r = load_robot("configs/robots/planar_3r.yaml")
    with pytest.raises(ConfigurationError, match="3 joints"):
        r.check_configuration([0.0, 0.0])
    with pytest.raises(ConfigurationError, match="NaN"):
        r.check_configuration([0.0, float("nan"), 0.0])
    with pytest.raises(ConfigurationError, match="outside its limits"):
        r.check_configuration([0.0, 4.0, 0.0])


def test_unknown_robot_lists_valid_names():
    with pytest.raises(UnknownRobot) as err:
        load_robot("pandaa")
    assert "panda_collision" in str(err.value) and "ur5" in str(err.value)


def test_bad_robot_yaml(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text("type: planar_arm\nlinks: [1.0, -0.5]\n")
    with pytest.raises(ConfigError, match=r"links\[1\]"):
        load_robot(str(p))
    p.write_text("type: tripod\n")
    with pytest.raises(ConfigError, match="type"):
        load_robot(str(p))
    p.write_text("type: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_robot(str(p))
    with pytest.raises(ConfigError, match="not found"):
        load_robot(str(tmp_path / "missing.yaml"))


def test_urdf_path_loads():
    import example_robot_data as erd

    from example_robot_data import robots_loader

    path = robots_loader.ROBOTS["ur5"]().df_path
    r = load_robot(path)
    assert r.n == 6 and len(r.geom_model.geometryObjects) > 0


# ---------------------------------------------------------------------------- URDF + SRDF
URDF_DIR = Path(__file__).parent / "data" / "urdf"


def test_srdf_groups_pick_the_planning_joints():
    urdf, srdf = URDF_DIR / "arm3.urdf", URDF_DIR / "arm3.srdf"
    want = {"arm": ("j1", "j2", "j3"),            # chain base_link -> tool (a fixed joint)
            "shoulder": ("j1", "j2"),             # joints
            "wrist": ("j3",),                     # the joint carrying link3; tool_joint is fixed
            "shoulder_and_wrist": ("j1", "j2", "j3")}  # subgroups
    for group, joints in want.items():
        assert load_robot(urdf, srdf=srdf, group=group).joint_names == joints


def test_srdf_disabled_pairs_are_dropped():
    urdf, srdf = URDF_DIR / "arm3.urdf", URDF_DIR / "arm3.srdf"
    plain, with_srdf = load_robot(urdf), load_robot(urdf, srdf=srdf)
    names = plain.geometry_names
    pairs = lambda r: {(names[a], names[b]) for a, b in r.self_pairs}  # noqa: E731
    assert ("link1_0", "link3_0") in pairs(plain)
    assert pairs(with_srdf) == pairs(plain) - {("link1_0", "link3_0")}
    assert plain.content_hash() != with_srdf.content_hash()


def test_robot_yaml_of_type_urdf():
    r = load_robot(URDF_DIR / "arm3.yaml")
    assert r.joint_names == ("j1", "j2") and r.name == "arm3"
    j3 = r.model.idx_qs[r.model.getJointId("j3")]
    assert r.q_fixed[j3] == 0.5
    # arguments override the file
    assert load_robot(URDF_DIR / "arm3.yaml", joints=["j3"]).joint_names == ("j3",)


def test_example_robot_data_group_from_its_shipped_srdf():
    assert load_robot("panda_collision", group="arm").joint_names == tuple(
        f"panda_joint{i}" for i in range(1, 8))


def test_srdf_group_errors(tmp_path):
    urdf, srdf = URDF_DIR / "arm3.urdf", URDF_DIR / "arm3.srdf"
    with pytest.raises(ConfigError, match="no group 'elbow'.*valid: arm, shoulder, wrist"):
        load_robot(urdf, srdf=srdf, group="elbow")
    with pytest.raises(ConfigError, match="either group or joints"):
        load_robot(urdf, srdf=srdf, group="arm", joints=["j1"])
    with pytest.raises(ConfigError, match="needs an SRDF"):
        load_robot(urdf, group="arm")
    bad = tmp_path / "bad.srdf"
    bad.write_text("<robot><group name='g'><chain base_link='link3' tip_link='link1'/></group>"
                   "<group name='loop'><group name='loop'/></group>"
                   "<group name='ghost'><link name='nowhere'/></group></robot>")
    with pytest.raises(ConfigError, match="'link3' is not above link 'link1'"):
        load_robot(urdf, srdf=bad, group="g")
    with pytest.raises(ConfigError, match="subgroup cycle"):
        load_robot(urdf, srdf=bad, group="loop")
    with pytest.raises(ConfigError, match="unknown link 'nowhere'"):
        load_robot(urdf, srdf=bad, group="ghost")
    with pytest.raises(ConfigError, match="a planar_arm robot has no SRDF"):
        load_robot("configs/robots/planar_2r.yaml", group="arm")
