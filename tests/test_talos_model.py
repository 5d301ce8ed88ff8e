"""TALOS, the second humanoid (models/talos.yaml, issue 16): each number of its YAML against the
URDF or the model it was taken from, and short runs of its scenarios."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from balancectl.model.robot import Robot, load_robot
from balancectl.runner import run
from balancectl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def talos() -> Robot:
    return load_robot("talos")


def _floats(text: str | None) -> np.ndarray:
    return np.array([float(v) for v in (text or "").split()])


def test_the_urdf_comes_from_example_robot_data(talos):
    """urdf: distribution + file, found through the installed distribution's RECORD."""
    import importlib.metadata

    dist = importlib.metadata.distribution("example-robot-data")
    assert talos.urdf.source == Path(str(dist.locate_file(talos.config.urdf.file))).resolve()
    assert talos.urdf.source.name == "talos_reduced_box.urdf"
    assert "example-robot-data" in talos.config.urdf.describe()


def test_sole_frames_and_rectangles_are_the_collision_boxes_bottom_faces(talos):
    """Read from the prepared URDF: each foot link's collision box; the sole origin is the centre
    of its bottom face and the rectangle that face, in the link's axes."""
    root = ET.fromstring(talos.urdf.text)
    links = {link.get("name"): link for link in root.findall("link")}
    for foot in talos.config.feet.values():
        boxes = links[foot.link].findall("collision")
        assert len(boxes) == 1
        origin = boxes[0].find("origin")
        xyz, rpy = _floats(origin.get("xyz")), _floats(origin.get("rpy"))
        size = _floats(boxes[0].find("geometry/box").get("size"))
        assert np.allclose(rpy, 0.0) and np.allclose(foot.rpy_deg, 0.0)
        bottom = xyz - np.array([0.0, 0.0, size[2] / 2])
        r = foot.rectangle
        centre = np.array(foot.position)
        np.testing.assert_allclose(centre, bottom, atol=1e-12)
        np.testing.assert_allclose(
            [r.x_min, r.x_max, r.y_min, r.y_max],
            [-size[0] / 2, size[0] / 2, -size[1] / 2, size[1] / 2],
            atol=1e-12,
        )


def test_torque_limits_are_the_urdf_efforts_and_the_rest_is_locked(talos):
    """torque_limits = <limit effort>; every movable joint outside `joints` is locked, the wrists
    at the SRDF's half_sitting 0.1 rad."""
    raw = ET.parse(talos.urdf.source).getroot()
    joints = {j.get("name"): j for j in raw.findall("joint")}
    for name in talos.config.joints:
        effort = float(joints[name].find("limit").get("effort"))
        assert talos.config.torque_limits[name] == effort
    movable = {n for n, j in joints.items() if j.get("type") == "revolute"}
    assert set(talos.urdf.locked_joints) == movable - set(talos.config.joints)
    assert math.radians(talos.config.locked_joints["arm_left_7_joint"]) == pytest.approx(0.1, 1e-4)


def test_home_is_half_sitting_with_flat_parallel_soles_and_the_com_above_them(talos):
    """The knees are bent (49.24 deg), both soles lie flat on z = 0, and the CoM projects inside
    the support polygon, near its middle."""
    cfg = talos.config
    assert cfg.home_posture["leg_left_4_joint"] == pytest.approx(math.degrees(0.859395), abs=1e-3)
    s = talos.standing_state()
    for foot in cfg.feet.values():
        T = talos.model.frame_pose(s, foot.sole_frame)
        assert abs(T.translation[2]) < 1e-12
        np.testing.assert_allclose(T.rotation[:, 2], [0.0, 0.0, 1.0], atol=1e-12)
    com = talos.model.com(s)
    left, right = (cfg.feet[k].rectangle for k in ("left", "right"))
    assert max(left.x_min, right.x_min) < com[0] < min(left.x_max, right.x_max)
    assert abs(com[1]) < 0.01 and abs(com[0]) < 0.01


def test_classical_postural_gains_are_kbar_p_times_the_joint_inertias(talos):
    """The YAML's rule: kp_postural = Kbar_p diag M_bar_j(q_home), to 2 significant digits (the
    diagonal of the corrected K_p^j = Kbar_p N_Lambda M_bar_j of eq. 23 without N_Lambda)."""
    g = talos.config.gains("momentum")
    M = np.diag(talos.model.compute(talos.standing_state()).lemma1.M_bar_j)
    expected = np.asarray(g["kbar_p"], dtype=float) * M
    np.testing.assert_allclose(g["kp_postural"], expected, rtol=0.06)


def test_talos_stands_and_balances_with_the_momentum_controller(tmp_path):
    """Short runs of the TALOS scenarios: the posture baseline and both momentum variants stay
    up, the soles flat, and the feet carry the robot's weight."""
    for name, sets in [
        ("talos_stand.yaml", ["duration=0.5"]),
        ("talos_nava_two_feet.yaml", ["duration=0.5"]),
        ("talos_nava_two_feet.yaml", ["duration=0.5", "controller.variant=corrected"]),
    ]:
        result = run(load_scenario(SCENARIOS / name, sets), tmp_path / name / sets[-1])
        assert result.status == "completed", (name, sets, result.reason)
        from balancectl.log import RunLog

        with RunLog(result.path) as log:
            fz = sum(log[f"contacts/{k}/wrench"][-1, 2] for k in ("left", "right"))
            poses = [log[f"contacts/{k}/sole_pose"][-1] for k in ("left", "right")]
        assert fz == pytest.approx(90.2722 * 9.81, rel=0.03)
        for pose in poses:  # quaternion xyzw: a flat sole has |x|, |y| ~ 0
            assert np.abs(pose[3:5]).max() < math.sin(math.radians(0.1) / 2)
