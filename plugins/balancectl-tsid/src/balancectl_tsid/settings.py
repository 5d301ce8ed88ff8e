"""The settings model of controller.type ``tsid`` (balancectl_tsid/controller.py): TSID's
inverse-dynamics balance controller (stack-of-tasks/tsid 1.10.0) re-implemented on Pinocchio and
solved by quadprog.

Why not the ``tsid`` wheel itself: ``tsid`` 1.10.0 has a cp311 wheel, but it requires
``libtsid==1.10.0``, which has no binary wheel on the index (``pip download --only-binary=:all:
libtsid==1.10.0``: "No matching distribution found ... (from versions: none)"). pip then builds
libtsid from its sdist, and beside balancectl's ``pin`` 4.1.0 that build fails: cmake configure
stops in pin 4.1.0's ``pinocchioConfig.cmake:181 (find_dependency)`` ('Could not find a package
configuration file provided by "Eigen3"'; with cmeel-eigen supplied, at the next one,
"urdfdom_headers"), and it would be a long C++ build on every fresh machine. placo 0.10.2 (Rhoban's
TSID-like solver) pins pin==3.8.0. So the formulation is TSID's, on Pinocchio (TSID's own model
library), and the QP is solved by quadprog (Goldfarb-Idnani, the dual active-set algorithm of
TSID's default solver eiquadprog).

Every gain is chosen by the closed-loop frequency it gives, as for the Nava controllers: a task
asking for xddot = xddot^d - K_p e - K_d edot, met exactly, is the loop edd + K_d ed + K_p e = 0,
whose natural frequency is omega and damping ratio zeta for K_p = omega^2, K_d = 2 zeta omega.
The defaults are TSID's biped demo (exercizes/talos_conf.py, exercizes/tsid_biped.py): kp_com =
kp_contact = 10 [1/s^2] with kd = 2 sqrt(kp), i.e. omega = sqrt(10) = 3.16 rad/s, zeta = 1;
kp_am = 10 [1/s] on x and y, 0 on z; weights w_com 1, w_am 1e-3, w_forceRef 1e-5 (w_posture: see
its field);
mu 0.3, fMin 5 N, fMax 1000 N. Where the defaults depart from the demo, the field says why.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from balancectl.fields import Boolean, Gain3OrZero, GainN, Number, Positive, SettingsModel
from balancectl.signals import FOOT, XYZ, ControllerSettings, Overlay, Plot, Signal, named

SQRT10 = math.sqrt(10.0)  # [rad/s] TSID's demo: kp = 10 1/s^2 with kd = 2 sqrt(kp)


class TsidGainSettings(SettingsModel):
    """Task gains as closed-loop frequencies: K_p = omega^2, K_d = 2 zeta omega."""

    omega_com: Positive = Field(
        default=SQRT10,
        description="CoM task natural frequency omega_com [rad/s] (kp_com = omega^2 [1/s^2]); "
        "TSID's demo kp_com = 10.",
    )
    zeta_com: Positive = Field(default=1.0, description="CoM task damping ratio [-].")
    omega_posture: GainN = Field(
        default=SQRT10,
        description="Posture task natural frequency [rad/s]: one, one per joint, or joint name -> "
        "value (kp = omega^2 [1/s^2]). TSID's demo gives TALOS per-joint kp 1-5000; one value, "
        "the CoM's, is the default here because the same gains must serve iCub and TALOS.",
    )
    zeta_posture: Positive = Field(default=1.0, description="Posture task damping ratio [-].")
    k_am: Gain3OrZero = Field(
        default=[10.0, 10.0, 0.0],
        description="Angular-momentum task rate gain K_am [1/s] per world axis: Ldot^d = -K_am L "
        "(a first-order loop, time constant 1/K_am). TSID's demo: 10 on x, y and 0 on z.",
    )
    omega_contact: Positive = Field(
        default=SQRT10,
        description="Contact task natural frequency [rad/s]: the sole's drift correction "
        "J dv + Jdot v = -K_p e - K_d J v (kp = omega^2); TSID's demo kp_contact = 10.",
    )
    zeta_contact: Positive = Field(default=1.0, description="Contact task damping ratio [-].")
    omega_foot: Positive = Field(
        default=SQRT10,
        description="Swing-foot task natural frequency [rad/s] (one foot stance: the lifted sole "
        "held at its pose, TSID's TaskSE3Equality foot task); TSID's demo kp_foot = 10.",
    )
    zeta_foot: Positive = Field(default=1.0, description="Swing-foot task damping ratio [-].")


class TsidWeights(SettingsModel):
    """Weights of the tasks in the QP cost (TSID's priority level 1), relative to the CoM's."""

    com: Positive = Field(default=1.0, description="CoM task weight [s^4/m^2].")
    posture: Number = Field(
        default=1e-3,
        ge=0,
        description="Posture task weight [s^4/rad^2]. TSID's demo has 0.1, with TALOS leg "
        "postures 10-100x softer than its CoM task; with one posture frequency for every joint, "
        "0.1 leaves the CoM at 30% of a reference step on iCub and 1e-3 at 97% "
        "(tests/test_tsid.py, test_the_com_loop_has_the_documented_frequency_on_the_mock_plant, "
        "measures both).",
    )
    am: Number = Field(
        default=1e-3,
        ge=0,
        description="Angular-momentum task weight [s^2/(kg m^2)^2] (TSID's demo 1e-3).",
    )
    foot: Number = Field(
        default=0.1,
        ge=0,
        description="Swing-foot task weight [s^4/m^2] (TSID's demo w_foot 0.1).",
    )
    force_regularization: Number = Field(
        default=1e-5,
        ge=0,
        description="Weight of each contact's force regularization toward its reference "
        "[1/N^2] (TSID's w_forceRef 1e-5; Contact6d's per-axis weights 1, 1, 1e-3, 2, 2, 2 "
        "apply inside it).",
    )


class TsidContactSettings(SettingsModel):
    """The 6-D contact of each foot (TSID's Contact6d): four sole corners, a 3-D force each."""

    mu: Positive = Field(
        default=0.3,
        description="Friction coefficient of the linearised pyramid |f_t,i| <= mu f_n,i per "
        "corner and tangent axis [-] (TSID's demo 0.3).",
    )
    f_min: Number = Field(
        default=5.0, ge=0, description="Minimum total normal force per foot [N] (TSID's demo 5)."
    )
    f_max: Positive = Field(
        default=1000.0, description="Maximum total normal force per foot [N] (TSID's demo 1000)."
    )

    @model_validator(mode="after")
    def _ordered(self) -> TsidContactSettings:
        if self.f_min > self.f_max:
            raise ValueError(f"f_min {self.f_min} N exceeds f_max {self.f_max} N")
        return self


class TsidSettings(ControllerSettings):
    """TSID's inverse-dynamics balance controller, one quadprog QP a tick (plug-in).

    TSID's InverseDynamicsFormulationAccForce: the QP in [dv; f], the floating-base dynamics and
    the contacts as equalities, the tasks as the cost (balancectl_tsid/controller.py)."""

    type: Literal["tsid"] = Field(
        description="TSID's inverse-dynamics balance controller (plug-in balancectl-tsid)."
    )
    gains: TsidGainSettings = Field(
        default_factory=TsidGainSettings, description="Task gains by closed-loop frequency."
    )
    weights: TsidWeights = Field(default_factory=TsidWeights, description="Task weights.")
    contact: TsidContactSettings = Field(
        default_factory=TsidContactSettings, description="Contact constraints per foot."
    )
    torque_scaling: Positive = Field(
        default=1.0,
        description="Torque bounds |tau| <= torque_scaling tau_max, tau_max the robot's limits "
        "(models/<robot>.yaml torque_limits: the URDF effort limits) [-]. TSID's demo uses 1.45 "
        "x the URDF's; 1 here, because balancectl's runner saturates at tau_max.",
    )
    hessian_regularization: Positive = Field(
        default=1e-8,
        description="Added to the QP Hessian's diagonal [-] (TSID's "
        "DEFAULT_HESSIAN_REGULARIZATION, solver-HQP-eiquadprog-fast.cpp).",
    )
    compensate_joint_damping: Boolean = Field(
        default=True,
        description="Add the plant's joint damping torque D qdot_j (plant.joint_damping) to tau, "
        "so that the controller's rigid-body model holds (as the momentum controller).",
    )


# What the controller logs under /controller (balancectl_tsid/controller.py, step).
_CORNERS = tuple(f"c{i}_{a}" for i in range(4) for a in XYZ)
TsidSettings.signals = (
    Signal("com_error", "m", "x_com - x_com^d", (3,), named(XYZ, "m")),
    Signal(
        "com_acc_residual",
        "m/s^2",
        "J_com dv + Jdot_com v - xddot_com^*: what the QP leaves of the CoM task",
        (3,),
        named(XYZ, "m/s^2"),
    ),
    Signal(
        "L",
        "kg m^2/s",
        "centroidal angular momentum L (the AM task's)",
        (3,),
        named(XYZ, "kg m^2/s"),
    ),
    Signal(
        f"f_{FOOT}",
        "N",
        f"corner forces of the {FOOT} sole (Contact6d), sole axes, corners as the rectangle's",
        (12,),
        named(_CORNERS, "N"),
    ),
    Signal(
        f"wrench_{FOOT}",
        "N; N m",
        f"{FOOT} wrench at the sole origin, world axes: blkdiag(R, R) G f",
        (6,),
        named(("F_x", "F_y", "F_z"), "N") + named(("M_x", "M_y", "M_z"), "N m"),
    ),
    Signal(
        f"cop_{FOOT}",
        "m",
        f"CoP of the {FOOT} corner forces, sole frame",
        (2,),
        named(("x", "y"), "m"),
    ),
    Signal(
        "qp_status",
        "-",
        "0: solved; 1: solved without the torque bounds (infeasible with them); 2: infeasible "
        "without them too, last tau held; 3: quadprog found the Hessian not positive definite, "
        "last tau held",
        (),
    ),
    Signal("qp_active", "-", "number of active inequalities (quadprog's active set)", ()),
    Signal("qp_solve_time", "s", "wall time of the QP (wall clock)", ()),
    Signal(
        "tau",
        "N m",
        "tau = M_a dv + h_a - J_a^T f (actuated rows; the torque sent adds D qdot_j)",
        ("n",),
    ),
)
TsidSettings.plots = (
    Plot(
        "tsid",
        "balancectl_tsid.plots:tsid_figure",
        ("com_error", "qp_active", "cop_left", "cop_right"),
    ),
)
TsidSettings.overlays = (
    Overlay("compare_tsid_com", "com_error", None, "e_com", "m", "TSID CoM error"),
)
