"""RAM/V's fast tick (controllers/ramv.py evaluate_fast, controllers/ramv_raw.py) against the
reference path (quasi_velocity.py's maps and resolve_joint_rates as eq. (15) writes them), at
random states: the same law to rounding; and its closed-form pieces against numpy/LAPACK."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import lapack

from balancectl.controllers import controller_settings
from balancectl.controllers.base import ControlContext
from balancectl.controllers.quasi_velocity import (
    contact_maps,
    quasi_velocity,
    system_angular_velocity,
)
from balancectl.controllers.ramv import (
    RAV_MODES,
    RamvController,
    filtered_factors,
    filtered_pinv,
    inv3_floats,
    positive_definite3,
)
from balancectl.controllers.references import OrientationTrajectory, References, Trajectory3
from balancectl.errors import ScenarioError
from balancectl.model.rotations import (
    exp_so3,
    exp_so3_floats,
    log_so3,
    log_so3_floats,
    matmul3_floats,
    matmul3t_floats,
)
from balancectl.model.sampling import random_state
from balancectl.model.state import RobotState

DAMPING = 1e-4
REFS = {
    "com": {"type": "sinusoid", "axis": "y", "amplitude": 0.02, "frequency": 0.3},
    "base_orientation": {"type": "sinusoid", "axis": "z", "amplitude_deg": 10.0, "frequency": 0.5},
}


def _pair(icub, rav, feet, s0, foot_yaw=False, damping=DAMPING):
    """The fast and the reference controller, each with its own references, reset at s0."""
    out = []
    for kernel in ("fast", "reference"):
        ctx = ControlContext(
            icub,
            tuple(feet),
            False,
            1e-3,
            References(REFS),
            controller_settings(
                icub,
                {
                    "type": "ramv",
                    "rav": rav,
                    "damping": damping,
                    "kernel": kernel,
                    "foot_yaw": foot_yaw,
                },
            ),
        )
        c = RamvController(ctx)
        mq = icub.model.compute(s0)
        c.ctx.references.reset(0.0, mq.p_com, s0.R_world_base)
        c.reset(0.0, s0, mq)
        out.append(c)
    assert out[0].kernel_name == "fast" and out[1].kernel_name == "reference"
    return out


def _near(a, b, what, tol=1e-9):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    assert np.array_equal(np.isnan(a), np.isnan(b)), what
    a, b = a[~np.isnan(b)], b[~np.isnan(b)]
    scale = max(1.0, float(np.abs(b).max(initial=0.0)))
    assert np.abs(a - b).max(initial=0.0) <= tol * scale, (what, np.abs(a - b).max())


def _states(icub, rng, count):
    """Random states: near standing (the law's working range) and anywhere (random_state)."""
    for k in range(count):
        if k % 2:
            yield random_state(icub, rng, velocity=0.5, spread=0.2)
        else:
            q = icub.config.q_home + rng.uniform(-0.1, 0.1, icub.n)
            yield icub.standing_state(q).with_velocity(rng.normal(size=6 + icub.n) * 0.5)


def test_raw_quantities_are_the_model_maps(icub, rng):
    """mq.ramv_raw from one Pinocchio pass: J_c of eq. (4) (closed-form C_c, no 6x6 inverse),
    H_C, I_C, H, p_C, v_C and the sole poses equal the reference maps to rounding."""
    for s in _states(icub, rng, 6):
        ref, mq = icub.model.compute(s), icub.model.compute(s)
        raw = mq.ramv_raw
        feet = tuple(icub.model.sole_frame_ids)
        _near(raw.J_c, contact_maps(ref, feet).J, "J_c", 1e-12)
        _near(raw.H_C, ref.H_C, "H_C", 1e-12)
        _near(np.reshape(raw.I_com, (3, 3)), ref.I_com, "I_C", 1e-12)
        _near(raw.H, ref.H, "H", 1e-12)
        _near(raw.p_com, ref.p_com, "p_com", 1e-14)
        _near(raw.v_com, ref.v_com, "v_com", 1e-12)
        for i, side in enumerate(feet):
            _near(raw.feet_p[i], ref.feet[side].p, side, 1e-14)
            _near(np.reshape(raw.feet_R[i], (3, 3)), ref.feet[side].R, side, 1e-14)
        assert mq.H is raw.H and mq.p_com.tolist() == list(raw.p_com)  # the log's, as computed


@pytest.mark.parametrize("rav", RAV_MODES)
@pytest.mark.parametrize("feet", [("left", "right"), ("right",), ("left",)])
def test_fast_tick_is_the_reference_tick(icub, rng, rav, feet):
    """Every term of evaluate and every command and signal of step: fast = reference to 1e-9
    (relative to each quantity's size), at random states, every RAV mode, double and single
    stance (no swing task: both paths without a mobility task), with and without foot_yaw."""
    s0 = icub.standing_state(support="both" if len(feet) == 2 else feet[0])
    for k, s in enumerate(_states(icub, rng, 4)):
        fast, ref = _pair(icub, rav, feet, s0, foot_yaw=bool(k % 2))
        t = 0.31 * (k + 1)
        a = fast.evaluate(t, s, icub.model.compute(s))
        b = ref.evaluate(t, s, icub.model.compute(s))
        assert a.rates.N_c is None and b.rates.N_c is not None  # each path served its tick
        for name in ("c", "m", "am", "n", "omega_tilde", "total"):
            _near(getattr(a.rates, name), getattr(b.rates, name), name)
        assert a.rates.filtered_c == b.rates.filtered_c
        for name in (
            "V_M_ref",
            "V_M",
            "p_com_desired",
            "e_pC",
            "e_oB",
            "e_oF_stance",
            "delta_omega_ref",
            "omega_C",
            "E_SW",
            "V_SW_ref",
            "I_com",
            "H_C",
        ):
            _near(getattr(a, name), getattr(b, name), name)
        assert a.e_oF.keys() == b.e_oF.keys()
        for side in a.e_oF:
            _near(a.e_oF[side], b.e_oF[side], f"e_oF_{side}")
        assert a.contact_residual < 1e-9 and b.contact_residual < 1e-9
        ca, cb = fast.step(t, s, icub.model.compute(s)), ref.step(t, s, icub.model.compute(s))
        for name in ("q_ref", "dq_ref", "q_j_desired", "com_desired", "momentum_desired"):
            _near(getattr(ca, name), getattr(cb, name), name)
        assert ca.signals.keys() == cb.signals.keys()
        for key in ca.signals:
            if key != "contact_residual":  # rounding: compared above, both below 1e-9
                _near(ca.signals[key], cb.signals[key], key)


def test_null_space_input_near_the_limits_is_projected_alike(icub, rng):
    """theta_dot^n (the joint-limit gradient through N(J_c) N(J_bar_omega)) with joints inside
    the limit band: the fast path's N(J_c) x = x - J_c^T G^-1 J_c x (no n x n projector) equals
    the reference's projector, and it moves no sole and no omega~ (eq. 15's priorities)."""
    lo, hi = icub.model.model.lowerPositionLimit, icub.model.model.upperPositionLimit
    lo, hi = lo[icub.model.idx_q], hi[icub.model.idx_q]
    s0 = icub.standing_state()
    for _ in range(4):
        q = icub.config.q_home.copy()
        j = rng.choice(icub.n, size=4, replace=False)
        q[j] = np.where(
            rng.random(4) < 0.5, lo[j] + 0.02 * (hi[j] - lo[j]), hi[j] - 0.02 * (hi[j] - lo[j])
        )
        s = icub.standing_state(q).with_velocity(rng.normal(size=6 + icub.n) * 0.3)
        for rav in ("zero_angular_momentum", "off"):
            fast, ref = _pair(icub, rav, ("left", "right"), s0)
            mq = icub.model.compute(s)
            a, b = fast.evaluate(0.2, s, mq), ref.evaluate(0.2, s, icub.model.compute(s))
            assert np.abs(b.rates.n).max() > 1e-3  # the band acts
            _near(a.rates.n, b.rates.n, f"theta_n {rav}")
            J_c = contact_maps(mq, ("left", "right")).J
            assert np.abs(J_c @ a.rates.n).max() < 1e-9
            if rav != "off":
                assert np.abs(b.I_com @ np.linalg.solve(b.I_com, b.H_C) @ a.rates.n).max() < 1e-9


@pytest.mark.parametrize("damping", [100.0, 0.06, 1e-3])
def test_filtered_pseudo_inverses_agree(icub, rng, damping):
    """A damping delta above sigma_i^2 of J_c (1e-3: the smallest only; 0.06: that of J_bar_omega
    too; 100: every one): filtered_pinv's eigen-decomposition branch, on the fast path as
    (rows, rows) factors, gives the reference's terms, with filtered_c set as there."""
    s0 = icub.standing_state()
    for rav in ("zero_angular_momentum", "off"):
        s = next(_states(icub, rng, 1))
        fast, ref = _pair(icub, rav, ("left", "right"), s0, damping=damping)
        a = fast.evaluate_fast(0.1, s, icub.model.compute(s))
        b = ref.evaluate(0.1, s, icub.model.compute(s))
        assert a.rates.filtered_c and b.rates.filtered_c
        for name in ("c", "am", "n", "omega_tilde", "total"):
            _near(getattr(a.rates, name), getattr(b.rates, name), f"{rav} {name}")


def test_filtered_factors_are_filtered_pinv(rng):
    """J^+ = (A_pinv J)^T and W W^T = J^T A_proj J against filtered_pinv, for matrices with
    singular values below sqrt(delta) and of deficient rank (the projector's rank tolerance)."""
    for rank in (12, 9, 3):
        U, _ = np.linalg.qr(rng.normal(size=(12, 12)))
        V, _ = np.linalg.qr(rng.normal(size=(23, 23)))
        sigma = np.zeros(12)
        sigma[:rank] = np.geomspace(1.0, 1e-3, rank)
        J = (U * sigma) @ V[:12]
        ref = filtered_pinv(J, DAMPING)
        A_pinv, A_proj, filtered = filtered_factors(J @ J.T, DAMPING)
        assert filtered == ref.filtered
        _near((A_pinv @ J).T, ref.pinv, f"pinv rank {rank}", 1e-9)
        _near(J.T @ A_proj @ J, ref.row_projector, f"projector rank {rank}", 1e-9)


def test_filter_threshold_is_the_reference_one(icub):
    """Near delta = lambda_min(J_c J_c^T) the fast path's shortcut (trace(G^-1) delta < 1 proves
    G - delta 1 positive definite) does not apply and the exact test decides, as filtered_pinv's
    does: just below lambda_min unfiltered, just above filtered, and the terms agree."""
    s = icub.standing_state()
    mq = icub.model.compute(s)
    J_c = contact_maps(mq, ("left", "right")).J
    G = J_c @ J_c.T
    lam_min, trace = float(np.linalg.eigvalsh(G)[0]), float(np.trace(np.linalg.inv(G)))
    assert 1.0 / trace < 0.98 * lam_min  # a delta between the two exists
    s1 = s.with_velocity(np.full(6 + icub.n, 0.1))
    for delta, filtered in ((0.98 * lam_min, False), (1.02 * lam_min, True)):
        assert delta * trace > 1.0
        fast, ref = _pair(icub, "zero_angular_momentum", ("left", "right"), s, damping=delta)
        a = fast.evaluate_fast(0.1, s1, icub.model.compute(s1))
        b = ref.evaluate(0.1, s1, icub.model.compute(s1))
        assert a.rates.filtered_c == b.rates.filtered_c == filtered
        _near(a.rates.total, b.rates.total, "total")


def test_the_fast_path_only_without_a_mobility_task(icub):
    """A swing task or the torso held (rav_joints: arms) take the reference path; an unknown
    kernel is a scenario error naming the key."""
    refs = References({"swing_foot": {"type": "lift", "height": 0.02, "duration": 1.0}})
    base = ("right",), False, 1e-3
    for options, refs_, name in (
        ({"kernel": "fast"}, refs, "reference"),
        ({"kernel": "fast", "rav_joints": "arms"}, References({}), "reference"),
        ({}, References({}), "fast"),
    ):
        settings = controller_settings(icub, {"type": "ramv", **options})
        assert RamvController(ControlContext(icub, *base, refs_, settings)).kernel_name == name
    with pytest.raises(ScenarioError, match="controller.kernel"):
        controller_settings(icub, {"type": "ramv", "kernel": "c"})


def test_float_helpers_are_the_numpy_ones(rng):
    """exp/log on SO(3), 3x3 products, the adjugate inverse and the Cholesky test on Python
    floats against numpy and LAPACK (log near pi included)."""
    for k in range(200):
        w = rng.normal(size=3) * (0.5 if k % 3 else 1e-17)
        if k % 50 == 7:
            w = w / np.linalg.norm(w) * (np.pi - 1e-8)  # the near-pi branch
        R = exp_so3(w)
        _near(np.reshape(exp_so3_floats(*w.tolist()), (3, 3)), R, "exp", 1e-15)
        _near(log_so3_floats(R.ravel().tolist()), log_so3(R), "log", 1e-12)
        A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        a, b = tuple(A.ravel().tolist()), tuple(B.ravel().tolist())
        _near(np.reshape(matmul3_floats(a, b), (3, 3)), A @ B, "A B", 1e-15)
        _near(np.reshape(matmul3t_floats(a, b), (3, 3)), A @ B.T, "A B^T", 1e-15)
        _near(np.reshape(inv3_floats(a), (3, 3)), np.linalg.inv(A), "inv", 1e-9)
        G = A @ A.T
        for shift in (0.0, float(np.linalg.eigvalsh(G)[0]) * rng.uniform(0.5, 1.5)):
            expected = lapack.dpotrf(G - shift * np.eye(3), lower=1)[1] == 0
            assert positive_definite3(tuple(G.ravel().tolist()), shift) == expected
    assert inv3_floats((1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0)) is None


def test_reference_floats_are_the_reference_samples(rng):
    """Trajectory3.floats and OrientationTrajectory.floats: the numbers of __call__."""
    traj = Trajectory3({"type": "sinusoid", "axis": "y", "amplitude": 0.02, "frequency": 0.3})
    traj.reset(0.1, rng.normal(size=3))
    rot = OrientationTrajectory(REFS["base_orientation"])
    rot.reset(0.1, exp_so3(rng.normal(size=3)))
    for t in rng.uniform(0.0, 5.0, 20):
        p, v = traj.floats(t)
        sample = traj(t)
        assert p == sample.p.tolist() and v == sample.v.tolist()
        R, w = rot.floats(t)
        R_ref, w_ref, _ = rot(t)
        _near(np.reshape(R, (3, 3)), R_ref, "R_des", 1e-15)
        assert w == w_ref.tolist()


def test_quasi_velocity_parts_agree(icub, rng):
    """The fast path's V_M = [H_lin / m; omega_B] and omega_C = I_C^-1 l_C are those of
    quasi_velocity.py (one more check that the two paths read the same state)."""
    s: RobotState = random_state(icub, rng)
    mq = icub.model.compute(s)
    raw = icub.model.compute(s).ramv_raw
    _near([*raw.v_com, *s.omega_base], quasi_velocity(mq), "V_M", 1e-12)
    I_inv = np.reshape(inv3_floats(raw.I_com), (3, 3))
    _near(I_inv @ raw.H[3:], system_angular_velocity(mq), "omega_C", 1e-9)
