"""Pinocchio (the controller's model) and PyBullet (the plant) describe the same robot.

Acceptance of issue 2: mass, CoM, mass matrix, gravity, one-step forward dynamics, the state round
trip and momentum conservation in free flight, at seeded random configurations.
"""

from __future__ import annotations

import numpy as np
import pybullet
import pytest

from balancectl.model.urdf import packaged_urdf
from balancectl.sim import agreement as ag
from balancectl.sim.plant import PlantOptions
from balancectl.sim.pybullet_plant import PyBulletPlant

N_RANDOM = 10


@pytest.fixture
def world(icub):
    w = PyBulletPlant(icub, PlantOptions(ground=False))
    yield w
    w.close()


def test_total_mass_is_33_06_kg_in_both_engines(icub, world):
    """Both engines load 33.06 kg."""
    m_pb, _ = world.mass_and_com()
    assert icub.model.mass == pytest.approx(33.0617, abs=1e-4)
    assert m_pb == pytest.approx(icub.model.mass, rel=1e-12)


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


def test_com_agrees_to_1e_9_m(icub, world, rng):
    """CoM from PyBullet's link inertial frames equals Pinocchio's to 1e-9 m."""
    for _ in range(N_RANDOM):
        assert ag.com_error(world, ag.random_state(icub, rng)) < 1e-9


def test_joint_mass_matrix_agrees(icub, world, rng):
    """Joint-space mass matrix M_j: max relative error <= 1e-6."""
    for _ in range(N_RANDOM):
        assert ag.joint_mass_matrix_error(world, ag.random_state(icub, rng)) <= 1e-6


def test_full_mass_matrix_agrees_through_kinetic_energy(icub, world, rng):
    """The whole (6+n) mass matrix, base blocks included, through the kinetic energy: <= 1e-6."""
    for _ in range(N_RANDOM):
        assert ag.kinetic_energy_error(world, ag.random_state(icub, rng)) <= 1e-6


def test_gravity_torques_agree(icub, world, rng):
    """Joint gravity torques: max relative error <= 1e-6."""
    for _ in range(N_RANDOM):
        s = ag.random_state(icub, rng, velocity=0.0)
        assert ag.gravity_error(world, s) <= 1e-6


@pytest.mark.parametrize("velocity", [0.0, 0.3])
def test_one_step_forward_dynamics_matches_aba(icub, world, rng, velocity):
    """One PyBullet step under random torques, no contact, gravity on: the finite difference of the
    velocities over the step equals pinocchio.aba to a relative 1e-5 (joint accelerations; from
    rest, the base accelerations too)."""
    for _ in range(N_RANDOM):
        s = ag.random_state(icub, rng, velocity=velocity)
        joint_err, full_err = ag.forward_dynamics_error(world, s, rng.uniform(-5.0, 5.0, icub.n))
        assert joint_err <= 1e-5
        if velocity == 0.0:
            assert full_err <= 1e-5


def test_state_round_trip_is_exact(icub, world, rng):
    """state -> PyBullet -> state returns the same state to 1e-12."""
    for _ in range(N_RANDOM):
        assert ag.round_trip_error(world, ag.random_state(icub, rng)) < 1e-12


def test_free_flight_conserves_centroidal_momentum(icub, rng):
    """No gravity, no contact, zero torque: the centroidal momentum stays constant within a bound
    that halves (or better) when dt halves (a first-order integrator on a consistent model)."""
    s0 = ag.random_state(icub, rng, velocity=0.5)
    d1 = ag.free_flight_drift(icub, s0, 1e-3, 0.5)
    d2 = ag.free_flight_drift(icub, s0, 5e-4, 0.5)
    H0 = icub.model.compute(s0).H
    assert np.abs(H0).max() > 1.0  # a real motion, not a robot at rest
    assert 0.0 < d1 < 1e-2 * np.abs(H0).max()
    assert d2 <= 0.55 * d1, (d1, d2)
