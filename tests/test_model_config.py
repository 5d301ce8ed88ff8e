"""``models/<robot>.yaml`` and the prepared URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from balancectl.errors import ModelError
from balancectl.model.config import load_robot_config


def test_icub_has_the_23_joints_of_nava_et_al(icub):
    """Torso 3, arms 2x4, legs 2x6, in balancectl's order; home posture in radians."""
    cfg = icub.config
    assert cfg.n == 23
    assert cfg.joints[:3] == ["torso_pitch", "torso_roll", "torso_yaw"]
    assert cfg.joints[11:17] == [
        "l_hip_pitch",
        "l_hip_roll",
        "l_hip_yaw",
        "l_knee",
        "l_ankle_pitch",
        "l_ankle_roll",
    ]
    assert cfg.q_home[cfg.joint_index("l_elbow")] == pytest.approx(np.radians(50.0))


def test_prepared_urdf_locks_removes_and_resolves(icub):
    """Uncontrolled joints are fixed, inertia-less leaf links gone, mesh paths absolute and existing."""
    root = ET.fromstring(icub.urdf.text)
    movable = [j.get("name") for j in root.findall("joint") if j.get("type") != "fixed"]
    assert sorted(movable) == sorted(icub.config.joints)
    assert all(link.find("inertial") is not None for link in root.findall("link"))
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and not any(m.startswith("package://") for m in meshes)
    from pathlib import Path

    assert all(Path(m).exists() for m in meshes)
    assert "neck_pitch" in icub.urdf.locked_joints


def test_a_second_robot_is_one_more_yaml_file(tmp_path, monkeypatch):
    """A robot YAML with a joint the URDF lacks is rejected with the joint named."""
    src = load_robot_config("icub").model_dump(mode="json")
    src["name"] = "icub_bad"
    src["joints"] = [*src["joints"][:-1], "r_ankle_twist"]
    src["limbs"]["right leg"] = [*src["limbs"]["right leg"][:-1], "r_ankle_twist"]
    src["home_posture"] = {j: 0.0 for j in src["joints"]}
    src["torque_limits"] = {j: 10.0 for j in src["joints"]}
    import yaml

    (tmp_path / "icub_bad.yaml").write_text(yaml.safe_dump(src))
    monkeypatch.setenv("BALANCECTL_MODELS", str(tmp_path))
    from balancectl.errors import UnknownNameError
    from balancectl.model.urdf import prepare_urdf

    cfg = load_robot_config("icub_bad")
    with pytest.raises(UnknownNameError, match="unknown joint 'r_ankle_twist'"):
        prepare_urdf(cfg)


def test_bad_robot_yaml_names_file_and_key(tmp_path):
    """A robot YAML missing a joint's torque limit is rejected with the file and the key."""
    src = load_robot_config("icub").model_dump(mode="json")
    del src["torque_limits"]["l_knee"]
    import yaml

    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(src))
    with pytest.raises(
        ModelError, match=r"broken.yaml.*torque_limits: missing joints \['l_knee'\]"
    ):
        load_robot_config(path)
