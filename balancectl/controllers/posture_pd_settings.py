"""The settings model of controller.type posture_pd (balancectl/controllers/posture_pd.py)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from balancectl.fields import GainN, SettingsModel, gain_field


class PosturePDGainSettings(SettingsModel):
    """Joint-space PD gains (scalar, one per joint, or joint name -> gain)."""

    kp: GainN | None = gain_field("Proportional gain [N m/rad].")
    kd: GainN | None = gain_field("Derivative gain [N m s/rad].")


class PosturePDSettings(SettingsModel):
    """Joint PD towards the home posture plus gravity compensation."""

    type: Literal["posture_pd"] = Field(description="Posture PD controller.")
    gains: PosturePDGainSettings = Field(
        default_factory=PosturePDGainSettings, description="PD gains."
    )
