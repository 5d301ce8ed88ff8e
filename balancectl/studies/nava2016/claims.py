"""Nava et al. 2016's claims as data: Figs. 1-5 (the momentum error goes to zero; the classical
controller's |q_j - q_j^d| grows while the corrected one settles, Lemma 2), each judged on a
section's runs (:data:`CASES`) by a rule fixed before the runs (:data:`RULES`).

A section is a ``balancectl compare`` of one scenario (:class:`Case`); each of its claims names the
variant it is judged on (``*``: every variant), the metric measured and the rule; the verdict names
the reading of Lemma 2 the run used (:data:`READINGS`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from balancectl.log import RunLog
from balancectl.studies.claims import ClaimSpec

# Rules (fixed before looking at results):
GROWTH_RATIO = 1.5  # "keeps growing": last per-period sample >= 1.5x the first one, slope > 0
SETTLED_SPREAD = 0.1  # "settles": the last 5 per-period samples within 10% of their mean ...
SETTLED_BOUND = 0.5  # ... and below 0.5 rad
MOMENTUM_ZERO = 0.05  # "goes to zero": RMS |H~| over the last third < 5% of max |H^d|

PERIOD = 1.0 / 0.3  # [s] the paper's CoM sinusoid
RAMP = 3.33  # [s] the public scenarios' ramp of the CoM reference


def joint_error(log: RunLog) -> np.ndarray:
    return np.linalg.norm(
        log["state/joint_positions"] - log["control/joint_positions_desired"], axis=1
    )


def per_period(log: RunLog, values: np.ndarray, period: float, t_from: float = 0.0) -> np.ndarray:
    """``values`` sampled once per period (at t = k period >= t_from), as the paper's forcing repeats."""
    t = log.time
    ks = np.arange(np.ceil(t_from / period), np.floor(t[-1] / period) + 1)
    idx = np.clip(np.searchsorted(t, ks * period - 1e-9), 0, len(t) - 1)
    return values[idx]


def grows(samples: np.ndarray) -> bool:
    if len(samples) < 3:
        return False
    slope = np.polyfit(np.arange(len(samples)), samples, 1)[0]
    return bool(slope > 0 and samples[-1] >= GROWTH_RATIO * samples[0])


def settles(samples: np.ndarray) -> bool:
    if len(samples) < 5:
        return False
    last = samples[-5:]
    mean = float(np.mean(last))
    return bool(
        np.max(np.abs(last - mean)) <= SETTLED_SPREAD * max(mean, 1e-3)
        and np.max(last) < SETTLED_BOUND
    )


def momentum_to_zero(log: RunLog) -> tuple[bool, float, float]:
    """(claim holds, RMS |H~| over the last third, max |H^d|)."""
    t = log.time
    H, Hd = log["momentum/centroidal"], log["momentum/desired"]
    late = t >= t[-1] * 2.0 / 3.0
    rms = float(np.sqrt(np.mean(np.sum((H - Hd)[late] ** 2, axis=1))))
    scale = float(np.max(np.linalg.norm(Hd, axis=1)))
    return rms < MOMENTUM_ZERO * scale, rms, scale


@dataclass(frozen=True)
class Measure:
    """What a run's log gives a claim: its status, the per-period joint error, the momentum."""

    status: str
    joint_error: np.ndarray  # [rad] |q_j - q_j^d| once per period
    momentum: tuple[bool, float, float]  # momentum_to_zero
    limit_fraction: float  # share of logged rows with a joint on a limit


# rule name -> verdict of a measure (the claims' words made numeric)
RULES: dict[str, Callable[[Measure], bool]] = {
    "goes_to_zero": lambda m: m.momentum[0],
    "grows": lambda m: grows(m.joint_error),
    "diverges_or_grows": lambda m: m.status == "diverged" or grows(m.joint_error),
    "settles": lambda m: m.status == "completed" and settles(m.joint_error),
    "settles_for_good": lambda m: (
        m.status == "completed" and settles(m.joint_error) and not grows(m.joint_error)
    ),
}


def measured(metric: str, m: Measure, limits: bool) -> str:
    """The figure a verdict shows, with units (``limits``: with the share of rows on a limit)."""
    if metric == "momentum_error":
        _, rms, scale = m.momentum
        text = (
            f"RMS |H~| over the last third {rms:.3g} vs max |H^d| {scale:.3g} "
            f"(rule < {MOMENTUM_ZERO:.0%})"
        )
    elif metric == "joint_error":
        s = m.joint_error
        fmt = ", ".join(f"{x:.3f}" for x in s[:: max(1, len(s) // 8)])
        text = f"status {m.status}; per-period |q_j - q_j^d| [rad]: {fmt}"
    else:
        raise KeyError(f"unknown metric {metric!r}; metrics: ['momentum_error', 'joint_error']")
    if limits:
        text += f"; joints on a limit in {100 * m.limit_fraction:.0f}% of the rows"
    return text


# How each run reads Lemma 2 (controller.postural; README, Nava): the name every verdict carries.
READINGS = {
    "classical": "classical (eqs. 12, 15c)",
    "corrected": "corrected, eq. (23) as printed",
    "paper": "corrected, eq. (23) as printed",
    "authors_matlab": "corrected as the authors ran it (MATLAB: damped N_Lambda at q_j(0))",
    "authors_simulink": "corrected as the authors ran it (Simulink: damped Lambda^+)",
    "diagonal": "corrected, integral (22) with diagonal gains (15c)",
}


@dataclass(frozen=True)
class Case:
    """One section: a compare of ``scenario`` over ``vary`` and the claims judged on it."""

    name: str
    scenario: str
    vary: str
    reproduces: str  # the paper figure(s) it reproduces
    claims: tuple[ClaimSpec, ...]
    duration: float = 60.0  # [s] at scale 1
    extra: tuple[str, ...] = ()  # --set of every run
    t_from: float = RAMP + PERIOD  # [s] the first per-period sample
    linearise: bool = False  # the appendix's eigenvalues of the scenario
    limits: bool = False  # the verdicts name the share of rows on a joint limit
    figures: tuple[tuple[str, str], ...] = ()  # (compare figure stem, caption)
    summaries: bool = False  # each variant's summary sheet


# The plants each Nava claim runs on (issue 21), as --set overrides: the ideal plant (the
# rigid-body model at 1 kHz, no joint damping: the authors' MATLAB simulator integrated it with
# ode15s, the controller evaluated continuously) and the authors' Gazebo plant (their 10 ms
# controller; the 2016 Gazebo iCub's 1 N m s/rad joint damping, which their controllers did not
# compensate). A case without a plant runs on its scenario's own (the authors' set-ups).
PLANTS: dict[str, tuple[str, ...]] = {
    "ideal": ("control_rate=1000", "plant.joint_damping=0"),
    "authors_gazebo": (
        "control_rate=100",
        "plant.joint_damping=1",
        "controller.compensate_joint_damping=false",
    ),
}


def on_plant(case: Case, plant: str) -> Case:
    """``case`` run on ``plant``: its overrides appended, its name suffixed (but the ideal
    plant's, which keeps the scenario's name), its figure captions renamed."""
    name = case.name if plant == "ideal" else f"{case.name}_{plant}"
    figures = tuple((stem, caption.replace(case.name, name, 1)) for stem, caption in case.figures)
    return replace(case, name=name, extra=(*case.extra, *PLANTS[plant]), figures=figures)


def with_plants(*cases: Case) -> tuple[Case, ...]:
    """Each case once per plant it runs on: the two-feet cases (the authors' Figs. 3, 5 came from
    Gazebo) on the ideal and the authors' Gazebo plant, the one-foot cases (from their MATLAB
    simulator) on the ideal one, the authors' set-ups (``nava_authors_*``) on their own."""
    out: list[Case] = []
    for case in cases:
        if case.name.startswith("nava_authors"):
            out.append(case)
            continue
        out.append(on_plant(case, "ideal"))
        if "two_feet" in case.name:
            out.append(on_plant(case, "authors_gazebo"))
    return tuple(out)


CLASSICAL_CORRECTED = "controller.variant=classical,corrected"
READING_FORMS = "controller.postural=paper,authors_matlab,diagonal"
_ZERO = "the momentum error goes to zero"


def _public(name: str, reproduces: str, claims: tuple[ClaimSpec, ...], **kw) -> Case:
    pair = "(classical vs corrected)"
    figs = tuple(
        (s, f"{name}: {s.replace('_', ' ')} {pair}") for s in ("compare_errors", "compare_com")
    )
    return Case(
        name,
        f"{name}.yaml",
        CLASSICAL_CORRECTED,
        reproduces,
        claims,
        figures=figs,
        summaries=True,
        **kw,
    )


def _explanation(name: str, what: str, reproduces: str) -> Case:
    """The runs that test the README's explanation of the corrected controller's disagreement,
    each removing one cause ``what`` (their claims are the paper's own predictions)."""
    src = f"README (explanation), {what}"
    return _public(
        name,
        f"not in the paper: {reproduces} (the README's explanation of Figs. 1, 4)",
        (
            ClaimSpec(src, _ZERO, "*", "momentum_error", "goes_to_zero"),
            ClaimSpec(
                src,
                "|q_j - q_j^d(t)| keeps growing (unstable zero dynamics, Fig. 2)",
                "classical",
                "joint_error",
                "grows",
            ),
            ClaimSpec(
                src,
                "|q_j - q_j^d(t)| settles (Lemma 2, Fig. 4)",
                "corrected",
                "joint_error",
                "settles_for_good",
            ),
        ),
    )


def _readings(name: str, scenario: str, reproduces: str, zero: str, settle: str) -> Case:
    return Case(
        name,
        scenario,
        READING_FORMS,
        reproduces,
        (
            ClaimSpec(zero, _ZERO, "*", "momentum_error", "goes_to_zero"),
            ClaimSpec(settle, "|q_j - q_j^d| settles", "*", "joint_error", "settles"),
        ),
        extra=("controller.variant=corrected",),
        t_from=PERIOD,
        limits=True,
        figures=(("compare_errors", f"{name}: joint and momentum errors per reading"),),
    )


_GROWS = "|q_j - q_j^d| keeps growing (unstable zero dynamics)"
_SETTLES = "|q_j - q_j^d| settles (Lemma 2)"


def _authors(name: str, reproduces: str, zero: str, grows: str, settles: str, form: str) -> Case:
    """The authors' own set-up (``scenarios/NAME.yaml``: their gains, ramp, posture, plant),
    classical against corrected in their form ``form`` of Lemma 2."""
    return Case(
        name,
        f"{name}.yaml",
        CLASSICAL_CORRECTED,
        reproduces,
        (
            ClaimSpec(zero, _ZERO, "classical", "momentum_error", "goes_to_zero"),
            ClaimSpec(grows, "|q_j - q_j^d| keeps growing", "classical", "joint_error", "grows"),
            ClaimSpec(zero, _ZERO, "corrected", "momentum_error", "goes_to_zero", reading=form),
            ClaimSpec(
                settles,
                "|q_j - q_j^d| settles",
                "corrected",
                "joint_error",
                "settles",
                reading=form,
            ),
        ),
        t_from=PERIOD,
        limits=True,
        figures=(("compare_errors", f"{name}: joint and momentum errors per reading"),),
    )


# Every Nava section, in the demo's order, each on the plants it runs on (with_plants).
CASES: tuple[Case, ...] = with_plants(
    _public(
        "nava_one_foot",
        "Figs. 1, 2, 4",
        (
            ClaimSpec("Nava Fig. 1", _ZERO, "*", "momentum_error", "goes_to_zero"),
            ClaimSpec("Nava Fig. 2", _GROWS, "classical", "joint_error", "grows"),
            ClaimSpec("Nava Fig. 4", _SETTLES, "corrected", "joint_error", "settles"),
        ),
        linearise=True,
    ),
    _public(
        "nava_one_foot_uneven",
        "Sec. III (unstable zero dynamics)",
        (
            ClaimSpec(
                "Nava Sec. III",
                "diverges (gains beyond the instability threshold)",
                "classical",
                "joint_error",
                "diverges_or_grows",
            ),
            ClaimSpec("Nava Lemma 2", _SETTLES, "corrected", "joint_error", "settles"),
        ),
        duration=20.0,
        linearise=True,
    ),
    _public(
        "nava_two_feet",
        "Figs. 3, 5",
        (
            ClaimSpec("Nava Fig. 3/5", _ZERO, "*", "momentum_error", "goes_to_zero"),
            ClaimSpec("Nava Fig. 3", _GROWS, "classical", "joint_error", "grows"),
            ClaimSpec("Nava Fig. 5", _SETTLES, "corrected", "joint_error", "settles"),
        ),
    ),
    _explanation(
        "nava_one_foot_follow_com", "q_j^d follows the CoM", "q_j^d follows the CoM reference"
    ),
    _explanation("nava_one_foot_no_limits", "joint limits off", "PyBullet's joint limits off"),
    _readings(
        "nava_one_foot_readings",
        "nava_one_foot.yaml",
        "Figs. 1, 4 per reading of Lemma 2 (public gains)",
        "Nava Fig. 1",
        "Nava Fig. 4",
    ),
    _readings(
        "nava_two_feet_readings",
        "nava_two_feet.yaml",
        "Fig. 5 per reading of Lemma 2 (public gains)",
        "Nava Fig. 5",
        "Nava Fig. 5",
    ),
    _authors(
        "nava_authors_one_foot",
        "Figs. 1, 2, 4 in the authors' one-foot set-up (their gains, ramp, posture; corrected = "
        "their MATLAB form; their MATLAB simulator's plant: 1 kHz here, no joint damping)",
        "Nava Fig. 1",
        "Nava Fig. 2",
        "Nava Fig. 4",
        "authors_matlab",
    ),
    _authors(
        "nava_authors_two_feet",
        "Figs. 3, 5 in the authors' two-feet set-up on their plant (their Simulink gains, form, "
        "posture, ramp; 100 Hz, the 2016 Gazebo iCub's 1 N m s/rad joint damping, uncompensated)",
        "Nava Fig. 5",
        "Nava Fig. 3",
        "Nava Fig. 5",
        "authors_simulink",
    ),
)
