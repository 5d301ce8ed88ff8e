"""The joint actuators of balancectl/sim/actuator.py: the torque-level PD servo checked against the
statics of the robot (a loaded joint deflects by load / stiffness, the load from Pinocchio's
gravity torques), its damping against the kinetic-energy balance of the engine, and the rigid
engine servo kept as it was."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from balancectl.errors import ScenarioError
from balancectl.sim.actuator import PDServo, pd_servo_from
from balancectl.sim.plant import PlantOptions, make_plant


def test_pd_torques_are_the_saturated_formula(rng):
    """tau = sat(K (q_ref - q) + D (dq_ref - dq) + tau_ff), re-computed element by element."""
    n = 5
    K, D = rng.uniform(1, 100, n), rng.uniform(0, 10, n)
    tau_max = np.full(n, 3.0)
    pd = PDServo(K, D, tau_max)
    q_ref, dq_ref, q, dq, ff = (rng.normal(size=n) * 0.05 for _ in range(5))
    tau = pd.torques(q_ref, dq_ref, q, dq, ff)
    for i in range(n):
        raw = K[i] * (q_ref[i] - q[i]) + D[i] * (dq_ref[i] - dq[i]) + ff[i]
        assert tau[i] == pytest.approx(max(-3.0, min(3.0, raw)), abs=1e-14)
    big = pd.torques(np.full(n, 10.0), np.zeros(n), np.zeros(n), np.zeros(n))
    assert np.all(big == 3.0)


def test_pd_servo_takes_robot_defaults_and_rejects_bad_gains(icub):
    """Null scenario gains -> models/icub.yaml defaults.servo (iCub's Gazebo position PIDs:
    legs 1000, torso/arms 100 N m/rad, 10 N m s/rad: the 2016 Gazebo iCub, tests/test_servo_gains.py);
    a per-joint mapping must name every joint; a negative gain is an error naming the key."""
    cfg = icub.config
    servo = SimpleNamespace(stiffness=None, damping=None, gravity_feedforward=False)
    pd = pd_servo_from(servo, cfg.gains("servo"), list(cfg.joints), cfg.tau_max)
    assert pd.stiffness[cfg.joint_index("l_knee")] == 1000.0
    assert pd.stiffness[cfg.joint_index("torso_pitch")] == 100.0
    assert pd.stiffness[cfg.joint_index("l_elbow")] == 100.0
    assert np.all(pd.damping == 10.0)
    with pytest.raises(ScenarioError, match="controller.servo.stiffness"):
        pd_servo_from(
            SimpleNamespace(stiffness=-1.0, damping=None),
            cfg.gains("servo"),
            list(cfg.joints),
            cfg.tau_max,
        )


def _hold(plant, pd: PDServo, q_ref: np.ndarray, steps: int, model=None) -> None:
    for _ in range(steps):
        s = plant.read_state()
        ff = model.compute(s).g[6:] if model is not None else None
        plant.apply_torques(pd.torques(q_ref, np.zeros_like(q_ref), s.q_j, s.dq_j, ff))
        plant.step()


@pytest.mark.parametrize("engine", ["pybullet"])
def test_loaded_joint_deflects_by_load_over_stiffness(icub, engine):
    """iCub welded by its left foot, the PD servo holding q_ref = home , no feed-forward, 4 s to rest.
    At rest each torso and arm joint carries its distal subtree's weight, g_j(q) (Pinocchio's
    generalized gravity at the measured state: independent of the servo, and free of the weld
    wrench, which acts on the leg rows only), so q_ref - q = g_j(q) / K to 1 % for every joint
    loaded by more than 0.5 N m. The same holds with K halved. With gravity
    feed-forward the same joints stay within 1e-4 rad of q_ref."""
    cfg = icub.config
    upper = [
        i
        for i, j in enumerate(cfg.joints)
        if j.startswith(("torso", "l_shoulder", "l_elbow", "r_shoulder", "r_elbow"))
    ]
    assert len(upper) == 11
    defaults = cfg.gains("servo")
    servo = SimpleNamespace(stiffness=None, damping=None, gravity_feedforward=False)
    base = pd_servo_from(servo, defaults, list(cfg.joints), cfg.tau_max)
    deflections = {}
    for scale in (1.0, 0.5):
        pd = PDServo(base.stiffness * scale, base.damping, base.tau_max)
        # the URDF's joint damping (a scenario's default plant): no static effect, a faster rest
        options = PlantOptions(dt=1e-3, joint_damping=tuple(icub.urdf_joint_damping))
        with make_plant(engine, icub, options) as plant:
            s0 = icub.standing_state()
            plant.reset(s0)
            plant.weld_foot("left")
            _hold(plant, pd, s0.q_j, 4000)
            s = plant.read_state()
        assert np.abs(s.dq_j).max() < 2e-4  # at rest
        g = icub.model.compute(s).g[6:]
        d_meas = (s0.q_j - s.q_j)[upper]
        d_pred = g[upper] / pd.stiffness[upper]
        loaded = np.abs(g[upper]) > 0.5
        assert loaded.sum() >= 4
        assert (
            np.abs(d_meas[loaded] - d_pred[loaded]).max()
            <= 0.01 * np.abs(d_pred[loaded]).min() + 1e-6
        )
        assert np.all(np.abs(d_meas[loaded] / d_pred[loaded] - 1) < 0.01)
        deflections[scale] = d_meas[loaded]
    assert np.all(
        np.abs(deflections[0.5]) > 1.5 * np.abs(deflections[1.0])
    )  # softer: deflects more
    with make_plant(engine, icub, PlantOptions(dt=1e-3)) as plant:
        s0 = icub.standing_state()
        plant.reset(s0)
        plant.weld_foot("left")
        _hold(plant, base, s0.q_j, 1000, model=icub.model)
        s = plant.read_state()
    assert np.abs((s0.q_j - s.q_j)[upper]).max() < 1e-4


def test_damping_dissipates_dq_D_dq(icub, rng):
    """No gravity, no ground, K = 0: the PD servo is a pure damper, so the engine's kinetic energy
    falls by the integral of dq^T D dq (the power of tau = -D dq) over 0.1 s, to 2 %; and with
    D = 0 it is conserved to the same tolerance (the integrator's own error is below that)."""
    n = icub.n
    s0 = icub.standing_state().with_velocity(np.r_[np.zeros(6), rng.normal(size=n)])
    for D in (1.0, 0.0):
        pd = PDServo(np.zeros(n), np.full(n, D), np.full(n, 1e6))
        with make_plant("pybullet", icub, PlantOptions(dt=1e-4, gravity=0.0, ground=False)) as p:
            p.reset(s0)
            E0 = p.kinetic_energy()
            dissipated = 0.0
            for _ in range(1000):
                s = p.read_state()
                tau = pd.torques(s.q_j, np.zeros(n), s.q_j, s.dq_j)
                p.apply_torques(tau)
                p.step()
                s1 = p.read_state()
                dissipated += 0.5 * (s.dq_j @ (D * s.dq_j) + s1.dq_j @ (D * s1.dq_j)) * 1e-4
            E1 = p.kinetic_energy()
        scale = max(dissipated, 0.05 * E0)
        assert abs((E0 - E1) - dissipated) <= 0.02 * scale, (D, E0, E1, dissipated)
        if D > 0:
            assert dissipated > 0.2 * E0  # the damping did dissipate a sizeable share
