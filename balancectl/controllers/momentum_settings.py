"""The settings model of controller.type momentum (balancectl/controllers/momentum.py: Nava et al.
2016), with its gains, the QP's contact constraints and the authors' postural regularisation."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from balancectl.fields import Boolean, Gain3, Gain3OrZero, GainN, Number, SettingsModel, gain_field
from balancectl.signals import (
    LIN_ANG,
    MOMENTUM_ELEMENTS,
    ControllerSettings,
    Signal,
    named,
)


class MomentumGainSettings(SettingsModel):
    """Gains of the momentum-based controller (Nava et al. 2016)."""

    kp_com: Gain3 | None = gain_field("CoM position gain [1/s^2].")
    kd_com: Gain3 | None = gain_field("CoM velocity gain [1/s].")
    ki_com: Gain3 | None = gain_field("CoM integral gain [1/s^3].")
    kp_ang: Gain3 | None = gain_field("Angular momentum gain [1/s].")
    ki_ang: Gain3OrZero | None = gain_field(
        "Angular momentum integral gain [1/s^2]; 0 = the classical variant of eq. (12)."
    )
    kp_postural: GainN | None = gain_field("Postural task stiffness [N m/rad].")
    kd_postural: GainN | None = gain_field("Postural task damping [N m s/rad].")
    kbar_p: GainN | None = gain_field("Corrected postural stiffness [N m/rad].")
    kbar_d: GainN | None = gain_field("Corrected postural damping [N m s/rad].")


class FrictionSettings(SettingsModel):
    """Contact constraints of the controller's QP (not the simulator's friction)."""

    mu: Number = Field(default=1 / 3, gt=0, description="Static friction coefficient [-].")
    torsional_mu: Number = Field(
        default=1 / 75, gt=0, description="Torsional friction coefficient [m]."
    )
    f_min: Number = Field(default=10.0, ge=0, description="Minimum normal force per foot [N].")


class PosturalRegularization(SettingsModel):
    """The authors' regularisation of the postural task (controller.postural: authors_*); null =
    the form's default (balancectl/controllers/momentum.py POSTURAL_DEFAULTS)."""

    pinv_damping: Number | None = Field(
        default=None,
        ge=0,
        description="eps of the damped Lambda^+ = Lambda^T (Lambda Lambda^T + eps 1)^-1 [-] "
        "(authors_matlab 5e-6, authors_simulink 0.01).",
    )
    pinv_tolerance: Number | None = Field(
        default=None,
        ge=0,
        description="Absolute singular-value tolerance of pinv(N_Lambda M_bar_j, tol) "
        "(authors_matlab 1e-8, authors_simulink 1e-5).",
    )
    identity_stiffness: Number | None = Field(
        default=None, description="c_p of (diag(K) pinv(N M) + c_p 1) N M [1/s^2] (0.1)."
    )
    identity_damping: Number | None = Field(
        default=None,
        description="c_d of (diag(D) pinv(N M) + c_d 1) N M [1/s] (authors_matlab 0.1, "
        "authors_simulink 0).",
    )


class MomentumSettings(ControllerSettings):
    """Momentum-based balance control: a QP on the contact wrenches, then joint torques."""

    type: Literal["momentum"] = Field(description="Momentum-based controller.")
    variant: Literal["classical", "corrected"] = Field(
        default="classical",
        description="Postural task: 'classical' or 'corrected' (Nava et al. 2016).",
    )
    qp_solver: Literal["daqp", "quadprog", "clarabel", "osqp", "proxqp"] = Field(
        default="daqp", description="QP solver (qpsolvers name); the runner checks it is installed."
    )
    gains: MomentumGainSettings = Field(default_factory=MomentumGainSettings, description="Gains.")
    friction: FrictionSettings = Field(
        default_factory=FrictionSettings, description="QP contact constraints."
    )
    regularization: Number = Field(default=1e-6, ge=0, description="QP wrench regularization [-].")
    kernel: Literal["c", "python"] | None = Field(
        default=None,
        description=(
            "The per-tick linear algebra: 'c' (the compiled kernel, the default when built) or "
            "'python' (numpy, the reference it is tested against; same results to ~1e-12)."
        ),
    )
    postural: Literal["paper", "authors_matlab", "authors_simulink", "diagonal"] | None = Field(
        default="paper",
        description=(
            "The corrected variant's postural term (classical is always eq. 15c): 'paper' (the "
            "default; null means it too) = eq. (23) as printed; 'authors_matlab' = the custom "
            "MATLAB simulator's form (mex-wholebodymodel, damped N_Lambda at q_j(0)); 'authors_simulink' = the "
            "Simulink torqueBalancing form (damped Lambda^+ everywhere; Python path only); "
            "'diagonal' = eq. (15c)'s gains with eq. (22)'s integral."
        ),
    )
    compensate_joint_damping: Boolean = Field(
        default=True,
        description=(
            "Add the plant's joint damping torque D qdot_j (plant.joint_damping) to the commanded "
            "torques, so that the controller's rigid-body model (the same URDF) holds: with one "
            "physics step per control tick it cancels the damping exactly (the run is the "
            "undamped one); at a slower control rate the held term also cancels the damping's "
            "stabilising effect between ticks (at 100 Hz the two-feet cases diverge with it and "
            "stand without it). false = as the authors' controllers, which had no such term."
        ),
    )
    postural_regularization: PosturalRegularization = Field(
        default_factory=PosturalRegularization,
        description="eps, tol and identity terms of the authors_* postural forms.",
    )
    posture_reference: Literal["fixed", "follow_com"] = Field(
        default="fixed",
        description=(
            "q_j^d: 'fixed' = q_j(0), as in the paper; 'follow_com' = q_j(0) + Q (x_com^d(t) - "
            "x_com^d(0)), the least-inertia posture change that moves the CoM with its reference "
            "at zero angular momentum with the feet fixed (not in the paper)."
        ),
    )


# What the controller logs under /controller (balancectl/controllers/momentum.py, step).
MomentumSettings.signals = (
    Signal("H_tilde", "kg m/s; kg m^2/s", "H~ = H - H^d, eq. (11a)", (6,), MOMENTUM_ELEMENTS),
    Signal(
        "I_H",
        "kg m; kg m^2",
        "I_H~ = [m (x_com - x_com^d); I_omega], eqs. (11a), (22)",
        (6,),
        named(LIN_ANG[0], "kg m") + named(LIN_ANG[1], "kg m^2"),
    ),
    Signal(
        "Hdot_star",
        "N; N m",
        "Hdot* = Hdot^d - K_p H~ - K_i I_H~, eq. (11a)",
        (6,),
        named(LIN_ANG[0], "N") + named(LIN_ANG[1], "N m"),
    ),
    Signal(
        "Hdot_residual",
        "N; N m",
        "G f - m g e_3 - Hdot*: what the QP's eq. (16c) misses",
        (6,),
        named(LIN_ANG[0], "N") + named(LIN_ANG[1], "N m"),
    ),
    Signal("tau_0", "N m", "tau_0 = h_bar_j - J_bar_j^T f - u_0, eq. (15c)", ("n",)),
    Signal("qp_status", "-", "status of the wrench QP (0: solved)", ()),
    Signal("qp_solve_time", "s", "wall time of the wrench QP (wall clock)", ()),
    Signal("tau_saturated", "-", "number of joints whose |tau| exceeds its limit", ()),
)
