"""Eq. (15) of Kanamiya 2018 for the RAM/V controller (balancectl/controllers/ramv.py): the
singular-value-filtered pseudo-inverses and exact null-space projectors it is built from, the
closed forms of the fast path (3x3 adjugate, Cholesky test), :func:`resolve_joint_rates` (the four
levels as written) and the joint-limit gradient of its null-space input. Split from ramv.py by
responsibility; ramv.py re-exports the names (its module docstring states the definitions)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from balancectl.controllers.quasi_velocity import TwistMaps
from balancectl.errors import BalancectlError

# Fraction of each joint's range, at either end, where the joint-limit potential acts. [-]
JOINT_LIMIT_MARGIN = 0.1
# Singular values below RANK_TOL * sigma_max are taken as zero in the projectors' bases. [-]
RANK_TOL = 1e-6


# -- linear algebra ----------------------------------------------------------------------------
class FilteredInverse(NamedTuple):
    """A pseudo-inverse and the orthogonal projector onto the row space of the matrix inverted."""

    pinv: np.ndarray  # (cols, rows) J^+ (module docstring: exact for sigma >= sqrt(delta))
    row_projector: np.ndarray  # (cols, cols) W W^T = 1 - N(J), W an orthonormal row-space basis
    filtered: bool  # some sigma_i < sqrt(delta): the filter acted


def filtered_pinv(J: np.ndarray, damping: float) -> FilteredInverse:
    """J^+ = V diag(sigma / max(sigma^2, damping)) U^T and W W^T (module docstring).

    With G = J J^T = U diag(sigma^2) U^T, J^+ = J^T U diag(1 / max(sigma^2, delta)) U^T. When
    G - delta 1 is positive definite (a Cholesky factorisation succeeds) no sigma is filtered and
    J^+ = J^T G^-1 exactly; otherwise the eigen-decomposition of G is used. (Two Cholesky
    factorisations of a 12x12 cost a tenth of an SVD here.) The projector W W^T = J^+_exact J is
    formed from the unfiltered inverse on the numerical row space (sigma > RANK_TOL sigma_max)."""
    rows, cols = J.shape
    if rows == 0:
        return FilteredInverse(np.zeros((cols, 0)), np.zeros((cols, cols)), False)
    G = J @ J.T
    _, info = lapack.dpotrf(G - scaled_eye(rows, damping), lower=1)
    if info == 0:
        c, info = lapack.dpotrf(G, lower=1)
        if info == 0:
            X, info = lapack.dpotrs(c, J, lower=1)  # G^-1 J
            if info == 0:
                return FilteredInverse(np.ascontiguousarray(X.T), J.T @ X, False)
    lam, U = np.linalg.eigh(G)
    lam = np.maximum(lam, 0.0)
    JtU = J.T @ U
    pinv = (JtU / np.maximum(lam, damping)) @ U.T
    keep = lam > (RANK_TOL**2) * max(float(lam[-1]), 1e-300)
    W = JtU[:, keep] / np.sqrt(lam[keep])
    return FilteredInverse(pinv, W @ W.T, bool(np.any(lam < damping)))


@functools.lru_cache(maxsize=32)
def scaled_eye(n: int, scale: float) -> np.ndarray:
    """scale * np.eye(n), made once per (n, scale) and read-only (shared)."""
    out = scale * np.eye(n)
    out.flags.writeable = False
    return out


def inv3_floats(A: tuple[float, ...] | list[float]) -> tuple[float, ...] | None:
    """A^-1 of a row-major 3x3 (9,) on Python floats, by the adjugate (None when det(A) = 0):
    the closed form for I_C^-1 of eq. (9) and (J_bar_omega J_bar_omega^T)^-1."""
    a, b, c, d, e, f, g, h, i = A
    c00, c01, c02 = e * i - f * h, c * h - b * i, b * f - c * e
    det = a * c00 + d * c01 + g * c02
    if det == 0.0:
        return None
    k = 1.0 / det
    return (
        c00 * k,
        c01 * k,
        c02 * k,
        (f * g - d * i) * k,
        (a * i - c * g) * k,
        (c * d - a * f) * k,
        (d * h - e * g) * k,
        (b * g - a * h) * k,
        (a * e - b * d) * k,
    )


def matvec3_floats(A: tuple[float, ...], x: float, y: float, z: float) -> np.ndarray:
    """A (x, y, z) for a row-major 3x3 (9,) on Python floats, as an array (3,)."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = A
    return np.array(
        (a00 * x + a01 * y + a02 * z, a10 * x + a11 * y + a12 * z, a20 * x + a21 * y + a22 * z)
    )


def filtered_factors(G: np.ndarray, damping: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """(A_pinv, A_proj, filtered): :func:`filtered_pinv`'s eigen-decomposition branch for J with
    G = J J^T, as J^+ = (A_pinv J)^T and W W^T = J^T A_proj J: A_pinv = U diag(1 / max(lambda,
    delta)) U^T and A_proj = U_k diag(1 / lambda_k) U_k^T over the numerical row space (lambda_k >
    RANK_TOL^2 lambda_max). The fast path's form: the (rows, rows) factors, no (n, n) product."""
    lam, U = np.linalg.eigh(G)
    lam = np.maximum(lam, 0.0)
    A_pinv = (U / np.maximum(lam, damping)) @ U.T
    keep = lam > (RANK_TOL**2) * max(float(lam[-1]), 1e-300)
    Uk = U[:, keep]
    return A_pinv, (Uk / lam[keep]) @ Uk.T, bool(np.any(lam < damping))


def positive_definite3(G: tuple[float, ...] | list[float], shift: float) -> bool:
    """Whether G - shift 1 (symmetric 3x3, row-major (9,)) is positive definite: its Cholesky
    factorisation succeeds (every pivot > 0), the test filtered_pinv makes with LAPACK."""
    g00, g01, g02, _, g11, g12, _, _, g22 = G
    d0 = g00 - shift
    if not d0 > 0.0:
        return False
    l10, l20 = g01 / math.sqrt(d0), g02 / math.sqrt(d0)
    d1 = g11 - shift - l10 * l10
    if not d1 > 0.0:
        return False
    l21 = (g12 - l20 * l10) / math.sqrt(d1)
    return g22 - shift - l20 * l20 - l21 * l21 > 0.0


def project_out(N: np.ndarray, P_row: np.ndarray) -> np.ndarray:
    """N - P_row: for P_row the projector onto a row space inside range(N) (that of J N), the
    projector N(J_c) N(J_bar) of eq. (15) as one symmetric matrix."""
    return N - P_row


# -- eq. (15) ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class JointRates:
    """The four levels of eq. (15) and what they were built from."""

    c: np.ndarray  # (n,) theta_dot^c = -J_c^+ C_c^T V_M^ref            [rad/s]
    m: np.ndarray  # (n,) theta_dot^m = J_bar_m^+ V~^m_ref
    am: np.ndarray  # (n,) theta_dot^am = J_bar_omega^+ (Delta omega^ref - omega~)
    n: np.ndarray  # (n,) theta_dot^n = N(J_c) N(J_bar_m) N(J_bar_omega) theta_dot_u
    omega_tilde: np.ndarray  # (3,) omega~ = J_omega (theta_dot^c + theta_dot^m) [rad/s]
    # the projectors, None from RamvController.evaluate_fast (which forms none):
    N_c: np.ndarray | None  # (n, n) N(J_c)
    N_cm: np.ndarray | None  # (n, n) N(J_c) N(J_bar_m)
    N_cmw: np.ndarray | None  # (n, n) N(J_c) N(J_bar_m) N(J_bar_omega) (= N_cm without theta^am)
    filtered_c: bool  # the filter of J_c^+ acted (a near-singular stance): (4) is then inexact

    @property
    def total(self) -> np.ndarray:
        return self.c + self.m + self.am + self.n


def resolve_joint_rates(
    contact: TwistMaps,
    V_M_ref: np.ndarray,
    J_omega: np.ndarray,
    damping: float,
    mobility: TwistMaps | None = None,
    V_bar_m_ref: np.ndarray | None = None,
    delta_omega_ref: np.ndarray | None = None,
    theta_dot_u: np.ndarray | None = None,
) -> JointRates:
    """Eq. (15) of Kanamiya 2018 (eq. 13 when ``delta_omega_ref`` is None: no theta_dot^am).

    ``contact``: (C_c, J_c) of eq. (4); ``mobility``: (C_m, J_m) of eq. (5) with the reference
    ``V_bar_m_ref`` (eta,) of eq. (14), or None (no mobility task: theta_dot^m = 0);
    ``J_omega`` (3, n) of eq. (9); ``theta_dot_u`` (n,) the null-space input (None: 0)."""
    n = contact.J.shape[1]
    Jc = filtered_pinv(contact.J, damping)
    Cc_T_V = contact.C.T @ V_M_ref
    theta_c = -Jc.pinv @ Cc_T_V  # eq. (10)
    N_c = project_out(scaled_eye(n, 1.0), Jc.row_projector)
    theta_m = np.zeros(n)
    N_cm = N_c
    if mobility is not None and mobility.J.shape[0]:
        if V_bar_m_ref is None:
            raise BalancectlError("resolve_joint_rates: a mobility task needs V_bar_m_ref")
        J_m = mobility.J
        V_tilde = V_bar_m_ref + J_m @ (Jc.pinv @ Cc_T_V) - mobility.C.T @ V_M_ref  # after eq. (13)
        Jm_bar = filtered_pinv(J_m @ N_c, damping)
        theta_m = Jm_bar.pinv @ V_tilde
        N_cm = project_out(N_c, Jm_bar.row_projector)
    omega_tilde = J_omega @ (theta_c + theta_m)
    theta_am = np.zeros(n)
    N_cmw = N_cm
    if delta_omega_ref is not None:
        Jw_bar = filtered_pinv(J_omega @ N_cm, damping)
        theta_am = Jw_bar.pinv @ (delta_omega_ref - omega_tilde)
        N_cmw = project_out(N_cm, Jw_bar.row_projector)
    theta_n = N_cmw @ theta_dot_u if theta_dot_u is not None else np.zeros(n)
    return JointRates(
        theta_c, theta_m, theta_am, theta_n, omega_tilde, N_c, N_cm, N_cmw, Jc.filtered
    )


def joint_limit_gradient(
    q: np.ndarray, lower: np.ndarray, upper: np.ndarray, margin: float = JOINT_LIMIT_MARGIN
) -> np.ndarray:
    """grad U (n,) [rad] of U = 1/2 sum d_i^2, d_i = how far joint i is inside the outer ``margin``
    fraction of its range [lower, upper] (positive near the upper limit, negative near the lower)."""
    band = margin * (upper - lower)
    return np.maximum(q - (upper - band), 0.0) + np.minimum(q - (lower + band), 0.0)
