"""Pinocchio (the controller's model) and PyBullet (the plant) describe the same robot.

Acceptance of issue 2: mass, CoM, mass matrix, gravity, one-step forward dynamics, the state round
trip and momentum conservation in free flight, at seeded random configurations; for every robot
of models/ (issue 16), with fewer random states for the robots after iCub (the CI cost).
"""

from __future__ import annotations

import numpy as np
import pybullet
import pytest

from balancectl.model.robot import load_robot
from balancectl.model.urdf import packaged_urdf
from balancectl.paths import available_robots
from balancectl.sim import agreement as ag
from balancectl.sim.plant import PlantOptions
from balancectl.sim.pybullet_plant import PyBulletPlant

# Sum of the URDF's <mass> values over the links both engines load (iCub: Nava et al.'s 23-DoF
# iCubGazeboV2_5; TALOS: talos_reduced_box.urdf, every link of it). A robot not listed here is
# still checked for PyBullet = Pinocchio.
URDF_MASS = {"icub": 33.0617, "talos": 90.2722}


def _random_states(name: str) -> int:
    return 10 if name == "icub" else 4


@pytest.fixture(scope="module", params=available_robots())
def robot(request):
    return load_robot(request.param)


@pytest.fixture
def world(robot):
    # with the URDF's joint damping (a scenario's default): the one-step test includes -D dq_j
    w = PyBulletPlant(
        robot, PlantOptions(ground=False, joint_damping=tuple(robot.urdf_joint_damping))
    )
    yield w
    w.close()


def test_every_robot_is_checked():
    """The agreement tests run on each models/*.yaml, and there are two humanoids."""
    assert {"icub", "talos"} <= set(available_robots())


def test_total_mass_agrees_in_both_engines(robot, world):
    """Both engines load the URDF's mass (iCub 33.06 kg, TALOS 90.27 kg)."""
    m_pb, _ = world.mass_and_com()
    if robot.config.name in URDF_MASS:
        assert robot.model.mass == pytest.approx(URDF_MASS[robot.config.name], abs=1e-4)
    assert m_pb == pytest.approx(robot.model.mass, rel=1e-12)


def test_urdf_mass_is_the_sum_of_its_inertials(robot):
    """Independent of both engines: the prepared URDF's <mass> values add up to the model's."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(robot.urdf.text)
    total = sum(float(m.get("value")) for m in root.iter("mass"))
    assert total == pytest.approx(robot.model.mass, rel=1e-12)


def test_raw_urdf_would_weigh_207_kg(icub):
    """Why the URDF is prepared: PyBullet gives each inertia-less link of the raw URDF 1 kg."""
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(packaged_urdf(icub.config)), physicsClientId=client)
        total = sum(
            pybullet.getDynamicsInfo(body, i, physicsClientId=client)[0]
            for i in range(-1, pybullet.getNumJoints(body, physicsClientId=client))
        )
    finally:
        pybullet.disconnect(client)
    assert total > 200.0


def test_com_agrees_to_1e_9_m(robot, world, rng):
    """CoM from PyBullet's link inertial frames equals Pinocchio's to 1e-9 m."""
    for _ in range(_random_states(robot.config.name)):
        assert ag.com_error(world, ag.random_state(robot, rng)) < 1e-9


def test_joint_mass_matrix_agrees(robot, world, rng):
    """Joint-space mass matrix M_j: max relative error <= 1e-6."""
    for _ in range(_random_states(robot.config.name)):
        assert ag.joint_mass_matrix_error(world, ag.random_state(robot, rng)) <= 1e-6


def test_full_mass_matrix_agrees_through_kinetic_energy(robot, world, rng):
    """The whole (6+n) mass matrix, base blocks included, through the kinetic energy: <= 1e-6."""
    for _ in range(_random_states(robot.config.name)):
        assert ag.kinetic_energy_error(world, ag.random_state(robot, rng)) <= 1e-6


def test_gravity_torques_agree(robot, world, rng):
    """Joint gravity torques: max relative error <= 1e-6."""
    for _ in range(_random_states(robot.config.name)):
        s = ag.random_state(robot, rng, velocity=0.0)
        assert ag.gravity_error(world, s) <= 1e-6


@pytest.mark.parametrize("velocity", [0.0, 0.3])
def test_one_step_forward_dynamics_matches_aba(robot, world, rng, velocity):
    """One PyBullet step under random torques, no contact, gravity on, the URDF's joint damping D:
    the finite difference of the velocities over the step equals pinocchio.aba with tau - D dq_j to
    a relative 1e-5 (joint accelerations; from rest, the base accelerations too)."""
    for _ in range(_random_states(robot.config.name)):
        s = ag.random_state(robot, rng, velocity=velocity)
        joint_err, full_err = ag.forward_dynamics_error(world, s, rng.uniform(-5.0, 5.0, robot.n))
        assert joint_err <= 1e-5
        if velocity == 0.0:
            assert full_err <= 1e-5


def test_state_round_trip_is_exact(robot, world, rng):
    """state -> PyBullet -> state returns the same state to 1e-12."""
    for _ in range(_random_states(robot.config.name)):
        assert ag.round_trip_error(world, ag.random_state(robot, rng)) < 1e-12


def test_free_flight_conserves_centroidal_momentum(robot, rng):
    """No gravity, no contact, zero torque: the centroidal momentum stays constant within a bound
    that halves (or better) when dt halves (a first-order integrator on a consistent model)."""
    s0 = ag.random_state(robot, rng, velocity=0.5)
    d1 = ag.free_flight_drift(robot, s0, 1e-3, 0.5)
    d2 = ag.free_flight_drift(robot, s0, 5e-4, 0.5)
    H0 = robot.model.compute(s0).H
    assert np.abs(H0).max() > 1.0  # a real motion, not a robot at rest
    assert 0.0 < d1 < 1e-2 * np.abs(H0).max()
    assert d2 <= 0.55 * d1, (d1, d2)
