"""The corrected controller's postural forms (controller.postural, balancectl/controllers/momentum.py)
against independent re-implementations of their formulas: eq. (23) as printed, the authors' custom
MATLAB simulator (mex-wholebodymodel 8ba926e, gainsAndConstraints_SoT.m + stackOfTaskController.m),
their Simulink torqueBalancing (WBI-Toolbox-controllers balancingController.m) and the diagonal
gains of eq. (15c) with eq. (22)'s integral. The references below are written as the authors wrote
them: in the mixed coordinates of the floating-base model (M, h, J_c, never Lemma 1's), with numpy's
pinv (a relative cutoff) standing in for MATLAB's pinv(A, tol)."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.controllers import controller_settings
from balancectl.controllers import momentum as mom
from balancectl.controllers.base import ControlContext
from balancectl.controllers.references import References
from balancectl.errors import ScenarioError
from balancectl.model.sampling import random_state

FEET = [("left",), ("left", "right")]


def _controller(robot, feet, postural, kernel="python", s0=None, **options):
    refs = References(
        {"com": {"type": "sinusoid", "axis": "y", "amplitude": 0.05, "frequency": 0.3}}
    )
    opts = {"variant": "corrected", "postural": postural, "kernel": kernel, **options}
    settings = controller_settings(robot, {"type": "momentum", **opts})
    ctx = ControlContext(robot, feet, len(feet) == 1, 1e-3, refs, settings)
    ctrl = mom.MomentumController(ctx)
    if s0 is None:
        s0 = robot.standing_state(support="both" if len(feet) == 2 else feet[0])
    mq = robot.model.compute(s0)
    refs.reset(0.0, mq.p_com, s0.R_world_base)
    ctrl.reset(0.0, s0, mq)
    return ctrl


def _mixed(robot, state, feet):
    """M, h, J_c, Jdot_c nu of the floating-base model in mixed coordinates (the authors' inputs)."""
    mq = robot.model.compute(state)
    J = np.vstack([mq.feet[k].J for k in feet])
    Jdot_nu = np.concatenate([mq.feet[k].Jdot_nu for k in feet])
    return mq.M, mq.h, J, Jdot_nu


def _pinv_tol(A, tol):
    """MATLAB pinv(A, tol) through numpy's relative cutoff."""
    smax = np.linalg.svd(A, compute_uv=False)[0]
    return np.linalg.pinv(A, rcond=tol / smax)


def _authors_terms(M, J, n):
    """Lambda = J_c M^-1 S, M_bar = M_j - M_bj^T M_b^-1 M_bj, JBar = J_j^T - M_bj^T M_b^-1 J_b^T."""
    S = np.vstack([np.zeros((6, n)), np.eye(n)])
    JcMinv = J @ np.linalg.inv(M)
    Lam = JcMinv @ S
    Mb, Mbj, Mj = M[:6, :6], M[:6, 6:], M[6:, 6:]
    Mbar = Mj - Mbj.T @ np.linalg.solve(Mb, Mbj)
    JBar = J[:, 6:].T - Mbj.T @ np.linalg.solve(Mb, J[:, :6].T)
    return JcMinv, Lam, Mbar, JBar


def _damped(Lam, eps):
    return Lam.T @ np.linalg.inv(Lam @ Lam.T + eps * np.eye(Lam.shape[0]))


def _reference_tau(robot, ctrl, state, feet, f, postural):
    """tauModel + Sigma f of the authors' code, u_0 of each form from its formula."""
    n = robot.n
    M, h, J, Jdot_nu = _mixed(robot, state, feet)
    JcMinv, Lam, Mbar, JBar = _authors_terms(M, J, n)
    g = ctrl.gains
    e, dq = state.q_j - ctrl.q_j_desired, state.dq_j
    kp, kd = g.kp_postural, ctrl.kd_postural
    if postural == "authors_simulink":
        Lp = _damped(Lam, 0.01)
    else:
        Lp = np.linalg.pinv(Lam, rcond=1e-12)
    N = np.eye(n) - Lp @ Lam
    if postural == "paper":  # eq. (23)
        u_0 = g.kbar_p * (N @ Mbar @ e) + g.kbar_d * (N @ Mbar @ dq)
    elif postural == "diagonal":  # eq. (15c)
        u_0 = kp * e + kd * dq
    elif postural == "authors_matlab":  # gainsAndConstraints_SoT.m, at q_j(0) = q_j^d
        s0 = robot.standing_state(ctrl.q_j_desired, support="both" if len(feet) == 2 else feet[0])
        M0, _, J0, _ = _mixed(robot, s0, feet)
        _, Lam0, Mbar0, _ = _authors_terms(M0, J0, n)
        NL0 = np.eye(n) - _damped(Lam0, 5e-6) @ Lam0
        P = _pinv_tol(NL0 @ Mbar0, 1e-8)
        imp = np.diag(kp) @ P + 0.1 * np.eye(n)
        damp = np.diag(kd) @ P + 0.1 * np.eye(n)
        u_0 = imp @ NL0 @ Mbar0 @ e + damp @ NL0 @ Mbar0 @ dq
    else:  # balancingController.m
        NLMbar = N @ Mbar
        P = _pinv_tol(NLMbar, 1e-5)
        imp = np.diag(kp) @ P + 0.1 * np.eye(n)
        damp = np.diag(kd) @ P + 0.0 * np.eye(n)
        u_0 = imp @ NLMbar @ e + damp @ NLMbar @ dq
    h_j = h[6:] - M[:6, 6:].T @ np.linalg.solve(M[:6, :6], h[:6])
    tau_model = Lp @ (JcMinv @ h - Jdot_nu) + N @ (h_j - u_0)
    Sigma = -(Lp @ JcMinv @ J.T + N @ JBar)
    return tau_model + Sigma @ f


@pytest.mark.parametrize("feet", FEET)
@pytest.mark.parametrize("postural", mom.POSTURAL_FORMS)
def test_each_form_is_its_formula(icub, rng, feet, postural):
    """The controller's torques, for its own wrenches f, equal the authors' tauModel + Sigma f
    with each form's u_0 written from its formula (module docstring), at random states."""
    ctrl = _controller(icub, feet, postural)
    assert ctrl.postural == postural
    for _ in range(2):
        s = random_state(icub, rng, velocity=0.5, spread=0.2)
        terms = ctrl.evaluate(0.2, s, icub.model.compute(s))
        tau = _reference_tau(icub, ctrl, s, feet, terms.f, postural)
        scale = max(1.0, float(np.abs(tau).max()))
        assert np.abs(terms.tau - tau).max() < 1e-7 * scale, postural


@pytest.mark.parametrize("feet", FEET)
@pytest.mark.parametrize("postural", ["paper", "authors_matlab", "diagonal"])
def test_c_kernel_matches_the_python_path_for_each_form(icub, rng, feet, postural):
    """Every form the C kernel runs, term by term against the numpy path."""
    c, py = (_controller(icub, feet, postural, kernel=k) for k in ("c", "python"))
    assert c._kernel is not None and py._kernel is None
    for trial in range(3):
        s = random_state(icub, rng, velocity=0.5, spread=0.2)
        a = c.evaluate(0.3 * trial, s, icub.model.compute(s))
        b = py.evaluate(0.3 * trial, s, icub.model.compute(s))
        for name in ("tau", "tau_0", "f", "Hdot_star", "I_H"):
            x, y = getattr(a, name), getattr(b, name)
            assert np.abs(x - y).max() <= 1e-9 * max(1.0, np.abs(y).max()), name
        assert np.abs(a.torque_map.tau_c - b.torque_map.tau_c).max() <= 1e-9 * max(
            1.0, np.abs(b.torque_map.tau_c).max()
        )


def test_authors_simulink_runs_on_the_python_path(icub):
    """The damped-Lambda^+ form is not in the C kernel: the default is the Python path, an explicit
    kernel: c is an error naming the key."""
    assert _controller(icub, ("left",), "authors_simulink", kernel=None)._kernel is None
    with pytest.raises(mom.ControllerSetupError, match="controller.kernel"):
        _controller(icub, ("left",), "authors_simulink", kernel="c")


def test_options_and_errors(icub):
    """Classical ignores the option (eq. 15c); unknown forms and keys are errors naming the key;
    postural_regularization overrides the form's defaults."""
    refs = References(None)
    settings = controller_settings(icub, {"type": "momentum", "postural": "paper"})
    ctx = ControlContext(icub, ("left",), True, 1e-3, refs, settings)
    assert mom.MomentumController(ctx).postural == "diagonal"  # classical
    for opts, key in (
        ({"variant": "corrected", "postural": "matlab"}, "controller.postural"),
        (
            {
                "variant": "corrected",
                "postural": "authors_matlab",
                "postural_regularization": {"eps": 1},
            },
            "controller.postural_regularization",
        ),
    ):
        with pytest.raises(ScenarioError, match=key):
            controller_settings(icub, {"type": "momentum", **opts})
    ctrl = _controller(
        icub,
        ("left",),
        "authors_simulink",
        postural_regularization={"pinv_damping": 1.0, "identity_damping": None},
    )
    assert ctrl.postural_regularization == {
        "pinv_damping": 1.0,
        "pinv_tolerance": 1e-5,
        "identity_stiffness": 0.1,
        "identity_damping": 0.0,
    }


def test_authors_matrices_limits(icub, rng):
    """authors_postural_matrices: with eps = 0 and a tolerance that drops the 6 zero singular
    values, G_p = diag(k) P + c N M_bar_j with P the orthogonal projector on the row space of
    N M_bar_j (rank n - 6); with the authors' eps = 5e-6, N_eps M_bar_j keeps all n singular values,
    6 of them tiny, and its pinv(., 1e-8) keeps those above 1e-8."""
    s = icub.standing_state(support="left")
    bar = mom.bar_quantities(icub.model.compute(s), ("left",))
    n = icub.n
    k = rng.uniform(1.0, 5.0, n)
    G_p, _, Lp = mom.authors_postural_matrices(
        bar.M_bar_j,
        bar.J_bar_j,
        k,
        k,
        {
            "pinv_damping": 0.0,
            "pinv_tolerance": 1e-6,
            "identity_stiffness": 0.1,
            "identity_damping": 0.0,
        },
    )
    Lam = bar.J_bar_j @ np.linalg.inv(bar.M_bar_j)
    N = np.eye(n) - np.linalg.pinv(Lam) @ Lam
    NM = N @ bar.M_bar_j
    U, sv, _ = np.linalg.svd(NM)
    assert np.sum(sv > 1e-6) == n - 6
    P = np.linalg.pinv(NM, rcond=1e-6 / sv[0]) @ NM
    assert np.allclose(G_p, np.diag(k) @ P + 0.1 * NM, atol=1e-8 * np.abs(G_p).max())
    assert np.allclose(P @ P, P, atol=1e-8)
    assert np.allclose(Lp, np.linalg.pinv(Lam), atol=1e-8 * np.abs(Lp).max())
    # the authors' damping: the zero singular values become O(eps)
    _, Lp_eps = mom.lambda_and_damped_pinv(bar.M_bar_j, bar.J_bar_j, 5e-6)
    sv_eps = np.linalg.svd((np.eye(n) - Lp_eps @ Lam) @ bar.M_bar_j, compute_uv=False)
    assert np.all(sv_eps > 0) and 0 < sv_eps[-1] < 1e-6 and sv_eps[n - 7] > 1e-3
    assert np.allclose(
        mom.pinv_absolute(NM, 1e-6), np.linalg.pinv(NM, rcond=1e-6 / sv[0]), atol=1e-10
    )


def test_analyze_reports_every_postural_form(tmp_path):
    """``balancectl analyze --controllers all``: per postural form the spectrum and the equilibrium
    shift per cm; where a closed form exists (all but authors_simulink) the numerical A and shift
    agree with it. Every corrected form is Hurwitz at the public gains; the shift of eq. (23) read
    literally is ~5x the authors' forms' (0.55 vs ~0.1 rad/cm along y)."""
    from balancectl.analysis import linearize as lin
    from balancectl.errors import UnknownNameError
    from balancectl.scenario import load_scenario

    path = tmp_path / "one_foot.yaml"
    path.write_text(
        "name: one_foot\nduration: 1.0\nstance:\n  feet: left\n  stance_contact: welded\n"
        "controller:\n  type: momentum\n  variant: corrected\n"
    )
    res = lin.analyze(load_scenario(path).scenario, ["all"], n_modes=0)
    names = ["classical", *(f"corrected:{f}" for f in mom.POSTURAL_FORMS)]
    assert list(res["controllers"]) == names
    shift_y = {}
    for name in names[1:]:
        r = res["controllers"][name]
        assert r["postural"] == name.split(":")[1]
        assert r["hurwitz"] and r["zero_eigenvalues"] == 0
        shift_y[r["postural"]] = r["equilibrium_shift"]["rad_per_cm"][1]
        if r["postural"] == "authors_simulink":
            assert "closed_form" not in r
            continue
        cf = r["closed_form"]
        assert cf["A_max_rel_diff"] < 1e-7
        assert cf["equilibrium_shift_rel_diff"] < 1e-3
    assert shift_y["paper"] > 4.0 * max(shift_y["authors_matlab"], shift_y["diagonal"])
    report = lin.format_analysis(res)
    assert "corrected:authors_matlab" in report and "closed form" in report
    with pytest.raises(UnknownNameError):
        lin.expand_controllers(["corrected:literal"])
