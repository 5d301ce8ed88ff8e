"""The hinge model of a rolling sole (balancectl/studies/kanamiya2018/edge_roll.py) against independent
definitions: the hinge constraints and the momentum about the edge from Pinocchio's centroidal
momentum matrix (not the mass matrix the map is built from), the closed form (*) of the module
docstring, finite differences of the sole pose, and the roll pivot of sim/initial.py."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from balancectl.controllers.quasi_velocity import contact_maps
from balancectl.model.rotations import log_so3
from balancectl.paths import scenarios_dir
from balancectl.scenario.loader import load_scenario
from balancectl.sim.initial import foot_roll_pivot, initial_state
from balancectl.studies.kanamiya2018.edge_roll import (
    edge_inertia,
    edge_momentum,
    hinge_rows,
    rav_authority,
    roll_rate_map,
    sole_edges,
)

STANCES = {
    "double": ("ramv_foot_roll.yaml", ("left", "right")),
    "single": ("ramv_foot_roll_single.yaml", ("left",)),
}


def rolled(icub, stance):
    name, feet = STANCES[stance]
    sc = load_scenario(scenarios_dir() / name).scenario
    s = initial_state(icub, sc)
    return sc, s, icub.model.compute(s), feet


@pytest.mark.parametrize("stance", sorted(STANCES))
def test_edges_are_the_pivot_of_the_initial_roll(icub, stance):
    """The edge lines are those sim/initial.py rolls the robot about (point on the line, axis)."""
    sc, s, mq, feet = rolled(icub, stance)
    edges = sole_edges(icub, mq, feet, "toe")
    pivot, axis, _ = foot_roll_pivot(
        icub, icub.standing_state(s.q_j, sc.stance.feet), sc.initial_state.foot_roll.feet, "toe"
    )
    mean = np.mean([e.point for e in edges], axis=0)
    for e in edges:  # the rolled pose keeps the edge where the standing pose had it
        assert abs(e.axis @ axis) > 1 - 1e-9
    off = (mean - pivot) - ((mean - pivot) @ axis) * axis
    assert np.linalg.norm(off) < 1e-6


@pytest.mark.parametrize("stance", sorted(STANCES))
def test_roll_map_meets_the_hinges_and_conserves_the_momentum_about_the_edge(icub, rng, stance):
    """For joint rates that the closed chain admits, nu^+ = [base0 + base_map theta_dot; theta_dot]
    meets every hinge constraint, and the momentum about the edge axis, from Pinocchio's centroidal
    momentum matrix, is the one before (the map is built from the mass matrix)."""
    _, s, mq, feet = rolled(icub, stance)
    edges = sole_edges(icub, mq, feet, "toe")
    rm = roll_rate_map(mq, edges)
    assert rm.free_directions == 1
    A = hinge_rows(mq, edges)
    Z = sla.null_space(rm.chain)  # joint rates the chain admits
    for _ in range(3):
        th = Z @ rng.normal(size=Z.shape[1])
        nu = np.concatenate([rm.base0 + rm.base_map @ th, th])
        # exactly, but for the misalignment of the two toe edges (double stance: sigma_min of the
        # base block, 1e-4, times the free motion: edge_roll.RANK_TOL)
        sigma_min = np.linalg.svd(A[:, :6], compute_uv=False)[-1]
        assert np.abs(A @ nu).max() < 1e-9 + 2 * sigma_min * np.linalg.norm(nu[:6])
        for e in edges:
            L0, L1 = edge_momentum(mq, e), edge_momentum(mq, e, nu)
            # double stance: the free rotation is about the mean of two edges 0.1 mm apart
            tol = 1e-9 if len(edges) == 1 else 1e-4
            assert abs(L1 - L0) < tol * max(1.0, abs(L0))
        # the roll rate of each sole, a . omega_sole, is phi0 + G theta_dot
        for k, e in enumerate(edges):
            w = mq.feet[e.side].J[3:] @ nu
            assert abs(e.axis @ w - (rm.phi0[k] + rm.G[k] @ th)) < 1e-9


def test_roll_rate_is_the_sole_rotation_by_finite_differences(icub, rng):
    """phi0 + G theta_dot is the rate of the sole's rotation about its edge axis, measured by
    central differences of the sole pose along nu^+ (single stance)."""
    _, s, mq, feet = rolled(icub, "single")
    (e,) = sole_edges(icub, mq, feet, "toe")
    rm = roll_rate_map(mq, [e])
    th = rng.normal(size=icub.n)
    nu = np.concatenate([rm.base0 + rm.base_map @ th, th])
    frame = icub.config.feet["left"].sole_frame
    eps = 1e-6
    Rp = icub.model.frame_pose(s.integrate(nu, eps), frame).rotation
    Rm = icub.model.frame_pose(s.integrate(nu, -eps), frame).rotation
    fd = e.axis @ log_so3(Rp @ Rm.T) / (2 * eps)
    assert abs(fd - (rm.phi0[0] + rm.G[0] @ th)) < 1e-6


@pytest.mark.parametrize("stance", sorted(STANCES))
def test_rav_level_rolls_the_soles_by_the_reaction_ratio(icub, rng, stance):
    """(*): for joint rates in N(J_c) (soles, CoM and base still), the roll rate they add is
    -a . H_C theta_dot / I_e, I_e = a . I_C a + m |a x (r_C - p_e)|^2, from the centroidal map; and
    the authority per unit Delta omega along a is -(a . I_C a) / I_e."""
    _, s, mq, feet = rolled(icub, stance)
    edges = sole_edges(icub, mq, feet, "toe")
    rm = roll_rate_map(mq, edges)
    N = sla.null_space(contact_maps(mq, feet).J)
    for _ in range(3):
        th = N @ rng.normal(size=N.shape[1])
        for k, e in enumerate(edges):
            I_e = e.axis @ mq.I_com @ e.axis + mq.mass * np.sum(
                np.cross(e.axis, mq.p_com - e.point) ** 2
            )
            assert abs(edge_inertia(mq, e) - I_e) < 1e-9
            expected = -(e.axis @ mq.H_C @ th) / I_e
            assert abs(rm.G[k] @ th - expected) < 1e-6 * max(1.0, abs(expected))
    auth = rav_authority(icub, mq, feet, "toe")
    assert auth.reaction_ratio < 0  # eq. (22)'s sign rolls the soles back towards flat
    assert np.allclose(auth.roll_per_delta_omega, auth.reaction_ratio, rtol=1e-3)


def test_stroke_is_the_minimum_norm_reaction_displacement(icub):
    """stroke_per_rad = |Delta theta| of the least-norm RAV-level displacement (in N(J_c)) whose
    momentum about the edge, a . H_C Delta theta, equals I_e (one radian of roll)."""
    _, s, mq, feet = rolled(icub, "double")
    auth = rav_authority(icub, mq, feet, "toe")
    (e, _) = sole_edges(icub, mq, feet, "toe")
    N = sla.null_space(contact_maps(mq, feet).J)
    h = (e.axis @ mq.H_C @ N).reshape(1, -1)
    x = np.linalg.lstsq(h, np.array([edge_inertia(mq, e)]), rcond=None)[0]
    assert abs(np.linalg.norm(x) - auth.stroke_per_rad) < 1e-3 * auth.stroke_per_rad
    # and the gain of the map from RAV joint rates to the roll rate, |G N| (mass-matrix hinge
    # model), is 1 / stroke (centroidal map): G N = -(a . H_C N) / I_e
    assert np.allclose(auth.roll_gain, 1.0 / auth.stroke_per_rad, rtol=1e-3)


def test_replay_of_a_rolling_start_matches_the_plant(icub, tmp_path):
    """On PyBullet (PD servo, both soles on their toe edges, rolling on at 20 deg/s) the hinge model
    with the measured joint rates gives the measured roll rate of the soles (the plant's soles do
    roll about their edges), and the replay's tilt is the logged sole tilt (claims.sole_tilt_deg)."""
    from balancectl.log import RunLog
    from balancectl.runner import run
    from balancectl.studies.kanamiya2018.claims import sole_tilt_deg
    from balancectl.studies.kanamiya2018.edge_roll import replay

    res = run(
        load_scenario(scenarios_dir() / "ramv_foot_roll.yaml", ["duration=0.03", "log.rate=1000"]),
        tmp_path / "roll",
    )
    with RunLog(res.path) as log:
        rp = replay(icub, log)
        tilt = sole_tilt_deg(log, "left")
    assert np.abs(rp.roll_rate_model - rp.roll_rate).max() < 0.01
    assert np.abs(np.degrees(rp.tilt[:, 0]) - tilt).max() < 1e-3
    assert np.all(rp.roll_am[:, 0] < 0)  # the commanded RAV motion rolls the soles back


@pytest.mark.parametrize("stance", sorted(STANCES))
def test_loop_gain_of_eq_22_is_the_reaction_ratio_times_k_of_minus_k_ob(icub, stance):
    """At a roll at rest with the CoM on its reference, the whole commanded theta_dot of eq. (15)
    with eq. (22) rolls the soles at -(a.I_C a / I_e)(K_oF - K_oB) phi on the hinge model
    (models/icub.yaml, k_of): the base task levels the base through the legs (omega_B^ref =
    K_oB e_oB, e_oB = e_oF after the re-anchoring) and the RAV level adds -K_oF e_oF."""
    from balancectl.controllers import controller_settings
    from balancectl.controllers.base import ControlContext
    from balancectl.controllers.ramv import RamvController
    from balancectl.controllers.references import References

    sc, s, mq, feet = rolled(icub, stance)
    s = s.with_velocity(np.zeros(6 + icub.n))  # at rest
    mq = icub.model.compute(s)
    gains = icub.config.gains("ramv")
    settings = controller_settings(icub, {"type": "ramv", "rav": "roll_collocated"})
    ctx = ControlContext(icub, feet, False, 1e-3, References({}), settings)
    c = RamvController(ctx)
    c.ctx.references.reset(0.0, mq.p_com, s.R_world_base)
    c.reset(0.0, s, mq)
    terms = c.evaluate(0.0, s, mq)
    edges = sole_edges(icub, mq, feet, "toe")
    rm = roll_rate_map(mq, edges)
    phi = -(edges[0].axis @ terms.e_oF_stance)
    assert phi > 0.04  # the scenario's roll (3 or 4 deg)
    ratio = (edges[0].axis @ mq.I_com @ edges[0].axis) / edge_inertia(mq, edges[0])
    k = float(np.mean(gains["k_of"])) - float(np.mean(gains["k_ob"]))
    expected = -ratio * k * phi
    got = rm.G @ terms.rates.total
    assert np.allclose(got, expected, rtol=1e-4), (got, expected)


def test_plant_split_of_two_runs(icub, tmp_path):
    """plant_split on two 10 ms runs from one start (eq. 22 on and off): the upper body / legs
    split covers every joint once (legs: iCub's hip, knee and ankle joints), the measured part
    sums to G (dq_on - dq_off), and the tilt difference is that of the logged sole tilts."""
    from balancectl.log import RunLog
    from balancectl.model.state import RobotState
    from balancectl.runner import run
    from balancectl.studies.kanamiya2018.claims import sole_tilt_deg
    from balancectl.studies.kanamiya2018.edge_roll import plant_split

    logs = {}
    for rav in ("roll_collocated", "off"):
        sets = ["duration=0.01", "log.rate=1000", f"controller.rav={rav}"]
        logs[rav] = run(
            load_scenario(scenarios_dir() / "ramv_foot_roll.yaml", sets), tmp_path / rav
        )
    with RunLog(logs["roll_collocated"].path) as on, RunLog(logs["off"].path) as off:
        (row,) = plant_split(icub, on, off, [5])
        s = RobotState(
            *(
                on[k][5]
                for k in (
                    "state/base_position",
                    "state/base_orientation",
                    "state/joint_positions",
                    "state/base_linear_velocity",
                    "state/base_angular_velocity",
                    "state/joint_velocities",
                )
            )
        )
        mq = icub.model.compute(s)
        G = roll_rate_map(mq, sole_edges(icub, mq, ("left", "right"), "toe")).G[0]
        ddq = on["state/joint_velocities"][5] - off["state/joint_velocities"][5]
        legs = [
            i
            for i, j in enumerate(icub.config.joints)
            if any(k in j for k in ("hip", "knee", "ankle"))
        ]
        up = [i for i in range(icub.n) if i not in legs]
        assert abs(row["measured_legs"] - G[legs] @ ddq[legs]) < 1e-12
        assert abs(row["measured_upper"] - G[up] @ ddq[up]) < 1e-12
        d_tilt = sole_tilt_deg(on, "left")[5] - sole_tilt_deg(off, "left")[5]
        assert abs(np.degrees(row["tilt_on_minus_off"]) - d_tilt) < 1e-4 * max(1.0, abs(d_tilt))
