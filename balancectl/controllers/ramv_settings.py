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
from balancectl.signals import (
    FOOT,
    TWIST_ELEMENTS,
    XYZ,
    ControllerSettings,
    Overlay,
    Plot,
    Signal,
    named,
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


class RamvSettings(ControllerSettings):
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


# What the controller logs under /controller (balancectl/controllers/ramv.py, step), the
# figure that draws it (balancectl/analysis/plots/ramv.py) and the overlay of compare.
_RAD_S = "rad/s"
RamvSettings.signals = (
    Signal(
        "V_M", "m/s; rad/s", "measured CRB twist [v_C; omega_B], eq. (11)", (6,), TWIST_ELEMENTS
    ),
    Signal(
        "V_M_ref",
        "m/s; rad/s",
        "CRB twist reference [v_C^ref; omega_B^ref], eqs. (11)-(12)",
        (6,),
        TWIST_ELEMENTS,
    ),
    Signal(
        "omega_C",
        _RAD_S,
        "measured CRB angular velocity omega_C",
        (3,),
        aliases=("omega_sys", "system_angular_velocity", "omega_system"),
    ),
    Signal(
        "omega_B",
        _RAD_S,
        "base angular velocity omega_B",
        (3,),
        aliases=("omega_base", "base_angular_velocity"),
    ),
    Signal(
        "delta_omega",
        _RAD_S,
        "Delta omega = omega_C - omega_B, Sec. 6",
        (3,),
        aliases=("domega", "d_omega", "rav", "relative_angular_velocity"),
    ),
    Signal(
        "delta_omega_ref",
        _RAD_S,
        "the RAV input Delta omega^ref, eqs. (19)-(21)",
        (3,),
        aliases=(
            "delta_omega_des",
            "delta_omega_desired",
            "delta_omega_d",
            "domega_ref",
            "rav_ref",
            "rav_desired",
        ),
    ),
    Signal(
        "l_crb",
        "kg m^2/s",
        "I_C omega_B, the CRB part of the angular momentum, eq. (2)",
        (3,),
        aliases=("crb_angular_momentum", "angular_momentum_crb", "L_C_crb"),
    ),
    Signal(
        "l_coupling",
        "kg m^2/s",
        "H_C theta_dot, the coupling angular momentum, eq. (2)",
        (3,),
        aliases=(
            "L_coupl",
            "coupling_angular_momentum",
            "angular_momentum_coupling",
            "L_C_coupling",
        ),
    ),
    Signal("theta_dot_c", _RAD_S, "theta_dot^c = -J_c^+ C_c^T V_M^ref, eq. (15)", ("n",)),
    Signal("theta_dot_m", _RAD_S, "theta_dot^m, the CRB-motion term of eq. (15)", ("n",)),
    Signal("theta_dot_am", _RAD_S, "theta_dot^am, the RAV term of eq. (15)", ("n",)),
    Signal("theta_dot_n", _RAD_S, "theta_dot^n, the null-space term of eq. (15)", ("n",)),
    Signal("theta_dot", _RAD_S, "joint rates commanded, eq. (15)", ("n",)),
    Signal(
        "q_ref",
        "rad",
        "joint position reference of the servo (after the anti-windup clamp)",
        ("n",),
    ),
    Signal(
        "dq_ref",
        _RAD_S,
        "servo velocity reference: eq. (15)'s rates, 0 where q_ref is at its range",
        ("n",),
    ),
    Signal(
        "q_ref_clamped",
        "-",
        "per joint: 1 where the anti-windup clamp held q_ref this tick",
        ("n",),
    ),
    Signal("e_pC", "m", "e_pC = r_C^des - r_C, eq. (12)", (3,)),
    Signal("e_oB", "rad", "e_oB = log(R_B^des R_B^T), eq. (12)", (3,)),
    Signal(
        "e_oF",
        "rad",
        "tilt of the mean stance sole (eq. 22's e_oF)",
        (3,),
    ),
    Signal(f"e_oF_{FOOT}", "rad", f"tilt of the sole {FOOT}", (3,)),
    Signal(
        "E_SW",
        "m; rad",
        "swing-foot error [p^des - p; log(R^des R^T)]",
        (6,),
        named(tuple(f"p_{a}" for a in XYZ), "m") + named(tuple(f"o_{a}" for a in XYZ), "rad"),
    ),
    Signal("V_SW_ref", "m/s; rad/s", "swing-foot twist reference V_SW^ref", (6,), TWIST_ELEMENTS),
    Signal("omega_tilde", _RAD_S, "omega~ = J_omega (theta_dot^c + theta_dot^m), eq. (15)", (3,)),
    Signal("contact_residual", "m/s, rad/s", "max |C_c^T V_M^ref + J_c theta_dot|", ()),
    Signal("Jc_filtered", "-", "the filter of J_c^+ acted (a near-singular stance)", ()),
)
RamvSettings.plots = (
    Plot(
        "ramv",
        "balancectl.analysis.plots.ramv:ramv_figure",
        ("omega_C", "omega_B", "delta_omega", "delta_omega_ref", "l_crb", "l_coupling"),
    ),
)
RamvSettings.overlays = (
    Overlay(
        "compare_ramv",
        "delta_omega",
        "delta_omega_ref",
        "Δω",
        _RAD_S,
        "RAM/V relative angular velocity (reference dashed)",
        "Δω^ref",
    ),
)
