"""The settings model of a scenario's ``references`` block (balancectl/controllers/references.py:
CoM, base orientation, swing foot), beside the controllers' own settings models; the scenario
schema (balancectl/scenario/schema.py) re-exports it. Each sinusoid says what its fields mean as
one :class:`Sinusoid` (SI amplitude, phase, ramp), so that the reference reads typed values and
no default is repeated outside these fields."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, NamedTuple

from pydantic import Field

from balancectl.fields import Number, SettingsModel

_Model = SettingsModel


class Sinusoid(NamedTuple):
    """amplitude sin(2 pi frequency t + phase) along ``axis``, amplitude ramped in over ``ramp``."""

    axis: str
    amplitude: float  # [m] or [rad]
    frequency: float  # [Hz]
    phase: float = 0.0  # [rad]
    ramp: float = 0.0  # [s]
    ramp_shape: str = "smoothstep"


Axis = Literal["x", "y", "z"]


class ConstantReference(_Model):
    """Hold the initial value."""

    type: Literal["constant"] = Field(default="constant", description="Hold the initial value.")


def _ramp_field() -> Any:
    """The ``ramp`` option of the sinusoidal references (see controllers/references.py)."""
    return Field(
        default=0.0,
        ge=0,
        description="Amplitude ramp-in time [s]: the amplitude grows by a quintic smoothstep, so the "
        "reference starts at rest (0 = none: the sinusoid starts at full speed).",
    )


class ComSinusoid(_Model):
    """CoM reference: initial position + amplitude * sin(2 pi frequency t + phase) on one axis."""

    type: Literal["sinusoid"] = Field(description="Sinusoid about the initial value.")
    axis: Axis = Field(description="World axis.")
    amplitude: Number = Field(description="Amplitude [m].")
    frequency: Number = Field(gt=0, description="Frequency [Hz].")
    phase: Number = Field(default=0.0, description="Phase [rad].")
    ramp: Number = _ramp_field()
    ramp_shape: Literal["smoothstep", "exponential"] = Field(
        default="smoothstep",
        description="'smoothstep': quintic over [0, ramp]; 'exponential': 1 - exp(-t/ramp), the "
        "authors' MATLAB ramp (ramp = their time constant, 0.25 s).",
    )

    def sinusoid(self) -> Sinusoid:
        return Sinusoid(
            self.axis, self.amplitude, self.frequency, self.phase, self.ramp, self.ramp_shape
        )


class OrientationSinusoid(_Model):
    """Base orientation reference: a sinusoidal rotation about one world axis."""

    type: Literal["sinusoid"] = Field(description="Sinusoid about the initial orientation.")
    axis: Axis = Field(description="World axis of rotation.")
    amplitude_deg: Number = Field(description="Amplitude [deg].")
    frequency: Number = Field(gt=0, description="Frequency [Hz].")
    ramp: Number = _ramp_field()

    def sinusoid(self) -> Sinusoid:
        """In radians, with no phase (the reference starts at the initial orientation)."""
        return Sinusoid(self.axis, _radians(self.amplitude_deg), self.frequency, 0.0, self.ramp)


class SwingSinusoid(_Model):
    """Swing foot reference: a sinusoid about its initial position on one axis."""

    type: Literal["sinusoid"] = Field(description="Sinusoid about the initial position.")
    axis: Axis = Field(description="World axis.")
    amplitude: Number = Field(description="Amplitude [m].")
    frequency: Number = Field(gt=0, description="Frequency [Hz].")

    def sinusoid(self) -> Sinusoid:
        return Sinusoid(self.axis, self.amplitude, self.frequency)


class SwingLift(_Model):
    """Swing foot reference: rise by ``height`` over ``duration`` and stay there."""

    type: Literal["lift"] = Field(description="Lift the swing foot.")
    height: Number = Field(gt=0, description="Lift height [m].")
    duration: Number = Field(gt=0, description="Lift duration [s].")


ComReference = Annotated[ConstantReference | ComSinusoid, Field(discriminator="type")]
OrientationReference = Annotated[
    ConstantReference | OrientationSinusoid,
    Field(discriminator="type"),
]
SwingReference = Annotated[
    ConstantReference | SwingSinusoid | SwingLift,
    Field(discriminator="type"),
]


class ReferencesSettings(_Model):
    """Desired trajectories."""

    com: ComReference = Field(default_factory=ConstantReference, description="CoM reference.")
    base_orientation: OrientationReference = Field(
        default_factory=ConstantReference, description="Base orientation reference."
    )
    swing_foot: SwingReference | None = Field(
        default=None, description="Swing foot reference (one-foot stance); null = none."
    )


def _radians(deg: float) -> float:
    """deg in radians, as numpy's radians computes it (deg * (pi / 180))."""
    return float(deg * (math.pi / 180.0))
