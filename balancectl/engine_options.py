"""What each plant engine accepts of a scenario's ``contact`` and servo options: one table read by
the scenario's validation (``balancectl validate`` and ``run`` refuse a scenario with file:line
before any engine starts) and by the plants themselves (sim/mujoco_plant.py).

* ``contact.restitution`` > 0: PyBullet only; MuJoCo's contact has no restitution coefficient
  (a bounce comes only from an underdamped solref).
* ``contact.contact_stiffness`` / ``contact_damping``: PyBullet's compliant contact, per contact
  point in N/m and N s/m; MuJoCo's direct stiffness is mass-normalised, per constraint row, so
  there is no equivalent in those units (refused rather than mapped to something else).
* ``controller.servo.type: rigid_engine``: the engine's own position servo, which only PyBullet
  has (POSITION_CONTROL; ``Plant.apply_position_servo``, tests/test_faults_cli.py pins the set to
  the plants that implement it).
"""

from __future__ import annotations

POSITION_SERVO_ENGINES = frozenset({"pybullet"})


def engine_option_issues(
    engine: str,
    restitution: float = 0.0,
    stiffness: float | None = None,
    damping: float | None = None,
    servo_type: str | None = None,
) -> list[tuple[str, str]]:
    """The options ``engine`` cannot honour, as (dotted key from the scenario's root, message)."""
    issues: list[tuple[str, str]] = []
    if engine == "mujoco":
        if restitution != 0.0:
            issues.append(
                (
                    "contact.restitution",
                    f"{restitution:g}: MuJoCo's contact has no restitution coefficient"
                    " (sim/mujoco_plant.py); use 0 with plant.engine: mujoco",
                )
            )
        for key, value in (("contact_stiffness", stiffness), ("contact_damping", damping)):
            if value is not None:
                issues.append(
                    (
                        f"contact.{key}",
                        f"{value:g}: PyBullet's compliant contact has no MuJoCo equivalent in"
                        " those units; the MuJoCo plant has one rigid-as-possible contact"
                        " (sim/mujoco_plant.py). Use plant.engine: pybullet, or null",
                    )
                )
    if servo_type == "rigid_engine" and engine not in POSITION_SERVO_ENGINES:
        issues.append(
            (
                "controller.servo.type",
                f"rigid_engine is the engine's own position servo, which plant.engine: {engine}"
                f" does not have (only {sorted(POSITION_SERVO_ENGINES)}); use type: pd",
            )
        )
    return issues
