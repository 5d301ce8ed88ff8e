"""Lemma 1 of Nava et al. 2016 (eqs. 3-6) for the momentum controller
(balancectl/controllers/momentum.py): the block-diagonal coordinates M_bar_j, h_bar_j, J_bar_b,
J_bar_j at one state, the maps built on them (J_bar_G of eq. 20, the CoM-following map), and
Lambda = J_bar_j M_bar_j^-1 (eq. 14) with its pseudo-inverses (exact, damped, and the authors'
postural matrices). Split from momentum.py by responsibility; momentum.py re-exports the names."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.robot import Robot
from balancectl.model.rotations import skew

PINV_FALLBACK_DAMPING = 1e-6  # [-] relative Tikhonov term of Lambda^+ at a singular stance only


def spd_solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A^-1 B for a symmetric positive definite A (one LAPACK dposv call: numpy's solve costs ~3x)."""
    _, x, info = lapack.dposv(A, B, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(
            f"dposv failed (LAPACK info {info}): matrix not positive definite"
        )
    return x


# -- Lemma 1 coordinates ----------------------------------------------------------------------
@dataclass(slots=True)
class BarQuantities:
    """Lemma 1 of Nava et al. 2016 (eqs. 3-6) at one state, for the feet in contact.

    Computed from the mixed-coordinate model by closed forms (cheaper than forming T^-T M T^-1 and
    checked against :attr:`ModelQuantities.lemma1` in tests/test_momentum_controller.py). With
    cX_B of eq. (4b), r_B = p_com - p_B, M_bar_b = diag(m 1_3, I) and the centroidal momentum
    matrix A = J_G = M_bar_b [T_b T_bj] (Sec. IV: J_G T^-1 = [M_bar_b 0]):

        M_b^-1 M_bj = cX_B^-1 M_bar_b^-1 A_j
        M_bar_j = M_j - A_j^T M_bar_b^-1 A_j                           (6a, Schur complement)
        h_bar_j = h_j - A_j^T M_bar_b^-1 cX_B^-T h_b                   (T_dot terms cancel)
        J_bar_b = [1, -S(p_C - p_com); 0, 1],  J_bar_j = J_j - J_bar_b M_bar_b^-1 A_j    (6d)
        J_bar_b M_bar_b^-1 h_bar_b - J_bar_dot nu_bar = J_bar_b M_bar_b^-1 cX_B^-T h_b - J_dot nu
    """

    mass: float  # [kg]
    I_com_inv: np.ndarray  # (3, 3) inverse of the locked inertia I(q) of eq. (6a)
    M_bar_j: np.ndarray  # (n, n)
    h_bar_j: np.ndarray  # (n,)
    J_bar_b: np.ndarray  # (6k, 6) stacked per foot
    J_bar_j: np.ndarray  # (6k, n)
    a_drift: np.ndarray  # (6k,) J_bar_b M_bar_b^-1 h_bar_b - J_bar_dot nu_bar
    G: np.ndarray  # (6, 6k) = J_bar_b^T: the wrenches' net wrench at the CoM (eq. 10)
    r_feet: np.ndarray  # (k, 3) p_C - p_com [m]

    def Mb_inv_vec(self, x: np.ndarray) -> np.ndarray:
        """M_bar_b^-1 x for a 6-vector x = [linear; angular]."""
        out = np.empty(6)
        np.divide(x[:3], self.mass, out=out[:3])
        np.matmul(self.I_com_inv, x[3:], out=out[3:])
        return out


_J_BAR_B_TEMPLATE = {k: np.tile(np.eye(6), (k, 1)) for k in (1, 2)}
# Flat indices in J_bar_b (6k x 6) of the entries of -S(r) of each foot, in the order of the values
# (z, -y, -z, x, y, -x) that bar_quantities puts there.
_J_BAR_B_SKEW = {
    k: np.array(
        [
            6 * (6 * i + row) + col
            for i in range(k)
            for row, col in ((0, 4), (0, 5), (1, 3), (1, 5), (2, 3), (2, 4))
        ]
    )
    for k in (1, 2)
}


def _inv3(I: np.ndarray) -> np.ndarray:
    """Inverse of a 3x3 matrix by cofactors on Python floats (np.linalg.inv costs ~12 us here)."""
    (a, b, c), (d, e, f), (g, h, i) = I.tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    k = 1.0 / (a * A + b * B + c * C)
    return np.array(
        [
            [A * k, (c * h - b * i) * k, (b * f - c * e) * k],
            [B * k, (a * i - c * g) * k, (c * d - a * f) * k],
            [C * k, (b * g - a * h) * k, (a * e - b * d) * k],
        ]
    )


def bar_quantities(
    mq: ModelQuantities, feet: tuple[str, ...], wrench_at_com: np.ndarray | None = None
) -> BarQuantities:
    """:class:`BarQuantities` of ``mq`` for the contact ``feet`` (in that order). With
    ``wrench_at_com`` = w (6,), ``a_drift`` is J_bar_b M_bar_b^-1 (h_bar_b - w) - J_bar_dot nu_bar
    instead (the drift of eq. 15a once the contact wrenches give J_bar_b^T f = w). Written for speed
    (each numpy call costs 1-4 us at this size): small vectors go through Python floats, matrix
    products stay numpy's (whose sums BLAS orders its own way)."""
    m = mq.mass
    A_j = mq.A[:, 6:]
    I_inv = _inv3(mq.I_com)
    # cX_B^-T h_b: the base rows' bias as a wrench about the CoM, r_B = p_com - p_B
    h = mq.h
    hx, hy, hz, mx, my, mz = h[:6].tolist()
    cx, cy, cz = mq.p_com.tolist()
    bx, by, bz = mq.state.p_base.tolist()
    rx, ry, rz = cx - bx, cy - by, cz - bz
    wx, wy, wz = mx - (ry * hz - rz * hy), my - (rz * hx - rx * hz), mz - (rx * hy - ry * hx)
    w_b = np.array([hx, hy, hz, wx, wy, wz])
    MbinvA = np.empty((6, A_j.shape[1]))  # M_bar_b^-1 A_j
    np.divide(A_j[:3], m, out=MbinvA[:3])
    np.matmul(I_inv, A_j[3:], out=MbinvA[3:])
    if wrench_at_com is not None:
        fx, fy, fz, tx, ty, tz = wrench_at_com.tolist()
        hx, hy, hz = hx - fx, hy - fy, hz - fz
        wx, wy, wz = wx - tx, wy - ty, wz - tz
    ax, ay, az = (I_inv @ np.array([wx, wy, wz])).tolist()
    Mbinv_wb = np.array([hx / m, hy / m, hz / m, ax, ay, az])
    M_bar_j = A_j.T @ MbinvA
    np.subtract(mq.M_j, M_bar_j, out=M_bar_j)
    h_bar_j = h[6:] - MbinvA.T @ w_b
    k = len(feet)
    r = []
    skew_values: list[float] = []
    for side in feet:
        px, py, pz = mq.feet[side].p.tolist()
        x, y, z = px - cx, py - cy, pz - cz
        r.append((x, y, z))
        skew_values += (z, -y, -z, x, y, -x)  # -S(r)
    J_bar_b = _J_BAR_B_TEMPLATE[k].copy()
    J_bar_b.put(_J_BAR_B_SKEW[k], skew_values)
    if k == 1:
        foot = mq.feet[feet[0]]
        J, Jdot_nu = foot.J, foot.Jdot_nu
    else:
        J, Jdot_nu = mq.stacked_feet(feet)
    J_j = J[:, 6:]
    J_bar_j = J_bar_b @ MbinvA
    np.subtract(J_j, J_bar_j, out=J_bar_j)
    a_drift = J_bar_b @ Mbinv_wb
    a_drift -= Jdot_nu
    return BarQuantities(
        m, I_inv, M_bar_j, h_bar_j, J_bar_b, J_bar_j, a_drift, J_bar_b.T, np.array(r)
    )


def centroidal_joint_map(robot: Robot, q_j: np.ndarray, side: str) -> np.ndarray:
    """J_bar_G(q_j) of eq. (20): H = J_bar_G qdot_j when the sole ``side`` is fixed, at posture
    ``q_j`` with that sole at the world origin, world-aligned (Robot.standing_state). (6, n)."""
    s = robot.standing_state(np.asarray(q_j, dtype=float), support=side)
    mq = robot.model.compute(s)
    bar = bar_quantities(mq, (side,))
    # J_bar_b^-1 = [1, S(r); 0, 1]; J_bar_G = -M_bar_b J_bar_b^-1 J_bar_j
    Jb_inv = np.eye(6)
    Jb_inv[:3, 3:] = skew(bar.r_feet[0])
    M_bar_b = np.zeros((6, 6))
    M_bar_b[:3, :3] = bar.mass * np.eye(3)
    M_bar_b[3:, 3:] = mq.I_com
    return -M_bar_b @ Jb_inv @ bar.J_bar_j


def com_following_map(bar: BarQuantities) -> np.ndarray:
    """Q (n, 3): the joint motion dq_j = Q dx_com of least M_bar_j-norm that moves the CoM by dx_com
    at zero centroidal angular momentum with every contact foot of ``bar`` fixed.

    In Lemma 1's coordinates nu_bar_b = M_bar_b^-1 H = [xdot_com; I^-1 H_w], so the feet stay fixed
    (J_bar nu_bar = 0) at H_w = 0 iff J_bar_j qdot_j = -J_bar_b[:, :3] xdot_com; the least-norm
    solution is qdot_j = -M_bar_j^-1 J_bar_j^T (J_bar_j M_bar_j^-1 J_bar_j^T)^-1 J_bar_b[:, :3] xdot_com.
    Its angular momentum is zero, so J_G^w(q_j^d) Q = 0 and eq. (22)'s integral is unchanged
    along q_j^d(t) (tests/test_momentum_controller.py)."""
    Lambda_T = spd_solve(bar.M_bar_j, bar.J_bar_j.T)  # M_bar_j^-1 J_bar_j^T (n, 6k)
    return -Lambda_T @ spd_solve(bar.J_bar_j @ Lambda_T, bar.J_bar_b[:, :3])


def cholesky(A: np.ndarray) -> np.ndarray:
    c, info = lapack.dpotrf(A, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"Cholesky factorisation failed (LAPACK dpotrf info {info})")
    return c


def cholesky_solve(c: np.ndarray, b: np.ndarray) -> np.ndarray:
    x, info = lapack.dpotrs(c, b, lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f"Cholesky solve failed (LAPACK dpotrs info {info})")
    return x


def lambda_and_pinv(M_bar_j: np.ndarray, J_bar_j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Lambda, Lambda^+): Lambda = J_bar_j M_bar_j^-1 (eq. 14), Lambda^+ its exact right
    pseudo-inverse (damped only at a singular stance; module docstring)."""
    Lambda_T = cholesky_solve(cholesky(M_bar_j), J_bar_j.T)  # (n, 6k) = M_bar_j^-1 J_bar_j^T
    Lambda = Lambda_T.T
    LLt = Lambda @ Lambda_T
    c, info = lapack.dpotrf(LLt, lower=1)
    if info != 0:
        rows = LLt.shape[0]
        LLt.flat[:: rows + 1] += PINV_FALLBACK_DAMPING * np.trace(LLt) / rows
        c = cholesky(LLt)
    Lambda_pinv = cholesky_solve(c, Lambda).T  # (n, 6k)
    return np.ascontiguousarray(Lambda), np.ascontiguousarray(Lambda_pinv)


def lambda_and_damped_pinv(
    M_bar_j: np.ndarray, J_bar_j: np.ndarray, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """(Lambda, Lambda^+_eps): Lambda = J_bar_j M_bar_j^-1 (eq. 14) and the damped right inverse
    Lambda^T (Lambda Lambda^T + eps 1)^-1 of the authors' ``pinvDamped`` (an absolute eps, as in
    their code), used by the ``authors_*`` postural forms."""
    Lambda_T = cholesky_solve(cholesky(M_bar_j), J_bar_j.T)
    LLt = Lambda_T.T @ Lambda_T
    LLt.flat[:: LLt.shape[0] + 1] += eps
    Lambda_pinv = cholesky_solve(cholesky(LLt), Lambda_T.T).T
    return np.ascontiguousarray(Lambda_T.T), np.ascontiguousarray(Lambda_pinv)


def pinv_absolute(A: np.ndarray, tol: float) -> np.ndarray:
    """MATLAB's ``pinv(A, tol)``: the pseudo-inverse keeping the singular values above the
    *absolute* tolerance ``tol`` (numpy's rcond is relative)."""
    U, s, Vt = np.linalg.svd(A)
    keep = s > tol
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def authors_postural_matrices(
    M_bar_j: np.ndarray,
    J_bar_j: np.ndarray,
    k_p: np.ndarray,
    k_d: np.ndarray,
    reg: dict[str, float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(G_p, G_d, Lambda^+_eps) of the authors' postural task at one state:

        N_eps = 1 - Lambda^+_eps Lambda,  Lambda^+_eps = Lambda^T (Lambda Lambda^T + eps 1)^-1
        G_p = (diag(k_p) pinv(N_eps M_bar_j, tol) + c_p 1) N_eps M_bar_j
        G_d = (diag(k_d) pinv(N_eps M_bar_j, tol) + c_d 1) N_eps M_bar_j

    so that u_0 = G_p (q_j - q_j^d) + G_d qdot_j. ``reg``: pinv_damping (eps), pinv_tolerance
    (tol), identity_stiffness (c_p), identity_damping (c_d). With eps = 0 and tol large enough to
    drop the 6k zero singular values, G_p = diag(k_p) P + c_p N M_bar_j with P the projector on the
    row space of N_Lambda M_bar_j (rank n - 6k). With eps > 0 those singular values become small
    but nonzero (iCub, left foot at home, eps 5e-6: 2e-7, 4e-8, 5e-9, 2e-11, 6e-12, 6e-12): the
    ones above tol survive (2 of 6 at tol 1e-8, so P has rank 19 of 23), and the c_p term makes
    G_p invertible, which is what keeps the equilibrium near q_j^d (README, Nava)."""
    Lambda, Lambda_pinv = lambda_and_damped_pinv(M_bar_j, J_bar_j, float(reg["pinv_damping"]))
    NM = M_bar_j - Lambda_pinv @ (Lambda @ M_bar_j)
    P = pinv_absolute(NM, float(reg["pinv_tolerance"]))
    n = M_bar_j.shape[0]
    G_p = (k_p[:, None] * P + float(reg["identity_stiffness"]) * np.eye(n)) @ NM
    G_d = (k_d[:, None] * P + float(reg["identity_damping"]) * np.eye(n)) @ NM
    return G_p, G_d, Lambda_pinv
