"""Reference trajectories: values, derivatives (against finite differences) and the ramp-in."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.controllers.references import References, smoothstep


def _refs(**com):
    r = References(
        {"com": {"type": "sinusoid", "axis": "y", "amplitude": 0.05, "frequency": 0.3, **com}}
    )
    r.reset(1.0, np.array([0.1, 0.2, 0.5]), np.eye(3))
    return r


@pytest.mark.parametrize("ramp", [0.0, 3.0])
def test_sinusoid_velocity_and_acceleration_are_the_derivatives(ramp):
    """v and a of the CoM sinusoid (with or without ramp-in) equal central differences of p and v."""
    r = _refs(ramp=ramp)
    h = 1e-5
    for t in np.linspace(1.0 + 2 * h, 8.0, 40):
        s, sp, sm = r.com(t), r.com(t + h), r.com(t - h)
        assert np.abs((sp.p - sm.p) / (2 * h) - s.v).max() < 1e-7
        assert np.abs((sp.v - sm.v) / (2 * h) - s.a).max() < 1e-5


def test_sinusoid_starts_at_the_anchor_and_moves_along_its_axis():
    """At reset the reference is the anchor; it moves along y with amplitude 0.05 m."""
    r = _refs()
    assert np.allclose(r.com(1.0).p, [0.1, 0.2, 0.5])
    ys = [r.com(t).p[1] - 0.2 for t in np.linspace(1.0, 5.0, 400)]
    assert max(ys) == pytest.approx(0.05, abs=1e-4) and min(ys) == pytest.approx(-0.05, abs=1e-4)
    assert np.allclose([r.com(t).p[0] for t in (2.0, 3.0)], 0.1)


def test_ramp_starts_the_sinusoid_at_rest():
    """With a ramp the reference starts with zero velocity and acceleration; without, at A*omega."""
    assert np.abs(_refs(ramp=3.0).com(1.0).v).max() == 0.0
    assert _refs().com(1.0).v[1] == pytest.approx(0.05 * 2 * np.pi * 0.3)
    f, df, ddf = smoothstep(1.5, 3.0)
    assert f == pytest.approx(0.5) and df > 0
    assert smoothstep(3.0, 3.0) == (1.0, 0.0, 0.0)


def test_exponential_ramp_is_the_authors_and_consistent():
    """ramp_shape: exponential is 1 - exp(-t/T) (the authors' generTraj_SoT.m, T = 0.25 s), and the
    reference's velocity and acceleration are the time derivatives of its position (central
    differences), the ramp's own derivatives included."""
    from balancectl.controllers.references import Trajectory3, exponential_ramp

    assert exponential_ramp(-1.0, 0.25) == (0.0, 0.0, 0.0)
    assert exponential_ramp(0.5, 0.0) == (1.0, 0.0, 0.0)
    f, _, _ = exponential_ramp(0.25, 0.25)
    assert abs(f - (1.0 - np.exp(-1.0))) < 1e-15
    spec = {"type": "sinusoid", "axis": "y", "amplitude": 0.05, "frequency": 0.3}
    traj = Trajectory3({**spec, "ramp": 0.25, "ramp_shape": "exponential"})
    traj.reset(0.0, np.zeros(3))
    h = 1e-5
    for t in (0.05, 0.3, 1.0, 4.0):
        s = traj(t)
        v_fd = (traj(t + h).p - traj(t - h).p) / (2 * h)
        a_fd = (traj(t + h).v - traj(t - h).v) / (2 * h)
        assert np.allclose(s.v, v_fd, atol=1e-8) and np.allclose(s.a, a_fd, atol=1e-6)
    far = traj(30.0).p[1]  # the ramp has died out: the plain sinusoid
    assert abs(far - 0.05 * np.sin(2 * np.pi * 0.3 * 30.0)) < 1e-12
