"""iCub's PD joint-servo gains (models/icub.yaml defaults.servo) against the [POSITION_CONTROL] gains
of icub-models' Gazebo configuration files as installed (icub-models 3.2.0: robotology/icub-models
637553d), each file's ``jointNames`` mapped to balancectl's joint order by name (issue 21): the
torso file lists yaw, roll, pitch, balancectl pitch, roll, yaw. Legs and arms are the installed
values; the torso is the 2016 Gazebo iCub's (100 N m/rad, 10 N m s/rad on all three joints: the
plant of the papers' time), which the installed file stiffened in 2023."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from balancectl.controllers.base import broadcast_gain
from balancectl.model.urdf import packaged_urdf

FILES = (
    "gazebo_icub_torso.ini",
    "gazebo_icub_left_leg.ini",
    "gazebo_icub_right_leg.ini",
    "gazebo_icub_left_arm_no_hand_for_no_hand_model.ini",
    "gazebo_icub_right_arm_no_hand_for_no_hand_model.ini",
)
PER_DEGREE = 180.0 / math.pi  # metric_units: N m/deg, N m s/deg -> per radian
# The 2016 Gazebo iCub's torso gains, (kp [N m/rad], kd [N m s/rad]) on pitch, roll and yaw alike:
# 1.745 N m/deg and 0.174 N m s/deg (robotology-legacy/icub-gazebo-legacy b3fc742 [GAZEBO_PIDS]).
TORSO_2016 = (1.745 * PER_DEGREE, 0.174 * PER_DEGREE)


def read_position_gains(path: Path) -> dict[str, tuple[float, float]]:
    """joint -> (kp [N m/rad], kd [N m s/rad]) of one Gazebo controlboard file: its jointNames
    line and the kp / kd lines of its [POSITION_CONTROL] group (metric units, per degree)."""
    text = path.read_text()
    names_line = re.search(r"^jointNames\s+(.+)$", text, re.M)
    assert names_line is not None, path
    names = names_line.group(1).split()
    group = re.search(r"^\[POSITION_CONTROL\]\n(.*?)(?=^\[|\Z)", text, re.M | re.S)
    assert group is not None, path
    assert re.search(r"^controlUnits\s+metric_units", group.group(1), re.M), path
    rows = {}
    for key in ("kp", "kd"):
        line = re.search(rf"^{key}\s+(.+)$", group.group(1), re.M)
        assert line is not None, (path, key)
        rows[key] = [float(v) * PER_DEGREE for v in line.group(1).split()]
    return {name: (rows["kp"][i], rows["kd"][i]) for i, name in enumerate(names)}


def test_torso_file_lists_yaw_roll_pitch_and_the_gains_differ_by_joint(icub):
    """The mapping matters: the torso file's order is not balancectl's and its yaw gains differ
    from its roll and pitch gains (a positional copy would swap pitch and yaw)."""
    conf = packaged_urdf(icub.config).parents[2] / "conf"
    torso = read_position_gains(conf / "gazebo_icub_torso.ini")
    assert list(torso) == ["torso_yaw", "torso_roll", "torso_pitch"]
    assert list(icub.config.joints[:3]) == ["torso_pitch", "torso_roll", "torso_yaw"]
    assert torso["torso_yaw"][0] == pytest.approx(100.0, rel=1e-3)
    assert torso["torso_pitch"][0] == pytest.approx(1145.9, rel=1e-3)
    assert torso["torso_yaw"][1] == pytest.approx(57.3, rel=1e-3)


def test_servo_defaults_are_the_installed_gazebo_gains_by_joint_name(icub):
    conf = packaged_urdf(icub.config).parents[2] / "conf"
    files: dict[str, tuple[float, float]] = {}
    for name in FILES:
        files.update(read_position_gains(conf / name))
    joints = list(icub.config.joints)
    assert set(joints) <= set(files)
    servo = icub.config.gains("servo")
    kp = broadcast_gain(servo["stiffness"], icub.n, joints, what="stiffness")
    kd = broadcast_gain(servo["damping"], icub.n, joints, what="damping")
    expected_kp = np.array([files[j][0] for j in joints])
    expected_kd = np.array([files[j][1] for j in joints])
    torso = [i for i, j in enumerate(joints) if j.startswith("torso_")]
    assert [joints[i] for i in torso] == ["torso_pitch", "torso_roll", "torso_yaw"]
    expected_kp[torso] = TORSO_2016[0]  # the 2016 Gazebo iCub (icub-gazebo-legacy b3fc742)
    expected_kd[torso] = TORSO_2016[1]
    # the YAML rounds to 3-4 significant digits (1.745 N m/deg = 99.98 N m/rad is written 100)
    np.testing.assert_allclose(kp, expected_kp, rtol=5e-3)
    np.testing.assert_allclose(kd, expected_kd, rtol=5e-3)
