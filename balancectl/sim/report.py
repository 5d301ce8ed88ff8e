"""``balancectl model info``: what the robot is, and how well Pinocchio and each engine agree on it
(in sim/, as it builds plants)."""

from __future__ import annotations

import numpy as np

from balancectl.model.robot import load_robot


def model_report(
    robot_name: str, n_states: int = 5, seed: int = 0, engines: tuple[str, ...] = ("pybullet",)
) -> dict:
    """Joints, mass, home CoM, sole frames and the agreement figures of each engine, as plain data."""
    from balancectl.sim.agreement import agreement_report

    robot = load_robot(robot_name)
    cfg = robot.config
    s = robot.standing_state()
    mq = robot.model.compute(s)
    feet = {
        side: {
            "link": f.link,
            "frame": f.sole_frame,
            "position_home": mq.feet[side].p.round(6).tolist(),
            "rectangle": [
                f.rectangle.x_min,
                f.rectangle.x_max,
                f.rectangle.y_min,
                f.rectangle.y_max,
            ],
        }
        for side, f in cfg.feet.items()
    }
    return {
        "robot": cfg.name,
        "urdf_source": str(robot.urdf.source),
        "urdf_prepared": str(robot.urdf.path),
        "removed_links": len(robot.urdf.removed_links),
        "locked_joints": list(robot.urdf.locked_joints),
        "joints": cfg.joints,
        "home_posture_deg": [cfg.home_posture[j] for j in cfg.joints],
        "torque_limits": cfg.tau_max.tolist(),
        "mass": robot.model.mass,
        "com_home": mq.p_com.round(6).tolist(),
        "base_home": {
            "position": s.p_base.round(6).tolist(),
            "quat_xyzw": s.quat_world_base.round(6).tolist(),
        },
        "feet": feet,
        "agreement": {
            engine: agreement_report(robot, n_states=n_states, seed=seed, engine=engine).as_dict()
            for engine in engines
        },
    }


def format_report(r: dict) -> str:
    lines = [
        f"robot {r['robot']}  (URDF {r['urdf_source']})",
        f"  prepared URDF {r['urdf_prepared']}: {r['removed_links']} inertia-less links removed, "
        f"locked joints {', '.join(r['locked_joints']) or 'none'}",
        f"  {len(r['joints'])} controlled joints:",
    ]
    for name, q, t in zip(r["joints"], r["home_posture_deg"], r["torque_limits"], strict=True):
        lines.append(f"    {name:<18} home {q:8.2f} deg   |tau| <= {t:5.1f} N m")
    lines += [
        f"  total mass {r['mass']:.4f} kg",
        f"  CoM at home [m] {np.array(r['com_home'])}",
        f"  base at home [m] {np.array(r['base_home']['position'])}  quat xyzw {np.array(r['base_home']['quat_xyzw'])}",
    ]
    for side, f in r["feet"].items():
        lines.append(
            f"  {side} sole {f['frame']} on {f['link']} at {np.array(f['position_home'])} m, "
            f"rectangle x [{f['rectangle'][0]}, {f['rectangle'][1]}] y [{f['rectangle'][2]}, {f['rectangle'][3]}] m"
        )
    for engine, a in r["agreement"].items():
        lines += _agreement_lines(engine, a)
    return "\n".join(lines)


def _agreement_lines(engine: str, a: dict) -> list[str]:
    return [
        f"  Pinocchio vs {engine} over {a['n_states']} random states:",
        f"    mass                       {a['mass_pinocchio']:.6f} vs {a['mass_engine']:.6f} kg",
        f"    CoM                        max error {a['com_error_max']:.1e} m",
        f"    joint mass matrix          max rel. error {a['joint_mass_matrix_rel_error_max']:.1e}",
        f"    full M (kinetic energy)    max rel. error {a['kinetic_energy_rel_error_max']:.1e}",
        f"    gravity torques            max rel. error {a['gravity_rel_error_max']:.1e}",
        f"    one step vs ABA (joints)   max rel. error {a['aba_joint_rel_error_max']:.1e}",
        f"    one step vs ABA (from rest, base too) {a['aba_full_rel_error_max']:.1e}",
        f"    state round trip           max error {a['round_trip_error_max']:.1e}",
        f"    free-flight momentum drift over 0.5 s: {a['free_flight_drift_dt1ms']:.2e} (dt 1 ms), "
        f"{a['free_flight_drift_dt05ms']:.2e} (dt 0.5 ms)",
    ]
