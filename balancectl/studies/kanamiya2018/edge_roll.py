"""What the RAV input of eq. (22) can do to a rolling foot (Kanamiya 2018, Sec. 7), measured on the
model: a sole on its toe edge is a *hinge*, not the flat contact that eq. (15) assumes.

The RAM/V law (15) treats every stance sole as fixed (eq. 4: six constraints per sole) and puts the
RAV level theta_dot^am in N(J_c): joint motion that, for the V_M it commands, moves no sole. A sole
that rolls on an edge is instead held by five constraints (the edge point's velocity and the two
angular rates across the edge axis a): the rotation about a is free, and no joint torque acts on
it. With servo-stiff joints (the joint rates are what the servo imposes) the base velocity then
follows from (i) the hinge constraints and (ii) the conservation of the generalized momentum along
the free base direction s (contact impulses act only along the constraints, joint torques only on
the joints):

    A_b nu_b + A_j theta_dot = 0,          s^T (M_bb nu_b + M_bj theta_dot) = s^T M_b nu^-,

nu^- the velocity before the joint rates are imposed. s^T M_b nu is the angular momentum about the
edge axis, L_e = a . (l_C + (r_C - p_e) x m v_C), so the roll rate of the soles is

    phi_dot = (L_e - L_e(theta_dot)) / I_e,      I_e = a . I_C a + m |a x (r_C - p_e)|^2,

L_e(theta_dot) the momentum about the edge of the motion "soles still, joints at theta_dot" and I_e
the locked inertia about the edge. For a RAV-level motion (soles, CoM and base still: theta_dot in
N(J_c)), L_e(theta_dot) = a . H_C theta_dot = a . I_C Delta omega (eq. 9), so

    d phi_dot / d Delta omega = -(a . I_C)/I_e                                            (*)

whatever the stance (with both soles on one common edge line, double stance has the same single
free rotation). :func:`roll_rate_map` computes the map from the mass matrix (M, the hinge rows);
``tests/test_edge_roll.py`` checks it against (*) built from Pinocchio's centroidal momentum
matrix, against the hinge constraints and against momentum conservation.

:func:`rav_authority` turns it into the figures of the RAV level: the singular values of
J_bar_omega = J_omega N(J_c) N(J_bar_m) (eq. 15), the roll rate per unit Delta omega^ref about the
edge axis, the loop gain of eq. (22) (Delta omega^ref = -K_oF e_oF, e_oF = -phi a: negative is
restoring) and the *stroke*: the smallest RAV-level joint displacement |Delta theta| that rolls the
robot back by a given angle by reaction alone (momentum about the edge conserved, gravity aside),
|Delta theta| = I_e |Delta phi| / |a . H_C N| (the minimum-norm solution of
a . H_C N Delta theta = -I_e Delta phi).

Along a run's log, :func:`replay` splits the roll rate into what each level of eq. (15) commands,
:func:`attribute_sigma` finds which joints took the RAV level's authority away and
:func:`plant_split` compares two runs (RAV on and off) on the plant; ``python -m
balancectl.studies.kanamiya2018.edge_roll authority|replay|attribute|split`` prints the README's figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from balancectl.controllers.quasi_velocity import (
    TwistMaps,
    contact_maps,
    coupling_angular_velocity_jacobian,
)
from balancectl.controllers.ramv import resolve_joint_rates, upper_body_joints
from balancectl.errors import BalancectlError
from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.robot import Robot
from balancectl.model.rotations import skew
from balancectl.model.state import RobotState

EDGES = ("toe", "heel")
# A singular value of the hinge rows' base block below RANK_TOL * sigma_max counts as zero [-]: two
# toe edges a fraction of a millimetre off one line (iCub's home posture: 0.1 mm over the 0.15 m
# between the feet, sigma_min/sigma_max = 5e-5) count as one line, the servo's compliance taking
# up the misalignment; exactly, such a chain would be locked.
RANK_TOL = 1e-3


@dataclass(frozen=True)
class Edge:
    """The edge line a sole rolls on: a point on it and its unit axis, world frame. A rotation of
    the sole by +phi about ``axis`` lifts it off everything behind the edge (phi: the tilt)."""

    side: str
    point: np.ndarray  # (3,) [m] the middle of the edge
    axis: np.ndarray  # (3,) [-] the sole's y axis (toe edge) or minus it (heel edge)


def sole_edges(robot: Robot, mq: ModelQuantities, feet: tuple[str, ...], edge: str) -> list[Edge]:
    """The ``edge`` ('toe' or 'heel') line of each sole in ``feet`` at the state of ``mq`` (the
    support rectangles of ``models/<robot>.yaml``)."""
    if edge not in EDGES:
        raise BalancectlError(f"sole_edges: edge {edge!r}; valid: {EDGES}")
    out = []
    for side in feet:
        r = robot.config.feet[side].rectangle
        foot = mq.feet[side]
        x = r.x_max if edge == "toe" else r.x_min
        local = np.array([x, 0.5 * (r.y_min + r.y_max), 0.0])
        axis = foot.R[:, 1] * (1.0 if edge == "toe" else -1.0)
        out.append(Edge(side, foot.p + foot.R @ local, axis))
    return out


def hinge_rows(mq: ModelQuantities, edges: list[Edge]) -> np.ndarray:
    """A (5k, 6+n): A nu = [velocity of each edge point (3); angular rate across its axis (2)] per
    sole, mixed coordinates; A nu = 0 is the sole rolling on its edge without slipping."""
    rows = []
    for e in edges:
        J = mq.feet[e.side].J
        r = e.point - mq.feet[e.side].p
        rows.append(J[:3] - skew(r) @ J[3:])  # v_point = v_F + omega x r
        u, _, _ = np.linalg.svd(e.axis.reshape(3, 1))
        rows.append(u[:, 1:].T @ J[3:])  # the two directions orthogonal to the axis
    return np.vstack(rows)


@dataclass(frozen=True)
class RollRateMap:
    """phi_dot = phi0 + G theta_dot: each sole's roll rate about its edge axis [rad/s] once the
    joints move at theta_dot (servo-stiff), from the hinge constraints and the momentum about the
    edge (module docstring)."""

    edges: list[Edge]
    G: np.ndarray  # (k, n) [-]
    phi0: np.ndarray  # (k,) [rad/s] the roll rates with the joints stopped
    base_map: np.ndarray  # (6, n) nu_b = base0 + base_map theta_dot
    base0: np.ndarray  # (6,)
    chain: np.ndarray  # (5k, n) the hinge residual no base motion absorbs: (1 - A_b A_b^+) A_j
    free_directions: int  # dimension of the base motion the hinges leave free


def roll_rate_map(
    mq: ModelQuantities, edges: list[Edge], nu_before: np.ndarray | None = None
) -> RollRateMap:
    """The :class:`RollRateMap` at the state of ``mq``; ``nu_before`` (6+n,) the velocity whose
    momentum is conserved (default: the state's own)."""
    nu = mq.state.nu if nu_before is None else np.asarray(nu_before, dtype=float)
    A = hinge_rows(mq, edges)
    A_b, A_j = A[:, :6], A[:, 6:]
    U, sig, Vt = np.linalg.svd(A_b)
    rank = int(np.sum(sig > RANK_TOL * sig[0]))
    S = Vt[rank:].T  # (6, f) free base directions
    A_b_pinv = Vt[:rank].T @ np.diag(1.0 / sig[:rank]) @ U[:, :rank].T
    P = -A_b_pinv @ A_j  # a base motion meeting the hinges for theta_dot (least squares)
    M = mq.M
    M_bb, M_bj = M[:6, :6], M[:6, 6:]
    K = S.T @ M_bb @ S
    p_before = S.T @ (M[:6] @ nu)
    beta_map = -np.linalg.solve(K, S.T @ (M_bb @ P + M_bj))
    beta0 = np.linalg.solve(K, p_before)
    base_map = P + S @ beta_map
    base0 = S @ beta0
    G, phi0 = [], []
    for e in edges:
        Jw = mq.feet[e.side].J[3:]
        G.append(e.axis @ (Jw[:, :6] @ base_map + Jw[:, 6:]))
        phi0.append(e.axis @ (Jw[:, :6] @ base0))
    chain = A_j + A_b @ P
    return RollRateMap(edges, np.array(G), np.array(phi0), base_map, base0, chain, S.shape[1])


def edge_momentum(mq: ModelQuantities, edge: Edge, nu: np.ndarray | None = None) -> float:
    """L_e = a . (l_C + (r_C - p_e) x m v_C) [kg m^2/s]: the angular momentum about the edge axis,
    from Pinocchio's centroidal momentum matrix (``nu``: default the state's velocity)."""
    h = mq.A @ (mq.state.nu if nu is None else nu)
    return float(edge.axis @ (h[3:] + np.cross(mq.p_com - edge.point, h[:3])))


def edge_inertia(mq: ModelQuantities, edge: Edge) -> float:
    """I_e = a . I_C a + m |a x (r_C - p_e)|^2 [kg m^2]: the locked inertia about the edge axis."""
    d = mq.p_com - edge.point
    a = edge.axis
    return float(a @ mq.I_com @ a + mq.mass * np.sum(np.cross(a, d) ** 2))


@dataclass(frozen=True)
class RavAuthority:
    """What the RAV level of eq. (15) can do to the roll (module docstring), at one state."""

    sigma: np.ndarray  # (3,) singular values of J_bar_omega = J_omega N(J_c) N(J_bar_m) [-]
    null_dim: int  # rank of N(J_c) N(J_bar_m): the joint motions left to the RAV level
    roll_per_delta_omega: np.ndarray  # (k,) d phi_dot / d Delta omega^ref along the edge axis [-]
    reaction_ratio: float  # -(a . I_C a)/I_e: (*) of the module docstring, for comparison [-]
    rate_per_delta_omega: float  # |J_bar_omega^+ a| [rad/s per rad/s]: joint rates asked
    stroke_per_rad: float  # |Delta theta| [rad] per rad of roll recovered by reaction alone
    roll_gain: np.ndarray  # (k,) |G N|: the largest roll rate per unit RAV-level joint rate [-]
    inertia_edge: float  # I_e [kg m^2]
    inertia_com: float  # a . I_C a [kg m^2]


def rav_authority(
    robot: Robot,
    mq: ModelQuantities,
    feet: tuple[str, ...],
    edge: str = "toe",
    rav_joints: str = "torso_and_arms",
    damping: float = 1e-4,
) -> RavAuthority:
    """The :class:`RavAuthority` of the RAM/V controller's RAV level at the state of ``mq``, for the
    stance soles ``feet`` rolling on their ``edge``; ``rav_joints`` as the controller option
    (``arms``: the torso joints held with the base, i.e. in the mobility task)."""
    n = mq.n
    contact = contact_maps(mq, feet)
    mobility = None
    V_bar = None
    if rav_joints == "arms":
        sel = upper_body_joints(robot)
        mobility = TwistMaps(np.zeros((6, sel.size)), np.eye(n)[sel])
        V_bar = np.zeros(sel.size)
    elif rav_joints != "torso_and_arms":
        raise BalancectlError(f"rav_authority: rav_joints {rav_joints!r}")
    J_omega = coupling_angular_velocity_jacobian(mq)
    rates = resolve_joint_rates(
        contact, np.zeros(6), J_omega, damping, mobility, V_bar, delta_omega_ref=np.zeros(3)
    )
    N = rates.N_cm
    assert N is not None  # the reference path (resolve_joint_rates) forms the projector
    Jw_bar = J_omega @ N
    sigma = np.linalg.svd(Jw_bar, compute_uv=False)
    edges = sole_edges(robot, mq, feet, edge)
    a = np.mean([e.axis for e in edges], axis=0)
    a /= np.linalg.norm(a)
    rmap = roll_rate_map(mq, edges)
    Jw_pinv = np.linalg.pinv(Jw_bar, rcond=1e-10)
    roll = rmap.G @ (Jw_pinv @ a)
    I_e = float(np.mean([edge_inertia(mq, e) for e in edges]))
    I_c = float(a @ mq.I_com @ a)
    h = a @ mq.H_C @ N  # (n,) the RAV level's momentum about the edge axis per joint rate
    return RavAuthority(
        sigma=sigma,
        null_dim=int(round(np.trace(N))),
        roll_per_delta_omega=roll,
        reaction_ratio=-I_c / I_e,
        rate_per_delta_omega=float(np.linalg.norm(Jw_pinv @ a)),
        stroke_per_rad=I_e / float(np.linalg.norm(h)),
        roll_gain=np.linalg.norm(rmap.G @ N, axis=1),
        inertia_edge=I_e,
        inertia_com=I_c,
    )


# -- along a run -------------------------------------------------------------------------------
@dataclass(frozen=True)
class RollReplay:
    """The roll budget along a RAM/V run's log (:func:`replay`), one row per logged sample."""

    t: np.ndarray  # (T,) [s]
    tilt: np.ndarray  # (T, k) phi of each stance sole about its edge axis [rad] (-a . e_oF)
    roll_rate: np.ndarray  # (T, k) measured a . omega_sole [rad/s] (the plant's state)
    roll_rate_model: (
        np.ndarray
    )  # (T, k) phi0 + G dq_j: the hinge model with the measured joint rates
    roll_c: np.ndarray  # (T, k) G theta_dot^c: what the CRB level (legs) commands of the roll
    roll_am: np.ndarray  # (T, k) G theta_dot^am: what the RAV level commands of it
    roll_n: np.ndarray  # (T, k) G theta_dot^n
    roll_momentum: np.ndarray  # (T, k) phi0: the roll rate the momentum about the edge carries
    sigma: np.ndarray  # (T, 3) singular values of J_bar_omega
    roll_gain: np.ndarray  # (T,) |G N| of the first stance sole (RavAuthority.roll_gain)
    sigma_c: np.ndarray  # (T,) smallest singular value of J_c (stretched knees: legs singular)
    rate_am: np.ndarray  # (T,) |theta_dot^am| [rad/s]
    chain_cmd: np.ndarray  # (T,) max |chain theta_dot|: commanded rates the closed chain refuses
    chain_meas: np.ndarray  # (T,) the same for the measured joint rates [m/s or rad/s]
    free_directions: np.ndarray  # (T,) int


def _logged_state(log, i: int) -> RobotState:
    """The state of row ``i`` of a log (or of a mapping with the log's state datasets)."""
    return RobotState(
        log["state/base_position"][i],
        log["state/base_orientation"][i],
        log["state/joint_positions"][i],
        log["state/base_linear_velocity"][i],
        log["state/base_angular_velocity"][i],
        log["state/joint_velocities"][i],
    )


def replay(robot: Robot, log, edge: str = "toe", rav_joints: str | None = None) -> RollReplay:
    """Rebuild the model at every logged sample of a RAM/V run (``log``: a
    :class:`balancectl.log.reader.RunLog` with the controller's theta_dot^c/am/n) and split the
    roll rate the hinge model predicts into what each level of eq. (15) commands (``rav_joints``:
    None, the run's ``controller.rav_joints``)."""
    import yaml

    resolved = yaml.safe_load(log.resolved_yaml)
    stance_feet = resolved["stance"]["feet"]
    stance = tuple(robot.config.feet) if stance_feet == "both" else (stance_feet,)
    if rav_joints is None:  # the run's own choice
        rav_joints = resolved["controller"].get("rav_joints", "torso_and_arms")
    rows: dict[str, list] = {k: [] for k in RollReplay.__dataclass_fields__}
    names = ("theta_dot_c", "theta_dot_am", "theta_dot_n")
    data = {k: log[k] for k in ("state/base_position", "state/base_orientation")}
    for k in ("state/joint_positions", "state/joint_velocities"):
        data[k] = log[k]
    for k in ("state/base_linear_velocity", "state/base_angular_velocity"):
        data[k] = log[k]
    for k in names:
        data[k] = log[f"controller/{k}"]
    for i, t in enumerate(log.time):
        s = _logged_state(data, i)
        mq = robot.model.compute(s)
        edges = sole_edges(robot, mq, stance, edge)
        rm = roll_rate_map(mq, edges)
        th = {k: np.nan_to_num(data[k][i]) for k in names}
        rows["t"].append(t)
        rows["tilt"].append([-(e.axis @ log[f"controller/e_oF_{e.side}"][i]) for e in edges])
        rows["roll_rate"].append([e.axis @ (mq.feet[e.side].J[3:] @ s.nu) for e in edges])
        rows["roll_rate_model"].append(rm.phi0 + rm.G @ s.dq_j)
        rows["roll_c"].append(rm.G @ th["theta_dot_c"])
        rows["roll_am"].append(rm.G @ th["theta_dot_am"])
        rows["roll_n"].append(rm.G @ th["theta_dot_n"])
        rows["roll_momentum"].append(rm.phi0)
        auth = rav_authority(robot, mq, stance, edge, rav_joints)
        rows["sigma"].append(auth.sigma)
        rows["roll_gain"].append(auth.roll_gain[0])
        rows["sigma_c"].append(np.linalg.svd(contact_maps(mq, stance).J, compute_uv=False)[-1])
        rows["rate_am"].append(np.linalg.norm(th["theta_dot_am"]))
        cmd = sum(th.values())
        rows["chain_cmd"].append(np.abs(rm.chain @ cmd).max())
        rows["chain_meas"].append(np.abs(rm.chain @ s.dq_j).max())
        rows["free_directions"].append(rm.free_directions)
    return RollReplay(**{k: np.asarray(v) for k, v in rows.items()})


def plant_split(
    robot: Robot, log_on, log_off, rows: list[int], edge: str = "toe"
) -> list[dict[str, float]]:
    """Finite differences on the plant: two runs from the same start, the RAV level on (eq. 22)
    and off. At each row, the roll rate G (dq_on - dq_off) that the measured difference of joint
    rates makes (first stance sole), split into the upper body and the legs (the joints on the
    path from the base to a sole), against the same split of the commanded theta_dot^am, and the
    difference of the soles' tilts [rad]."""
    import yaml

    stance_feet = yaml.safe_load(log_on.resolved_yaml)["stance"]["feet"]
    stance = tuple(robot.config.feet) if stance_feet == "both" else (stance_feet,)
    m = robot.model.model
    names = list(robot.config.joints)
    legs = set()
    for foot in robot.config.feet.values():
        j = m.frames[m.getFrameId(foot.sole_frame)].parentJoint
        while j > 0:
            if m.names[j] in names:
                legs.add(names.index(m.names[j]))
            j = m.parents[j]
    lg = np.array(sorted(legs), dtype=int)
    up = np.array([i for i in range(robot.n) if i not in legs], dtype=int)
    out = []
    for i in rows:
        s = _logged_state(log_on, i)
        mq = robot.model.compute(s)
        edges = sole_edges(robot, mq, stance, edge)
        G = roll_rate_map(mq, edges).G[0]
        a, side = edges[0].axis, edges[0].side
        ddq = log_on["state/joint_velocities"][i] - log_off["state/joint_velocities"][i]
        am = log_on["controller/theta_dot_am"][i]
        tilt_on = -(a @ log_on[f"controller/e_oF_{side}"][i])
        tilt_off = -(a @ log_off[f"controller/e_oF_{side}"][i])
        out.append(
            {
                "t": float(log_on.time[i]),
                "measured_upper": float(G[up] @ ddq[up]),
                "measured_legs": float(G[lg] @ ddq[lg]),
                "commanded_upper": float(G[up] @ am[up]),
                "commanded_legs": float(G[lg] @ am[lg]),
                "tilt_on_minus_off": float(tilt_on - tilt_off),
                # |dq_on - dq_off| / |theta_dot^am| per group: how much of the RAV command the
                # servo has realised
                "realised_upper": float(np.linalg.norm(ddq[up]) / np.linalg.norm(am[up])),
                "realised_legs": float(np.linalg.norm(ddq[lg]) / np.linalg.norm(am[lg])),
            }
        )
    return out


def attribute_sigma(
    robot: Robot, log, row: int, groups: dict[str, list[str]], edge: str = "toe"
) -> dict[str, float]:
    """sigma_3 (the smallest singular value of J_bar_omega) at logged ``row``, and with each group
    of joints put back to its value at the first row (the rest of the posture as logged): which
    joints' motion took the RAV level's authority away. Keys: 'as logged' and the group names."""
    import yaml

    stance_feet = yaml.safe_load(log.resolved_yaml)["stance"]["feet"]
    stance = tuple(robot.config.feet) if stance_feet == "both" else (stance_feet,)
    q = log["state/joint_positions"]
    names = list(robot.config.joints)

    def sigma3(q_j: np.ndarray) -> float:
        s = RobotState(
            log["state/base_position"][row],
            log["state/base_orientation"][row],
            q_j,
            np.zeros(3),
            np.zeros(3),
            np.zeros(robot.n),
        )
        return float(rav_authority(robot, robot.model.compute(s), stance, edge).sigma[-1])

    out = {"as logged": sigma3(q[row])}
    for name, joints in groups.items():
        idx = [names.index(j) for j in joints]
        qq = q[row].copy()
        qq[idx] = q[0][idx]
        out[name] = sigma3(qq)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m balancectl.studies.kanamiya2018.edge_roll authority SCENARIO.yaml [--rav-joints
    arms]``, ``... replay RUN.h5 [--every N]``, ``... attribute RUN.h5 --at T``, ``... split ON.h5
    OFF.h5``: the figures of the README's paragraph on eq. (22) (Kanamiya section)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m balancectl.studies.kanamiya2018.edge_roll")
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("authority")
    a.add_argument("scenario")
    a.add_argument("--rav-joints", default="torso_and_arms")
    r = sub.add_parser("replay")
    r.add_argument("log")
    r.add_argument("--every", type=int, default=10)
    at = sub.add_parser("attribute")
    at.add_argument("log")
    at.add_argument("--at", type=float, required=True, help="time [s] of the logged row")
    p = sub.add_parser("split")
    p.add_argument("on")
    p.add_argument("off")
    args = ap.parse_args(argv)
    commands = {
        "authority": _print_authority,
        "replay": _print_replay,
        "attribute": _print_attribute,
        "split": _print_split,
    }
    commands[args.cmd](args)
    return 0


def _print_authority(args: Any) -> None:
    """The RAV level's authority at the scenario's initial state."""
    from balancectl.model.robot import load_robot
    from balancectl.scenario.loader import load_scenario
    from balancectl.sim.initial import initial_state

    sc = load_scenario(args.scenario).scenario
    robot = load_robot(sc.robot)
    mq = robot.model.compute(initial_state(robot, sc))
    feet = tuple(robot.config.feet) if sc.stance.feet == "both" else (sc.stance.feet,)
    edge = sc.initial_state.foot_roll.edge if sc.initial_state.foot_roll else "toe"
    au = rav_authority(robot, mq, feet, edge, args.rav_joints)
    rm = roll_rate_map(mq, sole_edges(robot, mq, feet, edge))
    print(f"feet {feet}, RAV joints {args.rav_joints}: N(J_c)N(J_bar_m) rank {au.null_dim}")
    print(f"  singular values of J_bar_omega       {np.array2string(au.sigma, precision=3)}")
    print(f"  d phi_dot / d Delta omega_a          {au.roll_per_delta_omega.round(4)}")
    print(f"  -(a.I_C a)/I_e (closed form)          {au.reaction_ratio:.4f}")
    print(f"  a.I_C a, I_e [kg m^2]                 {au.inertia_com:.3f}, {au.inertia_edge:.3f}")
    print(f"  |J_bar_omega^+ a| [rad/s per rad/s]   {au.rate_per_delta_omega:.2f}")
    print(f"  stroke [rad of joints per rad roll]   {au.stroke_per_rad:.1f}")
    print(f"  |G N| roll rate per RAV joint rate    {au.roll_gain.round(4)}")
    print(f"  roll rate carried by the momentum     {rm.phi0.round(3)} rad/s")
    print(f"  free base rotations left by hinges    {rm.free_directions}")


def _print_replay(args: Any) -> None:
    """The roll rate along a log, split into what each level of eq. (15) commands."""
    from balancectl.log.reader import RunLog
    from balancectl.model.robot import load_robot

    robot = load_robot("icub")
    rp = replay(robot, RunLog(args.log))
    print(
        "t tilt roll_rate(plant) roll_rate(model) | G.th_c G.th_am G.th_n phi0 | "
        "sigma(J_bar_omega) | |G N| | sigma_min(J_c) | |th_am|"
    )
    for i in range(0, len(rp.t), args.every):
        print(
            f"{rp.t[i]:.3f} {rp.tilt[i, 0]:+.4f} {rp.roll_rate[i, 0]:+.3f} "
            f"{rp.roll_rate_model[i, 0]:+.3f} | {rp.roll_c[i, 0]:+.3f} {rp.roll_am[i, 0]:+.3f} "
            f"{rp.roll_n[i, 0]:+.3f} {rp.roll_momentum[i, 0]:+.3f} | "
            f"{np.array2string(rp.sigma[i], precision=3)} | {rp.roll_gain[i]:.4f} | "
            f"{rp.sigma_c[i]:.4f} | "
            f"{rp.rate_am[i]:.1f}"
        )
    k = int(np.argmin(rp.sigma[:, -1]))
    j = int(np.argmin(rp.sigma_c))
    g = int(np.argmin(rp.roll_gain))
    print(f"|G N| {rp.roll_gain[0]:.4f} at the start, min {rp.roll_gain[g]:.4f} at {rp.t[g]:.3f} s")
    print(
        f"min sigma_3 {rp.sigma[k, -1]:.3f} at {rp.t[k]:.3f} s; min sigma(J_c) "
        f"{rp.sigma_c[j]:.4f} at {rp.t[j]:.3f} s; max |th_am| {rp.rate_am.max():.1f} rad/s; "
        f"max |roll rate plant - model| {np.abs(rp.roll_rate - rp.roll_rate_model).max():.3f}"
    )
    before = rp.t < rp.t[j]
    if before.any():
        d = np.abs(rp.roll_rate - rp.roll_rate_model)[before].max()
        print(f"max |roll rate plant - model| before {rp.t[j]:.3f} s: {d:.4f} rad/s")


def _print_attribute(args: Any) -> None:
    """Which joint groups took the RAV level's authority at one logged row."""
    from balancectl.log.reader import RunLog
    from balancectl.model.robot import load_robot

    robot = load_robot("icub")
    log = RunLog(args.log)
    row = int(np.argmin(np.abs(log.time - args.at)))
    joints = list(robot.config.joints)
    groups = {
        "torso": [j for j in joints if j.startswith("torso")],
        "arms": [j for j in joints if "shoulder" in j or "elbow" in j],
        "knees": [j for j in joints if j.endswith("knee")],
        "legs": [j for j in joints if "hip" in j or "knee" in j or "ankle" in j],
    }
    for group, v in attribute_sigma(robot, log, row, groups).items():
        print(f"t {log.time[row]:.3f} sigma_3 {group}: {v:.3f}")


def _print_split(args: Any) -> None:
    """Two runs (RAV on and off) compared on the plant."""
    from balancectl.log.reader import RunLog
    from balancectl.model.robot import load_robot

    robot = load_robot("icub")
    on, off = RunLog(args.on), RunLog(args.off)
    for split in plant_split(robot, on, off, [2, 5, 10, 20, 30, 40]):
        print(" ".join(f"{k} {v:+.3f}" for k, v in split.items()))


if __name__ == "__main__":
    raise SystemExit(main())
