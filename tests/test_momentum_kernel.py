"""The C kernel of the momentum controller (balancectl/controllers/_momentum_kernel.c) against its
reference, the numpy path of balancectl/controllers/momentum.py: the same tick, term by term, on
random states, for one welded foot and two feet, both variants, both posture references."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.controllers import controller_settings
from balancectl.controllers import momentum as mom
from balancectl.controllers.base import ControlContext
from balancectl.controllers.references import References
from balancectl.model.sampling import random_state

CASES = [
    (feet, variant, ref)
    for feet in (("left",), ("right",), ("left", "right"))
    for variant in mom.VARIANTS
    for ref in mom.POSTURE_REFERENCES
]


def test_kernel_is_built():
    """CI builds the extension (pip install -e .): the default is the C kernel, not a fallback."""
    assert mom._momentum_kernel is not None


def _pair(robot, feet, variant, ref, s0):
    """The same controller twice, C kernel and Python path, reset at s0."""
    spec = {"com": {"type": "sinusoid", "axis": "y", "amplitude": 0.05, "frequency": 0.3}}
    out = []
    for kernel in ("c", "python"):
        refs = References(spec)
        opts = {"type": "momentum", "variant": variant, "posture_reference": ref, "kernel": kernel}
        ctx = ControlContext(
            robot, feet, len(feet) == 1, 1e-3, refs, controller_settings(robot, opts)
        )
        ctrl = mom.MomentumController(ctx)
        mq = robot.model.compute(s0)
        refs.reset(0.0, mq.p_com, s0.R_world_base)
        ctrl.reset(0.0, s0, mq)
        out.append(ctrl)
    return out


def _close(a, b, what, rtol=1e-9):
    scale = max(1.0, float(np.abs(b).max()))
    err = float(np.abs(np.asarray(a) - np.asarray(b)).max())
    assert err <= rtol * scale, f"{what}: |c - python| = {err:.3g} (scale {scale:.3g})"


@pytest.mark.parametrize("feet,variant,ref", CASES)
def test_kernel_matches_the_python_path(icub, rng, feet, variant, ref):
    _check_pair(icub, rng, feet, variant, ref)


@pytest.mark.parametrize("variant", mom.VARIANTS)
def test_kernel_matches_the_python_path_on_talos(rng, variant):
    """The second humanoid (22 joints, another tree and base link), on two feet."""
    from balancectl.model.robot import load_robot

    _check_pair(load_robot("talos"), rng, ("left", "right"), variant, "fixed")


def test_robots_above_the_kernels_buffers_take_the_python_path():
    """NMAX/KMAX are the limits the C kernel enforces; above them the default is the Python
    path and an explicit kernel: c is refused, naming the limits."""
    k = mom._momentum_kernel
    assert (k.NMAX, k.KMAX) == (64, 2)
    n, nv = k.NMAX + 1, k.NMAX + 7
    z = np.zeros
    args = [
        np.arange(6, nv, dtype=np.int64), np.eye(nv), z(nv), z((6, nv)), np.eye(3), z(3), z(3), 1,
        z((6, nv)), z((6, nv)), z(6), z(6), z((4, 4)), z((4, 4)), z(6), z(n), z(n), z(n), z(n),
        1.0, False, 0.0, z(n), z((n, 6)), z((6, 6)), z(n), z((6, 6)), z(6), z((1, 3)), z(3),
    ]  # fmt: skip
    with pytest.raises(ValueError, match=f"{n} joints: 1 to {k.NMAX} supported"):
        k.core(*args)
    assert mom.choose_kernel(None, k.NMAX, 2) is k
    assert mom.choose_kernel(None, n, 2) is None
    assert mom.choose_kernel("python", 23, 2) is None
    with pytest.raises(mom.ControllerSetupError, match="at most 64 joints"):
        mom.choose_kernel("c", n, 2)
    with pytest.raises(mom.ControllerSetupError, match="not built"):
        mom.choose_kernel("c", 23, 2, module=None)


def _check_pair(robot, rng, feet, variant, ref):
    s0 = robot.standing_state(support="both" if len(feet) == 2 else feet[0])
    c, py = _pair(robot, feet, variant, ref, s0)
    assert c._kernel is not None and py._kernel is None
    for trial in range(4):
        s = random_state(robot, rng, velocity=0.5, spread=0.2)
        t = 0.37 * (trial + 1)
        # fresh ModelQuantities for each path: the C path reads Pinocchio's raw outputs
        a = c.evaluate(t, s, robot.model.compute(s))
        b = py.evaluate(t, s, robot.model.compute(s))
        for name in ("H_tilde", "I_H", "Hdot_star", "tau_0", "tau", "f", "q_j_desired"):
            _close(getattr(a, name), getattr(b, name), f"{feet} {variant} {ref}: {name}")
        _close(a.torque_map.tau_c, b.torque_map.tau_c, "tau_c")
        _close(a.torque_map.T_f, b.torque_map.T_f, "T_f")
        _close(a.G, b.G, "G")
        assert a.solution.status == b.solution.status
        if len(feet) == 2:  # the QP's cost, as the kernel wrote it and as build() forms it
            _close(c._builder.cost_P, py._builder.cost_P, "QP P")
            _close(c._builder.cost_q, py._builder.cost_q, "QP q")


def test_kernel_rejects_bad_arguments(icub):
    """Wrong sizes or dtypes raise (never a read past a buffer)."""
    k = mom._momentum_kernel
    n, nv = icub.n, icub.n + 6
    z = np.zeros
    args = [
        np.arange(6, nv, dtype=np.int64), np.eye(nv), z(nv), z((6, nv)), np.eye(3), z(3), z(3), 1,
        z((6, nv)), z((6, nv)), z(6), z(6), z((4, 4)), z((4, 4)), z(6), z(n), z(n), z(n), z(n),
        1.0, False, 0.0, z(n), z((n, 6)), z((6, 6)), z(n), z((6, 6)), z(6), z((1, 3)), z(3),
    ]  # fmt: skip
    bad_size = list(args)
    bad_size[15] = z(n - 1)
    with pytest.raises(ValueError, match="argument 15"):
        k.core(*bad_size)
    bad_type = list(args)
    bad_type[0] = np.arange(6, nv, dtype=float)
    with pytest.raises(TypeError, match="int64"):
        k.core(*bad_type)
    with pytest.raises(TypeError, match="30 arguments"):
        k.core(*args[:-1])
    bad_k = list(args)
    bad_k[7] = 3
    with pytest.raises(ValueError, match="k"):
        k.core(*bad_k)


def test_kernel_path_through_a_failed_qp(icub, rng, monkeypatch):
    """When the QP fails (here: every backend raises), the C path takes the reference path for that
    tick's relaxed torques (eq. 15a with the wrenches chosen): the same torques as the Python path."""
    import daqp
    import qpsolvers

    def boom(*args, **kwargs):
        raise RuntimeError("backend exploded")

    monkeypatch.setattr(qpsolvers, "solve_problem", boom)
    monkeypatch.setattr(daqp, "solve", boom)
    s0 = icub.standing_state(support="both")
    c, py = _pair(icub, ("left", "right"), "classical", "fixed", s0)
    s = random_state(icub, rng, velocity=0.3, spread=0.1)
    a = c.evaluate(0.5, s, icub.model.compute(s))
    b = py.evaluate(0.5, s, icub.model.compute(s))
    assert a.solution.status == b.solution.status == mom.QPStatus.FAILED
    _close(a.tau, b.tau, "tau after a failed QP")
    _close(a.tau_0, b.tau_0, "tau_0 after a failed QP")


def test_cached_raw_quantities_survive_other_pinocchio_calls(icub, rng):
    """momentum_raw is cached on its ModelQuantities: computing other states on the same model
    (the same pin.Data) between two evaluations of one state changes nothing."""
    s0 = icub.standing_state(support="both")
    c, _ = _pair(icub, ("left", "right"), "corrected", "fixed", s0)
    s = random_state(icub, rng, velocity=0.3, spread=0.1)
    mq = icub.model.compute(s)
    a = c.evaluate(0.2, s, mq).tau.copy()
    for _ in range(3):
        other = random_state(icub, rng)
        _ = icub.model.compute(other).momentum_raw  # Pinocchio runs on the shared data again
    b = c.evaluate(0.2, s, mq).tau
    assert np.array_equal(a, b)


def test_kernel_refuses_big_endian_arrays(icub):
    k = mom._momentum_kernel
    A, out = np.eye(2), np.zeros(2)
    bad = np.array([1.0, 2.0], dtype=">f8" if np.little_endian else "<f8")
    with pytest.raises(ValueError):
        k.matvec(A, bad, out)
    k.matvec(A, np.array([1.0, 2.0]), out)
    assert out.tolist() == [1.0, 2.0]


@pytest.mark.parametrize("variant", mom.VARIANTS)
def test_whole_runs_agree_between_the_c_and_the_python_paths(tmp_path, variant):
    """End to end: 1.5 s of the two-feet scenario (the QP every tick) with controller.kernel c and
    python: the logged joint trajectories stay within 1e-10 rad (rounding only, not a different
    controller), and so do the torques relative to their size."""
    from pathlib import Path

    from balancectl.log import RunLog
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "nava_two_feet.yaml"
    logs = {}
    for kernel in mom.KERNELS:
        sets = ["duration=1.5", f"controller.variant={variant}", f"controller.kernel={kernel}"]
        result = run(load_scenario(scenario, sets), tmp_path / kernel)
        assert result.status == "completed", result.reason
        with RunLog(result.path) as log:
            logs[kernel] = (log["state/joint_positions"][:], log["control/joint_torques"][:])
    (q_c, tau_c), (q_py, tau_py) = logs["c"], logs["python"]
    assert np.abs(q_c - q_py).max() < 1e-10  # measured 7e-14 rad
    assert np.abs(tau_c - tau_py).max() < 1e-9 * max(1.0, np.abs(tau_py).max())  # 5e-12 N m


def _fast_and_reference(robot, feet, variant, postural=None):
    """The same C-kernel controller twice, reset at the home stance on ``feet`` (not welded):
    the whole tick on the kernel (_evaluate_fast) and the reference tick around the same core."""
    spec = {"com": {"type": "sinusoid", "axis": "y", "amplitude": 0.05, "frequency": 0.3}}
    s0 = robot.standing_state(support="both" if len(feet) == 2 else feet[0])
    out = []
    for fast in (True, False):
        refs = References(spec)
        opts = {"type": "momentum", "variant": variant, "kernel": "c", "qp_solver": "daqp"}
        if postural is not None:
            opts["postural"] = postural
        ctx = ControlContext(robot, feet, False, 1e-3, refs, controller_settings(robot, opts))
        ctrl = mom.MomentumController(ctx)
        assert ctrl._fast  # the case the fast path takes
        ctrl._fast = fast
        mq = robot.model.compute(s0)
        refs.reset(0.0, mq.p_com, s0.R_world_base)
        ctrl.reset(0.0, s0, mq)
        out.append(ctrl)
    return out


def _near(robot, feet, rng):
    """A random state near standing on ``feet`` (posture within 0.03 rad, rates ~0.1 rad/s): a
    QP the fast path accepts, mostly (random_state's tilted bases make it infeasible)."""
    from balancectl.model.state import RobotState

    s = robot.standing_state(support="both" if len(feet) == 2 else feet[0])
    nu = rng.normal(size=6 + robot.n) * 0.1
    q = s.q_j + rng.uniform(-0.03, 0.03, robot.n)
    return RobotState(s.p_base, s.quat_world_base, q, nu[:3], nu[3:6], nu[6:])


@pytest.mark.parametrize(
    "feet,variant,postural",
    [
        (("left", "right"), "classical", None),
        (("left", "right"), "corrected", "paper"),
        (("left", "right"), "corrected", "authors_matlab"),
        (("right",), "corrected", "diagonal"),
    ],
)
def test_fast_tick_matches_the_reference_tick(icub, rng, feet, variant, postural):
    """_evaluate_fast (target, core, qp_rows, daqp, qp_check, post on the kernel) against
    _evaluate around the same core: eq. (11a)'s terms to the bit (the same elementwise
    operations), the QP's rows and right-hand sides, the wrenches, the torques, the momentum
    residual and the saturation count to rounding; and through step(), the same command."""
    fast, ref = _fast_and_reference(icub, feet, variant, postural)
    compared = 0
    for trial in range(40):
        if compared == 4:
            break
        s = _near(icub, feet, rng)
        t = 0.37 * (trial + 1)
        a = fast._evaluate_fast(t, s, icub.model.compute(s))
        rows, rhs = fast._builder.rows.copy(), fast._builder.rhs.copy()
        b = ref.evaluate(t, s, icub.model.compute(s))
        # the fast path hands the tick over exactly when the reference's QP is not accepted
        assert (a is None) == (b.solution.status != mom.QPStatus.OK)
        if a is None:
            continue
        compared += 1
        assert b.Hdot_residual is None  # the reference tick leaves them to step()
        for name in ("H_tilde", "I_H", "Hdot_star", "H_d"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        _close(rows, ref._builder.rows, "QP rows")
        _close(rhs, ref._builder.rhs, "QP rhs")
        for name in ("f", "tau", "tau_0", "q_j_desired", "com_desired"):
            _close(getattr(a, name), getattr(b, name), f"{feet} {variant}: {name}")
        residual = b.G @ b.f - fast._gravity_wrench - b.Hdot_star
        _close(a.Hdot_residual, residual, "Hdot_residual", rtol=1e-7)
        assert a.n_saturated == int(np.sum(np.abs(b.tau) > icub.config.tau_max))
        assert a.solution.status == b.solution.status == mom.QPStatus.OK
        ca, cb = fast.step(t, s, icub.model.compute(s)), ref.step(t, s, icub.model.compute(s))
        _close(ca.tau, cb.tau, "step tau")
        assert ca.signals.keys() == cb.signals.keys()
        assert ca.signals["tau_saturated"] == cb.signals["tau_saturated"]
        _close(ca.signals["Hdot_residual"], cb.signals["Hdot_residual"], "signal", rtol=1e-7)
    assert compared == 4, f"only {compared} accepted QPs in 40 random states"


def test_fast_tick_hands_a_rejected_qp_to_the_reference_tick(icub, rng, monkeypatch):
    """A QP solution qp_check does not accept (here: daqp made to fail) ends the fast path: the
    tick is the reference one, with its relaxation and fallbacks (status FAILED, the same torques
    as the reference controller)."""
    import daqp

    def fail(*args, **kwargs):
        raise RuntimeError("backend exploded")

    fast, ref = _fast_and_reference(icub, ("left", "right"), "classical")
    s = icub.standing_state(support="both")
    assert fast._evaluate_fast(0.0, s, icub.model.compute(s)) is not None
    monkeypatch.setattr(daqp, "solve", fail)
    assert fast._evaluate_fast(0.0, s, icub.model.compute(s)) is None
    a = fast.evaluate(0.0, s, icub.model.compute(s))
    b = ref.evaluate(0.0, s, icub.model.compute(s))
    assert a.solution.status == b.solution.status != mom.QPStatus.OK
    _close(a.tau, b.tau, "tau after a failed QP")


def test_qp_check_is_the_python_check():
    """qp_check against wrench_qp._check on random stacked problems whose residuals straddle the
    tolerance (about half accepted): acceptance, |Ax - b|_inf and max(Gx - h) (to rounding), the
    tolerance scaled by the wrench target (the equality rows' rhs) only; a NaN anywhere in x, the
    rows or the rhs is never accepted."""
    from balancectl.controllers import wrench_qp as wq

    k = mom._momentum_kernel
    rng = np.random.default_rng(3)
    m, r = 20, 12
    accepted = 0
    for trial in range(200):
        scale = 10.0 ** rng.uniform(0, 3)  # the wrench target's size sets the tolerance
        rows = rng.normal(size=(m + 6, r))
        x = rng.normal(size=r)
        b = rows @ x
        b[m:] *= scale
        rows[m:] *= scale
        tol = wq.CHECK_TOLERANCE * max(1.0, float(np.max(np.abs(b[m:]))))
        # residuals res = rows x - rhs around the tolerance: inside it, or one row just past it
        res = np.concatenate([-np.abs(rng.normal(size=m)) * tol, rng.uniform(-0.9, 0.9, 6) * tol])
        miss = rng.integers(0, 3)  # 0: accepted; 1: an inequality violated; 2: an equality missed
        if miss:
            row = rng.integers(0, m) if miss == 1 else m + rng.integers(0, 6)
            res[row] = rng.uniform(1.1, 2.0) * tol * (1 if miss == 1 else rng.choice([-1, 1]))
        rhs = b - res
        ok, eq, ineq = wq._check(rows @ x - rhs, m, tol)
        ok_c, eq_c, ineq_c = k.qp_check(rows, rhs, x, m, wq.CHECK_TOLERANCE)
        assert ok_c == ok, (trial, eq, ineq, tol)
        assert abs(eq_c - eq) <= 1e-9 * tol
        assert abs(ineq_c - ineq) <= 1e-9 * max(tol, abs(ineq))
        accepted += ok
    assert 40 <= accepted <= 100, f"{accepted} of 200 accepted: the cases do not straddle"
    # the tolerance follows the equality rows only: a large inequality rhs does not widen it
    rows = np.vstack([np.eye(r), np.zeros((m + 6 - r, r))])
    x = np.zeros(r)
    rhs = np.zeros(m + 6)
    rhs[:m] = 1e6  # slack inequalities, huge
    rhs[m] = 2e-6  # an equality missed by 2e-6 against tol = 1e-6 * max(1, 2e-6)
    assert k.qp_check(rows, rhs, x, m, wq.CHECK_TOLERANCE)[0] is False
    rhs[m] = 5e-7
    assert k.qp_check(rows, rhs, x, m, wq.CHECK_TOLERANCE)[0] is True
    for where in ("x", "rows", "rhs_ineq", "rhs_eq"):
        xx, rr, hh = x.copy(), rows.copy(), rhs.copy()
        if where == "x":
            xx[3] = np.nan
        elif where == "rows":
            rr[5, 5] = np.nan
        elif where == "rhs_ineq":
            hh[7] = np.nan
        else:
            hh[m + 2] = np.nan
        ok_c, eq_c, ineq_c = k.qp_check(rr, hh, xx, m, wq.CHECK_TOLERANCE)
        assert ok_c is False and np.isnan(eq_c) and np.isnan(ineq_c), where
        if where != "x":
            assert wq._check(rr @ xx - hh, m, 1.0)[0] is False, where


def test_post_is_eqs_15a_15c_and_the_residual():
    """post against numpy on random data, with joints over their limits: tau = tau_c + T_f f,
    tau_0 = h_u + T_f f (J_bar_j^T f = -T_f f), G f - m g e_3 - Hdot*, and the count of
    |tau| > tau_max."""
    k = mom._momentum_kernel
    rng = np.random.default_rng(5)
    for n, r in ((23, 12), (23, 6), (7, 12)):
        T_f, f = rng.normal(size=(n, r)), rng.normal(size=r) * 50
        tau_c, h_u = rng.normal(size=n) * 20, rng.normal(size=n) * 20
        G, gw, Hs = rng.normal(size=(6, r)), rng.normal(size=6), rng.normal(size=6)
        tau_exp = tau_c + T_f @ f
        tau_max = np.abs(tau_exp) * rng.choice([0.5, 2.0], n)  # about half saturated
        tau, tau_0, res = np.empty(n), np.empty(n), np.empty(6)
        count = k.post(T_f, f, tau_c, h_u, G, gw, Hs, tau_max, tau, tau_0, res)
        np.testing.assert_allclose(tau, tau_exp, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(tau_0, h_u + T_f @ f, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(res, G @ f - gw - Hs, rtol=1e-12, atol=1e-9)
        assert count == int(np.sum(np.abs(tau_exp) > tau_max)) > 0


def test_fast_path_is_off_where_it_does_not_apply(icub):
    """The cases _evaluate_fast does not compute: a welded foot (eq. 13, no QP), a CoM integral
    (ki_com), a QP solver other than daqp, the authors' Simulink form (Python path) and
    kernel: python."""
    spec = None
    gains = icub.config.gains("momentum")
    cases = {
        "welded": (("left",), True, {}, gains),
        "ki_com": (("left", "right"), False, {}, {**gains, "ki_com": [1.0, 1.0, 1.0]}),
        "quadprog": (("left", "right"), False, {"qp_solver": "quadprog"}, gains),
        "simulink": (
            ("left", "right"),
            False,
            {"variant": "corrected", "postural": "authors_simulink"},
            gains,
        ),
        "python": (("left", "right"), False, {"kernel": "python"}, gains),
    }
    for name, (feet, welded, opts, g) in cases.items():
        settings = controller_settings(icub, {"type": "momentum", **opts, "gains": g})
        ctx = ControlContext(icub, feet, welded, 1e-3, References(spec), settings)
        assert not mom.MomentumController(ctx)._fast, name
    settings = controller_settings(icub, {"type": "momentum", "gains": gains})
    ctx = ControlContext(icub, ("left", "right"), False, 1e-3, References(spec), settings)
    assert mom.MomentumController(ctx)._fast


def test_tick_functions_reject_bad_sizes():
    """target, qp_rows, qp_check and post raise on a wrong size or dtype (never read past a
    buffer)."""
    k = mom._momentum_kernel
    z = np.zeros
    with pytest.raises(ValueError):
        k.target(1.0, z(6), z(3), z(3), z(3), z(3), z(3), z(6), z(6), z(6), z(29))
    with pytest.raises(ValueError):
        k.target(1.0, z(6, dtype=np.float32), *[z(3)] * 5, z(6), z(6), z(6), z(30))
    with pytest.raises(TypeError):
        k.target(1.0, z(6))
    n, nc, r = 4, 15, 6
    good = [z((nc, r)), z((4, 4)), z((4, 4)), z(nc), z(n), z(n), z((n, r)), z(6),
            z((nc + 2 * n + 6, r)), z(nc + 2 * n + 6)]  # fmt: skip
    k.qp_rows(*good)
    for i, wrong in ((0, z((nc, 7))), (5, z(n + 1)), (6, z((n, 12))), (8, z((nc + 2 * n, r)))):
        bad = list(good)
        bad[i] = wrong
        with pytest.raises(ValueError):
            k.qp_rows(*bad)
    with pytest.raises(ValueError, match="argument 2"):  # the message names the argument
        k.target(1.0, z(6), z(4), z(3), z(3), z(3), z(3), z(6), z(6), z(6), z(30))
    for i, wrong in ((0, z((r, nc))), (1, z(16)), (3, z(nc + 1)), (9, z(nc + 2 * n + 5))):
        bad = list(good)
        bad[i] = wrong  # transposed, flat, or one short
        with pytest.raises(ValueError):
            k.qp_rows(*bad)
    with pytest.raises(ValueError):
        k.qp_check(z((5, 3)), z(5), z(4), 2, 1e-6)
    with pytest.raises(ValueError):
        k.qp_check(z((3, 5)), z(5), z(3), 2, 1e-6)  # transposed rows
    with pytest.raises(ValueError):
        k.qp_check(z((5, 3)), z(5), z(3), 6, 1e-6)
    post = [z((n, r)), z(r), z(n), z(n), z((6, r)), z(6), z(6), z(n), z(n), z(n), z(6)]
    assert k.post(*post) == 0
    wrongs = ((0, z((r, n))), (2, z(n + 1)), (3, z(n - 1)), (4, z((3, 2 * r))), (7, z(n + 1)),
              (8, z(n - 1)), (9, z(n + 1)), (10, z(5)), (1, z(0)))  # fmt: skip
    for i, wrong in wrongs:
        bad = list(post)
        bad[i] = wrong
        with pytest.raises(ValueError):
            k.post(*bad)
