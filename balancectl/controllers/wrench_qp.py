"""The contact-wrench QP of Nava et al. 2016, eqs. (16)-(19): built apart from its solution.

Decision variable: the stacked contact wrenches f = [f_1; ...; f_k] (6 per foot: force and moment
at the sole origin, world-aligned axes, ground on robot; DESIGN.md). On the momentum constraint
(16c) the joint torques of eqs. (17)-(18) are affine in f, tau(f) = tau_c + T_f f
(:class:`TorqueMap`, built by the momentum controller; there T_f = -J_bar_j^T), so eq. (16) is the QP

    minimise    1/2 |tau_c + T_f f|^2 + 1/2 eps |f|^2                      (16a), eps = regularization
    subject to  G f = Hdot* + m g e_3                                       (16c), G = [J_bar_b,1^T ...]
                C f <= d   (per foot: friction pyramid, torsion, f_z >= f_min, CoP in the sole)  (16b)
                -tau_max <= tau_c + T_f f <= tau_max                        (torque limits)

:func:`build_wrench_qp` returns it as a ``qpsolvers.Problem`` that a test can inspect
(:class:`WrenchQPBuilder` does the same into reused buffers, for the control loop);
:func:`solve_wrench_qp` solves it, checks the answer (equality residual and the violation of every
inequality row: the friction rows are a polygon *inscribed* in the true cone, so meeting them
meets the cone) and, when the solver fails or the problem is infeasible, falls back to the
least-squares relaxation (:func:`relaxed_problem`): the momentum equation becomes a heavily
weighted cost and the torque limits are dropped, leaving only the contact constraints, which
always admit f_z = f_min with zero moments. If even that fails, the unconstrained least-squares
wrench is returned with ``QPStatus.FAILED``. Nothing here raises on a bad tick.

Every backend is called through ``qpsolvers.solve_problem``, except the default, daqp, on the
full problem: :func:`solve_daqp` makes the very ``daqp.solve`` call that qpsolvers' daqp backend
makes (inequality rows, then equality rows with sense 5, lower bounds -1e30), from the builder's
rows, which are already stacked that way, and skips qpsolvers' per-call unpacking and stacking:
~95 of the ~115 us a tick spent in qpsolvers (``make bench``). tests/test_wrench_qp.py checks that
both give the same solution, bit for bit, on the controller's recorded problems.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
import qpsolvers

from balancectl.errors import UnknownNameError
from balancectl.model.config import Rectangle

# Facets of the linearised friction cone: a regular polygon *inscribed* in the circle of radius
# mu f_z, so every wrench it admits is inside the true cone (conservative by cos(pi/8) = 0.92).
FRICTION_FACETS = 8
# Weight of the momentum equation (16c) in the least-squares relaxation: 1 N of momentum-rate error
# costs as much as 100 N m of torque norm, so the relaxation tracks Hdot* as closely as the
# contact constraints allow and uses the torque norm only to break ties.
RELAXATION_WEIGHT = 1e4
# A solution is accepted when the equality residual and every row's violation are below this
# fraction of the wrench scale max(1, |Hdot* + m g e_3|_inf) (~ m g = 324 N for iCub) [-].
CHECK_TOLERANCE = 1e-6

# What ``pip install`` brings each qpsolvers backend (for the error message of a missing one).
_SOLVER_PACKAGES = {
    "daqp": "daqp",
    "quadprog": "quadprog",
    "clarabel": "clarabel",
    "osqp": "osqp",
    "proxqp": "proxsuite",
    "cvxopt": "cvxopt",
    "ecos": "ecos",
    "highs": "highspy",
    "piqp": "piqp",
    "scs": "scs",
}


class QPStatus(IntEnum):
    """Outcome of a tick's wrench computation (logged as ``/controller/qp_status``)."""

    NOT_USED = -1  # one welded foot: f from eq. (13), no QP
    OK = 0  # the QP of eqs. (16)-(19) solved and checked
    RELAXED = 1  # infeasible or failed QP: the least-squares relaxation solved and checked
    FAILED = 2  # the relaxation failed too: unconstrained least-squares wrench


class QPSolverUnavailableError(UnknownNameError):
    """A QP solver name that qpsolvers does not have on this machine."""

    def __init__(self, name: str) -> None:
        super().__init__("QP solver", name, qpsolvers.available_solvers)
        package = _SOLVER_PACKAGES.get(name)
        if package is not None:
            self.args = (f"{self.args[0]}. Install it with: pip install {package}",)


def check_solver(name: str) -> str:
    """``name`` if qpsolvers can use it here, else :class:`QPSolverUnavailableError`."""
    if name not in qpsolvers.available_solvers:
        raise QPSolverUnavailableError(name)
    return name


@dataclass(frozen=True)
class Friction:
    """The contact model of the QP (not the simulator's friction)."""

    mu: float = 1.0 / 3.0  # [-] static friction coefficient
    torsional_mu: float = 1.0 / 75.0  # [m] |M_z| <= torsional_mu f_z
    f_min: float = 10.0  # [N] minimum normal force


class TorqueMap(NamedTuple):
    """tau(f) = tau_c + T_f f: the joint torques of eqs. (17)-(18) for the wrenches f that meet the
    momentum constraint (16c) (the momentum controller gives T_f = -J_bar_j^T)."""

    tau_c: np.ndarray  # (n,) [N m]
    T_f: np.ndarray  # (n, 6k) [m] / [-]


def sole_constraints(rectangle: Rectangle, friction: Friction) -> tuple[np.ndarray, np.ndarray]:
    """(C_sole, d) with C_sole w <= d for the wrench w = [F; M] of one foot in its *sole* frame
    (force, and moment about the sole origin, sole axes). Rows: FRICTION_FACETS friction facets,
    two torsion bounds, f_z >= f_min, four CoP bounds (CoP = (-M_y, M_x) / F_z in the rectangle)."""
    mu, mu_t = friction.mu, friction.torsional_mu
    rows = []
    phi = 2.0 * np.pi * np.arange(FRICTION_FACETS) / FRICTION_FACETS
    mu_in = mu * np.cos(np.pi / FRICTION_FACETS)  # inscribed polygon
    for c, s in zip(np.cos(phi), np.sin(phi), strict=True):
        rows.append([c, s, -mu_in, 0.0, 0.0, 0.0])
    rows.append([0.0, 0.0, -mu_t, 0.0, 0.0, 1.0])  # M_z <= mu_t F_z
    rows.append([0.0, 0.0, -mu_t, 0.0, 0.0, -1.0])  # -M_z <= mu_t F_z
    rows.append([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])  # -F_z <= -f_min
    r = rectangle
    rows.append([0.0, 0.0, -r.x_max, 0.0, -1.0, 0.0])  # cop_x <= x_max
    rows.append([0.0, 0.0, r.x_min, 0.0, 1.0, 0.0])  # cop_x >= x_min
    rows.append([0.0, 0.0, -r.y_max, 1.0, 0.0, 0.0])  # cop_y <= y_max
    rows.append([0.0, 0.0, r.y_min, -1.0, 0.0, 0.0])  # cop_y >= y_min
    C = np.array(rows)
    d = np.zeros(len(rows))
    d[FRICTION_FACETS + 2] = -friction.f_min
    return C, d


def world_constraints(
    C_sole: np.ndarray, R_world_sole: np.ndarray, out: np.ndarray | None = None
) -> np.ndarray:
    """The rows of :func:`sole_constraints` for the world-aligned wrench: w_sole = blkdiag(R^T, R^T) w."""
    C = np.empty_like(C_sole) if out is None else out
    np.matmul(C_sole[:, :3], R_world_sole.T, out=C[:, :3])
    np.matmul(C_sole[:, 3:], R_world_sole.T, out=C[:, 3:])
    return C


def contact_violation(
    f_world: np.ndarray, R_world_sole: np.ndarray, rectangle: Rectangle, friction: Friction
) -> float:
    """Largest violation of the *true* contact model by one foot's wrench [N or N m]: the circular
    friction cone, torsion, f_z >= f_min and the CoP rectangle (CoP terms times f_z). <= 0: inside."""
    F = R_world_sole.T @ f_world[:3]
    M = R_world_sole.T @ f_world[3:]
    fz = F[2]
    r = rectangle
    return float(
        max(
            np.hypot(F[0], F[1]) - friction.mu * fz,
            abs(M[2]) - friction.torsional_mu * fz,
            friction.f_min - fz,
            -M[1] - r.x_max * fz,
            M[1] + r.x_min * fz,
            M[0] - r.y_max * fz,
            -M[0] + r.y_min * fz,
        )
    )


@dataclass(slots=True)
class WrenchQP:
    """The QP of eqs. (16)-(19) for one tick, and what is needed to check or relax it."""

    problem: qpsolvers.Problem
    torque_map: TorqueMap
    G: np.ndarray  # (6, 6k) wrench -> net wrench at the CoM
    wrench_target: np.ndarray  # (6,) Hdot* + m g e_3 [N; N m]
    C_contact: np.ndarray  # (rows, 6k) contact constraints, world-aligned wrenches
    d_contact: np.ndarray
    regularization: float
    rows: np.ndarray  # [problem.G; problem.A] stacked (one product checks both)
    rhs: np.ndarray  # [problem.h; problem.b]


class WrenchQPBuilder:
    """Builds :class:`WrenchQP` for a fixed size into buffers it keeps (the control loop builds one
    per tick; allocating and stacking the rows each time costs several numpy calls, ~3 us each on
    the 2-core test machine). The inequality rows G and the equality rows A of the problem are
    views of one buffer, so that :func:`solve_wrench_qp` checks both with one product; the
    ``qpsolvers.Problem`` is made once, on these buffers. A caller may write the contact rows
    straight into :attr:`contact_rows` and pass that view as ``C_contact`` (no copy then)."""

    def __init__(
        self, n_wrench: int, n_contact_rows: int, tau_max: np.ndarray | None, regularization: float
    ) -> None:
        self.tau_max = None if tau_max is None else np.asarray(tau_max, dtype=float)
        self.regularization = float(regularization)
        n_tau = 0 if tau_max is None else 2 * len(tau_max)
        m = n_contact_rows + n_tau
        self._rows = np.empty((m + 6, n_wrench))  # [contact; T_f; -T_f; G]
        self._rhs = np.empty(m + 6)  # [d; tau_max - tau_c; tau_max + tau_c; Hdot* + m g e_3]
        self._nc = n_contact_rows
        self._m = m
        self._reg_eye = regularization * np.eye(n_wrench)
        self._P = np.empty((n_wrench, n_wrench))
        self._q = np.empty(n_wrench)
        self.contact_rows = self._rows[:n_contact_rows]
        # Views a caller (the C kernel of the momentum controller) may fill in place before
        # build(..., filled=True): the cost P, q, the rows T_f of the torque limits and G.
        self.cost_P, self.cost_q = self._P, self._q
        self.torque_rows = self._rows[n_contact_rows : n_contact_rows + n_tau // 2]
        self.momentum_rows = self._rows[m:]
        # The whole stacked problem, for a caller that fills every row itself (the momentum
        # controller's C kernel, _momentum_kernel.qp_rows): [G; A], [h; b], m inequality rows.
        self.rows, self.rhs, self.n_inequality = self._rows, self._rhs, m
        self._problem = qpsolvers.Problem(
            self._P, self._q, self._rows[:m], self._rhs[:m], self._rows[m:], self._rhs[m:]
        )

    def build(
        self,
        torque_map: TorqueMap,
        G: np.ndarray,
        wrench_target: np.ndarray,
        C_contact: np.ndarray,
        d_contact: np.ndarray,
        filled: bool = False,
    ) -> WrenchQP:
        """The QP of eq. (16) as a ``qpsolvers.Problem`` (module docstring). The problem and its
        matrices are this builder's: valid until the next call. ``filled``: the caller has written
        :attr:`cost_P` = T_f^T T_f + regularization 1, :attr:`cost_q` = T_f^T tau_c,
        :attr:`torque_rows` = T_f (``torque_map.T_f`` is that view) and :attr:`momentum_rows` = G."""
        tau_c, T_f = torque_map
        if not filled:
            P = np.matmul(T_f.T, T_f, out=self._P)
            P += self._reg_eye
            np.matmul(T_f.T, tau_c, out=self._q)
        nc, m = self._nc, self._m
        rows, rhs = self._rows, self._rhs
        if C_contact is not self.contact_rows:
            rows[:nc] = C_contact
        rhs[:nc] = d_contact
        if self.tau_max is not None:
            n = len(self.tau_max)
            if not filled:
                rows[nc : nc + n] = T_f
            np.negative(T_f, out=rows[nc + n : m])
            np.subtract(self.tau_max, tau_c, out=rhs[nc : nc + n])
            np.add(self.tau_max, tau_c, out=rhs[nc + n : m])
        if not filled:
            rows[m:] = G
        rhs[m:] = wrench_target
        return WrenchQP(
            self._problem,
            torque_map,
            G,
            wrench_target,
            self.contact_rows,
            d_contact,
            self.regularization,
            rows,
            rhs,
        )


def build_wrench_qp(
    torque_map: TorqueMap,
    G: np.ndarray,
    wrench_target: np.ndarray,
    C_contact: np.ndarray,
    d_contact: np.ndarray,
    tau_max: np.ndarray | None,
    regularization: float,
) -> WrenchQP:
    """The QP of eq. (16) as a ``qpsolvers.Problem`` (see the module docstring), in fresh arrays."""
    builder = WrenchQPBuilder(G.shape[1], C_contact.shape[0], tau_max, regularization)
    return builder.build(torque_map, G, wrench_target, C_contact, d_contact)


def relaxed_problem(qp: WrenchQP) -> qpsolvers.Problem:
    """The least-squares relaxation: min 1/2 |tau(f)|^2 + 1/2 w |G f - b|^2 + 1/2 eps |f|^2
    s.t. the contact constraints only (w = RELAXATION_WEIGHT); always feasible."""
    tau_c, T_f = qp.torque_map
    w = RELAXATION_WEIGHT
    P = T_f.T @ T_f + w * (qp.G.T @ qp.G)
    P.flat[:: P.shape[0] + 1] += qp.regularization
    q = T_f.T @ tau_c - w * (qp.G.T @ qp.wrench_target)
    return qpsolvers.Problem(P, q, qp.C_contact.copy(), qp.d_contact.copy())


@dataclass(slots=True)
class WrenchSolution:
    f: np.ndarray  # (6k,) the wrenches [N; N m]
    status: QPStatus
    solve_time: float  # [s] wall time of all solver calls of this tick
    equality_residual: float  # |G f - b|_inf [N]
    inequality_violation: float  # max(C f - d) of the problem that was accepted [N]
    message: str = ""


def _check(r: np.ndarray, m: int, tol: float) -> tuple[bool, float, float]:
    """(accepted, |A x - b|_inf, max(G x - h)) from the stacked residual r = [G x - h; A x - b]
    (m inequality rows), against the absolute tolerance ``tol``."""
    # Python's max over .tolist() beats numpy's reductions at this size (~2 us vs ~6 us)
    values = r.tolist()
    if math.isnan(sum(values)):  # Python's max skips a NaN that is not first: test it apart
        return False, math.nan, math.nan
    ineq = max(values[:m]) if m else -math.inf
    eq = max(map(abs, values[m:])) if len(values) > m else 0.0
    ok = eq <= tol and ineq <= tol
    return ok, eq, ineq


def _finite(x: np.ndarray) -> bool:
    return math.isfinite(sum(x.tolist()))


# Backends that want scipy.sparse matrices (qpsolvers converts dense ones with a warning per call).
_SPARSE_SOLVERS = frozenset(
    {"clarabel", "osqp", "scs", "piqp", "highs", "ecos", "proxqp", "qpswift"}
)


def _for_solver(problem: qpsolvers.Problem, solver: str) -> qpsolvers.Problem:
    if solver not in _SPARSE_SOLVERS:
        return problem
    from scipy import sparse

    def csc(M: np.ndarray | None) -> sparse.csc_matrix | None:
        return None if M is None else sparse.csc_matrix(M)

    return qpsolvers.Problem(
        csc(problem.P), problem.q, csc(problem.G), problem.h, csc(problem.A), problem.b
    )


_DAQP_SENSE: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}


def solve_daqp(
    rows: np.ndarray, rhs: np.ndarray, P: np.ndarray, q: np.ndarray, m: int
) -> np.ndarray | None:
    """daqp.solve as qpsolvers' daqp backend calls it, on rows = [G; A], rhs = [h; b] (m rows G)."""
    import daqp

    key = (m, len(rhs) - m)
    if key not in _DAQP_SENSE:
        from ctypes import c_int

        sense = np.zeros(len(rhs), dtype=c_int)
        sense[m:] = 5  # equality rows
        _DAQP_SENSE[key] = (np.full(len(rhs), -1e30), sense)
    blower, sense = _DAQP_SENSE[key]
    try:
        x, _, exitflag, _ = daqp.solve(P, q, rows, rhs, blower, sense, primal_start=None)
    except Exception:  # as _solve: a backend's failure is a result
        return None
    return x if exitflag > 0 else None


def _solve(problem: qpsolvers.Problem, solver: str) -> np.ndarray | None:
    try:
        sol = qpsolvers.solve_problem(_for_solver(problem, solver), solver=solver)
    except Exception:  # a backend's failure is a result (the fallback takes over), not a crash
        return None
    return sol.x if sol.found else None


def solve_wrench_qp(qp: WrenchQP, solver: str) -> WrenchSolution:
    """Solve, check, and fall back (module docstring). Never raises on a bad problem. The checks'
    tolerance is CHECK_TOLERANCE x max(1, |Hdot* + m g e_3|_inf), in N (or N m) for every row."""
    t0 = time.perf_counter()
    tol = CHECK_TOLERANCE * max(1.0, max(map(abs, qp.wrench_target.tolist())))
    m = qp.rows.shape[0] - qp.G.shape[0]
    if solver == "daqp":
        x = solve_daqp(qp.rows, qp.rhs, qp.problem.P, qp.problem.q, m)
    else:
        x = _solve(qp.problem, solver)
    if x is not None and _finite(x):
        ok, eq, ineq = _check(qp.rows @ x - qp.rhs, m, tol)
        if ok:
            return WrenchSolution(x, QPStatus.OK, time.perf_counter() - t0, eq, ineq)
        why = f"solution rejected (|Gf-b| = {eq:.3g}, max(Cf-d) = {ineq:.3g})"
    else:
        why = "solver failed"
    relaxed = relaxed_problem(qp)
    x = _solve(relaxed, solver)
    if x is not None and _finite(x):
        ok, _, ineq = _check(qp.C_contact @ x - qp.d_contact, len(qp.d_contact), tol)
        if ok:
            eq = float(np.max(np.abs(qp.G @ x - qp.wrench_target)))
            return WrenchSolution(
                x, QPStatus.RELAXED, time.perf_counter() - t0, eq, ineq, f"QP: {why}; relaxed"
            )
    f = np.linalg.lstsq(qp.G, qp.wrench_target, rcond=None)[0]
    eq = float(np.max(np.abs(qp.G @ f - qp.wrench_target)))
    ineq = float(np.max(qp.C_contact @ f - qp.d_contact))
    return WrenchSolution(
        f,
        QPStatus.FAILED,
        time.perf_counter() - t0,
        eq,
        ineq,
        f"QP: {why}; relaxation failed too: least squares",
    )
