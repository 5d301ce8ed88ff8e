"""Kanamiya 2018's claims as data: Sec. 6 (eq. 19 keeps the centroidal angular momentum near zero,
eq. 20 the coupling one) and Sec. 7 (a foot roll under way: without the RAV term the robot falls,
the collocated RAV input of eq. 22 brings the feet back flat, the non-collocated one of eq. 21
rocks). Each is judged on an ensemble of perturbed runs (:data:`ENSEMBLE` seeded runs per variant,
joint angles perturbed by N(0, PERTURBATION^2) [rad]: the foot-roll and double-stance runs are
chaotic, a 1e-12 rad change grows to millimetres) by a rule fixed before the runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from balancectl.log import RunLog
from balancectl.model.rotations import quat_to_matrix
from balancectl.studies.claims import ClaimSpec

# Rules (fixed before looking at results):
FACTOR = 20.0  # RAV modes: each beats the other on its own quantity by >= 20x (RMS after 1 s)
FLAT_DEG = 0.5  # a sole is "flat" below 0.5 deg of tilt

ENSEMBLE = 3  # seeded runs per variant
PERTURBATION = 1e-4  # [rad] initial_state.perturbation of every run


def rms_after(log: RunLog, values: np.ndarray, t0: float = 1.0) -> float:
    """RMS of the norm of ``values`` (T, k) over t >= t0 (the whole run if it is shorter)."""
    keep = log.time >= min(t0, float(log.time[-1]) / 2.0)
    return float(np.sqrt(np.mean(np.sum(np.atleast_2d(values.T).T[keep] ** 2, axis=-1))))


def sole_tilt_deg(log: RunLog, side: str) -> np.ndarray:
    """Angle between each sole's z axis and the world z axis [deg], per logged row."""
    quats = log[f"contacts/{side}/sole_pose"][:, 3:]
    return np.degrees([np.arccos(np.clip(quat_to_matrix(q)[2, 2], -1.0, 1.0)) for q in quats])


def lift_offs(log: RunLog, side: str) -> int:
    """Times the foot went from in contact to out of contact."""
    c = log[f"contacts/{side}/in_contact"].astype(int)
    return int(np.sum(np.diff(c) == -1))


def time_to_flat(log: RunLog, sides: list[str]) -> float:
    """First time [s] from which every sole stays flat (< FLAT_DEG) to the end; nan if never."""
    tilt = np.max([sole_tilt_deg(log, s) for s in sides], axis=0)
    bad = np.nonzero(tilt >= FLAT_DEG)[0]
    if len(bad) == 0:
        return 0.0
    if bad[-1] == len(tilt) - 1:
        return float("nan")
    return float(log.time[bad[-1] + 1])


@dataclass(frozen=True)
class Case:
    """One section: an ensemble compare of ``scenario`` over ``vary`` and its claims."""

    name: str
    scenario: str
    vary: str
    title: str
    reproduces: str
    stance: str  # what every verdict names with the actuator and the ensemble size
    sides: tuple[str, ...]  # the soles whose tilt is measured
    duration: float  # [s] at scale 1
    claims: tuple[ClaimSpec, ...]


RAV_MODES = Case(
    "ramv_rav_modes",
    "ramv_rav_modes.yaml",
    "controller.rav=zero_angular_momentum,reaction_null_space",
    "Kanamiya 2018 — RAV modes, eq. (19) vs eq. (20)",
    "Sec. 6",
    "double stance",
    ("left", "right"),
    6.0,
    (
        ClaimSpec(
            "Kanamiya eq. (19)",
            "zero_angular_momentum keeps the centroidal angular momentum near zero",
            "zero_angular_momentum",
            "|l_C|",
            "beats_the_other_mode",
        ),
        ClaimSpec(
            "Kanamiya eq. (20)",
            "reaction_null_space keeps the coupling angular momentum near zero",
            "reaction_null_space",
            "|H_C dtheta|",
            "beats_the_other_mode",
        ),
    ),
)

_ROLL_VARY = "controller.rav=off,roll_noncollocated,roll_collocated"
_ROLL_CLAIMS = (
    ClaimSpec(
        "Kanamiya Sec. 7", "without the RAV term the rolling robot falls", "off", "status", "falls"
    ),
    ClaimSpec(
        "Kanamiya eq. (22)",
        "collocated RAV input: the feet return flat for good and the robot stands",
        "roll_collocated",
        "time_to_flat",
        "recovers",
    ),
    ClaimSpec(
        "Kanamiya eq. (21) (= eq. (19) here: constant base reference)",
        "non-collocated RAV input: rocking that does not converge",
        "roll_noncollocated",
        "time_to_flat",
        "does_not_recover",
    ),
)
FOOT_ROLL = tuple(
    Case(
        name,
        f"{name}.yaml",
        _ROLL_VARY,
        f"Kanamiya 2018 — foot roll under way, {stance}",
        "Sec. 7, Fig. 1 (a roll towards a fall)",
        stance,
        sides,
        5.0,
        _ROLL_CLAIMS,
    )
    for name, stance, sides in (
        ("ramv_foot_roll", "double stance", ("left", "right")),
        ("ramv_foot_roll_single", "single stance", ("left",)),
    )
)
CASES: tuple[Case, ...] = (RAV_MODES, *FOOT_ROLL)
