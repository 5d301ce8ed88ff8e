"""The linearised closed loop of the one-foot welded case (Nava et al. 2016, Appendix;
balancectl/analysis/linearize.py): Lemma 2, the structure of the spectrum, the classical loop's
zero modes, and the linear model against PyBullet."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla

from balancectl.analysis import linearize as lin
from balancectl.controllers.momentum import centroidal_joint_map

LEFT = "left"


@pytest.fixture(scope="module")
def gains(icub):
    return lin.public_gains(icub)


@pytest.fixture(scope="module")
def one_foot_posture(icub):
    """Home with the right leg bent (hip 30 deg, knee -50 deg): the right sole 2-5 cm above the
    ground when the left sole is at the origin."""
    cfg = icub.config
    q = cfg.q_home.copy()
    q[cfg.joint_index("r_hip_pitch")] = np.radians(30.0)
    q[cfg.joint_index("r_knee")] = np.radians(-50.0)
    return q


def _A(icub, variant, gains, q=None):
    ctrl = lin.welded_controller(icub, LEFT, icub.config.q_home if q is None else q, variant, gains)
    return ctrl, lin.numerical_A(lin.WeldedClosedLoop(icub, LEFT, ctrl))


@pytest.mark.parametrize("variant", ["classical", "corrected"])
def test_numerical_and_closed_form_A_agree(icub, gains, variant):
    """Two independent computations, one answer: A from central differences of the runner's
    controller code in the constrained dynamics equals the appendix's closed forms of A_1, A_2 to
    1e-9 relative (and the equilibrium (q_j^d, 0) is one: |q_ddot| < 1e-10)."""
    ctrl, A = _A(icub, variant, gains)
    A_cf = lin.closed_form_A(ctrl)
    assert np.abs(A - A_cf).max() < 1e-9 * np.abs(A_cf).max()
    loop = lin.WeldedClosedLoop(icub, LEFT, ctrl)
    assert np.abs(loop.acceleration(ctrl.q_j_desired, np.zeros(icub.n))).max() < 1e-10


@pytest.mark.parametrize("variant", ["classical", "corrected"])
def test_spectrum_splits_into_momentum_channels_and_postural_block(icub, gains, variant):
    """The spectrum of A is the union of the roots of s^2 + K_p,k s + K_i,k (6 momentum channels)
    and the eigenvalues of the 17-DoF postural block on the null space of Lambda, to 1e-4: at the
    public gains (cluster means: the critically damped channels are defective double roots) and, with
    every eigenvalue compared one by one, at gains with distinct roots."""
    ctrl, A = _A(icub, variant, gains)
    split = lin.split_spectrum(ctrl)
    predicted = np.concatenate([*split["channels"], split["postural"]])
    assert len(split["postural"]) == 2 * (icub.n - 6)
    assert lin.spectrum_distance(np.linalg.eigvals(A), predicted)[1] < 1e-4
    distinct = dict(gains, kd_com=[9.0, 11.0, 5.0], kp_ang=[1.3, 1.1, 0.9], ki_ang=[0.2, 0.15, 0.1])
    distinct["kd_postural"] = 1.0
    ctrl, A = _A(icub, variant, distinct)
    split = lin.split_spectrum(ctrl)
    predicted = np.concatenate([*split["channels"], split["postural"]])
    raw, _ = lin.spectrum_distance(np.linalg.eigvals(A), predicted)
    assert raw < 1e-4


def test_classical_has_three_semisimple_zero_eigenvalues(icub, gains):
    """Classical loop at the public gains: exactly 3 eigenvalues with |lambda| < 1e-6 (its angular
    channels are s (s + K_p,w)), semisimple (rank A = 2n - 3: no linear growth), all others <= -1.0:
    stable, not asymptotically."""
    _, A = _A(icub, "classical", gains)
    ev = np.linalg.eigvals(A)
    zero = np.abs(ev) < 1e-6
    assert zero.sum() == 3
    assert ev[~zero].real.max() <= -1.0 + 1e-4
    sv = np.linalg.svd(A, compute_uv=False)
    assert sv[-4] > 1e3 * sv[-3] and sv[-3] < 1e-6 * sv[0]  # rank 2n - 3


def test_zero_modes_keep_the_com_and_rotate_the_body(icub, gains):
    """The zero modes that ``linearize`` reports for classical are equilibria (A_1 x = 0), move no
    CoM (J_G^L x = 0) and rotate the body (average angular displacement I^-1 J_G^w x) about three
    independent axes: a 3-dimensional set of equilibria."""
    res = lin.linearize(icub, "classical", gains, cross_check=False)
    zero_modes = [m for m in res["modes"] if m["kind"] == "zero"]
    assert len(zero_modes) == 3
    n = icub.n
    A_1 = res["_A"][n:, :n]
    X = np.array([m["shape"] for m in zero_modes]).T
    assert np.abs(A_1 @ X).max() < 1e-6 * np.abs(A_1).max()
    JG = centroidal_joint_map(icub, icub.config.q_home, LEFT)
    mass = icub.model.mass
    assert np.abs(JG[:3] @ X).max() / mass < 1e-8  # [m/rad] CoM displacement per radian
    assert max(m["com_displacement"] for m in zero_modes) < 1e-8
    rotations = np.array([m["body_rotation"] for m in zero_modes])
    assert np.linalg.svd(rotations, compute_uv=False)[-1] > 1e-2


def test_lemma2_corrected_loop_is_hurwitz_for_random_gains(icub, gains):
    """Lemma 2 of Nava et al. 2016: for 24 random positive definite gain sets the corrected loop at
    home is Hurwitz. 20 sets are diagonal (K_p, K_i, Kbar_p, Kbar_d log-uniform in [0.1, 100]) and
    linearised numerically through the controller; 4 are full random SPD matrices, through the
    appendix's closed form (which the test above ties to the controller)."""
    rng = np.random.default_rng(2016)
    n = icub.n
    worst = -np.inf
    for _ in range(20):
        g = dict(gains)
        for key, size in lin.lemma2_gain_sizes(n):
            g[key] = (10.0 ** rng.uniform(-1, 2, size)).tolist()
        _, A = _A(icub, "corrected", g)
        worst = max(worst, float(np.linalg.eigvals(A).real.max()))
    assert worst < 0.0, worst

    def spd(k):
        X = rng.normal(size=(k, k))
        return X @ X.T + 0.1 * np.eye(k)

    ctrl = lin.welded_controller(icub, LEFT, icub.config.q_home, "corrected", gains)
    t = lin.appendix_terms(ctrl)
    M_inv = np.linalg.inv(t.M_j)
    P = M_inv @ t.Lambda_pinv @ t.J_b @ np.linalg.inv(t.M_b)
    Q = t.M_b @ np.linalg.solve(t.J_b, t.J_j)
    for _ in range(4):
        K_p, K_i, Kb_p, Kb_d = spd(6), spd(6), spd(n), spd(n)
        A_1 = -P @ K_i @ Q - M_inv @ t.N @ Kb_p @ t.N @ t.M_j
        A_2 = -P @ K_p @ Q - M_inv @ t.N @ Kb_d @ t.N @ t.M_j
        A = np.block([[np.zeros((n, n)), np.eye(n)], [A_1, A_2]])
        assert np.linalg.eigvals(A).real.max() < 0.0


def _simulate(icub, variant, gains, q_d, x0, duration):
    """PyBullet, left foot welded, the controller built as the linearisation builds it (references at
    the equilibrium); |q_j - q_j^d| every 10 ms, and the same from the linear model x(t) = e^{At} x0."""
    from balancectl.sim.pybullet_plant import PyBulletPlant

    ctrl, A = _A(icub, variant, gains, q_d)
    n = icub.n
    world = PyBulletPlant(icub)
    ts, sim = [], []
    try:
        world.reset(icub.standing_state(q_d + x0, support=LEFT))
        world.weld_foot(LEFT)
        for k in range(int(round(duration / 1e-3)) + 1):
            s = world.read_state()
            cmd = ctrl.step(k * 1e-3, s, icub.model.compute(s))
            if k % 10 == 0:
                ts.append(k * 1e-3)
                sim.append(np.linalg.norm(s.q_j - q_d))
            world.apply_torques(np.clip(cmd.tau, -icub.config.tau_max, icub.config.tau_max))
            world.step()
    finally:
        world.close()
    ts = np.array(ts)
    z0 = np.concatenate([x0, np.zeros(n)])
    E = sla.expm(A * 0.01)
    z, model = z0.copy(), []
    for _ in ts:
        model.append(np.linalg.norm(z[:n]))
        z = E @ z
    return ts, np.array(sim), np.array(model), A


def _rate(ts, e, t0, t1):
    m = (ts >= t0) & (ts <= t1)
    return float(np.polyfit(ts[m], np.log(e[m]), 1)[0])


def _perturbation(icub, q_d, direction, size):
    """``direction`` projected on the joint motions that keep the CoM (J_G^L x = 0), |x| = size."""
    JG = centroidal_joint_map(icub, q_d, LEFT)
    Z = sla.null_space(JG[:3])
    x = Z @ (Z.T @ direction)
    return size * x / np.linalg.norm(x)


@pytest.mark.slow
def test_linear_model_predicts_pybullet_corrected_decay(icub, gains, one_foot_posture):
    """Corrected, public gains, left foot welded, right foot lifted: from a 0.02 rad perturbation
    along the slowest mode (no CoM motion), PyBullet's decay rate of |q_j - q_j^d| over [2, 4] s is
    the linear model's within 25%, and the two trajectories agree within 10% throughout."""
    ctrl, A = _A(icub, "corrected", gains, one_foot_posture)
    ev, V = np.linalg.eig(A)
    x0 = _perturbation(icub, one_foot_posture, V[: icub.n, np.argmax(ev.real)].real, 0.02)
    ts, sim, model, _ = _simulate(icub, "corrected", gains, one_foot_posture, x0, 4.0)
    r_sim, r_lin = _rate(ts, sim, 2.0, 4.0), _rate(ts, model, 2.0, 4.0)
    assert r_lin < -0.1  # decaying
    assert abs(r_sim - r_lin) < 0.25 * abs(r_lin), (r_sim, r_lin)
    assert np.max(np.abs(sim - model) / model) < 0.1


@pytest.mark.slow
def test_linear_model_predicts_pybullet_classical_growth_with_uneven_gains(
    icub, gains, one_foot_posture
):
    """Classical with uneven diagonal postural gains (the public ones spread to a max/min ratio of
    1950, spread_gains exponent 3): exponentially unstable, and from a 2 mrad perturbation along the
    unstable mode PyBullet's growth rate over [0.5, 2] s is the linear model's (and the dominant
    eigenvalue's) within 25%."""
    g = lin.apply_sweep_value(icub, gains, "postural_spread", 3.0)
    ctrl, A = _A(icub, "classical", g, one_foot_posture)
    ev, V = np.linalg.eig(A)
    k = int(np.argmax(ev.real))
    assert ev[k].real > 1.0 and abs(ev[k].imag) < 1e-9
    x0 = _perturbation(icub, one_foot_posture, V[: icub.n, k].real, 0.002)
    ts, sim, model, _ = _simulate(icub, "classical", g, one_foot_posture, x0, 2.0)
    r_sim, r_lin = _rate(ts, sim, 0.5, 2.0), _rate(ts, model, 0.5, 2.0)
    assert abs(r_sim - r_lin) < 0.25 * r_lin, (r_sim, r_lin)
    assert abs(r_sim - ev[k].real) < 0.25 * ev[k].real


@pytest.mark.slow
def test_linear_model_predicts_pybullet_classical_offset_along_zero_modes(
    icub, gains, one_foot_posture
):
    """Classical at the public gains: from a random 0.02 rad perturbation (no CoM motion) the joints
    do not return to q_j^d; they stop on the set of equilibria. PyBullet's final |q_j - q_j^d| after
    2 s equals the linear model's limit (the projection onto the zero modes) within 25%."""
    rng = np.random.default_rng(7)
    x0 = _perturbation(icub, one_foot_posture, rng.normal(size=icub.n), 0.02)
    ts, sim, model, A = _simulate(icub, "classical", gains, one_foot_posture, x0, 2.0)
    limit = np.linalg.norm((sla.expm(A * 60.0) @ np.concatenate([x0, np.zeros(icub.n)]))[: icub.n])
    assert limit > 1e-3  # a visible offset is left
    assert abs(sim[-1] - limit) < 0.25 * limit, (sim[-1], limit)
    assert abs(model[-1] - limit) < 0.05 * limit  # 2 s is long enough for the other modes


def _scenario(tmp_path, variant="corrected"):
    path = tmp_path / "one_foot.yaml"
    path.write_text(
        "name: one_foot\nduration: 1.0\nstance:\n  feet: left\n  stance_contact: welded\n"
        f"controller:\n  type: momentum\n  variant: {variant}\n"
    )
    from balancectl.scenario import load_scenario

    return load_scenario(path).scenario


def test_analyze_reports_both_controllers_side_by_side(icub, tmp_path):
    """``analyze`` on a welded one-foot scenario returns, per controller, the eigenvalues as
    [re, im] pairs, the spectral abscissa, the modes and the closed-form cross-check; the classical
    entry has its 3 zero modes, the corrected one is Hurwitz with abscissa -0.5 (the angular channels
    (s + 0.5)^2 at K_p,w = 1, K_i,w = 0.25); the result is JSON, and the text report shows both."""
    res = lin.analyze(_scenario(tmp_path))
    text = json.dumps(res)
    assert json.loads(text)["controllers"].keys() == {"classical", "corrected"}
    cl, co = res["controllers"]["classical"], res["controllers"]["corrected"]
    assert len(cl["eigenvalues"]) == 2 * icub.n and all(len(e) == 2 for e in cl["eigenvalues"])
    assert cl["zero_eigenvalues"] == 3 and not cl["hurwitz"]
    assert sum(m["kind"] == "zero" for m in cl["modes"]) == 3
    assert co["hurwitz"] and abs(co["spectral_abscissa"] + 0.5) < 2e-3
    assert co["closed_form"]["A_max_rel_diff"] < 1e-8 and co["split"]["eigenvalue_distance"] < 1e-4
    report = lin.format_analysis(res)
    assert "classical" in report and "corrected" in report and "spectral abscissa" in report
    assert "zero" in report


def test_sweep_table_and_plot(icub, tmp_path):
    """``--sweep ki_ang=...``: the spectral abscissa of each controller over the values; classical
    ignores ki_ang (eq. 12: it stays at 0, its zero eigenvalues), the corrected one follows the
    angular channel roots of s^2 + s + K_i,w while they are slowest; the plot is written as PNG."""
    key, values = lin.parse_sweep("ki_ang=0.05,0.25")
    res = lin.analyze(_scenario(tmp_path), sweep=(key, values), n_modes=1)
    sw = res["sweep"]
    assert sw["values"] == [0.05, 0.25]
    assert all(abs(a) < 1e-6 for a in sw["spectral_abscissa"]["classical"])
    slow = (-1 + np.sqrt(1 - 4 * 0.05)) / 2  # slower root of s^2 + s + 0.05
    assert abs(sw["spectral_abscissa"]["corrected"][0] - slow) < 1e-3
    out = lin.plot_sweep(res, tmp_path / "sweep.png")
    assert out.exists() and out.stat().st_size > 1000
    assert "spectral abscissa [1/s] over ki_ang" in lin.format_analysis(res)


def test_sweep_errors_name_the_problem(icub):
    """A malformed --sweep or an unknown key is an error that says what was expected."""
    from balancectl.errors import ScenarioError, UnknownNameError

    with pytest.raises(ScenarioError, match="expected KEY=v1,v2"):
        lin.parse_sweep("ki_ang")
    with pytest.raises(ScenarioError, match="must be numbers"):
        lin.parse_sweep("ki_ang=a,b")
    with pytest.raises(UnknownNameError, match="postural_spread"):
        lin.apply_sweep_value(icub, lin.public_gains(icub), "bogus", 1.0)


@pytest.mark.parametrize("variant", ["classical", "corrected"])
def test_equilibrium_shift_with_the_com_reference(icub, gains, variant):
    """Where the equilibrium goes when the CoM reference moves by dx with q_j^d held (the README's
    explanation of the corrected runs): D from A_1 D = -dF/dx^d is an equilibrium to first order
    (the closed-loop acceleration at q_j^d + D dx falls as dx^2, against dx at q_j^d), for
    corrected it equals the closed form of Lemma 2's conditions, and it is ~25x larger along y
    than the classical loop's least-norm equilibrium."""
    ctrl, A = _A(icub, variant, gains)
    loop = lin.WeldedClosedLoop(icub, LEFT, ctrl)
    D = lin.equilibrium_shift(loop, A)
    traj = ctrl.ctx.references.com
    anchor = traj.anchor.copy()
    zero = np.zeros(icub.n)
    residual = {}
    for h in (1e-5, 1e-6):
        dx = np.array([0.0, h, 0.0])
        traj.anchor = anchor + dx
        at_q_d = np.abs(loop.acceleration(ctrl.q_j_desired, zero)).max()
        residual[h] = np.abs(loop.acceleration(ctrl.q_j_desired + D @ dx, zero)).max()
        assert residual[h] < 0.05 * at_q_d, (h, residual[h], at_q_d)
    traj.anchor = anchor
    assert residual[1e-5] > 50 * residual[1e-6], residual  # second order: the first is gone
    per_cm_y = 0.01 * np.linalg.norm(D[:, 1])
    if variant == "corrected":
        D_cf = lin.equilibrium_shift_closed_form(ctrl)
        assert np.abs(D - D_cf).max() < 1e-4 * np.abs(D_cf).max()
        assert 0.4 < per_cm_y < 0.7, per_cm_y  # rad per cm of CoM offset
    else:
        assert per_cm_y < 0.05, per_cm_y
