"""The momentum controller's fast path (balancectl/controllers/momentum.py): the tick on the C
kernel (balancectl/controllers/_momentum_kernel.c) from Pinocchio's raw outputs
(``mq.momentum_raw``), beside the reference it is tested against, the numpy tick of
:meth:`MomentumController._evaluate` with :meth:`MomentumController._core_python`
(tests/test_momentum_kernel.py: the same terms to rounding). The functions take the controller
as ``self`` (its methods ``_evaluate_fast`` and ``_core_kernel`` call them); the tick's result
types live here too."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from balancectl.controllers.momentum_lemma1 import BarQuantities
from balancectl.controllers.momentum_raw import MomentumRaw
from balancectl.controllers.wrench_qp import (
    CHECK_TOLERANCE,
    QPStatus,
    TorqueMap,
    WrenchSolution,
    solve_daqp,
)
from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.state import RobotState

# The controller these functions read (balancectl.controllers.momentum.MomentumController; not
# imported here: momentum.py imports this module).
MomentumController = Any


@dataclass(slots=True)
class TickCore:
    """What the torque map of one tick needs (:meth:`MomentumController._core_python` or its C
    kernel): tau = tau_c - J_bar_j^T f on (16c), tau_0 = h_u - J_bar_j^T f. The Python path keeps
    its Lemma 1 quantities for the relaxed-QP case; the C path leaves them None."""

    torque_map: TorqueMap  # (tau_c, T_f = -J_bar_j^T)
    G: np.ndarray  # (6, 6k) J_bar_b^T
    h_u: np.ndarray  # (n,) h_bar_j - u_0
    r_feet: np.ndarray  # (k, 3) p_sole - p_com
    bar: BarQuantities | None = None
    Lambda: np.ndarray | None = None
    Lambda_pinv: np.ndarray | None = None
    u_0: np.ndarray | None = None


@dataclass(slots=True)
class MomentumTerms:
    """Everything one tick computes (what :meth:`MomentumController.evaluate` returns). On the C
    path ``torque_map.T_f`` and ``G`` are views of the QP builder's rows: valid until the next
    tick of the same controller (copy them to keep them)."""

    tau: np.ndarray  # (n,) [N m] eq. (15a), not saturated
    f: np.ndarray  # (6k,) [N; N m] the contact wrenches, per foot in ctx.contact_feet order
    H_tilde: np.ndarray  # (6,)
    I_H: np.ndarray  # (6,) [kg m; kg m^2]
    Hdot_star: np.ndarray  # (6,)
    H_d: np.ndarray  # (6,)
    tau_0: np.ndarray  # (n,) eq. (15c)
    com_desired: np.ndarray  # (3,)
    q_j_desired: np.ndarray  # (n,) [rad] q_j^d(t) (posture_target)
    torque_map: TorqueMap
    solution: WrenchSolution
    G: np.ndarray = field(repr=False)  # (6, 6k) J_bar_b^T (eq. 10)
    # G f - m g e_3 - Hdot* and the count of |tau| > tau_max, when the tick computed them (the
    # fast path); MomentumController.step computes them otherwise
    Hdot_residual: np.ndarray | None = field(default=None, repr=False)
    n_saturated: int | None = None


def evaluate_fast(
    self: MomentumController, t: float, state: RobotState, mq: ModelQuantities
) -> MomentumTerms | None:
    """:meth:`MomentumController._evaluate` on the C kernel from end to end, for the common case (two feet or one
    foot on the ground, the daqp QP, no CoM integral): eq. (11a) and the wrench target
    (``_momentum_kernel.target``, the same bits as :meth:`_evaluate`), the core, the QP's rows
    (``qp_rows``), daqp, the acceptance check (``qp_check``) and eqs. (15a), (15c)
    (``post``), with the few Python objects a tick needs. None when the QP's solution is not
    accepted: then :meth:`_evaluate` does the tick (the relaxation and its fallbacks). The
    rows and the torques differ from :meth:`_evaluate`'s by rounding only (C loops against
    numpy's BLAS; tests/test_momentum_kernel.py)."""
    k = self._kernel
    assert k is not None
    ref = self.ctx.references.com(t)
    q_d, dq_d = self.posture_target(ref.p, ref.v)
    e = state.q_j - q_d
    de = state.dq_j - dq_d if self.follow_com else state.dq_j
    I_w = self.angular_integral(state, q_d)  # eq. (22) or (11b)
    raw = self.model_pass(mq)  # before mq.H, mq.p_com (MomentumController.model_pass)
    out = np.empty(30)  # [H^d, H~, I_H~, Hdot*, wrench target]
    k.target(
        mq.mass, mq.H, mq.p_com, ref.p, ref.v, ref.a, I_w,
        self._K_p, self._K_i, self._gravity_wrench, out,
    )  # fmt: skip
    wrench_target = out[24:]
    core = core_kernel(self, raw, mq, wrench_target, e, de)
    tau_c, T_f = core.torque_map
    b = self._builder
    feet = raw.T_sole
    k.qp_rows(
        self._C_sole_blkdiag, feet[self.feet[0]], feet[self.feet[-1]], self._d,
        self.tau_max, tau_c, T_f, wrench_target, b.rows, b.rhs,
    )  # fmt: skip
    t0 = time.perf_counter()
    f = solve_daqp(b.rows, b.rhs, b.cost_P, b.cost_q, b.n_inequality)
    if f is None:
        return None
    ok, eq, ineq = k.qp_check(b.rows, b.rhs, f, b.n_inequality, CHECK_TOLERANCE)
    if not ok:
        return None
    solution = WrenchSolution(f, QPStatus.OK, time.perf_counter() - t0, eq, ineq)
    n = self.n
    tau, tau_0, residual = np.empty(n), np.empty(n), np.empty(6)
    n_saturated = k.post(
        T_f, f, tau_c, core.h_u, core.G, self._gravity_wrench, out[18:24], self.tau_max,
        tau, tau_0, residual,
    )  # fmt: skip
    return MomentumTerms(
        tau, f, out[6:12], out[12:18], out[18:24], out[0:6], tau_0, ref.p, q_d,
        core.torque_map, solution, core.G, residual, n_saturated,
    )  # fmt: skip


def core_kernel(
    self: MomentumController,
    raw: MomentumRaw,
    mq: ModelQuantities,
    wrench_target: np.ndarray,
    e: np.ndarray,
    de: np.ndarray,
) -> TickCore:
    """:meth:`MomentumController._core_python` by the C kernel (balancectl/controllers/_momentum_kernel.c), from
    Pinocchio's raw outputs; T_f and G are written straight into the QP builder's rows."""
    n, k = self.n, len(self.feet)
    b = self._builder
    if self.welded or len(b.torque_rows) != n:
        T_f, G = np.empty((n, 6 * k)), np.empty((6, 6 * k))
    else:
        T_f, G = b.torque_rows, b.momentum_rows
    tau_c, h_u, r_feet = np.empty(n), np.empty(n), np.empty((k, 3))
    J0, acc0 = raw.feet[self.feet[0]]
    J1, acc1 = raw.feet[self.feet[-1]]
    gp, gd = self._postural_gains()
    paper = self.postural == "paper"
    if self.postural == "authors_matlab":
        # u_0 = G_p e + G_d edot here; the kernel's diagonal form with gp = 1, gd = 0 passes
        # it through unchanged (1 * u_0 + 0 * edot is u_0 to the bit)
        e = self.G_p @ e
        e += self.G_d @ de
        gp, gd = self._ones_n, self._zero_n
    status = self._kernel.core(  # type: ignore[union-attr]
        raw.vidx,
        raw.M_pin,
        raw.nle,
        raw.Ag,
        raw.R,
        raw.p_com,
        raw.p_base,
        k,
        J0,
        J1,
        acc0,
        acc1,
        raw.T_sole[self.feet[0]],
        raw.T_sole[self.feet[-1]],
        wrench_target,
        e,
        de,
        gp,
        gd,
        mq.mass,
        paper,
        self.regularization,
        tau_c,
        T_f,
        G,
        h_u,
        b.cost_P,
        b.cost_q,
        r_feet,
        raw.a0,
    )
    del status  # 1: the damped Lambda^+ of a singular stance (as lambda_and_pinv)
    return TickCore(TorqueMap(tau_c, T_f), G, h_u, r_feet)
