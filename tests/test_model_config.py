"""``models/<robot>.yaml`` and the prepared URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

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


def _talos_with_urdf(tmp_path, urdf: dict) -> Path:
    import yaml

    src = load_robot_config("talos").model_dump(mode="json")
    src["urdf"] = urdf
    path = tmp_path / "talos_bad.yaml"
    path.write_text(yaml.safe_dump(src))
    return path


def test_urdf_source_is_one_of_package_model_or_distribution_file(tmp_path):
    """Both sources at once, or half of one, is rejected with the file and the key."""
    both = {"package": "icub_models", "model": "iCubGazeboV2_5", "distribution": "x", "file": "y"}
    with pytest.raises(ModelError, match=r"talos_bad.yaml: urdf: .*either 'package' and 'model'"):
        load_robot_config(_talos_with_urdf(tmp_path, both))
    with pytest.raises(ModelError, match=r"urdf: .*both 'distribution' and 'file'"):
        load_robot_config(_talos_with_urdf(tmp_path, {"distribution": "example-robot-data"}))


def test_distribution_source_errors_name_what_is_missing(tmp_path):
    """An uninstalled distribution says how to install it; a file it does not ship lists the URDFs
    it does ship."""
    from balancectl.errors import UnknownNameError
    from balancectl.model.urdf import packaged_urdf

    cfg = load_robot_config(
        _talos_with_urdf(tmp_path, {"distribution": "no-such-dist", "file": "a"})
    )
    with pytest.raises(ModelError, match="pip install no-such-dist"):
        packaged_urdf(cfg)
    cfg = load_robot_config(
        _talos_with_urdf(tmp_path, {"distribution": "example-robot-data", "file": "talos.urdf"})
    )
    with pytest.raises(UnknownNameError, match="unknown file 'talos.urdf'.*talos_reduced_box.urdf"):
        packaged_urdf(cfg)


def test_limbs_must_name_controlled_joints_once(tmp_path):
    """A joint in two limbs is rejected with the file, the key and the joint."""
    import yaml

    src = load_robot_config("talos").model_dump(mode="json")
    src["limbs"]["torso"].append("leg_left_1_joint")
    path = tmp_path / "limbs.yaml"
    path.write_text(yaml.safe_dump(src))
    with pytest.raises(ModelError, match=r"limbs: .*two limbs \['leg_left_1_joint'\]"):
        load_robot_config(path)
