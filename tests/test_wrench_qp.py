"""The contact-wrench QP of Nava et al. 2016, eqs. (16)-(19) (balancectl/controllers/wrench_qp.py):
its constraints, the optimality of its solution, and the fallback on an infeasible problem."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers

from balancectl.controllers import controller_settings
from balancectl.controllers import wrench_qp as wq
from balancectl.controllers.base import ControlContext
from balancectl.controllers.momentum import MomentumController
from balancectl.controllers.references import References
from balancectl.model.config import Rectangle
from balancectl.model.rotations import rotation_about_axis

RECT = Rectangle(x_min=-0.08, x_max=0.08, y_min=-0.036, y_max=0.036)
FRICTION = wq.Friction(mu=1 / 3, torsional_mu=1 / 75, f_min=10.0)


def _captured_qp(robot, feet=("left", "right"), variant="corrected", setup=None):
    """The WrenchQP the momentum controller builds at the home posture (standing on ``feet``)."""
    support = "both" if len(feet) == 2 else feet[0]
    s = robot.standing_state(support=support)
    if setup is not None:
        s = setup(s)
    refs = References(None)
    block = {"type": "momentum", "variant": variant, "qp_solver": "daqp"}
    ctrl = MomentumController(
        ControlContext(robot, feet, False, 1e-3, refs, controller_settings(robot, block))
    )
    mq = robot.model.compute(s)
    refs.reset(0.0, mq.p_com, s.R_world_base)
    ctrl.reset(0.0, s, mq)
    box = {}
    build = ctrl._builder.build

    def spy(*args, **kw):
        box["qp"] = build(*args, **kw)
        return box["qp"]

    ctrl._builder.build = spy
    ctrl._fast = False  # the reference path builds a WrenchQP (the fast one fills the rows in C)
    terms = ctrl.evaluate(0.0, s, mq)
    return box["qp"], terms, mq


def test_sole_constraints_admit_exactly_the_contact_model():
    """C_sole w <= d is the contact model: for random sole-frame wrenches, meeting every row implies
    the true circular cone, torsion, f_z >= f_min and the CoP rectangle (the polygon is inscribed);
    and wrenches strictly inside the inscribed model meet every row."""
    C, d = wq.sole_constraints(RECT, FRICTION)
    rng = np.random.default_rng(0)
    inside = outside_rows = 0
    for _ in range(4000):
        w = rng.normal(size=6) * np.array([40, 40, 150, 6, 6, 2])
        w[2] = abs(w[2])
        rows_ok = bool(np.all(C @ w <= d + 1e-12))
        true_margin = wq.contact_violation(w, np.eye(3), RECT, FRICTION)
        if rows_ok:
            inside += 1
            assert true_margin <= 1e-9
        else:
            outside_rows += 1
        # strictly inside the inscribed model (tangential force within mu cos(pi/8) f_z)
        fz, ft = w[2], np.hypot(w[0], w[1])
        cop = np.array([-w[4], w[3]]) / fz if fz > 0 else np.array([np.inf, np.inf])
        strictly_in = (
            fz > FRICTION.f_min
            and ft < FRICTION.mu * np.cos(np.pi / wq.FRICTION_FACETS) * fz
            and abs(w[5]) < FRICTION.torsional_mu * fz
            and RECT.x_min < cop[0] < RECT.x_max
            and RECT.y_min < cop[1] < RECT.y_max
        )
        if strictly_in:
            assert rows_ok
    assert inside > 100 and outside_rows > 100  # both cases were exercised


def test_cop_rows_are_the_rectangle():
    """A vertical force whose CoP is just inside (outside) a corner of the rectangle meets (breaks)
    the CoP rows: CoP = (-M_y, M_x) / f_z in the sole frame (the convention of FootContact.centre_of_pressure)."""
    C, d = wq.sole_constraints(RECT, FRICTION)
    fz = 100.0
    for x, y in [(RECT.x_max, RECT.y_max), (RECT.x_min, RECT.y_min), (RECT.x_max, RECT.y_min)]:
        for scale, ok in [(0.99, True), (1.01, False)]:
            w = np.array([0, 0, fz, scale * y * fz, -scale * x * fz, 0.0])
            assert bool(np.all(C @ w <= d + 1e-12)) is ok


def test_world_constraints_rotate_with_the_sole():
    """The rows for a world-aligned wrench at a tilted sole equal the sole-frame rows applied to the
    wrench expressed in the sole frame (w_sole = blkdiag(R^T, R^T) w)."""
    C, d = wq.sole_constraints(RECT, FRICTION)
    R = rotation_about_axis([0.3, -1.0, 0.2], 0.4)
    Cw = wq.world_constraints(C, R)
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.normal(size=6) * 50
        w_sole = np.concatenate([R.T @ w[:3], R.T @ w[3:]])
        assert np.allclose(Cw @ w, C @ w_sole, atol=1e-12)


def test_two_feet_qp_is_solved_to_optimality_and_inside_the_cones(icub):
    """At two-feet quiet standing the QP (built by the controller) solves with daqp: primal and
    dual residuals below 1e-6 (qpsolvers' Solution), the momentum equation (16c) to 1e-8, every
    foot's wrench inside the true cone / CoP rectangle, and clarabel (a second solver) finds the
    same wrenches to 1e-3 N."""
    qp, terms, mq = _captured_qp(icub)
    sol = qpsolvers.solve_problem(qp.problem, solver="daqp")
    assert sol.found
    assert sol.primal_residual() < 1e-6 and sol.dual_residual() < 1e-6
    f = sol.x
    assert np.abs(qp.G @ f - qp.wrench_target).max() < 1e-8
    for i, side in enumerate(("left", "right")):
        v = wq.contact_violation(
            f[6 * i : 6 * i + 6], mq.feet[side].R, icub.config.feet[side].rectangle, FRICTION
        )
        assert v <= 1e-9, side
    from scipy import sparse

    p = qp.problem
    sparse_problem = qpsolvers.Problem(
        sparse.csc_matrix(p.P), p.q, sparse.csc_matrix(p.G), p.h, sparse.csc_matrix(p.A), p.b
    )
    ref = qpsolvers.solve_problem(sparse_problem, solver="clarabel")
    assert ref.found and np.abs(ref.x - f).max() < 1e-3
    # the controller's own checked solution is the same optimum
    assert terms.solution.status == wq.QPStatus.OK
    assert np.abs(terms.solution.f - f).max() < 1e-9


def test_qp_cost_is_the_torque_norm(icub):
    """The QP's cost 1/2 f^T P f + q^T f equals 1/2 |tau(f)|^2 (+ the regularisation) up to a
    constant, for the torque map tau(f) = tau_c - J_bar_j^T f of the controller (eq. 16a)."""
    qp, terms, _ = _captured_qp(icub)
    tau_c, T_f = qp.torque_map
    p = qp.problem
    rng = np.random.default_rng(2)
    fs = [rng.normal(size=12) * 20 for _ in range(3)]

    def cost(f):
        return 0.5 * f @ p.P @ f + p.q @ f

    def torque_norm(f):
        return 0.5 * np.sum((tau_c + T_f @ f) ** 2) + 0.5 * qp.regularization * f @ f

    diffs = [cost(f) - torque_norm(f) for f in fs]
    assert np.ptp(diffs) < 1e-8 * max(1.0, abs(torque_norm(fs[0])))
    # and the torques the controller sends are tau(f*) at its solution
    assert np.abs(terms.tau - (tau_c + T_f @ terms.f)).max() < 1e-9


def test_infeasible_qp_falls_back_to_the_relaxation(icub):
    """One foot resting on the ground with the CoM outside it (home posture, left foot only): the
    momentum equation cannot be met inside the friction cone and CoP limits. The controller does not
    raise: QPStatus.RELAXED, wrenches inside the contact model, and the residual of (16c) logged."""
    qp, terms, mq = _captured_qp(icub, feet=("left",))
    assert terms.solution.status == wq.QPStatus.RELAXED
    assert "relaxed" in terms.solution.message
    f = terms.solution.f
    assert (
        wq.contact_violation(f, mq.feet["left"].R, icub.config.feet["left"].rectangle, FRICTION)
        <= 1e-6
    )
    assert terms.solution.equality_residual > 1.0  # it could not meet (16c)


def test_failing_solver_never_crashes(icub, monkeypatch):
    """A backend that raises on every call: solve_wrench_qp returns QPStatus.FAILED with the
    unconstrained least-squares wrench, which meets (16c)."""
    qp, _, _ = _captured_qp(icub)

    def boom(*args, **kwargs):
        raise RuntimeError("backend exploded")

    import daqp

    monkeypatch.setattr(qpsolvers, "solve_problem", boom)
    monkeypatch.setattr(daqp, "solve", boom)  # the direct call of solve_daqp too
    sol = wq.solve_wrench_qp(qp, "daqp")
    assert sol.status == wq.QPStatus.FAILED
    assert "least squares" in sol.message
    assert np.abs(qp.G @ sol.f - qp.wrench_target).max() < 1e-8


def test_unknown_solver_message_lists_the_installed_ones():
    """An unknown solver name is an error that names it, lists the installed solvers and says how
    to install a known missing one."""
    with pytest.raises(wq.QPSolverUnavailableError) as info:
        wq.check_solver("nosuchsolver")
    msg = str(info.value)
    assert "'nosuchsolver'" in msg and "daqp" in msg and "Available QP solver names" in msg
    if "osqp" not in qpsolvers.available_solvers:
        with pytest.raises(wq.QPSolverUnavailableError, match="pip install osqp"):
            wq.check_solver("osqp")


@pytest.mark.parametrize(
    "solver", [s for s in ("daqp", "quadprog", "clarabel") if s in qpsolvers.available_solvers]
)
def test_every_supported_solver_gives_the_same_wrenches(icub, solver):
    """daqp, quadprog and clarabel (dense matrices converted for it) solve the controller's QP to
    the same optimum (1e-3 N), and their solutions pass the controller's checks."""
    qp, terms, _ = _captured_qp(icub)
    sol = wq.solve_wrench_qp(qp, solver)
    assert sol.status == wq.QPStatus.OK
    assert np.abs(sol.f - terms.f).max() < 1e-3


def test_direct_daqp_call_is_qpsolvers_daqp_bit_for_bit(icub):
    """solve_wrench_qp calls daqp.solve itself with what qpsolvers' daqp backend would pass it
    (module docstring): the same solution, bit for bit, on the controller's problems at perturbed
    two-feet states (and on the one-foot problem), and the same status through solve_wrench_qp."""
    rng = np.random.default_rng(7)

    def perturb(s):
        return s.with_velocity(rng.normal(size=6 + icub.n) * rng.choice([0.02, 0.3]))

    cases = [_captured_qp(icub, setup=perturb) for _ in range(10)]
    cases += [_captured_qp(icub, feet=("left",), setup=perturb)]
    found = 0
    for qp, _, _ in cases:
        ref = qpsolvers.solve_problem(qp.problem, solver="daqp")
        m = qp.rows.shape[0] - qp.G.shape[0]
        x = wq.solve_daqp(qp.rows, qp.rhs, qp.problem.P, qp.problem.q, m)
        if ref.found:
            found += 1
            assert x is not None and np.array_equal(x, ref.x)
            assert wq.solve_wrench_qp(qp, "daqp").status == wq.QPStatus.OK
        else:  # infeasible at that velocity (torque limits): both say so
            assert x is None
    assert found >= 3, found


def test_check_rejects_a_nan_wherever_it_is():
    """_check: a NaN residual anywhere (Python's max skips a NaN that is not first) is never
    accepted, and its residuals are NaN."""
    import math

    for r, m in (([-1.0, math.nan, 0.0], 2), ([-1.0, 0.0, 0.0, math.nan], 2), ([math.nan], 0)):
        ok, eq, ineq = wq._check(np.array(r), m, 1e-6)
        assert ok is False and math.isnan(eq) and math.isnan(ineq)
    assert wq._check(np.array([-1.0, 0.0, 1e-7]), 2, 1e-6)[0] is True
