"""The RAM/V fast path's pieces (:meth:`balancectl.controllers.ramv.RamvController.evaluate_fast`):
the same law as the reference path (:meth:`RamvController.evaluate_reference`, the definition),
on Python floats where numpy's per-call cost exceeds the arithmetic of 3- and 6-vectors, and with
one Cholesky factorisation of J_c J_c^T reused instead of n x n projectors. Each function names
what it speeds up; tests/test_ramv_fast.py compares the whole tick with the reference at random
states (to rounding). ``raw`` is ``mq.ramv_raw`` (balancectl/controllers/ramv_raw.py); ``fi``
maps a foot to its index in raw's per-foot lists; ``feet`` are the stance feet, in order."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import lapack

from balancectl.controllers.ramv_rates import (
    filtered_factors,
    inv3_floats,
    matvec3_floats,
    positive_definite3,
)
from balancectl.model.rotations import exp_so3_floats, matmul3t_floats

Floats3 = tuple[float, float, float]


def tilt_floats(zx: float, zy: float, zz: float) -> Floats3:
    """e_oF of a sole normal (zx, zy, zz) (any length) on Python floats: the world rotation
    vector of the smallest rotation taking it to the world e_z (ramv.sole_tilt)."""
    s = math.hypot(zx, zy)  # |z x e_z|, with z x e_z = (zy, -zx, 0)
    if s < 1e-12:
        return 0.0, 0.0, 0.0
    k = math.atan2(s, zz) / s
    return zy * k, -zx * k, 0.0


def sole_tilts(raw: Any, fi: dict[str, int], feet: tuple[str, ...]) -> tuple[dict, Floats3]:
    """({foot: e_oF} for every foot, e_oF of the mean stance normal): ramv.sole_tilt per foot
    and ramv.mean_tilt (the normals summed from 0 in order)."""
    e_oF_f = {}
    for side, i in fi.items():
        R = raw.feet_R[i]
        e_oF_f[side] = tilt_floats(R[2], R[5], R[8])
    zx = zy = zz = 0.0
    for side in feet:
        R = raw.feet_R[fi[side]]
        zx, zy, zz = zx + R[2], zy + R[5], zz + R[8]
    return e_oF_f, tilt_floats(zx, zy, zz)


def com_reference(
    raw: Any,
    fi: dict[str, int],
    feet: tuple[str, ...],
    support0: tuple[list[float], tuple[float, ...]],
    com: tuple[Any, Any],
    e_oF: Floats3,
) -> tuple[Floats3, Floats3]:
    """(r_C^des, v_C^des): RamvController.com_reference on floats, the CoM reference ``com``
    ((p, v) at t) carried by the support frame (mean stance-sole origin, tilt exp(-S(e_oF)))
    from its pose at reset ``support0``."""
    k = len(feet)
    px, py, pz = raw.feet_p[fi[feet[0]]]
    for side in feet[1:]:
        a, b, c = raw.feet_p[fi[side]]
        px, py, pz = px + a, py + b, pz + c
    px, py, pz = px / k, py / k, pz / k
    (p0x, p0y, p0z), R_S0 = support0
    ex, ey, ez = e_oF
    R = matmul3t_floats(exp_so3_floats(-ex, -ey, -ez), R_S0)  # R_S R_S0^T
    (cx, cy, cz), (cvx, cvy, cvz) = com
    dx, dy, dz = cx - p0x, cy - p0y, cz - p0z
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    p_des = (
        px + (r00 * dx + r01 * dy + r02 * dz),
        py + (r10 * dx + r11 * dy + r12 * dz),
        pz + (r20 * dx + r21 * dy + r22 * dz),
    )
    v_des = (
        r00 * cvx + r01 * cvy + r02 * cvz,
        r10 * cvx + r11 * cvy + r12 * cvz,
        r20 * cvx + r21 * cvy + r22 * cvz,
    )
    return p_des, v_des


def yaw_error(raw: Any, fi: dict[str, int], feet: tuple[str, ...], yaw0: float) -> float:
    """The stance soles' yaw at reset minus now, wrapped to (-pi, pi] (``foot_yaw``;
    RamvController.stance_yaw on floats)."""
    x = y = 0.0
    for side in feet:
        Rf = raw.feet_R[fi[side]]
        x, y = x + Rf[0], y + Rf[3]
    d = yaw0 - math.atan2(y, x)
    return math.atan2(math.sin(d), math.cos(d))


def minus_contact_twist(
    raw: Any, fi: dict[str, int], feet: tuple[str, ...], v: Floats3, w: Floats3
) -> np.ndarray:
    """-C_c^T V_M^ref (6k,) in closed form: per sole -[v + omega x (p_F - p_C); omega]."""
    vx, vy, vz = v
    wx, wy, wz = w
    Cx, Cy, Cz = raw.p_com
    out: list[float] = []
    for side in feet:
        fx, fy, fz = raw.feet_p[fi[side]]
        rx, ry, rz = fx - Cx, fy - Cy, fz - Cz
        out += (
            -(vx + (wy * rz - wz * ry)),
            -(vy + (wz * rx - wx * rz)),
            -(vz + (wx * ry - wy * rx)),
            -wx,
            -wy,
            -wz,
        )
    return np.array(out)


def contact_factors(
    J_c: np.ndarray, shift: np.ndarray, damping: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """(Y, Z, filtered) with J_c^+ = Y^T and the row projector W W^T = J_c^T Z, from one
    factorisation of G = J_c J_c^T (filtered_pinv's unfiltered branch, G^-1 J_c), or its
    eigen-decomposition branch as (rows, rows) factors where filtered_pinv filters. ``shift``:
    damping * 1 of G's size."""
    G = J_c @ J_c.T
    X, info = lapack.dposv(G, J_c, lower=1)[1:]  # G^-1 J_c (c, n), G factorised once
    # unfiltered iff G - delta 1 is positive definite (filtered_pinv's test). G^-1 = X X^T, so
    # trace(G^-1) = |X|_F^2 >= 1 / lambda_min(G): |X|_F^2 delta < 1 proves it without a
    # second factorisation; only otherwise is the test made as filtered_pinv makes it
    if info == 0 and (np.vdot(X, X) * damping < 1.0 or lapack.dpotrf(G - shift, lower=1)[1] == 0):
        return X, X, False
    A_pinv, A_proj, filtered = filtered_factors(G, damping)
    return A_pinv @ J_c, A_proj @ J_c, filtered


def rav_and_null_space_rates(
    J_omega: np.ndarray,
    J_c: np.ndarray,
    Z: np.ndarray,
    omega_tilde: np.ndarray,
    dw: tuple[float, ...] | None,
    theta_u: np.ndarray | None,
    damping: float,
    n: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(theta_dot^am, theta_dot^n) of eq. (15) without a mobility task: J_bar_omega = J_omega
    N(J_c) = J_omega - (J_omega J_c^T) Z, its 3x3 Gram inverse by the adjugate (or
    filtered_factors where it filters), and N(J_c) N(J_bar_omega) theta_u = N(J_c) theta_u -
    J_bar_omega^+ J_bar_omega theta_u, no n x n projector formed. ``dw`` None: no RAV level
    (``off``); ``theta_u`` None: no null-space input."""
    Jw_bar = Aw_proj = None
    if dw is None:
        theta_am = np.zeros(n)
    else:
        Jw_bar = J_omega - (J_omega @ J_c.T) @ Z  # J_omega N(J_c)
        Gw_array = Jw_bar @ Jw_bar.T
        Gw = Gw_array.ravel().tolist()
        Gw_inv = inv3_floats(Gw) if positive_definite3(Gw, damping) else None
        if Gw_inv is not None:  # unfiltered: (J_bar_omega J_bar_omega^T)^-1 by the adjugate
            Aw_pinv = Aw_proj = Gw_inv
        else:
            factors = filtered_factors(Gw_array, damping)
            Aw_pinv, Aw_proj = (tuple(F.ravel().tolist()) for F in factors[:2])
        otx, oty, otz = omega_tilde.tolist()
        theta_am = matvec3_floats(Aw_pinv, dw[0] - otx, dw[1] - oty, dw[2] - otz) @ Jw_bar
    if theta_u is None:
        return theta_am, np.zeros(n)
    theta_n = theta_u - (J_c @ theta_u) @ Z
    if Jw_bar is not None and Aw_proj is not None:
        theta_n -= matvec3_floats(Aw_proj, *(Jw_bar @ theta_u).tolist()) @ Jw_bar
    return theta_am, theta_n
