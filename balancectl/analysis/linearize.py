"""The linearised closed loop of the one-foot welded case (Nava et al. 2016, Appendix).

With one sole fixed to the world (Assumption 1) the joint angles are minimal coordinates, and the
closed loop is q_ddot_j = F(q_j, q_dot_j). About the equilibrium (q_j^d, 0) it linearises into

    x_dot = [[0, 1], [A_1, A_2]] x,    x = (q_j - q_j^d, q_dot_j)                         (30)

Two independent computations of A, one answer:

* :func:`numerical_A` differentiates (central differences) the closed loop built from the *same
  controller code* the runner uses (:meth:`MomentumController.evaluate`) and the constrained
  forward dynamics with the foot fixed (:class:`WeldedClosedLoop`). The integrals of eq. (11b)/(22)
  are functions of the configuration: I_L = m (x_com(q_j) - x_com^d) and (corrected)
  I_w = J_G^w(q_j^d) (q_j - q_j^d); eq. (12) zeroes the classical angular one.
* :func:`closed_form_A` evaluates the appendix's A_1, A_2 at q_j^d,
      A_1 = -M_j^-1 Lambda^+ J_b M_b^-1 K_i M_b J_b^-1 J_j - M_j^-1 N_Lambda K_q
      A_2 = -M_j^-1 Lambda^+ J_b M_b^-1 K_p M_b J_b^-1 J_j - M_j^-1 N_Lambda K_dq
  with K_q = Kbar_p N_Lambda M_j, K_dq = Kbar_d N_Lambda M_j (corrected, eq. 23) or the diagonal
  classical gains (the same derivation with eq. 15c), all in the coordinates of Lemma 1.

The spectrum splits (:func:`split_spectrum`): in z = M_j x the momentum part lives on the row space
of Lambda, where w = Lambda z obeys w'' = -W K_p W^-1 w' - W K_i W^-1 w (W = J_b M_b^-1): the roots
of s^2 + K_p,k s + K_i,k of each of the 6 momentum channels; the rest is a postural block on the
null space of Lambda (basis Z): s^2 + s Z^T K_dq M_j^-1 Z + Z^T K_q M_j^-1 Z. For the corrected
loop the postural block is symmetric (Z^T Kbar Z), for the classical one it is not, which is how
uneven diagonal gains make it unstable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg as sla

from balancectl.controllers import controller_settings
from balancectl.controllers.base import ControlContext
from balancectl.controllers.momentum import (
    POSTURAL_FORMS,
    MomentumController,
    bar_quantities,
    centroidal_joint_map,
    lambda_and_pinv,
)
from balancectl.controllers.references import References
from balancectl.errors import BalancectlError, ScenarioError
from balancectl.model.robot import Robot
from balancectl.model.state import RobotState

# Central-difference step of the numerical Jacobian [rad] and [rad/s]. Truncation error ~eps^2,
# round-off ~1e-16 |terms| / eps with |terms| ~ 1e4 (gravity torque over light-link inertia):
# 1e-5 balances both near 1e-7 (measured: |A_num - A_closed| ~ 1e-6 relative at the iCub home).
FD_STEP = 1e-5
# An eigenvalue below this magnitude counts as zero [1/s] (the classical loop's 3 angular
# eigenvalues come out ~1e-9 numerically).
ZERO_TOL = 1e-6
CHANNELS = ("linear x", "linear y", "linear z", "angular x", "angular y", "angular z")


class AnalysisError(BalancectlError):
    """The linearisation cannot be made for this scenario or gain set."""


# -- the closed loop ---------------------------------------------------------------------------
def welded_controller(
    robot: Robot,
    side: str,
    q_j_desired: np.ndarray,
    variant: str,
    gains: dict[str, Any],
    options: dict[str, Any] | None = None,
) -> MomentumController:
    """A momentum controller for ``side`` welded at the world origin (Robot.standing_state), reset at
    the equilibrium: CoM reference x_com(q_j^d), postural reference q_j^d."""
    q_d = np.asarray(q_j_desired, dtype=float)
    block = {**(options or {}), "type": "momentum", "variant": variant, "gains": dict(gains)}
    refs = References(None)
    ctx = ControlContext(robot, (side,), True, 1e-3, refs, controller_settings(robot, block))
    ctrl = MomentumController(ctx, q_j_desired=q_d)
    s_d = robot.standing_state(q_d, support=side)
    mq_d = robot.model.compute(s_d)
    refs.reset(0.0, mq_d.p_com, s_d.R_world_base)
    ctrl.reset(0.0, s_d, mq_d)
    if np.any(ctrl.gains.ki_com):
        raise AnalysisError(
            "ki_com adds 3 integrator states the linearisation of eq. (30) does not have; set it to 0"
        )
    return ctrl


@dataclass
class WeldedClosedLoop:
    """q_ddot_j = F(q_j, q_dot_j): the runner's controller on the robot with the sole ``side`` fixed
    at the world origin (sole frame = world frame), by constrained forward dynamics."""

    robot: Robot
    side: str
    controller: MomentumController

    def state(self, q_j: np.ndarray, dq_j: np.ndarray) -> RobotState:
        """The state with the sole fixed: base pose from the kinematics, base velocity from J nu = 0."""
        s = self.robot.standing_state(q_j, support=self.side)
        J = self.robot.model.compute(s).feet[self.side].J
        nu_b = np.linalg.solve(J[:, :6], -J[:, 6:] @ dq_j)
        return s.with_velocity(np.concatenate([nu_b, dq_j]))

    def acceleration(self, q_j: np.ndarray, dq_j: np.ndarray) -> np.ndarray:
        """q_ddot_j [rad/s^2]: [M, -J^T; J, 0] [nu_dot; f] = [B tau - h; -J_dot nu]."""
        s = self.state(q_j, dq_j)
        mq = self.robot.model.compute(s)
        tau = self.controller.evaluate(0.0, s, mq).tau
        n6 = 6 + self.robot.n
        foot = mq.feet[self.side]
        K = np.zeros((n6 + 6, n6 + 6))
        K[:n6, :n6] = mq.M
        K[:n6, n6:] = -foot.J.T
        K[n6:, :n6] = foot.J
        rhs = np.concatenate([-mq.h, -foot.Jdot_nu])
        rhs[6:n6] += tau
        return np.linalg.solve(K, rhs)[6:n6]


def numerical_A(loop: WeldedClosedLoop, eps: float = FD_STEP) -> np.ndarray:
    """A of eq. (30) by central differences of the closed loop about (q_j^d, 0). (2n, 2n)."""
    n = loop.robot.n
    q_d = loop.controller.q_j_desired
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    zero = np.zeros(n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        A[n:, i] = (loop.acceleration(q_d + e, zero) - loop.acceleration(q_d - e, zero)) / (2 * eps)
        A[n:, n + i] = (loop.acceleration(q_d, e) - loop.acceleration(q_d, -e)) / (2 * eps)
    return A


# -- where the equilibrium goes when the CoM reference moves -------------------------------------
def equilibrium_shift(loop: WeldedClosedLoop, A: np.ndarray, eps: float = FD_STEP) -> np.ndarray:
    """D (n, 3): to first order, the joint offset q_j* - q_j^d of the closed loop's equilibrium when
    the CoM reference moves by dx_com (q_j^d held, as in the paper): F(q_d + D dx, 0; x^d + dx) = 0,
    so A_1 D = -B with A_1 = dF/dq_j (the lower-left block of eq. 30's A) and B = dF/dx^d by central
    differences of the same closed loop. Where A_1 is singular (classical: its 3 zero modes leave a
    3-dimensional family of equilibria) this is the least-norm member (lstsq)."""
    n = loop.robot.n
    ctrl = loop.controller
    q_d, zero = ctrl.q_j_desired, np.zeros(n)
    traj = ctrl.ctx.references.com
    anchor = traj.anchor.copy()
    B = np.zeros((n, 3))
    try:
        for i in range(3):
            acc = []
            for sgn in (1.0, -1.0):
                traj.anchor = anchor.copy()
                traj.anchor[i] += sgn * eps
                acc.append(loop.acceleration(q_d, zero))
            B[:, i] = (acc[0] - acc[1]) / (2 * eps)
    finally:
        traj.anchor = anchor
    return -np.linalg.lstsq(A[n:, :n], B, rcond=1e-9)[0]


def has_closed_form(ctrl: MomentumController) -> bool:
    """The appendix's closed forms need the exact Lambda^+ (Lambda Lambda^+ = 1): every postural
    form but ``authors_simulink`` (damped Lambda^+ in the torques)."""
    return ctrl.postural != "authors_simulink"


def equilibrium_shift_closed_form(ctrl: MomentumController) -> np.ndarray:
    """:func:`equilibrium_shift` of ``corrected`` in closed form (welded foot). At rest the momentum
    channels need I_H~ = 0: J_G^L dq = m dx (the CoM on its reference) and J_G^w(q_j^d) dq = 0 (eq.
    22); the postural block needs N_Lambda K_q dq = 0, i.e. K_q dq in the range of Lambda^T
    (exact Lambda^+). ``paper`` (eq. 23, K_q = Kbar_p N_Lambda M_bar_j): M_bar_j dq in the range of
    Lambda^T, dq = M_bar_j^-1 Lambda^T mu; the invertible K_q of ``diagonal`` and
    ``authors_matlab``: dq = K_q^-1 Lambda^T mu. Six equations for mu (6,), hence
    D = W (J_G W)^-1 [m 1_3; 0] with W = M_bar_j^-1 Lambda^T or K_q^-1 Lambda^T."""
    if not ctrl.corrected or not has_closed_form(ctrl):
        raise AnalysisError(
            f"no closed-form equilibrium shift for {ctrl.variant}/{ctrl.postural} "
            "(classical: a 3-dimensional family; authors_simulink: damped Lambda^+)"
        )
    robot, side = ctrl.robot, ctrl.feet[0]
    s_d = robot.standing_state(ctrl.q_j_desired, support=side)
    bar = bar_quantities(robot.model.compute(s_d), (side,))
    Lambda, _ = lambda_and_pinv(bar.M_bar_j, bar.J_bar_j)
    if ctrl.postural == "paper":
        W = np.linalg.solve(bar.M_bar_j, Lambda.T)  # (n, 6)
    else:
        W = np.linalg.solve(appendix_terms(ctrl).K_q, Lambda.T)
    JG = centroidal_joint_map(robot, ctrl.q_j_desired, side)
    rhs = np.zeros((6, 3))
    rhs[:3] = bar.mass * np.eye(3)
    return W @ np.linalg.solve(JG @ W, rhs)


# -- the closed forms of the appendix ----------------------------------------------------------
@dataclass(frozen=True)
class AppendixTerms:
    """The matrices of the appendix at q_j^d, in the coordinates of Lemma 1."""

    M_j: np.ndarray  # (n, n) M_bar_j
    M_b: np.ndarray  # (6, 6) M_bar_b
    J_b: np.ndarray  # (6, 6) J_bar_b
    J_j: np.ndarray  # (6, n) J_bar_j
    Lambda: np.ndarray  # (6, n)
    Lambda_pinv: np.ndarray  # (n, 6)
    N: np.ndarray  # (n, n) N_Lambda
    K_q: np.ndarray  # (n, n) postural stiffness K_p^j
    K_dq: np.ndarray  # (n, n) postural damping K_d^j
    K_p: np.ndarray  # (6, 6)
    K_i: np.ndarray  # (6, 6)


def appendix_terms(ctrl: MomentumController) -> AppendixTerms:
    robot, side = ctrl.robot, ctrl.feet[0]
    s = robot.standing_state(ctrl.q_j_desired, support=side)
    mq = robot.model.compute(s)
    bar = bar_quantities(mq, (side,))
    M_b = np.zeros((6, 6))
    M_b[:3, :3] = mq.mass * np.eye(3)
    M_b[3:, 3:] = mq.I_com
    Lambda, Lambda_pinv = lambda_and_pinv(bar.M_bar_j, bar.J_bar_j)
    N = np.eye(robot.n) - Lambda_pinv @ Lambda
    g = ctrl.gains
    if not has_closed_form(ctrl):
        raise AnalysisError("authors_simulink has no closed-form A (damped Lambda^+)")
    if ctrl.postural == "paper":
        K_q = np.diag(g.kbar_p) @ N @ bar.M_bar_j
        K_dq = np.diag(g.kbar_d) @ N @ bar.M_bar_j
    elif ctrl.postural == "authors_matlab":  # constant, taken at q_j^d (momentum.py)
        K_q, K_dq = ctrl.G_p.copy(), ctrl.G_d.copy()
    else:  # classical and diagonal: eq. (15c)
        K_q, K_dq = np.diag(g.kp_postural), np.diag(ctrl.kd_postural)
    return AppendixTerms(
        bar.M_bar_j,
        M_b,
        bar.J_bar_b,
        bar.J_bar_j,
        Lambda,
        Lambda_pinv,
        N,
        K_q,
        K_dq,
        np.diag(g.K_p),
        np.diag(g.K_i),
    )


def closed_form_A(ctrl: MomentumController) -> np.ndarray:
    """A of eq. (30) from the appendix's A_1, A_2 (module docstring). (2n, 2n)."""
    t = appendix_terms(ctrl)
    n = t.M_j.shape[0]
    M_inv = np.linalg.inv(t.M_j)
    P = M_inv @ t.Lambda_pinv @ t.J_b @ np.linalg.inv(t.M_b)  # M_j^-1 Lambda^+ J_b M_b^-1
    Q = t.M_b @ np.linalg.solve(t.J_b, t.J_j)  # M_b J_b^-1 J_j = -J_bar_G (eq. 20)
    A_1 = -P @ t.K_i @ Q - M_inv @ t.N @ t.K_q
    A_2 = -P @ t.K_p @ Q - M_inv @ t.N @ t.K_dq
    return np.block([[np.zeros((n, n)), np.eye(n)], [A_1, A_2]])


def split_spectrum(ctrl: MomentumController) -> dict[str, Any]:
    """The spectrum predicted by the splitting (module docstring): the two roots of each momentum
    channel and the eigenvalues of the postural block on the null space of Lambda."""
    t = appendix_terms(ctrl)
    Kp, Ki = np.diag(t.K_p), np.diag(t.K_i)
    channels = [np.roots([1.0, Kp[k], Ki[k]]).astype(complex) for k in range(6)]
    Z = sla.null_space(t.Lambda)  # (n, n-6), orthonormal
    M_inv = np.linalg.inv(t.M_j)
    K_z = Z.T @ t.K_q @ M_inv @ Z
    D_z = Z.T @ t.K_dq @ M_inv @ Z
    r = Z.shape[1]
    postural = np.linalg.eigvals(np.block([[np.zeros((r, r)), np.eye(r)], [-K_z, -D_z]]))
    return {"channels": channels, "postural": postural, "postural_stiffness": K_z}


# -- eigen-analysis ----------------------------------------------------------------------------
def _sorted(ev: np.ndarray) -> np.ndarray:
    return ev[np.lexsort((ev.imag, -ev.real))]


def spectrum_distance(a: np.ndarray, b: np.ndarray, cluster: float = 1e-2) -> tuple[float, float]:
    """(raw, clustered) distance between two spectra of equal size: eigenvalues matched by optimal
    assignment, then the largest matched distance (raw), and the largest distance between the
    means of each cluster of ``b`` (eigenvalues within ``cluster`` max(1, |lambda|) of one another)
    and of their matches in ``a``. A defective k-fold eigenvalue moves by O(delta^(1/k)) under a
    perturbation delta, its cluster mean by O(delta): the critically damped channels are double
    roots, so the clustered distance is the meaningful one there."""
    from scipy.optimize import linear_sum_assignment

    a, b = np.asarray(a, dtype=complex), np.asarray(b, dtype=complex)
    D = np.abs(a[:, None] - b[None, :])
    ia, ib = linear_sum_assignment(D)
    raw = float(D[ia, ib].max())
    match = np.empty(len(b), dtype=int)
    match[ib] = ia
    label = -np.ones(len(b), dtype=int)
    for i in range(len(b)):  # single-linkage clusters of b
        if label[i] < 0:
            label[i] = i
            stack = [i]
            while stack:
                k = stack.pop()
                near = np.abs(b - b[k]) < cluster * max(1.0, abs(b[k]))
                for j in np.flatnonzero(near & (label < 0)).tolist():
                    label[j] = i
                    stack.append(j)
    clustered = max(
        abs(a[match[label == c]].mean() - b[label == c].mean()) for c in np.unique(label)
    )
    return raw, float(clustered)


def _mode_info(
    robot: Robot, JG: np.ndarray, I_com: np.ndarray, x: np.ndarray, mass: float
) -> dict[str, Any]:
    """Shape of a (real) joint-space mode x, normalised to |x| = 1 [rad]: the largest joints, the
    CoM displacement and the average body rotation it causes per radian of |x|."""
    x = x / np.linalg.norm(x)
    i = int(np.argmax(np.abs(x)))
    x = x * np.sign(x[i])
    order = np.argsort(-np.abs(x))[:5]
    return {
        "shape": x.tolist(),
        "top_joints": [[robot.config.joints[k], float(x[k])] for k in order],
        "com_displacement": float(np.linalg.norm(JG[:3] @ x) / mass),  # [m/rad]
        "body_rotation": (
            np.linalg.solve(I_com, JG[3:] @ x)
        ).tolist(),  # [rad/rad] average rotation
    }


def modes(ctrl: MomentumController, A: np.ndarray, count: int = 4) -> list[dict[str, Any]]:
    """The zero modes (a real basis of null(A_1): equilibria), and the ``count`` slowest (or
    unstable) nonzero modes, with their joint-space shapes."""
    robot, side = ctrl.robot, ctrl.feet[0]
    n = robot.n
    s = robot.standing_state(ctrl.q_j_desired, support=side)
    mq = robot.model.compute(s)
    JG = centroidal_joint_map(robot, ctrl.q_j_desired, side)
    ev, V = np.linalg.eig(A)
    out: list[dict[str, Any]] = []
    n_zero = int(np.sum(np.abs(ev) < ZERO_TOL))
    if n_zero:
        # x in null(A) <=> x_2 = 0, A_1 x_1 = 0: the smallest right singular vectors of A_1
        _, sv, Vt = np.linalg.svd(A[n:, :n])
        for k in range(n_zero):
            info = _mode_info(robot, JG, mq.I_com, Vt[-1 - k], mq.mass)
            info.update(eigenvalue=[0.0, 0.0], kind="zero", singular_value=float(sv[-1 - k]))
            out.append(info)
    order = [k for k in np.argsort(-ev.real) if abs(ev[k]) >= ZERO_TOL and ev[k].imag >= -1e-12]
    shapes: list[np.ndarray] = []
    for k in order:
        if len(shapes) >= count:
            break
        v = V[:n, k]
        v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))  # make the largest entry real
        x = v.real / np.linalg.norm(v.real)
        # a defective double root (a critically damped channel) comes out as two eigenvalues split
        # by ~sqrt(eps) with one eigenvector: report that shape once
        if any(abs(float(x @ y)) > 0.99 for y in shapes):
            continue
        shapes.append(x)
        info = _mode_info(robot, JG, mq.I_com, x, mq.mass)
        kind = "unstable" if ev[k].real > 0 else "slowest"
        info.update(eigenvalue=[float(ev[k].real), float(ev[k].imag)], kind=kind)
        out.append(info)
    return out


def linearize(
    robot: Robot,
    variant: str,
    gains: dict[str, Any],
    q_j_desired: np.ndarray | None = None,
    side: str = "left",
    options: dict[str, Any] | None = None,
    cross_check: bool = True,
    n_modes: int = 4,
) -> dict[str, Any]:
    """Linearise one controller: eigenvalues of the numerical A, the spectral abscissa, the zero and
    slowest modes, the closed-form cross-check and the spectrum-splitting check. Plain data."""
    q_d = robot.config.q_home if q_j_desired is None else np.asarray(q_j_desired, dtype=float)
    ctrl = welded_controller(robot, side, q_d, variant, gains, options)
    loop = WeldedClosedLoop(robot, side, ctrl)
    A = numerical_A(loop)
    ev = _sorted(np.linalg.eigvals(A))
    res: dict[str, Any] = {
        "variant": variant,
        "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
        "spectral_abscissa": float(ev.real.max()),
        "hurwitz": bool(ev.real.max() < -ZERO_TOL),
        "zero_eigenvalues": int(np.sum(np.abs(ev) < ZERO_TOL)),
        "equilibrium_residual": float(np.abs(loop.acceleration(q_d, np.zeros(robot.n))).max()),
        "modes": modes(ctrl, A, n_modes),
    }
    D = equilibrium_shift(loop, A)
    res["equilibrium_shift"] = {  # [rad of joint motion per cm of CoM reference offset], x y z
        "rad_per_cm": [float(0.01 * np.linalg.norm(D[:, i])) for i in range(3)],
        "unique": res["zero_eigenvalues"] == 0,
    }
    res["postural"] = ctrl.postural
    if cross_check and has_closed_form(ctrl):
        A_cf = closed_form_A(ctrl)
        ev_cf = np.linalg.eigvals(A_cf)
        res["closed_form"] = _closed_form_check(ctrl, A, ev, A_cf, ev_cf, D)
        res["split"] = _split_check(ctrl, ev_cf)
    res["_A"] = A
    return res


def _closed_form_check(
    ctrl: MomentumController,
    A: np.ndarray,
    ev: np.ndarray,
    A_cf: np.ndarray,
    ev_cf: np.ndarray,
    D: np.ndarray,
) -> dict[str, Any]:
    """The numerical A (eigenvalues ``ev``, equilibrium shift ``D``) against the appendix's closed
    form ``A_cf`` (eigenvalues ``ev_cf``) and, for the corrected variant, eq. (22)'s shift."""
    scale = max(1.0, float(np.abs(A).max()))
    out: dict[str, Any] = {
        "A_max_abs_diff": float(np.abs(A - A_cf).max()),
        "A_max_rel_diff": float(np.abs(A - A_cf).max() / scale),
        "spectral_abscissa": float(ev_cf.real.max()),
        "eigenvalue_distance": spectrum_distance(ev, ev_cf)[1],
        "eigenvalue_distance_raw": spectrum_distance(ev, ev_cf)[0],
    }
    if ctrl.variant == "corrected":
        D_cf = equilibrium_shift_closed_form(ctrl)
        out["equilibrium_shift_rel_diff"] = float(np.abs(D - D_cf).max() / np.abs(D_cf).max())
        out["equilibrium_shift_rad_per_cm"] = [
            float(0.01 * np.linalg.norm(D_cf[:, i])) for i in range(3)
        ]
    return out


def _split_check(ctrl: MomentumController, ev_cf: np.ndarray) -> dict[str, Any]:
    """The split spectrum (:func:`split_spectrum`: the momentum channels' roots and the postural
    block) against the closed form's eigenvalues ``ev_cf``."""
    split = split_spectrum(ctrl)
    ev_split = np.concatenate([*split["channels"], split["postural"]])
    return {
        "channels": [
            {
                "channel": CHANNELS[k],
                "K_p": float(ctrl.gains.K_p[k]),
                "K_i": float(ctrl.gains.K_i[k]),
                "roots": [[float(r.real), float(r.imag)] for r in split["channels"][k]],
            }
            for k in range(6)
        ],
        "postural_eigenvalues": [
            [float(e.real), float(e.imag)] for e in _sorted(split["postural"])
        ],
        "spectral_abscissa": float(ev_split.real.max()),
        "eigenvalue_distance": spectrum_distance(ev_cf, ev_split)[1],
        "eigenvalue_distance_raw": spectrum_distance(ev_cf, ev_split)[0],
    }


# -- gains, scenarios, sweeps ------------------------------------------------------------------
def public_gains(robot: Robot) -> dict[str, Any]:
    """The robot's default momentum gains (``models/<robot>.yaml`` defaults.momentum)."""
    gains = robot.config.gains("momentum")
    if not gains:
        raise AnalysisError(f"robot {robot.config.name} has no defaults.momentum gains in its YAML")
    return gains


def spread_gains(values: np.ndarray, exponent: float) -> np.ndarray:
    """Gains spread about their geometric mean: g_mean (g / g_mean)^exponent (1: unchanged; the
    max/min ratio becomes ratio^exponent)."""
    v = np.asarray(values, dtype=float)
    gm = math.exp(float(np.mean(np.log(v))))
    return gm * (v / gm) ** exponent


SWEEP_SPECIAL = {
    "postural_spread": "exponent of spread_gains on kp_postural (classical) and kbar_p (corrected)"
}


def apply_sweep_value(
    robot: Robot, gains: dict[str, Any], key: str, value: float
) -> dict[str, Any]:
    """A copy of ``gains`` with ``key`` (a gain name, optionally prefixed ``gains.`` or
    ``controller.gains.``, or ``postural_spread``) set to ``value`` (a scalar broadcast)."""
    from balancectl.controllers.base import broadcast_gain

    out = dict(gains)
    name = key.removeprefix("controller.").removeprefix("gains.")
    if name == "postural_spread":
        n, names = robot.n, robot.config.joints
        for k in ("kp_postural", "kbar_p"):
            out[k] = spread_gains(broadcast_gain(gains[k], n, names), value).tolist()
        out.pop("kd_postural", None)
        out.pop("kbar_d", None)
        return out
    valid = (
        "kp_com",
        "kd_com",
        "kp_ang",
        "ki_ang",
        "kp_postural",
        "kd_postural",
        "kbar_p",
        "kbar_d",
    )
    if name not in valid:
        from balancectl.errors import UnknownNameError

        raise UnknownNameError("sweep key", key, [*valid, *SWEEP_SPECIAL])
    out[name] = float(value)
    return out


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``KEY=v1,v2,...`` -> (KEY, [v1, v2, ...])."""
    if "=" not in text:
        raise ScenarioError(f"--sweep {text!r}: expected KEY=v1,v2,... (e.g. kp_ang=0.5,1,2)")
    key, _, values = text.partition("=")
    try:
        vals = [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise ScenarioError(
            f"--sweep {text!r}: the values must be numbers separated by commas"
        ) from None
    if not vals:
        raise ScenarioError(f"--sweep {text!r}: no values")
    return key.strip(), vals


def scenario_setup(
    scenario: Any,
) -> tuple[Robot, str, np.ndarray, dict[str, Any], dict[str, Any], list[str]]:
    """(robot, stance side, q_j^d, gains, options, notes) of a scenario, as the runner resolves them:
    q_j^d = the scenario's initial posture; gains and options = the momentum controller's settings
    as the runner builds them (:func:`balancectl.controllers.controller_settings`: the scenario's
    gains over the robot's defaults, validated by the gains model), or the robot's defaults for a
    scenario of another controller."""
    from balancectl.model.robot import load_robot
    from balancectl.sim.initial import initial_posture

    robot = load_robot(scenario.robot)
    notes = []
    feet = scenario.stance.feet
    side = "left" if feet == "both" else feet
    if feet == "both":
        notes.append(
            "the scenario stands on both feet: analysed welded on the left foot (Appendix, Assumption 1)"
        )
    elif scenario.stance.stance_contact != "welded":
        notes.append(
            f"the scenario's {side} foot rests on the ground: analysed welded (Assumption 1)"
        )
    q_d = initial_posture(robot, scenario)
    gains = public_gains(robot)
    options: dict[str, Any] = {}
    ctrl = scenario.controller
    if getattr(ctrl, "type", None) == "momentum":
        settings = controller_settings(robot, ctrl)
        gains = {k: v for k, v in settings.gains.model_dump().items() if v is not None}  # type: ignore[attr-defined]
        options = settings.model_dump(exclude={"type", "gains", "variant"})
    else:
        notes.append(
            f"the scenario's controller is {getattr(ctrl, 'type', '?')}: momentum gains are the robot's defaults"
        )
    return robot, side, q_d, gains, options, notes


def expand_controllers(names: Sequence[str]) -> list[str]:
    """The controller names of :func:`analyze`: ``classical``, ``corrected`` (with the scenario's
    postural form), ``corrected:<form>`` for each form of controller.postural, and ``all``
    (classical and every corrected form)."""
    valid = ["classical", "corrected", *(f"corrected:{f}" for f in POSTURAL_FORMS)]
    out: list[str] = []
    for c in names:
        expanded = ["classical", *valid[2:]] if c == "all" else [c]
        for e in expanded:
            if e not in valid:
                from balancectl.errors import UnknownNameError

                raise UnknownNameError("controller", e, [*valid, "all"])
            if e not in out:
                out.append(e)
    return out


def _controller_options(name: str, options: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """(variant, options) of a controller name of :func:`expand_controllers`."""
    variant, _, form = name.partition(":")
    opts = dict(options)
    if form:
        opts["postural"] = form
    return variant, opts


def analyze(
    scenario: Any,
    controllers: Sequence[str] = ("classical", "corrected"),
    sweep: tuple[str, Sequence[float]] | None = None,
    n_modes: int = 4,
) -> dict[str, Any]:
    """``balancectl analyze``: per controller variant, the eigenvalues of eq. (30), the spectral
    abscissa, the zero/slowest modes and the closed-form cross-check; with ``sweep`` = (key,
    values), the spectral abscissa of each variant over the values. ``scenario`` is a
    :class:`balancectl.scenario.Scenario` (or a path to a scenario file). Returns plain data
    (JSON-serialisable)."""
    if isinstance(scenario, (str, Path)):
        from balancectl.scenario import load_scenario

        scenario = load_scenario(scenario).scenario
    controllers = expand_controllers(controllers)
    robot, side, q_d, gains, options, notes = scenario_setup(scenario)
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "robot": robot.config.name,
        "stance_foot": side,
        "notes": notes,
        "joint_names": list(robot.config.joints),
        "q_j_desired": q_d.tolist(),
        "controllers": {},
    }
    for c in controllers:
        variant, opts = _controller_options(c, options)
        res = linearize(robot, variant, gains, q_d, side, opts, cross_check=True, n_modes=n_modes)
        res.pop("_A")
        out["controllers"][c] = res
    if sweep is not None:
        key, values = sweep
        table: dict[str, list[float]] = {c: [] for c in controllers}
        for v in values:
            g = apply_sweep_value(robot, gains, key, v)
            for c in controllers:
                variant, opts = _controller_options(c, options)
                res = linearize(robot, variant, g, q_d, side, opts, cross_check=False, n_modes=0)
                table[c].append(res["spectral_abscissa"])
        out["sweep"] = {
            "key": key,
            "values": [float(v) for v in values],
            "spectral_abscissa": table,
        }
    return out


# -- presentation ------------------------------------------------------------------------------
def _c(z: Sequence[float]) -> str:
    re, im = z
    return f"{re:+.4f}" if abs(im) < 5e-5 else f"{re:+.4f}{im:+.4f}j"


def _closed(key: str, fmt: str) -> Any:
    """A row's cell from ``closed_form[key]`` (``-`` without the cross-check)."""
    return lambda r: format(r["closed_form"][key], fmt) if "closed_form" in r else "-"


def _shift(r: dict[str, Any]) -> str:
    shift = r["equilibrium_shift"]
    return "/".join(f"{v:.3f}" for v in shift["rad_per_cm"]) + ("" if shift["unique"] else " (min)")


def _shift_closed(r: dict[str, Any]) -> str:
    closed = r.get("closed_form", {})
    if "equilibrium_shift_rad_per_cm" not in closed:
        return "-"
    return "/".join(f"{v:.3f}" for v in closed["equilibrium_shift_rad_per_cm"])


# The rows of format_analysis's side-by-side table: (label, cell of one controller's result).
_ROWS: tuple[tuple[str, Any], ...] = (
    ("spectral abscissa [1/s]", lambda r: f"{r['spectral_abscissa']:+.6f}"),
    ("Hurwitz", lambda r: "yes" if r["hurwitz"] else "no"),
    ("zero eigenvalues", lambda r: str(r["zero_eigenvalues"])),
    ("equilibrium |qdd|", lambda r: f"{r['equilibrium_residual']:.2e}"),
    ("|A_num - A_closed|", _closed("A_max_abs_diff", ".2e")),
    ("eig(A_num) vs closed", _closed("eigenvalue_distance", ".2e")),
    ("q* shift [rad/cm] x,y,z", _shift),
    ("  closed form", _shift_closed),
    (
        "closed vs split",
        lambda r: f"{r['split']['eigenvalue_distance']:.2e}" if "split" in r else "-",
    ),
)


def format_analysis(result: dict[str, Any], n_eigenvalues: int = 12) -> str:
    """The text report of :func:`analyze`: the controllers side by side."""
    ctrls = result["controllers"]
    names = list(ctrls)
    lines = [
        f"scenario {result['scenario']}: robot {result['robot']}, {result['stance_foot']} foot welded, "
        f"linearised about (q_j^d, 0) (Nava et al. 2016, eq. 30)",
        *[f"note: {t}" for t in result.get("notes", [])],
        "",
    ]
    w = max(26, *(len(c) + 2 for c in names))
    lines.append(" " * 24 + "".join(f"{c:>{w}}" for c in names))
    for label, fn in _ROWS:
        lines.append(f"{label:<24}" + "".join(f"{fn(ctrls[c]):>{w}}" for c in names))
    lines.append(f"{'eigenvalues (largest re)':<24}")
    for i in range(n_eigenvalues):
        cells = []
        for c in names:
            ev = ctrls[c]["eigenvalues"]
            cells.append(f"{_c(ev[i]) if i < len(ev) else '':>{w}}")
        lines.append(" " * 24 + "".join(cells))
    lines += _mode_lines(ctrls)
    if "sweep" in result:
        lines += _sweep_lines(result["sweep"])
    return "\n".join(lines)


def _mode_lines(ctrls: dict[str, Any]) -> list[str]:
    """Each controller's slowest, unstable and zero modes (format_analysis)."""
    lines = []
    for c in ctrls:
        lines.append("")
        lines.append(f"{c}: slowest / unstable / zero modes (joint-space shape, |x| = 1 rad)")
        for mode in ctrls[c]["modes"]:
            top = ", ".join(f"{j} {v:+.2f}" for j, v in mode["top_joints"][:4])
            rot = np.asarray(mode["body_rotation"])
            lines.append(
                f"  {mode['kind']:<8} lambda = {_c(mode['eigenvalue']):<20} CoM {mode['com_displacement']:.3f} m/rad, "
                f"rotation |{np.linalg.norm(rot):.3f}| rad/rad; {top}"
            )
    return lines


def _sweep_lines(sw: dict[str, Any]) -> list[str]:
    """The sweep's spectral abscissa, a row per value (format_analysis)."""
    lines = ["", f"spectral abscissa [1/s] over {sw['key']}"]
    lines.append(f"{sw['key']:>16}" + "".join(f"{c:>16}" for c in sw["spectral_abscissa"]))
    for i, v in enumerate(sw["values"]):
        lines.append(
            f"{v:>16.6g}"
            + "".join(f"{sw['spectral_abscissa'][c][i]:>+16.6f}" for c in sw["spectral_abscissa"])
        )
    return lines


def plot_sweep(result: dict[str, Any], path: Path | str) -> Path:
    """The sweep of :func:`analyze` as a PNG (and PDF next to it): spectral abscissa over the key."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if "sweep" not in result:
        raise AnalysisError("no sweep in this analysis (pass --sweep KEY=LIST)")
    sw = result["sweep"]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    for c, ys in sw["spectral_abscissa"].items():
        ax.plot(sw["values"], ys, marker="o", label=c)
    ax.axhline(0.0, color="k", lw=0.8)
    vals = np.asarray(sw["values"])
    if np.all(vals > 0) and vals.max() / vals.min() > 20:
        ax.set_xscale("log")
    ax.set_xlabel(sw["key"])
    ax.set_ylabel("spectral abscissa max Re(lambda) [1/s]")
    ax.set_title(
        f"{result['scenario']}: linearised closed loop, {result['stance_foot']} foot welded"
    )
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".pdf"))
    plt.close(fig)
    return path


# -- studies over gains (the numbers of the report; closed forms, tied to the controller by tests) --
def lemma2_gain_sizes(n: int) -> list[tuple[str, int]]:
    """The gains Lemma 2 needs positive definite (K_p, K_i, Kbar_p, Kbar_d) and their sizes."""
    return [
        ("kd_com", 3),
        ("kp_ang", 3),
        ("kp_com", 3),
        ("ki_ang", 3),
        ("kbar_p", n),
        ("kbar_d", n),
    ]
