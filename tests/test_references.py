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
