"""Reference trajectories of a scenario's ``references`` block: CoM, base orientation, swing foot.

Each is a function of time returning position, velocity and acceleration, anchored at the value the
robot has at the first control tick (so a "constant" reference holds the initial value, and a
sinusoid oscillates about it, as in Nava et al. 2016, Sec. III-B: "a sinusoidal reference along the
y coordinate with amplitude 0.05 m and frequency 0.3 Hz").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from balancectl.controllers.references_settings import ReferencesSettings, Sinusoid, SwingLift
from balancectl.model.rotations import exp_so3, exp_so3_floats, matmul3_floats

_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Sample:
    p: np.ndarray  # position [m] (or rotation vector offset [rad])
    v: np.ndarray  # [m/s] ([rad/s])
    a: np.ndarray  # [m/s^2] ([rad/s^2])


def settings_of(spec: ReferencesSettings | Mapping[str, Any] | None) -> ReferencesSettings:
    """``spec`` as the validated references model (a mapping is validated, None: every reference
    constant)."""
    if isinstance(spec, ReferencesSettings):
        return spec
    return ReferencesSettings.model_validate(dict(spec or {}))


def smoothstep(t: float, T: float) -> tuple[float, float, float]:
    """Quintic smoothstep 10s^3 - 15s^4 + 6s^5 of s = t/T and its first two time derivatives:
    0 -> 1 over [0, T] with zero velocity and acceleration at both ends (T = 0: a step at 0)."""
    if T <= 0.0 or t >= T:
        return 1.0, 0.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    s = t / T
    return (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        (30 * s**2 - 60 * s**3 + 30 * s**4) / T,
        (60 * s - 180 * s**2 + 120 * s**3) / T**2,
    )


def exponential_ramp(t: float, T: float) -> tuple[float, float, float]:
    """1 - exp(-t/T) and its first two time derivatives (0 before t = 0; T = 0: a step at 0): the
    amplitude ramp of the authors' custom MATLAB simulator (mex-wholebodymodel 8ba926e,
    matlab-src/torqueBalancing_matlab/StackOfTask_balancing/generTraj_SoT.m, T = 0.25 s). Their
    code leaves the ramp's derivatives out of the velocity and acceleration references; these
    are included here, so the three are consistent."""
    if T <= 0.0:
        return 1.0, 0.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    x = math.exp(-t / T)
    return 1.0 - x, x / T, -x / (T * T)


RAMP_SHAPES = {"smoothstep": smoothstep, "exponential": exponential_ramp}


class Trajectory3:
    """Constant or sinusoidal offset along one axis, added to an anchor set at reset."""

    def __init__(self, spec: Any = None) -> None:
        """``spec``: a references model with a ``sinusoid()`` (ComSinusoid, OrientationSinusoid,
        SwingSinusoid), or anything else for a constant (ConstantReference, SwingLift, None)."""
        sinusoid = spec.sinusoid() if hasattr(spec, "sinusoid") else None
        self.kind = "sinusoid" if sinusoid is not None else "constant"
        if sinusoid is None:
            sinusoid = Sinusoid("x", 0.0, 0.0)
        self.axis = _AXIS[sinusoid.axis] if self.kind == "sinusoid" else 0
        self.amplitude = float(sinusoid.amplitude)
        self.frequency = float(sinusoid.frequency)
        self.phase = float(sinusoid.phase)
        self.ramp = float(sinusoid.ramp)
        self._ramp_fn = RAMP_SHAPES[sinusoid.ramp_shape]
        self.anchor = np.zeros(3)
        self.t0 = 0.0

    def reset(self, t0: float, anchor: np.ndarray) -> None:
        self.t0 = t0
        self.anchor = np.asarray(anchor, dtype=float).copy()

    def _axis_offset(self, t: float) -> tuple[float, float, float]:
        """(position, velocity, acceleration) of the offset along the axis, on Python floats."""
        if self.kind != "sinusoid":
            return 0.0, 0.0, 0.0
        w = 2.0 * math.pi * self.frequency
        ph = w * (t - self.t0) + self.phase
        # sin(ph) - sin(phase): the reference starts at the anchor whatever the phase
        sin_ph = math.sin(ph)
        y, dy, ddy = sin_ph - math.sin(self.phase), w * math.cos(ph), -w * w * sin_ph
        f, df, ddf = self._ramp_fn(t - self.t0, self.ramp)
        A = self.amplitude
        return A * f * y, A * (df * y + f * dy), A * (ddf * y + 2.0 * df * dy + f * ddy)

    def offset(self, t: float) -> Sample:
        p, v, a = np.zeros(3), np.zeros(3), np.zeros(3)
        p[self.axis], v[self.axis], a[self.axis] = self._axis_offset(t)
        return Sample(p, v, a)

    def __call__(self, t: float) -> Sample:
        # offset() plus the anchor, without its three temporaries (this runs every control tick)
        x, dx, ddx = self._axis_offset(t)
        p = self.anchor.copy()
        p[self.axis] += x
        v, a = np.zeros(3), np.zeros(3)
        v[self.axis], a[self.axis] = dx, ddx
        return Sample(p, v, a)

    def floats(self, t: float) -> tuple[list[float], list[float]]:
        """(p, v) of :meth:`__call__` as lists of Python floats (the same numbers)."""
        x, dx, _ = self._axis_offset(t)
        p = self.anchor.tolist()
        p[self.axis] += x
        v = [0.0, 0.0, 0.0]
        v[self.axis] = dx
        return p, v


class OrientationTrajectory:
    """Base orientation reference R_des(t) = exp(S(offset(t))) R_0, angular velocity in the world."""

    def __init__(self, spec: Any) -> None:
        self.offset = Trajectory3(spec)
        self.R0 = np.eye(3)
        self._R0_floats = tuple(self.R0.ravel().tolist())

    def reset(self, t0: float, R0: np.ndarray) -> None:
        self.offset.reset(t0, np.zeros(3))
        self.R0 = np.asarray(R0, dtype=float).copy()
        self._R0_floats = tuple(self.R0.ravel().tolist())

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(R_des, omega_des, omega_dot_des): a rotation about a fixed world axis."""
        o = self.offset.offset(t)
        return exp_so3(o.p) @ self.R0, o.v, o.a

    def floats(self, t: float) -> tuple[tuple[float, ...], list[float]]:
        """(R_des row-major (9,), omega_des (3,)) of :meth:`__call__` on Python floats (the same
        rotation to rounding)."""
        w, dw = self.offset.floats(t)  # the offset's anchor is 0
        return matmul3_floats(exp_so3_floats(*w), self._R0_floats), dw


class References:
    """All references of a scenario; :meth:`reset` anchors them at the initial state."""

    def __init__(self, spec: ReferencesSettings | Mapping[str, Any] | None) -> None:
        """``spec``: the scenario's ``references`` (a mapping is validated by its model)."""
        settings = settings_of(spec)
        self.com = Trajectory3(settings.com)
        self.base_orientation = OrientationTrajectory(settings.base_orientation)
        swing = settings.swing_foot
        self.swing_kind = None if swing is None else swing.type
        lift = swing if isinstance(swing, SwingLift) else None
        self.swing_lift = (0.0, 1.0) if lift is None else (lift.height, lift.duration)
        self.swing = Trajectory3(swing)

    def reset(
        self, t0: float, p_com: np.ndarray, R_base: np.ndarray, p_swing: np.ndarray | None = None
    ) -> None:
        self.com.reset(t0, p_com)
        self.base_orientation.reset(t0, R_base)
        self.swing.reset(t0, p_swing if p_swing is not None else np.zeros(3))
        self._t0 = t0

    def swing_foot(self, t: float) -> Sample:
        """Swing-sole position reference (lift: a smooth raise by ``height`` over ``duration``)."""
        if self.swing_kind == "lift":
            h, T = self.swing_lift
            f, df, ddf = smoothstep(t - self._t0, T)
            e3 = np.array([0.0, 0.0, 1.0])
            return Sample(self.swing.anchor + h * f * e3, h * df * e3, h * ddf * e3)
        return self.swing(t)
