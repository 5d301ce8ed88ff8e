"""TSID's inverse-dynamics balance controller (stack-of-tasks/tsid 1.10.0, Del Prete et al.),
re-implemented on Pinocchio through balancectl's model quantities and solved by quadprog
(why not the ``tsid`` wheel: balancectl_tsid/settings.py).

One tick is one QP, in the variables of TSID's ``InverseDynamicsFormulationAccForce``
(src/formulations/inverse-dynamics-formulation-acc-force.cpp), x = [dv; f]: dv (6+n) the
generalised acceleration (balancectl's mixed coordinates), f (12 per contact) the 3-D forces at
the four sole corners of each contact foot, in its sole frame (``Contact6d``,
src/contacts/contact-6d.cpp). With X_k = blkdiag(R_k, R_k) G_k, G_k = [1 1 1 1; [p_i]x]
(``Contact6d::updateForceGeneratorMatrix``: corner p_i in the sole frame), w_k = X_k f_k is the
ground-on-foot wrench at the sole origin, world axes, and J_c,k = X_k^T J_k maps f_k to
generalised forces (``computeProblemData``: m_Jc = T^T J). With S the actuated-row selector:

    M dv + h = S^T tau + J_c^T f                                      full dynamics   (D)

* equalities (TSID's priority level 0):
    [M_u  -J_c,u^T] x = -h_u          the 6 unactuated rows of (D)   (``m_baseDynamics``)  (E1)
    J_k dv = a*_k - Jdot_k v          each contact's motion task      (``Contact6d`` motion) (E2)
    a*_k = -K_p,c e_k - K_d,c J_k v,  e_k = [p_k - p_k^0; log3(R_k R_k^0^T)]
* cost (level 1), sum_i w_i |A_i x - b_i|^2 + eps |x|^2 (eps: the Hessian regularization of
  ``SolverHQuadProgFast``):
    CoM      J_com dv - (xddot^d - K_p (x - x^d) - K_d (xdot - xdot^d) - Jdot_com v)
             (src/tasks/task-com-equality.cpp ``TaskComEquality::compute``)
    posture  dv_j - (-K_p,j (q_j - q_j^0) - K_d,j qdot_j)  (task-joint-posture.cpp)
    AM       A_w dv - (-K_am L - Adot_w v), L = A_w v     (task-angular-momentum-equality.cpp:
             ``TaskAMEquality`` has no position term, dL^d = -K_p (L - L^d) + dL_ref)
    foot     swing sole: J dv - (a^d - K_p e - K_d (J v - v^d) - Jdot v), the position
             reference the scenario's references.swing_foot (held at its start by default),
             the orientation held     (task-se3-equality.cpp, tsid_biped.py's leftFootTask)
    force    W (G_k f_k - w_ref,k), W = diag(1, 1, 1e-3, 2, 2, 2)  (``Contact6d`` force
             regularization task, m_weightForceRegTask)
* inequalities (level 0):
    per corner and tangent t in {t1, t2}: |t . f_i| <= mu n . f_i     (``Contact6d::
        updateForceInequalityConstraints``: rows (+-t - mu n)^T f_i <= 0; n = e_z of the sole)
    f_min <= sum_i n . f_i <= f_max                                     (the 17th row)
    -tau_max <= M_a dv + h_a - J_c,a^T f + D qdot_j <= tau_max          (task-actuation-bounds.cpp
        added by ``addActuationTask``: rows in x through the actuated rows of D; D qdot_j the
        joint-damping compensation step() adds, so that the torque sent is within the limits)
  The CoP lies in the sole because every corner force has n . f_i >= 0 (sum of each pair of
  pyramid rows), so the CoP is a convex combination of the corners.
* torques, ``InverseDynamicsFormulationAccForce::getActuatorForces``: tau = M_a dv + h_a -
  J_c,a^T f, the n actuated rows of (D).

Where this departs from TSID, and why:

* frames: TSID's TaskSE3Equality works in the LOCAL frame of the sole; balancectl's sole
  Jacobians are world-aligned at the sole origin (``FootQuantities``), so the contact and foot
  errors are world-aligned (position p - p^0, orientation log3(R R0^T)). For a sole at rest on
  the ground the two differ by the rotation R only, the same for every term;
* a single QP, not TSID's hierarchy: TSID's level 0 holds only constraints and its level 1 the
  weighted tasks, which is exactly one weighted QP with constraints, as here;
* the force regularization's reference: TSID's Contact6d defaults to w_ref = 0; here it is the
  robot's weight shared by the contacts, m g / k on the sole normal (a standing robot's wrench).
  With the weight 1e-5 (1e-8 on the normal force) the two differ in no figure;
* the torque bounds use the robot's limits x ``torque_scaling`` (1), not TSID demo's 1.45 x the
  URDF's effort limits: balancectl's runner saturates at the limits;
* a welded stance foot (stance.stance_contact: welded) is a contact like any other: its
  pyramid, normal-force bounds and sole stay, as on a real foot, though the plant would hold any
  wrench there;
* TSID's joint-bounds task is off in its biped demo (w_joint_bounds = 0) and absent here;
* a QP that quadprog finds infeasible is solved again without the torque bounds (qp_status 1);
  if that fails too, the previous torque is held (qp_status 2); a Hessian quadprog finds not
  positive definite holds it too (qp_status 3). TSID returns the failure.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import quadprog

from balancectl.controllers.base import Command, ControlContext, Controller, broadcast_gain
from balancectl.controllers.references import Sample
from balancectl.errors import BalancectlError
from balancectl.model.pinocchio_model import GRAVITY, ModelQuantities
from balancectl.model.rotations import skew
from balancectl.model.state import RobotState
from balancectl_tsid.settings import TsidSettings

# Contact6d's force-regularization weights on the sole wrench [F_x, F_y, F_z, M_x, M_y, M_z]
# (contact-6d.cpp, Contact6d::init: m_weightForceRegTask << 1, 1, 1e-3, 2, 2, 2).
FORCE_REG_AXES = np.array([1.0, 1.0, 1e-3, 2.0, 2.0, 2.0])
N_CORNERS = 4
# qp_status (settings.py's signal): solved; solved without the torque bounds; infeasible even
# without them; quadprog refused the Hessian as not positive definite. 2 and 3 hold the last tau.
QP_SOLVED, QP_RELAXED, QP_INFEASIBLE, QP_NOT_POSITIVE_DEFINITE = 0, 1, 2, 3


class TsidSetupError(BalancectlError):
    """The controller cannot be built for this stance."""


def pd_gains(omega: np.ndarray | float, zeta: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """K_p = omega^2 [1/s^2], K_d = 2 zeta omega [1/s]: the loop edd + K_d ed + K_p e = 0 has
    natural frequency omega and damping ratio zeta."""
    w = np.asarray(omega, dtype=float)
    return w * w, 2.0 * np.asarray(zeta, dtype=float) * w


def generator_matrix(corners: np.ndarray) -> np.ndarray:
    """G (6, 12): the sole wrench [F; M] at the sole origin of the four corner forces f_i (sole
    frame), corners (4, 2) [m] in the sole plane (``Contact6d::updateForceGeneratorMatrix``)."""
    G = np.zeros((6, 3 * N_CORNERS))
    for i, (x, y) in enumerate(corners):
        G[:3, 3 * i : 3 * i + 3] = np.eye(3)
        G[3:, 3 * i : 3 * i + 3] = skew(np.array([x, y, 0.0]))
    return G


def force_inequalities(mu: float) -> np.ndarray:
    """B (17, 12) of ``Contact6d::updateForceInequalityConstraints`` for n = e_z of the sole:
    rows 0-15 are (+-t - mu n)^T f_i <= 0 for t1 = n x e_x, t2 = n x t1; row 16 is sum n . f_i
    (bounded by f_min, f_max)."""
    n = np.array([0.0, 0.0, 1.0])
    t1 = np.cross(n, [1.0, 0.0, 0.0])
    t2 = np.cross(n, t1)
    block = np.array([-t1 - mu * n, t1 - mu * n, -t2 - mu * n, t2 - mu * n])
    B = np.zeros((4 * N_CORNERS + 1, 3 * N_CORNERS))
    for i in range(N_CORNERS):
        B[4 * i : 4 * i + 4, 3 * i : 3 * i + 3] = block
        B[-1, 3 * i : 3 * i + 3] = n
    return B


def pose_error(p: np.ndarray, R: np.ndarray, p_ref: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
    """e = [p - p_ref; log3(R R_ref^T)] (6,), world axes [m; rad]."""
    return np.concatenate([p - p_ref, pin.log3(R @ R_ref.T)])


@dataclass
class TsidProblem:
    """One tick's QP: minimise 1/2 x^T H x - g^T x s.t. A_eq x = b_eq, C_in x >= d_in (the
    torque rows last, ``n_torque`` of them), x = [dv; f]. Built apart from its solution, so that
    a test can inspect it."""

    H: np.ndarray
    g: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    C_in: np.ndarray
    d_in: np.ndarray
    n_torque: int
    # the pieces the torque and the checks need
    M: np.ndarray
    h: np.ndarray
    Jc: np.ndarray  # (12k, 6+n): J_c = X^T J, stacked over the contacts
    X: list[np.ndarray]  # per contact (6, 12): f_k -> world wrench at the sole origin
    a_com_star: np.ndarray  # (3,) xddot^* of the CoM task
    a_contact_star: np.ndarray  # (6k,) a*_k of the contact tasks: J_k dv + Jdot_k v = a*_k
    a_foot_star: dict[str, np.ndarray]  # swing foot -> (6,) a^* of its task (empty: none)
    com_ref: Sample  # the tick's CoM reference (p, v, a), evaluated once: the task and the log


@dataclass
class TsidSolution:
    dv: np.ndarray
    f: np.ndarray
    tau: np.ndarray
    status: int  # QP_SOLVED, QP_RELAXED, QP_INFEASIBLE or QP_NOT_POSITIVE_DEFINITE
    n_active: int
    solve_time: float


class TsidController(Controller):
    """TSID's InverseDynamicsFormulationAccForce on balancectl's model (module docstring)."""

    type_name = "tsid"
    settings_model = TsidSettings
    actuation = "torque"

    def __init__(self, ctx: ControlContext) -> None:
        super().__init__(ctx)
        s: TsidSettings = ctx.settings  # type: ignore[assignment]
        self.settings = s
        cfg = self.robot.config
        self.feet = tuple(ctx.contact_feet)
        if not self.feet or any(side not in cfg.feet for side in self.feet):
            raise TsidSetupError(
                f"stance.feet: contact feet {list(self.feet)} for robot {cfg.name}, expected "
                f"'both' or one of {sorted(cfg.feet)} (the feet of models/{cfg.name}.yaml)"
            )
        self.swing = tuple(side for side in cfg.feet if side not in self.feet)
        g = s.gains
        self.kp_com, self.kd_com = pd_gains(g.omega_com, g.zeta_com)
        omega_j = broadcast_gain(
            g.omega_posture, self.n, cfg.joints, "controller.gains.omega_posture"
        )
        self.kp_j, self.kd_j = pd_gains(omega_j, g.zeta_posture)
        self.k_am = broadcast_gain(g.k_am, 3, None, "controller.gains.k_am")
        self.kp_c, self.kd_c = pd_gains(g.omega_contact, g.zeta_contact)
        self.kp_foot, self.kd_foot = pd_gains(g.omega_foot, g.zeta_foot)
        self.tau_max = s.torque_scaling * cfg.tau_max
        self.G = {k: generator_matrix(cfg.feet[k].rectangle.corners) for k in self.feet}
        self.B = force_inequalities(s.contact.mu)
        self.mass = self.robot.model.mass
        D = ctx.joint_damping
        self.D_comp = (
            np.asarray(D, dtype=float).copy()
            if s.compensate_joint_damping and D is not None and np.any(D)
            else None
        )
        self.q_j_ref = cfg.q_home.copy()
        self.sole_ref: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.tau_last = np.zeros(self.n)

    # -- reset: TSID's references are the state at t = 0 (tsid_biped.py: q0, the feet poses)
    def reset(self, t: float, state: RobotState, mq: ModelQuantities) -> None:
        self.q_j_ref = state.q_j.copy()
        self.sole_ref = {k: (f.p.copy(), f.R.copy()) for k, f in mq.feet.items()}
        self.tau_last = mq.g[6:].copy()

    # -- the QP
    def build(self, t: float, state: RobotState, mq: ModelQuantities) -> TsidProblem:
        """The tick's QP: :meth:`equalities` (E1, E2), :meth:`cost`, :meth:`inequalities`."""
        nu = state.nu
        X, Jc_rows, a_c = [], [], []
        for side in self.feet:
            foot = mq.feet[side]
            Xk = np.zeros((6, 6))
            Xk[:3, :3] = foot.R
            Xk[3:, 3:] = foot.R
            Xk = Xk @ self.G[side]
            X.append(Xk)
            Jc_rows.append(Xk.T @ foot.J)
            p0, R0 = self.sole_ref[side]
            e = pose_error(foot.p, foot.R, p0, R0)
            a_c.append(-self.kp_c * e - self.kd_c * (foot.J @ nu))  # a*_k of (E2)
        Jc = np.concatenate(Jc_rows)
        A_eq, b_eq = self.equalities(mq, Jc, a_c)
        com_ref = self.ctx.references.com(t)
        H, g, a_com, a_foot = self.cost(t, state, mq, com_ref)
        C, d = self.inequalities(state, mq, Jc)
        return TsidProblem(
            H,
            g,
            A_eq,
            b_eq,
            C,
            d,
            2 * self.n,
            mq.M,
            mq.h,
            Jc,
            X,
            a_com,
            np.concatenate(a_c),
            a_foot,
            com_ref,
        )

    def equalities(
        self, mq: ModelQuantities, Jc: np.ndarray, a_c: list[np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """A_eq x = b_eq, x = [dv; f] (module docstring, TSID's level 0):

        [M_u  -J_c,u^T] x = -h_u                  the 6 base rows of (D)          (E1)
        [J_k  0] x = a*_k - Jdot_k v, each contact k                               (E2)
        """
        nv, k = 6 + self.n, len(self.feet)
        A_eq = np.zeros((6 + 6 * k, nv + 12 * k))
        b_eq = np.zeros(6 + 6 * k)
        A_eq[:6, :nv] = mq.M[:6]
        A_eq[:6, nv:] = -Jc[:, :6].T
        b_eq[:6] = -mq.h[:6]
        for i, side in enumerate(self.feet):
            foot = mq.feet[side]
            A_eq[6 + 6 * i : 12 + 6 * i, :nv] = foot.J
            b_eq[6 + 6 * i : 12 + 6 * i] = a_c[i] - foot.Jdot_nu
        return A_eq, b_eq

    def cost(
        self, t: float, state: RobotState, mq: ModelQuantities, ref: Sample
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """H, g of 1/2 x^T H x - g^T x = 1/2 sum_i w_i |A_i x - b_i|^2 + eps/2 |x|^2 + const:
        H = sum w_i A_i^T A_i + eps 1, g = sum w_i A_i^T b_i, over the module docstring's tasks

            CoM      A = [J_com 0],  b = xddot^* - Jdot_com v,
                     xddot^* = xddot^d - K_p (x - x^d) - K_d (xdot - xdot^d)
            posture  A = [0 1 0],    b = -K_p,j (q_j - q_j^0) - K_d,j qdot_j
            AM       A = [A_w 0],    b = -K_am L - Adot_w v
            foot     A = [J 0],      b = a^* - Jdot v, a^* = a^d - K_p e - K_d (J v - v^d)
            force    A = [0 W G_k],  b = W w_ref,k

        ``ref``: the tick's CoM reference (x^d, xdot^d, xddot^d). Also returns xddot^* and each
        swing foot's a^* (the tests' task residuals)."""
        s, w, nu = self.settings, self.settings.weights, state.nu
        n, nv, k = self.n, 6 + self.n, len(self.feet)
        nx = nv + 12 * k
        H = np.zeros((nx, nx))
        g = np.zeros(nx)
        a_com = ref.a - self.kp_com * (mq.p_com - ref.p) - self.kd_com * (mq.v_com - ref.v)
        J = mq.J_com
        H[:nv, :nv] += w.com * J.T @ J
        g[:nv] += w.com * J.T @ (a_com - mq.Jdot_nu_com)
        a_j = -self.kp_j * (state.q_j - self.q_j_ref) - self.kd_j * state.dq_j
        H[6:nv, 6:nv] += w.posture * np.eye(n)
        g[6:nv] += w.posture * a_j
        if w.am > 0:
            A_w = mq.A[3:6]
            dL = -self.k_am * mq.H[3:6]
            H[:nv, :nv] += w.am * A_w.T @ A_w
            g[:nv] += w.am * A_w.T @ (dL - mq.Adot_nu[3:6])
        a_foot: dict[str, np.ndarray] = {}
        for side in self.swing if w.foot > 0 else ():  # the scenario's swing position, R held
            foot = mq.feet[side]
            sw = self.ctx.references.swing_foot(t)
            e = pose_error(foot.p, foot.R, sw.p, self.sole_ref[side][1])
            v_ref = np.concatenate([sw.v, np.zeros(3)])
            a_ref = np.concatenate([sw.a, np.zeros(3)])
            a_foot[side] = a_ref - self.kp_foot * e - self.kd_foot * (foot.J @ nu - v_ref)
            H[:nv, :nv] += w.foot * foot.J.T @ foot.J
            g[:nv] += w.foot * foot.J.T @ (a_foot[side] - foot.Jdot_nu)
        f_ref = np.zeros(6)
        f_ref[2] = self.mass * -GRAVITY[2] / k
        for i, side in enumerate(self.feet):
            A_r = FORCE_REG_AXES[:, None] * self.G[side]
            sl = slice(nv + 12 * i, nv + 12 * i + 12)
            H[sl, sl] += w.force_regularization * A_r.T @ A_r
            g[sl] += w.force_regularization * A_r.T @ (FORCE_REG_AXES * f_ref)
        H[np.diag_indices(nx)] += s.hessian_regularization
        return H, g, a_com, a_foot

    def tau_compensation(self, state: RobotState) -> np.ndarray:
        """D qdot_j, the joint-damping torque step() adds to the QP's tau (zero when off)."""
        return np.zeros(self.n) if self.D_comp is None else self.D_comp * state.dq_j

    def inequalities(
        self, state: RobotState, mq: ModelQuantities, Jc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """C x >= d: per contact the 16 pyramid rows -(+-t - mu n)^T f_i >= 0 and
        sum n . f_i >= f_min, then per contact -sum n . f_i >= -f_max, then the 2n torque rows.
        The torque sent is tau + tau_c (tau_c = D qdot_j, :meth:`tau_compensation`), so the rows
        bound it, -tau_max <= tau + tau_c <= tau_max, with tau = T x + h_a, T = [M_a  -J_c,a^T]:

            -T x >= h_a - (tau_max - tau_c),     T x >= -(tau_max + tau_c) - h_a
        """
        n, nv, k = self.n, 6 + self.n, len(self.feet)
        nx, m_f = nv + 12 * k, self.B.shape[0]
        C = np.zeros((m_f * k + k + 2 * n, nx))
        d = np.zeros(m_f * k + k + 2 * n)
        c = self.settings.contact
        for i in range(k):
            r, col = m_f * i, nv + 12 * i
            C[r : r + m_f - 1, col : col + 12] = -self.B[:-1]  # -(+-t - mu n)^T f >= 0
            C[r + m_f - 1, col : col + 12] = self.B[-1]  # sum n . f >= f_min
            d[r + m_f - 1] = c.f_min
            C[m_f * k + i, col : col + 12] = -self.B[-1]  # -sum n . f >= -f_max
            d[m_f * k + i] = -c.f_max
        T = np.zeros((n, nx))
        T[:, :nv] = mq.M[6:]
        T[:, nv:] = -Jc[:, 6:].T
        h_a, tau_c = mq.h[6:], self.tau_compensation(state)
        r0 = m_f * k + k
        C[r0 : r0 + n] = -T
        d[r0 : r0 + n] = h_a - (self.tau_max - tau_c)
        C[r0 + n :] = T
        d[r0 + n :] = -(self.tau_max + tau_c) - h_a
        return C, d

    def torques(self, p: TsidProblem, dv: np.ndarray, f: np.ndarray) -> np.ndarray:
        """tau = M_a dv + h_a - J_c,a^T f (``getActuatorForces``)."""
        return p.M[6:] @ dv + p.h[6:] - p.Jc[:, 6:].T @ f

    def solve(self, p: TsidProblem) -> TsidSolution:
        """quadprog (Goldfarb-Idnani): equalities first (meq), then the inequalities. quadprog
        raises ValueError both for infeasible constraints ("constraints are inconsistent") and
        for a Hessian that is not positive definite ("matrix G is not positive definite"): the
        first is solved once more without the torque rows (qp_status 1, else 2), the second
        cannot be helped by dropping rows (qp_status 3). Failed: the previous torque is held."""
        nv = 6 + self.n
        meq = p.A_eq.shape[0]
        t0 = time.perf_counter()
        failed = QP_INFEASIBLE
        for status, rows in ((QP_SOLVED, len(p.d_in)), (QP_RELAXED, len(p.d_in) - p.n_torque)):
            Cq = np.vstack([p.A_eq, p.C_in[:rows]]).T
            bq = np.concatenate([p.b_eq, p.d_in[:rows]])
            try:
                x, _, _, _, _, iact = quadprog.solve_qp(p.H, p.g, Cq, bq, meq)
            except ValueError as error:
                if "positive definite" in str(error):
                    failed = QP_NOT_POSITIVE_DEFINITE
                    break
                continue
            dv, f = x[:nv], x[nv:]
            n_active = int(np.count_nonzero(iact > meq))  # iact is 1-based, 0 = unused
            tau = self.torques(p, dv, f)
            return TsidSolution(dv, f, tau, status, n_active, time.perf_counter() - t0)
        nf = p.H.shape[0] - nv
        return TsidSolution(
            np.zeros(nv), np.zeros(nf), self.tau_last.copy(), failed, 0, time.perf_counter() - t0
        )

    def step(self, t: float, state: RobotState, mq: ModelQuantities) -> Command:
        problem = self.build(t, state, mq)
        sol = self.solve(problem)
        self.tau_last = sol.tau
        tau = sol.tau + self.tau_compensation(state)  # within the limits: inequalities()
        ref = problem.com_ref
        signals: dict[str, object] = {
            "com_error": mq.p_com - ref.p,
            "com_acc_residual": mq.J_com @ sol.dv + mq.Jdot_nu_com - problem.a_com_star,
            "L": mq.H[3:6].copy(),
            "qp_status": sol.status,
            "qp_active": sol.n_active,
            "qp_solve_time": sol.solve_time,
            "tau": sol.tau,
        }
        wrenches = {}
        for i, side in enumerate(self.feet):
            f_k = sol.f[12 * i : 12 * i + 12]
            wrenches[side] = problem.X[i] @ f_k
            fz = f_k[2::3]
            corners = self.robot.config.feet[side].rectangle.corners
            total = float(fz.sum())
            cop = corners.T @ fz / total if total > 1e-9 else np.full(2, np.nan)
            signals[f"f_{side}"] = f_k
            signals[f"wrench_{side}"] = wrenches[side]
            signals[f"cop_{side}"] = cop
        H_d = np.zeros(6)
        H_d[:3] = self.mass * ref.v
        return Command(
            tau=tau,
            q_j_desired=self.q_j_ref,
            com_desired=ref.p,
            momentum_desired=H_d,
            wrench_desired=wrenches,
            signals=signals,
        )
