"""Momentum-based balance control of Nava et al. 2016 ("Stability Analysis and Design of
Momentum-based Controllers for Humanoid Robots"), variants ``classical`` and ``corrected``.

Every quantity of eqs. (13)-(19) lives in the block-diagonal coordinates of Lemma 1 (Remark 1 of
the paper: the overline is dropped there "as an abuse of notation"). Here the overline stays in
the names: ``M_bar_j``, ``h_bar_j``, ``J_bar_j``, ``J_bar_b``. Mixing in the ordinary mixed-coordinate
M_j, h_j, J_j (for instance Lambda = J_j M_j^-1 with the ordinary M) breaks eq. (15a), which
relies on M_bar^-1 B = [0; M_bar_j^-1], and was measured to make the corrected controller fall.

One tick (:meth:`MomentumController.evaluate`):

* momentum rate reference, eq. (11a): Hdot* = Hdot^d - K_p H~ - K_i I_H~, H~ = H - H^d, with
  H^d = [m xdot_com^d; 0], Hdot^d = [m xddot_com^d; 0], K_p = diag(kd_com, kp_ang) and
  K_i = diag(kp_com, ki_ang). The linear part of the integral is m (x_com - x_com^d) (eq. 11b
  and eq. 22 agree there: J_G^L(q_j) qdot_j = m xdot_com is integrable), so kp_com is the CoM
  *position* gain and kd_com the CoM *velocity* gain;
* ``classical``: K_i as eq. (12) (angular integral gain 0, whatever ``ki_ang`` says), the angular
  integral I_w of eq. (11b) integrated with the control period, postural gains diagonal (eq. 15c);
* ``corrected`` (Lemma 2): the integral of eq. (22), whose angular part is J_G^w(q_j^d) qdot_j
  with a constant matrix, hence I_w = J_G^w(q_j^d) (q_j - q_j^d) in closed form (the initial value
  that makes (q_j^d, 0) the equilibrium); postural gains K_p^j = Kbar_p N_Lambda M_bar_j and
  K_d^j = Kbar_d N_Lambda M_bar_j (eq. 23) as printed, or the authors' implementations of it, or
  the diagonal gains of eq. (15c) (option ``postural``, :class:`MomentumController`);
* one welded foot (Assumption 1): f = J_bar_b^-T (Hdot* + m g e_3), eq. (13);
  otherwise the wrench QP of eqs. (16)-(19) (:mod:`balancectl.controllers.wrench_qp`);
* torques, eq. (15a) with (15c): tau = Lambda^+ (J_bar M_bar^-1 (h_bar - J_bar^T f) - J_bar_dot nu_bar)
  + N_Lambda tau_0, tau_0 = h_bar_j - J_bar_j^T f - u_0, u_0 = K_p^j (q_j - q_j^d) + K_d^j qdot_j.
  With Lambda^+ Lambda + N_Lambda = 1 and M_bar block diagonal this is
      tau = h_bar_j - u_0 - J_bar_j^T f + Lambda^+ (Lambda u_0 + a(G f)),
      a(w) = J_bar_b M_bar_b^-1 (h_bar_b - w) - J_bar_dot nu_bar,   G = J_bar_b^T (eq. 10),
  and on the momentum constraint (16c) G f = Hdot* + m g e_3 it is tau_c - J_bar_j^T f with tau_c
  independent of f: the torque map of the QP (:class:`balancectl.controllers.wrench_qp.TorqueMap`).

The plant's viscous joint damping (plant.joint_damping, D: the URDF's <dynamics damping>; not the
paper's selection matrix B of eq. 1) is not in eq. (1)'s model; ``compensate_joint_damping`` (the
default) adds D qdot_j to the torques (:meth:`MomentumController.damping_compensated`), which
cancels it exactly when the control period is one physics step, and is held between ticks else.

Lambda^+ is the exact right pseudo-inverse Lambda^T (Lambda Lambda^T)^-1, with no damping: a
Tikhonov term of only 1e-10 x the mean eigenvalue of Lambda Lambda^T (cond 1.1e4 on the left foot at
home) was measured to leave |Lambda Lambda^+ - 1| = 3e-7, enough to break the constraint (15a) relies
on and to move the classical loop's zero eigenvalues to ~1e-5. Only if the Cholesky factorisation of
Lambda Lambda^T fails (a singular stance) is the damped inverse with delta = PINV_FALLBACK_DAMPING x
trace / rows used.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from balancectl.controllers import momentum_fast as fast
from balancectl.controllers.base import (
    Command,
    ControlContext,
    Controller,
)
from balancectl.controllers.momentum_fast import MomentumTerms, TickCore
from balancectl.controllers.momentum_lemma1 import (  # noqa: F401  (re-exported)
    PINV_FALLBACK_DAMPING,
    BarQuantities,
    authors_postural_matrices,
    bar_quantities,
    centroidal_joint_map,
    cholesky,
    cholesky_solve,
    com_following_map,
    lambda_and_damped_pinv,
    lambda_and_pinv,
    pinv_absolute,
    spd_solve,
)
from balancectl.controllers.momentum_raw import MomentumRaw
from balancectl.controllers.momentum_settings import MomentumSettings
from balancectl.controllers.momentum_setup import (  # noqa: F401  (re-exported)
    KERNELS,
    POSTURAL_DEFAULTS,
    POSTURAL_FORMS,
    POSTURE_REFERENCES,
    VARIANTS,
    ControllerSetupError,
    MomentumGains,
    choose_kernel,
    postural_form,
    postural_regularization,
    resolve_gains,
)
from balancectl.controllers.wrench_qp import (
    Friction,
    QPStatus,
    TorqueMap,
    WrenchQPBuilder,
    WrenchSolution,
    check_solver,
    sole_constraints,
    solve_wrench_qp,
)
from balancectl.errors import BalancectlError
from balancectl.model.pinocchio_model import GRAVITY, ModelQuantities
from balancectl.model.state import RobotState

try:  # the C kernel of the per-tick linear algebra (setup.py builds it; the Python path is the reference)
    from balancectl.controllers import _momentum_kernel
except ImportError:  # pragma: no cover - a source tree without the built extension
    _momentum_kernel = None  # type: ignore[assignment]

G0 = float(-GRAVITY[2])  # [m/s^2] the paper's g (z up)


# -- the controller ----------------------------------------------------------------------------
class MomentumController(Controller):
    """Nava et al. 2016, eqs. (11)-(19) (``classical``) and Lemma 2, eqs. (22)-(23) (``corrected``).

    ``ctx.settings`` (MomentumSettings): ``variant`` (classical | corrected), ``qp_solver`` (a qpsolvers name),
    ``kernel`` (``c``, the default when the extension is built, or ``python``: the same tick by
    numpy, the reference the C kernel is tested against),
    ``friction`` {mu, torsional_mu, f_min}, ``regularization`` (Tikhonov weight on the wrenches in
    the QP cost), ``posture_reference`` (fixed | follow_com: :meth:`posture_target`),
    ``compensate_joint_damping`` (:meth:`damping_compensated`), and, for
    programmatic use, ``q_j_desired`` (n,) [rad]: the postural reference q_j^d(0) (default: the
    posture at reset, as in Sec. III-B of the paper).

    ``postural`` selects the corrected variant's postural term u_0 (the integral is eq. 22's in
    every form; ``classical`` always uses eq. 15c's diagonal gains and ignores it). With
    e = q_j - q_j^d(t), edot = qdot_j - qdot_j^d(t):

    * ``paper`` (default): eq. (23) as printed, u_0 = Kbar_p N_Lambda M_bar_j e + Kbar_d N_Lambda
      M_bar_j edot, exact N_Lambda at the current state (gains ``kbar_p``, ``kbar_d``);
    * ``authors_matlab``: the custom MATLAB simulator behind Figs. 1, 2, 4 (mex-wholebodymodel
      8ba926e, matlab-src/torqueBalancing_matlab/StackOfTask_balancing/gainsAndConstraints_SoT.m
      and stackOfTaskController.m): u_0 = G_p e + G_d edot with the constant matrices of
      :func:`authors_postural_matrices` taken once at q_j^d = q_j(0) (damped eps 5e-6, tol 1e-8,
      c_p = c_d = 0.1); the torque (15a) keeps the exact Lambda^+ (their pinv(., 1e-8));
    * ``authors_simulink``: the Simulink torqueBalancing of WBI-Toolbox-controllers
      (src/balancingController.m, app/robots/icubGazeboSim/gains.m): the same G_p, G_d but at the
      current state, and the damped Lambda^+_eps (eps 0.01, tol 1e-5, c_p 0.1, c_d 0) in place of
      Lambda^+ everywhere in (15a), N_Lambda = 1 - Lambda^+_eps Lambda. Python path only;
    * ``diagonal``: u_0 = diag(kp_postural) e + diag(kd_postural) edot, eq. (15c)'s gains with
      eq. (22)'s integral: the integral correction of Lemma 2 alone.

    The ``authors_*`` forms take their diagonals from ``kp_postural`` and ``kd_postural``;
    ``postural_regularization`` {pinv_damping, pinv_tolerance, identity_stiffness,
    identity_damping} overrides :data:`POSTURAL_DEFAULTS`.
    """

    type_name = "momentum"
    settings_model = MomentumSettings
    actuation = "torque"

    def __init__(self, ctx: ControlContext, q_j_desired: np.ndarray | None = None) -> None:
        """``q_j_desired`` (n,) [rad], for programmatic use: the postural reference q_j^d(0)
        (None: the posture at reset, as in Sec. III-B of the paper)."""
        super().__init__(ctx)
        settings: MomentumSettings = ctx.settings  # type: ignore[assignment]
        self.settings = settings
        self.variant = settings.variant
        self.corrected = self.variant == "corrected"
        self.qp_solver = check_solver(settings.qp_solver)
        fr = settings.friction
        self.friction = Friction(mu=fr.mu, torsional_mu=fr.torsional_mu, f_min=fr.f_min)
        self.regularization = settings.regularization
        self.feet = tuple(ctx.contact_feet)
        if not self.feet or any(side not in self.robot.config.feet for side in self.feet):
            raise ControllerSetupError(
                f"contact feet {self.feet}: expected one or two of {sorted(self.robot.config.feet)}"
            )
        self.welded = bool(ctx.welded)
        if self.welded and len(self.feet) != 1:
            raise ControllerSetupError(
                "a welded stance (Assumption 1) needs exactly one contact foot"
            )
        self.gains = resolve_gains(self.robot, settings.gains, self.variant)
        self._q_d_option = q_j_desired
        self.posture_reference = settings.posture_reference
        self.follow_com = self.posture_reference == "follow_com"
        self.postural = postural_form(settings)
        self.postural_regularization = postural_regularization(settings, self.postural)
        kernel_opt = settings.kernel
        if self.postural == "authors_simulink":
            if kernel_opt == "c":
                raise ControllerSetupError(
                    "controller.kernel: c cannot run controller.postural: authors_simulink (its "
                    "damped Lambda^+ is in the Python path only); set controller.kernel: python"
                )
            kernel_opt = "python"
        self._kernel = choose_kernel(kernel_opt, self.n, len(self.feet))
        self.kernel_name = "c" if self._kernel is not None else "python"
        self._K_p = np.ascontiguousarray(self.gains.K_p, dtype=float)
        self._K_i = np.ascontiguousarray(self.gains.K_i, dtype=float)
        self.tau_max = self.robot.config.tau_max
        self._has_ki_com = bool(np.any(self.gains.ki_com))
        # the whole tick on the C kernel (_evaluate_fast): its case, and a kernel that has it
        self._fast = (
            self._kernel is not None
            and hasattr(self._kernel, "qp_rows")
            and not self.welded
            and self.qp_solver == "daqp"
            and not self._has_ki_com
        )
        self._build_contact_constraints()
        self._gravity_wrench = np.zeros(6)
        self._gravity_wrench[2] = self.robot.model.mass * G0  # m g e_3
        self._ones_n = np.ones(self.n)
        self._zero_n = np.zeros(self.n)
        # controller.compensate_joint_damping: the plant's D (None: nothing to compensate)
        D = ctx.joint_damping
        self.D_comp = (
            np.asarray(D, dtype=float).copy()
            if settings.compensate_joint_damping and D is not None and np.any(D)
            else None
        )
        self._before_reset()

    def _before_reset(self) -> None:
        """What :meth:`reset` sets, as it stands until then (q_j^d the home posture)."""
        self.q_j_desired = self.robot.config.q_home.copy()
        self.kd_postural = (
            self.gains.kd_postural if self.gains.kd_postural is not None else np.zeros(self.n)
        )
        self.JG_omega_d = np.zeros((3, self.n))
        self.G_p = np.zeros((self.n, self.n))  # authors_matlab: u_0 = G_p e + G_d edot
        self.G_d = np.zeros((self.n, self.n))
        self.Q_com = np.zeros((self.n, 3))  # follow_com: q_j^d(t) - q_j^d(0) = Q_com dx_com^d
        self._x_com_d0 = np.zeros(3)
        self._I_omega = np.zeros(3)
        self._I_com = np.zeros(3)
        self._reset_done = False

    def _build_contact_constraints(self) -> None:
        """The QP's contact constraints (eqs. 17-19 per sole, :func:`sole_constraints`) as one
        block-diagonal matrix over the feet, and the QP builder with its buffers."""
        cfg = self.robot.config
        self._sole = {
            side: sole_constraints(cfg.feet[side].rectangle, self.friction) for side in self.feet
        }
        rows = sum(C.shape[0] for C, _ in self._sole.values())
        # world_constraints of every foot as one product C_sole_blkdiag @ blkdiag(R_k^T, R_k^T, ...)
        # (the same bits: the other blocks add exact zeros)
        k = len(self.feet)
        self._C_sole_blkdiag = np.zeros((rows, 6 * k))
        r0 = 0
        for i, side in enumerate(self.feet):
            C_sole = self._sole[side][0]
            self._C_sole_blkdiag[r0 : r0 + C_sole.shape[0], 6 * i : 6 * i + 6] = C_sole
            r0 += C_sole.shape[0]
        self._R_T_blkdiag = np.zeros((6 * k, 6 * k))
        self._d = np.concatenate([self._sole[side][1] for side in self.feet])
        self._builder = WrenchQPBuilder(6 * len(self.feet), rows, self.tau_max, self.regularization)

    # -- set-up at the first tick ------------------------------------------------------------
    def reset(self, t: float, state: RobotState, mq: ModelQuantities) -> None:
        """q_j^d (the option, else the posture now), J_G^w(q_j^d) of eq. (22) rotated to the stance
        sole's orientation now, the critical default K_d^j, zero integrals (eq. 11b's angular part
        starts at 0; eq. 22's is in closed form), and for ``follow_com`` the map Q_com."""
        q_d = state.q_j if self._q_d_option is None else self._q_d_option
        self.q_j_desired = np.array(q_d, dtype=float).reshape(self.n)
        side = self.feet[0]
        JG = centroidal_joint_map(self.robot, self.q_j_desired, side)
        self.JG_omega_d = mq.feet[side].R @ JG[3:]
        if self.follow_com:
            mq_d = mq
            if self._q_d_option is not None:  # q_j^d is not the posture now: stand at q_j^d
                s_d = self.robot.standing_state(self.q_j_desired, support=side)
                mq_d = self.robot.model.compute(s_d)
            self.Q_com = com_following_map(bar_quantities(mq_d, self.feet))
            self._x_com_d0 = self.ctx.references.com(t).p.copy()
        if self.gains.kd_postural is None:
            s_d = self.robot.standing_state(self.q_j_desired, support=side)
            M_bar_j_d = bar_quantities(self.robot.model.compute(s_d), (side,)).M_bar_j
            self.kd_postural = 2.0 * np.sqrt(self.gains.kp_postural * np.diag(M_bar_j_d))
        if self.postural == "authors_matlab":  # taken once at q_j(0) = q_j^d, every contact foot
            mq_0 = mq
            if self._q_d_option is not None:
                mq_0 = self.robot.model.compute(
                    self.robot.standing_state(self.q_j_desired, support=side)
                )
            bar_0 = bar_quantities(mq_0, self.feet)
            self.G_p, self.G_d, _ = authors_postural_matrices(
                bar_0.M_bar_j,
                bar_0.J_bar_j,
                self.gains.kp_postural,
                self.kd_postural,
                self.postural_regularization,
            )
        self._I_omega = np.zeros(3)
        self._I_com = np.zeros(3)
        self._reset_done = True

    def posture_target(self, ref_p: np.ndarray, ref_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q_j^d(t), qdot_j^d(t)) for the CoM reference (x_com^d(t), xdot_com^d(t)).

        ``fixed`` (the paper, Sec. III-B): (q_j(0), 0). ``follow_com``: q_j^d(0) + Q (x^d(t) -
        x^d(0)) and Q xdot^d(t), with Q of :func:`com_following_map`, so that the posture reference
        is (to first order) a posture whose CoM is the CoM reference. Not in the paper: with q_j^d
        fixed, the equilibrium of Lemma 2 for a displaced CoM lies far from q_j^d (README, Nava).
        """
        if not self.follow_com:
            return self.q_j_desired, self._zero_n
        dx = ref_p - self._x_com_d0
        return self.q_j_desired + self.Q_com @ dx, self.Q_com @ ref_v

    def integrals(
        self, state: RobotState, mq: ModelQuantities, p_com_desired: np.ndarray
    ) -> np.ndarray:
        """I_H~ (6,): [m (x_com - x_com^d); I_w] with I_w of eq. (22) (corrected, closed form) or the
        running integral of eq. (11b) (classical)."""
        I_H = np.empty(6)
        I_H[:3] = mq.mass * (mq.p_com - p_com_desired)
        I_H[3:] = self.angular_integral(state, self.q_j_desired)
        return I_H

    def angular_integral(self, state: RobotState, q_d: np.ndarray) -> np.ndarray:
        """I_w (3,) [kg m^2]: eq. (22) for the corrected variant, J_G^w(q_j^d(0)) (q_j -
        q_j^d(0)) with its matrix constant (``q_d`` = q_j^d(t) is q_j^d(0) unless
        ``follow_com``), else the running integral of eq. (11b), advanced by :meth:`step`."""
        if self.corrected:
            return self.JG_omega_d @ (
                state.q_j - (q_d if not self.follow_com else self.q_j_desired)
            )
        return self._I_omega

    def model_pass(self, mq: ModelQuantities) -> MomentumRaw:
        """``mq.momentum_raw``, Pinocchio's one pass for the C kernel, taken before the tick reads
        ``mq.H`` or ``mq.p_com``. The model keeps the first value a quantity gets, and this pass
        computes H and p_com too (rounded unlike ``_kinematics``, ``_centroidal``: ~1e-16), so
        calling it first gives the tick the pass's H and p_com, whatever order the code below
        reads them in. What the runner read before the tick (p_com at the first tick, to anchor
        the references) stays as read: one definition of H and p_com in the model layer would
        remove that too, and would change the logs' last bits (benchmarks/compare_logs.py)."""
        return mq.momentum_raw  # type: ignore[no-any-return]

    def momentum_rate_reference(
        self, state: RobotState, mq: ModelQuantities, ref: Any, q_d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(H^d, H~, I_H~, Hdot*) of eq. (11a) for the CoM reference ``ref`` (p, v, a):

            H^d = [m xdot_com^d; 0],  H~ = H - H^d,  Hdot* = Hdot^d - K_p H~ - K_i I_H~,

        Hdot^d = [m xddot_com^d; 0], I_H~ = [m (x_com - x_com^d); I_w] with I_w of eq. (22)
        (corrected: J_G^w(q_j^d(0)) (q_j - q_j^d(0)), its matrix constant) or the running
        integral of eq. (11b) (classical); ``ki_com`` (not in the paper) subtracts
        ki_com m int (x_com - x_com^d) dt from the linear part. ``q_d`` is q_j^d(t)."""
        m = mq.mass
        I_w = self.angular_integral(state, q_d)
        H_d = np.zeros(6)
        H_d[:3] = m * ref.v
        H_tilde = mq.H - H_d
        I_H = np.concatenate([(mq.p_com - ref.p) * m, I_w])
        Hdot_star = -self._K_p * H_tilde - self._K_i * I_H
        Hdot_star[:3] += m * ref.a  # Hdot^d (its angular part is 0)
        if self._has_ki_com:
            Hdot_star[:3] -= self.gains.ki_com * (m * self._I_com)
        return H_d, H_tilde, I_H, Hdot_star

    # -- one tick ---------------------------------------------------------------------------
    def evaluate(self, t: float, state: RobotState, mq: ModelQuantities) -> MomentumTerms:
        """The tick's terms without advancing any integrator (the linearisation calls this)."""
        if not self._reset_done:
            raise BalancectlError("MomentumController.evaluate before reset")
        if self._fast:
            terms = self._evaluate_fast(t, state, mq)
            if terms is not None:
                return terms
        return self._evaluate(t, state, mq)

    def _evaluate_fast(
        self, t: float, state: RobotState, mq: ModelQuantities
    ) -> MomentumTerms | None:
        """The tick on the C kernel, or None (:func:`momentum_fast.evaluate_fast`)."""
        return fast.evaluate_fast(self, t, state, mq)

    def _evaluate(self, t: float, state: RobotState, mq: ModelQuantities) -> MomentumTerms:
        """The tick in numpy around the core (C kernel or Python path); the reference of
        :meth:`_evaluate_fast`."""
        ref = self.ctx.references.com(t)
        q_d, dq_d = self.posture_target(ref.p, ref.v)
        e = state.q_j - q_d  # [q_j - q_j^d, qdot_j - qdot_j^d]: the postural errors
        de = state.dq_j - dq_d if self.follow_com else state.dq_j
        raw = self.model_pass(mq) if self._kernel is not None else None
        H_d, H_tilde, I_H, Hdot_star = self.momentum_rate_reference(state, mq, ref, q_d)
        wrench_target = Hdot_star + self._gravity_wrench  # eq. (10): G f = Hdot* + m g e_3

        if raw is not None:
            core = self._core_kernel(raw, mq, wrench_target, e, de)
        else:
            core = self._core_python(mq, wrench_target, e, de)
        tau_c, T_f = core.torque_map

        solution = self._contact_wrenches(mq, raw, core, wrench_target)
        f = solution.f
        Jf = T_f @ f
        np.negative(Jf, out=Jf)  # J_bar_j^T f
        if solution.status in (QPStatus.OK, QPStatus.NOT_USED):
            tau = tau_c - Jf  # G f = wrench_target (to CHECK_TOLERANCE)
        else:  # the relaxation misses (16c): eq. (15a) with the wrenches actually chosen
            if core.bar is None:  # the C path keeps no Lambda: the reference path, this tick only
                core = self._core_python(mq, wrench_target, e, de)
            bar, Lambda, Lambda_pinv = core.bar, core.Lambda, core.Lambda_pinv
            assert bar is not None and Lambda is not None and Lambda_pinv is not None
            assert core.u_0 is not None
            Lu = (
                Lambda @ core.u_0
                + bar.a_drift
                + bar.J_bar_b @ bar.Mb_inv_vec(wrench_target - bar.G @ f)
            )
            tau = core.h_u - Jf + Lambda_pinv @ Lu
        h_u = core.h_u
        tau_0 = h_u - Jf  # eq. (15c)
        return MomentumTerms(
            tau,
            f,
            H_tilde,
            I_H,
            Hdot_star,
            H_d,
            tau_0,
            ref.p,
            q_d,
            core.torque_map,
            solution,
            core.G,
        )

    def _contact_wrenches(
        self,
        mq: ModelQuantities,
        raw: MomentumRaw | None,
        core: TickCore,
        wrench_target: np.ndarray,
    ) -> WrenchSolution:
        """The contact wrenches f for G f = ``wrench_target`` (= Hdot* + m g e_3): eq. (13) on a
        welded foot, f = J_bar_b^-T wrench_target with J_bar_b^-T = [1, 0; -S(r), 1]; the QP of
        eqs. (16)-(19) otherwise (its rows in the builder's buffers, which the C core filled)."""
        if self.welded:
            f = wrench_target.copy()
            f[3:] -= np.cross(core.r_feet[0], wrench_target[:3])
            return WrenchSolution(f, QPStatus.NOT_USED, 0.0, 0.0, -np.inf)
        R_T = self._R_T_blkdiag
        for i, side in enumerate(self.feet):
            RT = mq.feet[side].R.T if raw is None else raw.T_sole[side][:3, :3].T
            R_T[6 * i : 6 * i + 3, 6 * i : 6 * i + 3] = RT
            R_T[6 * i + 3 : 6 * i + 6, 6 * i + 3 : 6 * i + 6] = RT
        C = self._builder.contact_rows  # the contact rows, written in place
        np.matmul(self._C_sole_blkdiag, R_T, out=C)
        # filled: the kernel wrote the cost and the rows into the builder's own buffers
        filled = raw is not None and core.torque_map.T_f is self._builder.torque_rows
        qp = self._builder.build(core.torque_map, core.G, wrench_target, C, self._d, filled)
        return solve_wrench_qp(qp, self.qp_solver)

    def _postural_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """The diagonals (gp, gd) of u_0 = gp * e + gd * edot (``diagonal``, ``classical``), or of
        Kbar in eq. (23) (``paper``)."""
        g = self.gains
        if self.postural == "paper":
            return g.kbar_p, g.kbar_d
        return g.kp_postural, self.kd_postural

    def _core_python(
        self, mq: ModelQuantities, wrench_target: np.ndarray, e: np.ndarray, de: np.ndarray
    ) -> TickCore:
        """Lemma 1, Lambda and Lambda^+, u_0 (eq. 15c, or eq. 23 for corrected) and the torque map,
        by numpy: the reference path."""
        # a_drift here is J_bar_b M_bar_b^-1 (h_bar_b - wrench_target) - J_bar_dot nu_bar
        bar = bar_quantities(mq, self.feet, wrench_target)
        if self.postural == "authors_simulink":  # damped Lambda^+ everywhere, G_p, G_d now
            G_p, G_d, Lambda_pinv = authors_postural_matrices(
                bar.M_bar_j,
                bar.J_bar_j,
                self.gains.kp_postural,
                self.kd_postural,
                self.postural_regularization,
            )
            Lambda = np.ascontiguousarray(cholesky_solve(cholesky(bar.M_bar_j), bar.J_bar_j.T).T)
            u_0 = G_p @ e
            u_0 += G_d @ de
        elif self.postural == "authors_matlab":
            Lambda, Lambda_pinv = lambda_and_pinv(bar.M_bar_j, bar.J_bar_j)
            u_0 = self.G_p @ e
            u_0 += self.G_d @ de
        else:
            Lambda, Lambda_pinv = lambda_and_pinv(bar.M_bar_j, bar.J_bar_j)
            u_0 = self._u0_diagonal_or_paper(bar, Lambda, Lambda_pinv, e, de)
        # eq. (15a) with (15c), using Lambda^+ Lambda + N_Lambda = 1 (module docstring):
        #   tau = h_bar_j - u_0 - J_bar_j^T f + Lambda^+ (Lambda u_0 + a(G f)),
        # on (16c), G f = wrench_target, so tau(f) = tau_c - J_bar_j^T f with tau_c below.
        Lu = Lambda @ u_0
        Lu += bar.a_drift
        h_u = bar.h_bar_j - u_0
        tau_c = h_u + Lambda_pinv @ Lu
        return TickCore(
            TorqueMap(tau_c, bar.J_bar_j.T * -1.0),
            bar.G,
            h_u,
            bar.r_feet,
            bar,
            Lambda,
            Lambda_pinv,
            u_0,
        )

    def _u0_diagonal_or_paper(
        self,
        bar: BarQuantities,
        Lambda: np.ndarray,
        Lambda_pinv: np.ndarray,
        e: np.ndarray,
        de: np.ndarray,
    ) -> np.ndarray:
        """u_0 of eq. (15c) (diagonal gains) or of eq. (23) (``paper``)."""
        gp, gd = self._postural_gains()
        if self.postural == "paper":  # eq. (23): K^j = Kbar N_Lambda M_bar_j
            E = np.empty((self.n, 2))
            E[:, 0] = e
            E[:, 1] = de
            Y = bar.M_bar_j @ E
            Y -= Lambda_pinv @ (Lambda @ Y)  # N_Lambda M_bar_j [e, qdot]
            u_0 = gp * Y[:, 0]
            u_0 += gd * Y[:, 1]
        else:
            u_0 = gp * e
            u_0 += gd * de
        return u_0

    def _core_kernel(
        self,
        raw: MomentumRaw,
        mq: ModelQuantities,
        wrench_target: np.ndarray,
        e: np.ndarray,
        de: np.ndarray,
    ) -> TickCore:
        """:meth:`_core_python` by the C kernel (:func:`momentum_fast.core_kernel`)."""
        return fast.core_kernel(self, raw, mq, wrench_target, e, de)

    def damping_compensated(self, tau: np.ndarray, dq_j: np.ndarray) -> np.ndarray:
        """tau + D qdot_j (controller.compensate_joint_damping): the plant applies tau - D qdot_j
        (plant.joint_damping), which eq. (1)'s rigid-body model M nudot + h = B tau + J^T f
        (B: the paper's selection matrix) lacks; the sum makes the torque the joints receive the
        model's tau at the tick (held until the next tick, while qdot_j moves). ``tau`` itself
        when there is nothing to compensate."""
        if self.D_comp is None:
            return tau
        return tau + self.D_comp * dq_j

    def step(self, t: float, state: RobotState, mq: ModelQuantities) -> Command:
        terms = self.evaluate(t, state, mq)
        dt = self.ctx.dt_control
        if not self.corrected:  # eq. (11b), angular part (explicit Euler over the control period)
            self._I_omega = self._I_omega + dt * terms.H_tilde[3:]
        if self._has_ki_com:
            self._I_com = self._I_com + dt * (mq.p_com - terms.com_desired)
        sol = terms.solution
        f = terms.f
        wrench = {side: f[6 * i : 6 * i + 6] for i, side in enumerate(self.feet)}
        Hdot_residual = terms.Hdot_residual
        if Hdot_residual is None:
            Hdot_residual = terms.G @ f  # G f - m g e_3 - Hdot*: what (16c) misses
            Hdot_residual -= self._gravity_wrench
            Hdot_residual -= terms.Hdot_star
        tau = self.damping_compensated(terms.tau, state.dq_j)
        n_saturated = terms.n_saturated if tau is terms.tau else None
        if n_saturated is None:
            n_saturated = int(np.count_nonzero(np.abs(tau) > self.tau_max))
        signals = {
            "H_tilde": terms.H_tilde,
            "I_H": terms.I_H,
            "Hdot_star": terms.Hdot_star,
            "Hdot_residual": Hdot_residual,
            "tau_0": terms.tau_0,
            "qp_status": int(sol.status),
            "qp_solve_time": float(sol.solve_time),
            "tau_saturated": n_saturated,
        }
        return Command(
            tau=tau,
            q_j_desired=terms.q_j_desired,
            com_desired=terms.com_desired,
            momentum_desired=terms.H_d,
            wrench_desired=wrench,
            signals=signals,
        )
