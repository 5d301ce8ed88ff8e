"""plant.joint_damping (issue 21): the URDF's <dynamics damping> read per joint, applied by every
plant as -D dq_j at each physics step (one step against pinocchio.aba with tau - D dq_j, every
engine, every robot of models/, a random per-joint D so that a joint-order mistake shows), the
scenario key's shapes and errors, and the log's record of it."""

from __future__ import annotations

import json
import re

import h5py
import numpy as np
import pytest

from balancectl.model.robot import load_robot
from balancectl.model.sampling import aba_mixed, random_state
from balancectl.paths import available_robots
from balancectl.runner import joint_damping, run
from balancectl.scenario import InvalidScenarioError, load_scenario
from balancectl.sim import agreement as ag
from balancectl.sim.plant import PlantError, PlantOptions, make_plant
from tests.test_runner import SCENARIOS

# relative one-step tolerance of each engine against ABA (PyBullet's float32 paths; MuJoCo and
# the mock are double-precision rigid-body code: round-off)
TOL = {"pybullet": 1e-5, "mujoco": 1e-11, "mock": 1e-9}


def test_urdf_damping_is_the_packaged_files(icub):
    """Independent of the XML parser: the packaged iCubGazeboV2_5 URDF's joint blocks, read by a
    regular expression, give 1.0 for each of the 23 controlled joints (the 2016 Gazebo iCub's value,
    robotology-legacy/icub-gazebo-legacy b3fc742 icub/icub.sdf)."""
    text = icub.urdf.source.read_text()
    for name, d in zip(icub.config.joints, icub.urdf_joint_damping, strict=True):
        block = re.search(rf'<joint name="{name}".*?</joint>', text, re.S)
        assert block is not None
        found = re.search(r'<dynamics[^>]*damping="([^"]+)"', block.group(0))
        assert found is not None and float(found.group(1)) == d == 1.0


def test_talos_urdf_damping_is_torso_and_arms_only():
    talos = load_robot("talos")
    d = dict(zip(talos.config.joints, talos.urdf_joint_damping, strict=True))
    assert all(v == (0.0 if name.startswith("leg_") else 1.0) for name, v in d.items())


@pytest.mark.parametrize("engine", ["pybullet", "mujoco", "mock"])
@pytest.mark.parametrize("name", available_robots())
def test_one_step_with_damping_is_aba_with_tau_minus_d_dq(engine, name, rng):
    """Random per-joint D in [0.2, 3] N m s/rad, random states at 0.5 rad/s: one step's finite
    difference equals ABA(tau - D dq_j) to the engine's tolerance, and misses ABA(tau) (without
    the damping) by far more: the term is applied, on the right joints."""
    robot = load_robot(name)
    D = rng.uniform(0.2, 3.0, robot.n)
    with make_plant(engine, robot, PlantOptions(ground=False, joint_damping=tuple(D))) as p:
        np.testing.assert_array_equal(p.joint_damping, D)
        for _ in range(2):
            s = random_state(robot, rng, velocity=0.5)
            tau = rng.uniform(-5.0, 5.0, robot.n)
            joint_err, _ = ag.forward_dynamics_error(p, s, tau)
            assert joint_err < TOL[engine], joint_err
            # the same step against the undamped and the joint-reversed references
            p.reset(s)
            p.apply_torques(tau)
            p.step()
            fd = ((p.read_state().nu - s.nu) / p.dt)[6:]
            for wrong in (np.zeros(robot.n), D[::-1]):
                ref = aba_mixed(robot, s, tau - wrong * s.dq_j)[6:]
                assert np.abs(fd - ref).max() > 1e3 * TOL[engine] * np.abs(ref).max()


def test_bad_damping_vectors_are_refused(icub):
    for bad in ((1.0,) * (icub.n - 1), (-1.0,) + (1.0,) * (icub.n - 1)):
        with pytest.raises(PlantError, match="joint_damping"):
            make_plant("mock", icub, PlantOptions(ground=False, joint_damping=bad))


def test_scenario_shapes_resolve_per_joint(icub):
    """'urdf' (the default), a number, and a map over the URDF's values, in the YAML's order."""
    path = SCENARIOS / "stand.yaml"
    default = load_scenario(path).scenario
    assert default.plant.joint_damping == "urdf"
    np.testing.assert_array_equal(joint_damping(default, icub), icub.urdf_joint_damping)
    zero = load_scenario(path, ["plant.joint_damping=0"]).scenario
    np.testing.assert_array_equal(joint_damping(zero, icub), np.zeros(icub.n))
    mapped = load_scenario(path, ["plant.joint_damping={l_knee: 0.223, torso_yaw: 0.06}"])
    d = joint_damping(mapped.scenario, icub)
    expected = icub.urdf_joint_damping.copy()
    expected[icub.config.joints.index("l_knee")] = 0.223
    expected[icub.config.joints.index("torso_yaw")] = 0.06
    np.testing.assert_array_equal(d, expected)


def test_unknown_joint_and_bad_values_name_file_line_and_key(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(
        f"extends: {SCENARIOS / 'stand.yaml'}\n"
        "plant:\n"
        "  joint_damping:\n"
        "    l_knee: 0.5\n"
        "    l_kne: 1.0\n"
    )
    from balancectl.runner import check_scenario  # names against the robot: validate's 2nd pass

    with pytest.raises(InvalidScenarioError) as err:
        check_scenario(load_scenario(f))
    text = str(err.value)
    assert "s.yaml:5 plant.joint_damping.l_kne:" in text and "unknown joint 'l_kne'" in text
    for value, key in (("-1", ""), ("abc", ""), ("{l_knee: -2}", ".l_knee")):
        with pytest.raises(InvalidScenarioError) as err:
            load_scenario(SCENARIOS / "stand.yaml", [f"plant.joint_damping={value}"])
        assert f"--set plant.joint_damping{key}: " in str(err.value)
        assert "nonnegative number" in str(err.value)


def test_the_log_records_the_damping(tmp_path):
    """Root attributes: the setting as written and D per joint (JSON)."""
    loaded = load_scenario(
        SCENARIOS / "stand.yaml",
        ["duration=0.01", "plant.engine=mock", "plant.joint_damping={r_elbow: 0.5}"],
    )
    result = run(loaded, out=tmp_path / "run.h5")
    icub = load_robot("icub")
    with h5py.File(result.path) as f:
        assert json.loads(f.attrs["joint_damping"]) == {"r_elbow": 0.5}
        values = json.loads(f.attrs["joint_damping_values"])
    assert list(values) == list(icub.config.joints)
    assert values["r_elbow"] == 0.5 and values["l_elbow"] == 1.0


def _joint_velocities(tmp_path, name: str, engine: str, sets: list[str]) -> np.ndarray:
    loaded = load_scenario(
        SCENARIOS / "nava_two_feet.yaml", ["duration=0.3", f"plant.engine={engine}", *sets]
    )
    result = run(loaded, out=tmp_path / f"{name}.h5")
    assert result.status == "completed", result.reason
    with h5py.File(result.path) as f:
        return f["state/joint_velocities"][...]


@pytest.mark.parametrize("engine", ["mock", "pybullet", "mujoco"])
def test_compensation_with_one_physics_step_per_tick_is_the_undamped_plant(tmp_path, engine):
    """controller.compensate_joint_damping at 1 kHz with dt_sim = 1 ms: the plant's explicit
    -D dq_j is of the very velocity the controller read, so tau + D dq_j cancels it and the damped
    run is the undamped one to round-off; without the compensation it is not (by 1e-2 rad/s)."""
    undamped = _joint_velocities(tmp_path, "d0", engine, ["plant.joint_damping=0"])
    compensated = _joint_velocities(tmp_path, "dc", engine, [])  # the defaults: 'urdf', true
    uncompensated = _joint_velocities(
        tmp_path, "du", engine, ["controller.compensate_joint_damping=false"]
    )
    assert np.abs(compensated - undamped).max() < 1e-9
    assert np.abs(uncompensated - undamped).max() > 1e-3
