"""PyBulletPlant.read_state's C conversion (balancectl/sim/_state_kernel.c) against its Python reference
path, on random states of the iCub put into PyBullet, and its fallback on a non-finite state."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from balancectl.model.sampling import random_state
from balancectl.sim import pybullet_plant as world_module
from balancectl.sim.pybullet_plant import PyBulletPlant

FIELDS = ("p_base", "quat_world_base", "R_world_base", "v_base", "omega_base", "q_j", "dq_j")


def _raw(w):
    cid = w.p._client
    pos, orn = pybullet.getBasePositionAndOrientation(w.body, physicsClientId=cid)
    lin, ang = pybullet.getBaseVelocity(w.body, physicsClientId=cid)
    js = pybullet.getJointStates(w.body, w.joint_indices, physicsClientId=cid)
    return pos, orn, lin, ang, js


def test_kernel_is_built():
    assert world_module._state_kernel is not None


def test_c_state_equals_the_python_path(icub, rng):
    w = PyBulletPlant(icub)
    try:
        assert w._state_kernel is not None
        for _ in range(20):
            w.reset(random_state(icub, rng, velocity=2.0))
            c = w.read_state()
            py = w._get_state_python(*_raw(w))
            for name in FIELDS:
                a, b = getattr(c, name), getattr(py, name)
                assert a.shape == b.shape, name
                assert np.abs(a - b).max() <= 4e-16 * max(1.0, np.abs(b).max()), name
            assert np.allclose(c.R_world_base @ c.R_world_base.T, np.eye(3), atol=1e-14)
    finally:
        w.close()


def test_non_finite_input_falls_back_to_numpy(icub):
    """A NaN from PyBullet: the C path declines (False) and the numpy path propagates the NaN."""
    from balancectl.sim import _state_kernel

    w = PyBulletPlant(icub)
    try:
        pos, orn, lin, ang, js = _raw(w)
        buf = np.empty(25 + 2 * len(js))
        bad = (math.nan, *lin[1:])
        args = (pos, orn, bad, ang, js, w._R_B_inertial, w._p_B_inertial, buf)
        assert _state_kernel.state(*args) is False
        assert _state_kernel.state(pos, (0.0, 0.0, 0.0, 0.0), lin, ang, js, *args[5:]) is False
        assert _state_kernel.state(pos, orn, lin, ang, js, *args[5:]) is True
        s = w._get_state_python(pos, orn, bad, ang, js)
        assert np.isnan(s.v_base).any()
    finally:
        w.close()


def test_scan_equals_the_python_stop_checks(icub, rng, tmp_path):
    """_state_kernel.scan (the runner's stop checks) against Simulation._scan_python: finite
    states and commands, a NaN in the state, an infinite torque, no torque at all."""
    from pathlib import Path

    from balancectl.runner import Simulation
    from balancectl.scenario import load_scenario
    from balancectl.sim import _state_kernel

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "stand.yaml"
    sim = Simulation(load_scenario(scenario))
    try:
        for trial in range(12):
            s = random_state(icub, rng)
            tau = rng.normal(size=icub.n) * 50.0
            q_d = s.q_j + rng.normal(size=icub.n) * 0.1
            if trial == 1:
                s.v_base[1] = math.nan
            if trial == 2:
                tau[3] = math.inf
            t = None if trial == 3 else tau
            arrays = (s.p_base, s.v_base, s.omega_base, s.q_j, s.dq_j)
            c = _state_kernel.scan(arrays, t, sim.tau_max, s.q_j, q_d)
            py = sim._scan_python(s, t, q_d)
            assert c[0] is py[0], trial
            if py[0]:
                assert math.isclose(c[1], py[1], rel_tol=1e-15) and math.isclose(
                    c[2], py[2], rel_tol=1e-14
                ), (trial, c, py)
            else:
                assert math.isnan(c[1]) and math.isnan(c[2])
    finally:
        sim.close()


def test_check_stop_with_a_non_finite_value_follows_numpy(icub):
    """With stop.nonfinite off, a NaN in the state still lets the torque-ratio stop fire, as on the
    numpy path (the C scan returns NaN there and check_stop hands over to _scan_python)."""
    from pathlib import Path

    from balancectl.controllers.base import Command
    from balancectl.runner import Simulation
    from balancectl.scenario import load_scenario

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "stand.yaml"
    sim = Simulation(load_scenario(scenario, ["stop.nonfinite=false"]))
    try:
        s = icub.standing_state()
        s.v_base[0] = math.nan
        tau = np.full(icub.n, 1e6)
        stop = sim.check_stop(s, Command(tau=tau), s.q_j.copy())
        assert stop is not None and stop[0] == "diverged" and "torque limit" in stop[1], stop
    finally:
        sim.close()


def test_big_endian_arrays_are_refused():
    """Only float64 in this machine's byte order: a '>f8' array would be misread, so it raises."""
    from balancectl.sim import _state_kernel

    good = np.zeros(3)
    bad = np.zeros(3, dtype=">f8") if np.little_endian else np.zeros(3, dtype="<f8")
    with pytest.raises((TypeError, ValueError)):
        _state_kernel.scan((bad,), None, good, good, good)
    with pytest.raises((TypeError, ValueError)):
        _state_kernel.scan((good,), None, good, bad, good)
