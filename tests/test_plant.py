"""The plant interface (sim/plant.py): the registry, its errors, and the mock plant's physics
checked against definitions that do not share its code (ABA, Newton's law, momentum conservation)."""

from __future__ import annotations

import typing

import numpy as np
import pytest

from balancectl.model.sampling import random_state
from balancectl.model.state import RobotState
from balancectl.scenario import load_scenario, schema
from balancectl.sim import plant as plant_module
from balancectl.sim.agreement import forward_dynamics_error, round_trip_error
from balancectl.sim.mock_plant import MockPlant
from balancectl.sim.plant import (
    ENGINES,
    EngineNotInstalledError,
    PlantError,
    PlantOptions,
    UnknownEngineError,
    make_plant,
    plant_class,
)
from tests.test_runner import SCENARIOS


def test_schema_lists_the_registered_engines():
    """plant.engine accepts exactly the engines of the registry (the built-ins and any
    installed plug-in's), in its Literal and in the JSON schema."""
    assert {"pybullet", "mujoco", "mock"} <= set(ENGINES)
    assert set(typing.get_args(schema.PlantEngine)) == set(ENGINES)
    engine = schema.json_schema()["$defs"]["Plant"]["properties"]["engine"]
    assert engine["enum"] == list(ENGINES)


def test_unknown_engine_lists_the_available_ones():
    with pytest.raises(UnknownEngineError) as err:
        plant_class("gazebo")
    assert "unknown engine 'gazebo'. Available engines: [" in str(err.value)
    assert "'pybullet'" in str(err.value) and "'mock'" in str(err.value)


def test_uninstalled_engine_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(ENGINES, "nope", "balancectl_no_such_module:Plant")
    monkeypatch.setitem(plant_module.INSTALL_HINTS, "nope", "pip install nope")
    with pytest.raises(EngineNotInstalledError) as err:
        plant_class("nope")
    assert "engine 'nope' is not installed" in str(err.value)
    assert "install it with: pip install nope" in str(err.value)


def test_every_plant_implements_the_interface(icub):
    """Each registered engine builds, resets and reads back a state exactly, by names."""
    for engine in ENGINES:
        with make_plant(engine, icub, PlantOptions(ground=False)) as p:
            assert p.engine == engine
            s = icub.standing_state()
            p.reset(s)
            assert round_trip_error(p, s) < 1e-12
            assert "root_link" in p.link_names and "l_foot" in p.link_names
            pos, R = p.link_pose("root_link")
            np.testing.assert_allclose(pos, s.p_base, atol=1e-12)
            np.testing.assert_allclose(R, s.R_world_base, atol=1e-12)


def test_mock_step_is_pinocchio_forward_dynamics(icub, rng):
    """No weld, no ground: one mock step's velocity change over dt is ABA's acceleration (the mock
    solves M a = tau - h itself, ABA is Pinocchio's recursive algorithm: two computations)."""
    p = MockPlant(icub, PlantOptions(ground=False))
    for _ in range(5):
        s = random_state(icub, rng, velocity=0.5)
        joint_err, _ = forward_dynamics_error(p, s, rng.uniform(-5, 5, icub.n))
        assert joint_err < 1e-9, joint_err
        # the base's finite difference equals the mixed acceleration only from rest (first order)
        _, full_err = forward_dynamics_error(
            p, s.with_velocity(np.zeros(6 + icub.n)), rng.uniform(-5, 5, icub.n)
        )
        assert full_err < 1e-5, full_err  # as PyBullet's check: R(t + dt) v_B is first order


def test_mock_push_obeys_newton_euler(icub, rng):
    """A push at a point of the chest, no weld, no gravity: over the step, the centroidal momentum
    changes by the push alone, dh_G/dt = [f; (p - c) x f] with p the point in the world (Pinocchio's
    computeCentroidalMomentumTimeVariation and frame placement: definitions the mock does not use),
    and the push lasts one step (the next step conserves the momentum)."""
    import pinocchio as pin

    s = random_state(icub, rng, velocity=0.3)
    force, point = np.array([50.0, -20.0, 10.0]), np.array([0.05, 0.0, 0.1])
    p = MockPlant(icub, PlantOptions(ground=False, gravity=0.0))
    p.reset(s)
    p.apply_torques(rng.uniform(-2, 2, icub.n))  # internal torques change no momentum
    q0, v0 = p._q.copy(), p._v.copy()
    p.apply_wrench("chest", force, point)
    p.step()
    model, data = icub.model.model, icub.model.model.createData()
    dh = pin.computeCentroidalMomentumTimeVariation(model, data, q0, v0, (p._v - v0) / p.dt)
    c = data.com[0].copy()
    pin.framesForwardKinematics(model, data, q0)
    T = data.oMf[model.getFrameId("chest")]
    at = T.translation + T.rotation @ point
    mg = icub.model.mass * 9.81
    assert np.abs(dh.linear - force).max() < 1e-9 * mg
    assert np.abs(dh.angular - np.cross(at - c, force)).max() < 1e-9 * mg
    q1, v1 = p._q.copy(), p._v.copy()
    p.step()  # no push now
    dh1 = pin.computeCentroidalMomentumTimeVariation(model, data, q1, v1, (p._v - v1) / p.dt)
    assert np.abs(dh1.vector).max() < 1e-9 * mg


def test_mock_welded_foot_holds_and_its_wrench_obeys_newton(icub):
    """Left foot welded, zero torques, 0.3 s: the sole stays put (< 1 mm, < 1e-2 rad) while the
    robot sags about it, and each step the weld's wrench is what changes the centroidal momentum:
    dh_G/dt = A_G a + dA_G v (Pinocchio's computeCentroidalMomentumTimeVariation, an independent
    definition) equals [m g + f; m_sole + (p_sole - c) x f]."""
    import pinocchio as pin

    p = MockPlant(icub)
    s0 = icub.standing_state(support="left")
    p.reset(s0)
    p.weld_foot("left")
    c0 = p.foot_contact("left")
    model = icub.model.model
    data = model.createData()
    mass = icub.model.mass
    worst = 0.0
    for _ in range(300):
        q0, v0 = p._q.copy(), p._v.copy()
        p_sole = p.foot_contact("left").p_sole
        p.apply_torques(np.zeros(icub.n))
        p.step()
        a = (p._v - v0) / p.dt  # semi-implicit Euler: exactly the step's acceleration
        dh = pin.computeCentroidalMomentumTimeVariation(model, data, q0, v0, a)
        c = data.com[0]
        w = p.foot_contact("left").wrench
        expected_lin = mass * model.gravity.linear + w[:3]
        expected_ang = w[3:] + np.cross(p_sole - c, w[:3])
        err = max(np.abs(dh.linear - expected_lin).max(), np.abs(dh.angular - expected_ang).max())
        worst = max(worst, float(err / (mass * 9.81)))
    c1 = p.foot_contact("left")
    # the bound of the PyBullet weld's test (tests/test_pybullet_plant.py), while the robot collapses
    assert np.abs(c1.p_sole - c0.p_sole).max() < 1e-3
    assert np.abs(c1.R_sole - c0.R_sole).max() < 1e-2
    assert p.read_state().p_base[2] < s0.p_base[2] - 0.01  # it does sag about the weld
    assert worst < 1e-9, worst


def test_mock_free_flight_conserves_momentum(icub, rng):
    """No gravity, no welds, zero torque, 0.5 s: the centroidal momentum drifts less than 1% of it."""
    s0 = random_state(icub, rng, velocity=0.5)
    p = MockPlant(icub, PlantOptions(ground=False, gravity=0.0))
    p.reset(s0)
    H0 = icub.model.compute(s0).H
    drift = 0.0
    for _ in range(500):
        p.apply_torques(np.zeros(icub.n))
        p.step()
        drift = max(drift, float(np.abs(icub.model.compute(p.read_state()).H - H0).max()))
    assert np.abs(H0).max() > 1.0
    assert drift < 1e-2 * np.abs(H0).max()


def test_mock_welds_the_feet_resting_on_the_ground(icub):
    """refresh_contacts welds each foot that rests flat on z = 0, and only those; a robot with no
    foot on the ground is refused (it would fall through the mock's missing floor)."""
    p = MockPlant(icub)
    p.reset(icub.standing_state())
    p.refresh_contacts()
    assert p.ground_contact_links() == {"l_foot", "r_foot"}
    lifted = icub.standing_state()
    lifted = RobotState(
        lifted.p_base + np.array([0.0, 0.0, 0.01]),  # 1 cm up: no foot on the ground
        lifted.quat_world_base,
        lifted.q_j,
        lifted.v_base,
        lifted.omega_base,
        lifted.dq_j,
    )
    p2 = MockPlant(icub)
    p2.reset(lifted)
    with pytest.raises(PlantError, match="no foot rests flat on z = 0"):
        p2.refresh_contacts()
    p2.weld_foot("left")  # a weld is support enough, and the other foot stays free
    p2.refresh_contacts()
    assert p2.ground_contact_links() == {"l_foot"}
    assert not p2.foot_contact("right").in_contact


def test_controller_runs_on_the_mock_plant(tmp_path):
    """The Nava one-foot scenario (welded foot) on plant.engine=mock, 1 s: the run completes and
    the momentum controller tracks its momentum reference (no engine involved)."""
    from balancectl.runner import run

    loaded = load_scenario(SCENARIOS / "nava_one_foot.yaml", ["duration=1.0", "plant.engine=mock"])
    result = run(loaded, tmp_path / "mock")
    assert result.status == "completed", result.reason
    assert result.metrics["momentum_error_rms"] < 0.05
    from balancectl.log import RunLog

    with RunLog(result.path) as log:
        assert log.attrs["plant_engine"] == "mock"
        assert "controller=" in log.attrs["kernel_path"]


def test_a_failing_set_up_closes_its_plant(monkeypatch):
    """An error after the plant is built (here: the weld) closes the plant before it propagates:
    no engine client outlives a run that never started; an error before (a bad controller
    setting) never builds one."""
    from balancectl.runner import Simulation
    from balancectl.sim.pybullet_plant import PyBulletPlant

    closed, built = [], []
    original_close, original_init = PyBulletPlant.close, PyBulletPlant.__init__

    def init(self, *args, **kw):
        built.append(self)
        original_init(self, *args, **kw)

    def close(self):
        closed.append(self)
        original_close(self)

    def weld(self, side):
        raise RuntimeError("weld refused")

    monkeypatch.setattr(PyBulletPlant, "__init__", init)
    monkeypatch.setattr(PyBulletPlant, "close", close)
    monkeypatch.setattr(PyBulletPlant, "weld_foot", weld)
    with pytest.raises(RuntimeError, match="weld refused"):
        Simulation(load_scenario(SCENARIOS / "nava_one_foot.yaml", ["duration=0.1"]))
    assert len(built) == 1 and closed == built
    with pytest.raises(Exception, match="kernel"):
        Simulation(
            load_scenario(
                SCENARIOS / "nava_one_foot.yaml", ["duration=0.1", "controller.kernel=fortran"]
            )
        )
    assert len(built) == 1  # refused before any plant was built
