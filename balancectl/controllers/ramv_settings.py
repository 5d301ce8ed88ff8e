"""The settings model of controller.type ramv (balancectl/controllers/ramv.py: Kanamiya 2018),
with its gains, the joint servo (balancectl/sim/actuator.py) and the reference's anti-windup."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from balancectl.fields import (
    Boolean,
    Gain3,
    Gain6,
    GainN,
    Number,
    Positive,
    SettingsModel,
    gain_field,
)


class RamvGainSettings(SettingsModel):
    """Gains of the RAMV controller."""

    k_pc: Gain3 | None = gain_field("CoM position gain [1/s].")
    k_ob: Gain3 | None = gain_field("Base orientation gain [1/s].")
    k_rav: Gain3 | None = gain_field("Reaction angular velocity gain [1/s].")
    k_of: Gain3 | None = gain_field("Foot orientation gain [1/s].")
    k_sw: Gain6 | None = gain_field("Swing foot gain [1/s] (linear, angular).")
    k_limits: Positive | None = Field(
        default=None, description="Joint limit avoidance gain [1/s]. null = robot default."
    )


class ServoSettings(SettingsModel):
    """The joint actuator that tracks the RAM/V joint reference (balancectl/sim/actuator.py).

    ``pd`` (default): a torque-level PD servo computed in the loop, tau = sat(K (q_ref - q) +
    D (dq_ref - dq) [+ g_j(q)]), through the plant's torque input; iCub's default K and D are the
    position-control gains of its simulation model (robotology/icub-models
    iCub/conf/gazebo_icub_{left,right}_leg.ini, gazebo_icub_torso.ini,
    gazebo_icub_left_arm_no_hand.ini, [POSITION_CONTROL]: legs 1000 N m/rad, torso and arms
    100 N m/rad, 10 N m s/rad). ``rigid_engine``: the engine's own position servo (PyBullet
    POSITION_CONTROL, a velocity constraint: rigid up to the torque limit, whatever kp)."""

    type: Literal["pd", "rigid_engine"] = Field(
        default="pd",
        description="'pd': torque-level PD servo in the loop; 'rigid_engine': PyBullet POSITION_CONTROL.",
    )
    stiffness: GainN | None = gain_field("PD stiffness K [N m/rad] (type pd).")
    damping: GainN | None = gain_field("PD damping D [N m s/rad] (type pd).")
    gravity_feedforward: Boolean = Field(
        default=False,
        description="Add the model's joint gravity torques g_j(q) to the PD (type pd).",
    )
    kp: Number = Field(
        default=0.5,
        gt=0,
        description="PyBullet positionGain [-] (type rigid_engine; it does not set a stiffness).",
    )
    kd: Number = Field(
        default=1.0, ge=0, description="PyBullet velocityGain [-] (type rigid_engine)."
    )


class AntiWindupSettings(SettingsModel):
    """Bounds on the integrated joint reference q_ref(k+1) = q_ref(k) + theta_dot dt."""

    enabled: Boolean = Field(default=True, description="Clamp q_ref (false: the raw integral).")
    limit_margin_deg: Number = Field(
        default=1.0, ge=0, description="q_ref stays this far inside the URDF joint range [deg]."
    )
    max_tracking_error_deg: Number = Field(
        default=10.0, gt=0, description="|q_ref - q| is kept at most this per joint [deg]."
    )


class RamvSettings(SettingsModel):
    """Relative angular momentum/velocity (RAMV) balance control by joint velocities."""

    type: Literal["ramv"] = Field(description="RAMV controller.")
    rav: Literal[
        "zero_angular_momentum",
        "reaction_null_space",
        "roll_noncollocated",
        "roll_collocated",
        "roll_collocated_switched",
        "off",
    ] = Field(default="reaction_null_space", description="Reaction angular velocity (RAV) mode.")
    gains: RamvGainSettings = Field(default_factory=RamvGainSettings, description="Gains.")
    damping: Number = Field(
        default=1e-4, gt=0, description="Damping of the pseudo-inverses [-] (keeps them bounded)."
    )
    rav_joints: Literal["torso_and_arms", "arms"] = Field(
        default="torso_and_arms",
        description=(
            "Joints left to the RAV level theta_dot^am of eq. (15): 'torso_and_arms' (J_bar_omega as "
            "written, on iCub the torso too) or 'arms' (the torso held with the base, Sec. 5's "
            "'coupling only via motion in the arms')."
        ),
    )
    foot_yaw: Boolean = Field(
        default=False,
        description=(
            "Eq. (22) with the yaw of the stance sole(s) too (e_oF_z = its yaw at the start minus "
            "now); false: e_oF is the sole tilt only (the paper is silent on yaw)."
        ),
    )
    servo: ServoSettings = Field(default_factory=ServoSettings, description="Joint servo.")
    kernel: Literal["fast", "reference"] = Field(
        default="fast",
        description=(
            "The per-tick code path: 'fast' (one Pinocchio pass and closed forms, wherever no "
            "mobility task is involved) or 'reference' (the maps and eq. (15) as written, which "
            "'fast' is tested against; the same law to rounding)."
        ),
    )
    anti_windup: AntiWindupSettings = Field(
        default_factory=AntiWindupSettings, description="Bounds on the integrated joint reference."
    )
