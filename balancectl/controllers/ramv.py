"""The relative angular momentum/velocity (RAM/V) balance controller of Kanamiya 2018 ("Balance
Control With Relative Angular Momentum/Velocity"), eqs. (10)-(22), on a position-controlled robot.

One tick (:meth:`RamvController.evaluate`), every quantity in world axes:

* CRB twist reference, eqs. (11)-(12): V_M^ref = [v_C^ref; omega_B^ref],
  v_C^ref = v_C^des + K_pC e_pC, e_pC = r_C^des - r_C, and omega_B^ref = omega_B^des + K_oB e_oB,
  e_oB = log(R_B^des R_B^T) (desired minus actual, a world rotation vector);
* swing-foot twist reference, eq. (14) (single stance with a ``references.swing_foot``):
  V_SW^ref = V_SW^des + K_SW E_SW, E_SW = [p^des - p; log(R^des R^T)], the orientation held;
* the RAV input Delta omega^ref of Sec. 6-7 (option ``rav``, :data:`RAV_MODES`):
    - ``zero_angular_momentum``: omega_C^ref = 0, eq. (19). With Delta omega = omega_C - omega_B
      (eq. 9) this needs Delta omega^ref = -omega_B^ref: eq. (19) as printed drops the minus
      (a test pins the sign: with the printed sign the centroidal angular momentum doubles);
    - ``reaction_null_space``: Delta omega^ref = 0, eq. (20): the coupling angular momentum
      H_C theta_dot is conserved at zero (the joint rates stay in the reaction null space);
    - ``roll_noncollocated``: Delta omega^ref = -K e_oB, eq. (21), K = K_oB as written, or the
      separate gain ``k_rav`` when the scenario sets one (the robot default is null: K_oB);
    - ``roll_collocated``: Delta omega^ref = -K_oF e_oF, eq. (22), e_oF the tilt of the stance
      sole(s) (the rotation taking the mean sole normal to the world z: an IMU on the foot);
    - ``roll_collocated_switched``: eq. (22) while the stance tilt exceeds :data:`RAV_SWITCH_DEG`,
      eq. (19) once the soles are flat (Sec. 7's "control switching"; README, Kanamiya section:
      it ends the wind-up of the RAV joints on one foot, not the double-stance divergence);
    - ``off``: theta_dot^am omitted; the law is then eq. (13) with theta_dot_u of the joint limits.
* the joint rates, eq. (15), by :func:`resolve_joint_rates`:
      theta_dot = -J_c^+ C_c^T V_M^ref + J_bar_m^+ V~^m_ref + J_bar_omega^+ (Delta omega^ref - omega~)
                  + N(J_c) N(J_bar_m) N(J_bar_omega) theta_dot_u
  with J_bar_m = J_m N(J_c), V~^m = V_bar^m_ref + (J_m J_c^+ C_c^T - C_m^T) V_M^ref,
  J_bar_omega = J_omega N(J_c) N(J_bar_m), omega~ = J_omega (theta_dot^c + theta_dot^m);
* theta_dot_u = -k_limits grad U(theta): gradient projection (Liegeois 1977) of the joint-limit
  potential U = 1/2 sum_i d_i^2, d_i the depth by which joint i is inside the outer
  :data:`JOINT_LIMIT_MARGIN` of its range (0 elsewhere). Liegeois's own potential, a quadratic
  about mid-range, would pull iCub's torso to 25 deg pitch and its shoulders to 80 deg roll (the
  middles of their ranges) with no joint near a limit: here only the joints near a limit move.
* the servo command: q_ref(k+1) = q_ref(k) + theta_dot dt_control from the measured q at reset,
  dq_ref = theta_dot, with anti-windup (:meth:`RamvController.integrate_reference`: q_ref kept
  inside the joint range less a margin and within a bounded tracking error of q); the runner's
  joint actuator tracks them (balancectl/sim/actuator.py: a PD servo by default).

Pseudo-inverses (``damping`` = delta [-], the scenario option): every (.)^+ is the
singular-value-filtered inverse J^+ = V diag(sigma_i / max(sigma_i^2, delta)) U^T. It is exact for
sigma_i >= sqrt(delta) (0.01 with the default delta = 1e-4; iCub's J_c has sigma_min = 0.030 at
home, so the contact task is inverted exactly and the priority property holds to rounding), and
near a singularity it is continuous and bounded by 1/sqrt(delta). The null-space projectors are
exact, N = 1 - W W^T with W an orthonormal basis of the row space, so the lower levels never
disturb the higher ones, whatever they ask (:func:`filtered_pinv`).

Two code paths for one tick (``controller.kernel``): ``reference`` computes the maps of
quasi_velocity.py and eq. (15) by :func:`resolve_joint_rates` as written above; ``fast`` (the
default, :meth:`RamvController.evaluate_fast`) computes the same law from one Pinocchio pass
(controllers/ramv_raw.py), closed-form inverses of the small blocks, one Cholesky factorisation
reused and no n x n projector, and is tested against the reference at random states (to rounding,
tests/test_ramv_fast.py). A mobility task (a swing foot, ``rav_joints: arms``) takes the reference
path.

Which joints the RAV level moves: as written, J_bar_omega = J_omega N(J_c) N(J_bar_m) leaves it every
joint motion that keeps the feet and V_M. On iCub, whose base link is the pelvis, that includes the
three torso joints (with the legs compensating their CoM shift), while Sec. 5 has "the legs and the
upper body controlled by the first two components" on the paper's robot. The scenario option
``rav_joints: arms`` (or a subclass's ``hold_upper_body``; default ``torso_and_arms``) adds
the torso joints to the mobility task of
eq. (5) as joint-space directions (C_m rows 0, J_m rows the torso selection) with the reference
V_bar = K_oB (theta_torso(0) - theta_torso), leaving the RAV level the arms only. Measured at home:
the singular values of J_bar_omega are 0.81, 0.25, 0.24 with the torso and 0.27 (yaw), 0.06 (pitch),
0.034 (roll) with the arms alone; with the arms alone the collocated recovery of a 4 deg toe roll
(K_oF = 20 1/s) diverged within 0.15 s, the arms asked for tens of rad/s. Hence the default.

References: the runner anchors the CoM and base references at the first tick. Two choices, both
the identity while the stance soles stay flat and still (every case of the paper but Sec. 7):

* the base-orientation reference is re-anchored at the *levelled* base orientation
  exp(S(e_oF)) R_B, the orientation the base would have with the stance soles flat. From a
  foot-roll start e_oB is then the roll itself, as Sec. 7 needs; anchored at the rolled orientation
  the base task would hold the roll;
* the CoM reference is carried by the support frame S (origin: the mean stance-sole origin;
  orientation: the tilt of the stance soles, exp(-S(e_oF))): r_C^des(t) = p_S + R_S R_S0^T
  (r_ref(t) - p_S0), v_C^des = R_S R_S0^T v_ref(t). Eq. (10) moves the CoM relative to feet it
  takes as fixed; a reference fixed in the world instead turns a foot rotation into a CoM error
  (4 deg about the toe edge: 35 mm) that the legs then chase, and chasing it drives the next roll
  (measured from a 4 deg toe roll on both feet with a world-fixed CoM reference: rocking that grew
  to a fall or a divergence within 1.3 s with rav off, roll_noncollocated and roll_collocated).
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from balancectl.controllers import ramv_fast as fast
from balancectl.controllers import ramv_raw  # noqa: F401  (registers mq.ramv_raw)
from balancectl.controllers.base import (
    Command,
    ControlContext,
    Controller,
)
from balancectl.controllers.quasi_velocity import (
    TwistMaps,
    contact_maps,
    coupling_angular_velocity_jacobian,
    mobility_maps,
    quasi_velocity,
    system_angular_velocity,
)
from balancectl.controllers.ramv_rates import (  # noqa: F401  (re-exported)
    JOINT_LIMIT_MARGIN,
    RANK_TOL,
    FilteredInverse,
    JointRates,
    filtered_factors,
    filtered_pinv,
    inv3_floats,
    joint_limit_gradient,
    matvec3_floats,
    positive_definite3,
    project_out,
    resolve_joint_rates,
    scaled_eye,
)
from balancectl.controllers.ramv_settings import RamvSettings
from balancectl.controllers.ramv_setup import (  # noqa: F401  (re-exported)
    RamvGains,
    mean_tilt,
    resolve_gains,
    sole_tilt,
    upper_body_joints,
)
from balancectl.errors import BalancectlError, ScenarioError
from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.rotations import (
    exp_so3,
    log_so3,
    log_so3_floats,
    matmul3t_floats,
)
from balancectl.model.state import RobotState

RAV_MODES: tuple[str, ...] = typing.get_args(RamvSettings.model_fields["rav"].annotation)
# roll_collocated_switched: eq. (22) while the stance soles are tilted by more than this [deg]
# (the flat criterion of studies/kanamiya2018/claims.py time_to_flat), eq. (19) otherwise.
RAV_SWITCH_DEG = 0.5
# controller.kernel: the tick's two code paths (RamvController.evaluate_fast, .evaluate_reference)
KERNELS = ("fast", "reference")


_ONES3 = np.ones(3)
_ONES3.flags.writeable = False


class RavLaw(NamedTuple):
    """Delta omega^ref = -K x (:meth:`RamvController.rav_law`): x is ``omega_B_ref`` (eq. 19
    with K = 1), ``e_oB`` (eq. 21), ``e_oF`` (eq. 22) or ``zero`` (eq. 20: Delta omega^ref = 0)."""

    input: str
    K: np.ndarray  # (3,) [1/s] (ones for eq. 19)


_NAN6 = np.full(6, np.nan)
_NAN6.flags.writeable = False  # shared by every tick without a swing task


# -- the controller ----------------------------------------------------------------------------
@dataclass(frozen=True)
class RamvTerms:
    """Everything one tick computes (what :meth:`RamvController.evaluate` returns)."""

    rates: JointRates
    V_M_ref: np.ndarray  # (6,) [v_C^ref; omega_B^ref]
    V_M: np.ndarray  # (6,) measured [v_C; omega_B]
    p_com_desired: np.ndarray  # (3,)
    e_pC: np.ndarray  # (3,) [m]
    e_oB: np.ndarray  # (3,) [rad]
    e_oF: dict[str, np.ndarray]  # per foot (3,) [rad], the sole tilt
    e_oF_stance: np.ndarray  # (3,) the tilt of the mean stance sole (eq. 22's e_oF)
    delta_omega_ref: np.ndarray  # (3,) (NaN with rav = off)
    omega_C: np.ndarray  # (3,) measured
    E_SW: np.ndarray  # (6,) swing error twist (NaN without a swing task)
    V_SW_ref: np.ndarray  # (6,) (NaN without a swing task)
    contact_residual: float  # max |C_c^T V_M^ref + J_c theta_dot| [m/s, rad/s]
    I_com: np.ndarray  # (3, 3) I_C (eq. 2) [kg m^2]
    H_C: np.ndarray  # (3, n) coupling inertia (eq. 2)


class RamvController(Controller):
    """Kanamiya 2018, eq. (15), with the RAV inputs of eqs. (19)-(22) (module docstring).

    ``ctx.settings`` (:class:`RamvSettings`): ``rav`` (one of :data:`RAV_MODES`), ``damping``
    (delta of the pseudo-inverses), ``servo`` (read by the runner), ``rav_joints``, ``foot_yaw``,
    ``kernel``, ``anti_windup`` and the gains k_pc, k_ob, k_rav, k_of, k_sw, k_limits. A subclass
    may set ``hold_upper_body`` (module docstring).
    """

    type_name = "ramv"
    settings_model = RamvSettings
    actuation = "servo"
    hold_upper_body = False  # True: the torso joints join the mobility task (module docstring)

    def __init__(self, ctx: ControlContext) -> None:
        super().__init__(ctx)
        settings: RamvSettings = ctx.settings  # type: ignore[assignment]
        self.settings = settings
        self.rav = settings.rav
        self.damping = settings.damping  # delta of the pseudo-inverses [-] (> 0: the model's check)
        self.gains = resolve_gains(settings.gains, ctx.robot.config.name)
        self.feet = tuple(ctx.contact_feet)
        if not self.feet:
            raise ScenarioError("controller ramv: needs at least one foot in contact")
        sides = tuple(ctx.robot.config.feet)
        self.swing = tuple(k for k in sides if k not in self.feet)
        refs = ctx.references
        self.swing_task = bool(self.swing) and getattr(refs, "swing_kind", None) is not None
        model = ctx.robot.model
        self.q_lower = model.model.lowerPositionLimit[model.idx_q].copy()
        self.q_upper = model.model.upperPositionLimit[model.idx_q].copy()
        self.q_ref = ctx.robot.config.q_home.copy()
        self.q_j_desired = ctx.robot.config.q_home.copy()
        self.upper_body = (
            upper_body_joints(ctx.robot)
            if self.hold_upper_body or settings.rav_joints == "arms"
            else np.zeros(0, dtype=int)
        )
        self._S_upper = np.eye(self.n)[self.upper_body]
        aw = settings.anti_windup
        self.anti_windup = aw.enabled
        margin = math.radians(aw.limit_margin_deg)
        self.q_ref_lower = np.minimum(self.q_lower + margin, 0.5 * (self.q_lower + self.q_upper))
        self.q_ref_upper = np.maximum(self.q_upper - margin, 0.5 * (self.q_lower + self.q_upper))
        self.max_tracking_error = math.radians(aw.max_tracking_error_deg)
        self.foot_yaw = settings.foot_yaw
        self._yaw0 = 0.0
        self.R_swing_desired: dict[str, np.ndarray] = {}
        self._support0 = (np.zeros(3), np.eye(3))
        self._support0_floats: tuple[list[float], tuple[float, ...]] = ([0.0] * 3, (0.0,) * 9)
        self._reset_done = False
        # the fast path covers the law without a mobility task (no swing task, the torso free)
        self.fast = settings.kernel == "fast" and not self.swing_task and not self.upper_body.size
        self.kernel_name = "fast" if self.fast else "reference"
        self._fast_terms = 0  # ticks the fast path served (the rest: det(I_C) = 0, the reference)
        sides = tuple(model.sole_frame_ids)
        self._foot_index = {k: i for i, k in enumerate(sides)}
        rows = [6 * sides.index(k) + r for k in self.feet for r in range(6)]
        self._stance_rows = None if rows == list(range(6 * len(sides))) else np.array(rows)
        self._shift = scaled_eye(6 * len(self.feet), self.damping)
        band = JOINT_LIMIT_MARGIN * (self.q_upper - self.q_lower)
        self._limit_upper_band = self.q_upper - band  # joint_limit_gradient's two thresholds
        self._limit_lower_band = self.q_lower + band
        self._gain_floats: tuple[RamvGains, tuple[list[float], ...]] | None = None
        self._law_floats: tuple[np.ndarray, list[float]] | None = None

    def reset(self, t: float, state: RobotState, mq: ModelQuantities) -> None:
        """q_ref = measured q; the base-orientation reference re-anchored at the levelled base
        orientation (module docstring); the swing-sole orientation held as it is."""
        self.q_ref = state.q_j.copy()
        self.q_j_desired = state.q_j.copy()
        e_oF = mean_tilt(mq, self.feet)
        self.ctx.references.base_orientation.reset(t, exp_so3(e_oF) @ state.R_world_base)
        self._support0 = self.support_frame(mq)
        self._support0_floats = (
            self._support0[0].tolist(),
            tuple(self._support0[1].ravel().tolist()),
        )
        self._yaw0 = self.stance_yaw(mq)
        self.R_swing_desired = {k: mq.feet[k].R.copy() for k in self.swing}
        self._reset_done = True

    def stance_yaw(self, mq: ModelQuantities) -> float:
        """The mean yaw [rad] of the stance soles' x axes about the world z (``foot_yaw``)."""
        x = y = 0.0
        for k in self.feet:
            x, y = x + float(mq.feet[k].R[0, 0]), y + float(mq.feet[k].R[1, 0])
        return math.atan2(y, x)

    def support_frame(
        self, mq: ModelQuantities, e_oF: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(p_S, R_S): the mean stance-sole origin and the stance soles' tilt exp(-S(e_oF))
        (``e_oF``: :func:`mean_tilt` of the stance feet, if already computed)."""
        # the mean as np.mean([...], axis=0) computes it: summed in order, divided by the count
        x, y, z = mq.feet[self.feet[0]].p.tolist()
        for side in self.feet[1:]:
            a, b, c = mq.feet[side].p.tolist()
            x, y, z = x + a, y + b, z + c
        k = len(self.feet)
        p = np.array([x / k, y / k, z / k])
        return p, exp_so3(-(mean_tilt(mq, self.feet) if e_oF is None else e_oF))

    def com_reference(
        self, t: float, mq: ModelQuantities, e_oF: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(r_C^des, v_C^des) at ``t``: the runner's CoM reference carried by the support frame
        (module docstring)."""
        com = self.ctx.references.com(t)
        p_S0, R_S0 = self._support0
        p_S, R_S = self.support_frame(mq, e_oF)
        R = R_S @ R_S0.T
        return p_S + R @ (com.p - p_S0), R @ com.v

    def rav_law(self, e_oF_x: float, e_oF_y: float) -> RavLaw | None:
        """The RAV input of the mode (Sec. 6-7) as Delta omega^ref = -K x: which input x and
        which gain K (3,); None for ``off``. The one definition of the modes, which
        :meth:`delta_omega_ref` (the reference) and the fast path both evaluate. (e_oF_x,
        e_oF_y): the stance tilt, which the switched mode's choice reads."""
        g = self.gains
        if self.rav == "zero_angular_momentum":  # eq. (19), sign corrected (module docstring)
            return RavLaw("omega_B_ref", _ONES3)
        if self.rav == "reaction_null_space":  # eq. (20): Delta omega^ref = 0
            return RavLaw("zero", _ONES3)
        if self.rav == "roll_noncollocated":  # eq. (21)
            return RavLaw("e_oB", g.k_ob if g.k_rav is None else g.k_rav)
        if self.rav == "roll_collocated":  # eq. (22)
            return RavLaw("e_oF", g.k_of)
        if self.rav == "roll_collocated_switched":  # Sec. 7's "control switching"
            if math.hypot(e_oF_x, e_oF_y) > math.radians(RAV_SWITCH_DEG):
                return RavLaw("e_oF", g.k_of)  # eq. (22) while the soles roll
            return RavLaw("omega_B_ref", _ONES3)  # eq. (19) once they are flat
        return None

    def delta_omega_ref(
        self, omega_B_ref: np.ndarray, e_oB: np.ndarray, e_oF: np.ndarray
    ) -> np.ndarray | None:
        """Delta omega^ref = -K x of :meth:`rav_law` (Sec. 6-7); None for ``off``."""
        law = self.rav_law(e_oF[0], e_oF[1])
        if law is None:
            return None
        if law.input == "zero":
            return np.zeros(3)
        x = {"omega_B_ref": omega_B_ref, "e_oB": e_oB, "e_oF": e_oF}[law.input]
        return -(law.K * x)

    def integrate_reference(
        self, theta_dot: np.ndarray, q: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_ref(k+1), dq_ref, clamped): the servo reference q_ref(k+1) = q_ref(k) + theta_dot dt
        with anti-windup (``controller.anti_windup``): clamped to the URDF range less
        ``limit_margin_deg`` and to |q_ref - q| <= ``max_tracking_error_deg`` per joint (the
        tracking bound wins). dq_ref = theta_dot, but 0 on a joint whose reference sits on a
        range clamp (the reference does not move there). ``clamped`` (n,) 1.0 where a clamp
        acted, else 0.0. Disabled: the raw integral, dq_ref = theta_dot."""
        raw = self.q_ref + theta_dot * self.ctx.dt_control
        if not self.anti_windup:
            return raw, theta_dot, np.zeros(self.n)
        at_range = (raw < self.q_ref_lower) | (raw > self.q_ref_upper)
        q_ref = np.minimum(np.maximum(raw, self.q_ref_lower), self.q_ref_upper)
        e = self.max_tracking_error
        tracked = np.minimum(np.maximum(q_ref, q - e), q + e)
        clamped = at_range | (tracked != q_ref)
        dq_ref = np.where(at_range, 0.0, theta_dot)
        return tracked, dq_ref, clamped.astype(float)

    def evaluate(self, t: float, state: RobotState, mq: ModelQuantities) -> RamvTerms:
        """The tick's terms, without advancing q_ref: :meth:`evaluate_fast` (``kernel: fast``, the
        default) where it applies, else :meth:`evaluate_reference`."""
        if not self._reset_done:
            raise BalancectlError("RamvController.evaluate before reset")
        if self.fast:
            terms = self.evaluate_fast(t, state, mq)
            if terms is not None:
                self._fast_terms += 1
                return terms
        return self.evaluate_reference(t, state, mq)

    def evaluate_fast(self, t: float, state: RobotState, mq: ModelQuantities) -> RamvTerms | None:
        """:meth:`evaluate_reference` without a mobility task, from one Pinocchio pass
        (``mq.ramv_raw``, controllers/ramv_raw.py) and closed forms; None only when det(I_C) = 0
        (the reference path then serves the tick).

        The same law to rounding (tests/test_ramv_fast.py): the 3- and 6-vectors on Python floats
        (numpy's per-call cost exceeds their arithmetic), C_c^T V_M^ref in closed form
        (C_c^T = [[1, -S(p_F - p_C)], [0, 1]] per sole), I_C^-1 and (J_bar_omega
        J_bar_omega^T)^-1 by the adjugate, and the one Cholesky factorisation of G = J_c J_c^T
        reused for theta_dot^c, J_bar_omega = J_omega - (J_omega J_c^T) G^-1 J_c and the
        null-space input: N(J_c) x = x - J_c^T G^-1 J_c x, no n x n projector is formed (the
        JointRates' N_c, N_cm, N_cmw are None). Where filtered_pinv filters (a near-singular
        stance: straight knees), its eigen-decomposition branch as (rows, rows) factors
        (:func:`filtered_factors`)."""
        raw = mq.ramv_raw
        refs = self.ctx.references
        fi, feet = self._foot_index, self.feet
        e_oF_f, (ex, ey, ez) = fast.sole_tilts(raw, fi, feet)
        (pdx, pdy, pdz), (vdx, vdy, vdz) = fast.com_reference(
            raw, fi, feet, self._support0_floats, refs.com.floats(t), (ex, ey, ez)
        )
        if self.foot_yaw:
            ex, ey, ez = ex + 0.0, ey + 0.0, ez + fast.yaw_error(raw, fi, feet, self._yaw0)
        # eqs. (11), (12)
        R_des, (wdx, wdy, wdz) = refs.base_orientation.floats(t)
        R_B = state.R_world_base.ravel().tolist()
        obx, oby, obz = log_so3_floats(matmul3t_floats(R_des, R_B))
        Cx, Cy, Cz = raw.p_com
        epx, epy, epz = pdx - Cx, pdy - Cy, pdz - Cz
        kp, ko = self._gains_as_floats()
        vx, vy, vz = vdx + kp[0] * epx, vdy + kp[1] * epy, vdz + kp[2] * epz
        wx, wy, wz = wdx + ko[0] * obx, wdy + ko[1] * oby, wdz + ko[2] * obz
        dw = self._delta_omega_ref_floats((wx, wy, wz), (obx, oby, obz), (ex, ey, ez))
        minus_b = fast.minus_contact_twist(raw, fi, feet, (vx, vy, vz), (wx, wy, wz))
        # eq. (15): J_c^+ = J_c^T G^-1 (filtered_pinv's unfiltered branch), G factorised once
        J_c = raw.J_c if self._stance_rows is None else raw.J_c.take(self._stance_rows, axis=0)
        Y, Z, filtered_c = fast.contact_factors(J_c, self._shift, self.damping)
        theta_c = minus_b @ Y  # -J_c^+ C_c^T V_M^ref
        I_inv = inv3_floats(raw.I_com)
        if I_inv is None:
            return None
        J_omega = np.array(I_inv).reshape(3, 3) @ raw.H_C  # eq. (9)
        omega_tilde = J_omega @ theta_c
        theta_u = self._limit_input_fast(state.q_j)
        n = self.n
        theta_am, theta_n = fast.rav_and_null_space_rates(
            J_omega, J_c, Z, omega_tilde, dw, theta_u, self.damping, n
        )
        rates = JointRates(
            theta_c, np.zeros(n), theta_am, theta_n, omega_tilde, None, None, None, filtered_c
        )
        residual = J_c @ rates.total - minus_b
        wB = state.omega_base
        return RamvTerms(
            rates=rates,
            V_M_ref=np.array((vx, vy, vz, wx, wy, wz)),
            V_M=np.array((*raw.v_com, *wB.tolist())),
            p_com_desired=np.array((pdx, pdy, pdz)),
            e_pC=np.array((epx, epy, epz)),
            e_oB=np.array((obx, oby, obz)),
            e_oF={side: np.array(e) for side, e in e_oF_f.items()},
            e_oF_stance=np.array((ex, ey, ez)),
            delta_omega_ref=np.full(3, np.nan) if dw is None else np.array(dw),
            omega_C=matvec3_floats(I_inv, *raw.H[3:].tolist()),  # I_C^-1 l_C
            E_SW=_NAN6,
            V_SW_ref=_NAN6,
            contact_residual=float(np.abs(residual).max()),
            I_com=np.array(raw.I_com).reshape(3, 3),
            H_C=raw.H_C,
        )

    def _delta_omega_ref_floats(
        self, omega_B_ref: tuple[float, ...], e_oB: tuple[float, ...], e_oF: tuple[float, ...]
    ) -> tuple[float, ...] | None:
        """:meth:`delta_omega_ref` on Python floats (the fast path): -K x of :meth:`rav_law`."""
        law = self.rav_law(e_oF[0], e_oF[1])
        if law is None:
            return None
        if law.input == "zero":
            return (0.0, 0.0, 0.0)
        x = {"omega_B_ref": omega_B_ref, "e_oB": e_oB, "e_oF": e_oF}[law.input]
        K = self._law_gain_floats(law.K)
        return tuple(-(k * v) for k, v in zip(K, x, strict=True))

    def _limit_input_fast(self, q: np.ndarray) -> np.ndarray | None:
        """theta_dot_u = -k_limits grad U (:func:`joint_limit_gradient` with its thresholds
        made once); None where no joint is near a limit (the null-space level is then 0)."""
        grad = np.maximum(q - self._limit_upper_band, 0.0) + np.minimum(
            q - self._limit_lower_band, 0.0
        )
        return -self.gains.k_limits * grad if grad.any() else None

    def _law_gain_floats(self, K: np.ndarray) -> list[float]:
        """``K`` as Python floats, remade only when another array is asked for."""
        cached = self._law_floats
        if cached is None or cached[0] is not K:
            cached = (K, K.tolist())
            self._law_floats = cached
        return cached[1]

    def _gains_as_floats(self) -> tuple[list[float], ...]:
        """(K_pC, K_oB) as Python floats, for the gains as they are now (remade when
        ``self.gains`` is replaced)."""
        g = self.gains
        cached = self._gain_floats
        if cached is None or cached[0] is not g:
            cached = (g, (g.k_pc.tolist(), g.k_ob.tolist()))
            self._gain_floats = cached
        return cached[1]

    def evaluate_reference(self, t: float, state: RobotState, mq: ModelQuantities) -> RamvTerms:
        """The tick's terms by the reference path: the maps of quasi_velocity.py and
        :func:`resolve_joint_rates` as the module docstring writes them."""
        if not self._reset_done:
            raise BalancectlError("RamvController.evaluate before reset")
        g = self.gains
        refs = self.ctx.references
        e_oF_stance = mean_tilt(mq, self.feet)
        p_C_des, v_C_des = self.com_reference(t, mq, e_oF_stance)
        if self.foot_yaw:  # eq. (22) with the soles' yaw error too (the paper is silent on it)
            d = self._yaw0 - self.stance_yaw(mq)
            e_oF_stance = e_oF_stance + np.array([0.0, 0.0, math.atan2(math.sin(d), math.cos(d))])
        R_des, omega_des, _ = refs.base_orientation(t)
        e_pC = p_C_des - mq.p_com
        e_oB = log_so3(R_des @ state.R_world_base.T)
        V_M_ref = np.concatenate([v_C_des + g.k_pc * e_pC, omega_des + g.k_ob * e_oB])  # (11), (12)
        e_oF = {k: sole_tilt(f.R) for k, f in mq.feet.items()}
        dw_ref = self.delta_omega_ref(V_M_ref[3:], e_oB, e_oF_stance)

        mobility, V_bar_m_ref, E_SW, V_SW_ref = self.mobility_task(t, state, mq)
        contact = contact_maps(mq, self.feet)
        J_omega = coupling_angular_velocity_jacobian(mq)
        theta_u = -g.k_limits * joint_limit_gradient(state.q_j, self.q_lower, self.q_upper)
        rates = resolve_joint_rates(
            contact,
            V_M_ref,
            J_omega,
            self.damping,
            mobility=mobility,
            V_bar_m_ref=V_bar_m_ref,
            delta_omega_ref=dw_ref,
            theta_dot_u=theta_u,
        )
        residual = contact.C.T @ V_M_ref + contact.J @ rates.total
        return RamvTerms(
            rates=rates,
            V_M_ref=V_M_ref,
            V_M=quasi_velocity(mq),
            p_com_desired=p_C_des,
            e_pC=e_pC,
            e_oB=e_oB,
            e_oF=e_oF,
            e_oF_stance=e_oF_stance,
            delta_omega_ref=np.full(3, np.nan) if dw_ref is None else dw_ref,
            omega_C=system_angular_velocity(mq),
            E_SW=E_SW,
            V_SW_ref=V_SW_ref,
            contact_residual=float(np.abs(residual).max()),
            I_com=mq.I_com,
            H_C=mq.H_C,
        )

    def mobility_task(
        self, t: float, state: RobotState, mq: ModelQuantities
    ) -> tuple[TwistMaps | None, np.ndarray | None, np.ndarray, np.ndarray]:
        """(C_m, J_m) of eq. (5) with its reference V_bar^m_ref, and (E_SW, V_SW^ref): the swing
        foot of eq. (14) (single stance with a ``references.swing_foot``; NaN without), then the
        torso rows of ``rav_joints: arms`` (module docstring). (None, None, ...) without a
        mobility task."""
        g = self.gains
        C_rows, J_rows, V_rows = [], [], []
        V_SW_ref = np.full(6, np.nan)
        E_SW = np.full(6, np.nan)
        if self.swing_task:
            side = self.swing[0]
            foot = mq.feet[side]
            sw = self.ctx.references.swing_foot(t)
            E_SW = np.concatenate([sw.p - foot.p, log_so3(self.R_swing_desired[side] @ foot.R.T)])
            V_SW_ref = np.concatenate([sw.v, np.zeros(3)]) + g.k_sw * E_SW  # eq. (14)
            maps = mobility_maps(mq, (side,))
            C_rows.append(maps.C)
            J_rows.append(maps.J)
            V_rows.append(V_SW_ref)
        if self.upper_body.size:  # the upper body moves with the base (module docstring)
            k = self.upper_body.size
            C_rows.append(np.zeros((6, k)))
            J_rows.append(self._S_upper)
            V_rows.append(
                g.k_ob[0] * (self.q_j_desired[self.upper_body] - state.q_j[self.upper_body])
            )
        if not J_rows:
            return None, None, E_SW, V_SW_ref
        mobility = TwistMaps(np.hstack(C_rows), np.vstack(J_rows))
        return mobility, np.concatenate(V_rows), E_SW, V_SW_ref

    def step(self, t: float, state: RobotState, mq: ModelQuantities) -> Command:
        terms = self.evaluate(t, state, mq)
        rates = terms.rates
        theta_dot = rates.total
        q_ref, dq_ref, clamped = self.integrate_reference(theta_dot, state.q_j)
        self.q_ref = q_ref
        omega_B = state.omega_base
        omega_C_ref = terms.V_M_ref[3:] + terms.delta_omega_ref
        I_com = terms.I_com
        H_des = np.concatenate([mq.mass * terms.V_M_ref[:3], I_com @ omega_C_ref])
        signals = {
            "V_M_ref": terms.V_M_ref,
            "V_M": terms.V_M,
            "omega_C": terms.omega_C,
            "omega_B": omega_B,
            "delta_omega": terms.omega_C - omega_B,
            "delta_omega_ref": terms.delta_omega_ref,
            "l_crb": I_com @ omega_B,  # eq. (2): I_C omega_B
            "l_coupling": terms.H_C @ state.dq_j,  # eq. (2): H_C theta_dot (the CAM)
            "theta_dot_c": rates.c,
            "theta_dot_m": rates.m,
            "theta_dot_am": rates.am,
            "theta_dot_n": rates.n,
            "theta_dot": theta_dot,
            "q_ref": self.q_ref,
            "dq_ref": dq_ref,
            "q_ref_clamped": clamped,
            "e_pC": terms.e_pC,
            "e_oB": terms.e_oB,
            "e_oF": terms.e_oF_stance,
            **{f"e_oF_{k}": v for k, v in terms.e_oF.items()},
            "E_SW": terms.E_SW,
            "V_SW_ref": terms.V_SW_ref,
            "omega_tilde": rates.omega_tilde,
            "contact_residual": terms.contact_residual,
            "Jc_filtered": rates.filtered_c,
        }
        return Command(
            q_ref=self.q_ref.copy(),
            dq_ref=dq_ref,
            q_j_desired=self.q_j_desired,
            com_desired=terms.p_com_desired,
            momentum_desired=H_des,
            signals=signals,
        )
