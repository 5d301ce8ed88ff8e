"""``make demo``: the main job. Reproduces both papers' results from a fresh clone into
results/demo/, with ``index.md`` and ``index.html`` showing each figure beside the paper figure it
reproduces, the key numbers and, for each claim, whether the simulation agrees (rules in
:mod:`balancectl.analysis.claims`, fixed before the runs).

Every claim is checked on each engine of :data:`ENGINES` (``BALANCECTL_DEMO_ENGINES``, comma
separated, overrides it): the sections run once per engine (the first engine's files in
results/demo/, the others' in results/demo/<engine>/), and the claims table has one verdict column
per engine and a column "engines agree". RAM/V's joint servo is the PD servo of
sim/actuator.py, through each plant's torque input, so the Kanamiya sections run on every engine
too (PyBullet's own rigid servo, ``rigid_engine``, is not in the demo).

Sections: the model report; Nava et al. 2016 one foot (Figs. 1, 2, 4, with the appendix's
eigenvalues), uneven postural gains, two feet (Figs. 3, 5); Kanamiya 2018 RAV modes (Sec. 6) and
foot-roll recovery (Sec. 7); a rendered replay. Every run goes through ``balancectl compare``'s
engine, one process per core. ``BALANCECTL_DEMO_SCALE`` (default 1) scales the simulated durations
(the tests run the demo at a small scale).
"""

from __future__ import annotations

import html
import json
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from balancectl.paths import results_dir, scenarios_dir


@dataclass
class Section:
    title: str
    paper: str  # which paper figure(s) this reproduces
    text: list[str] = field(default_factory=list)  # markdown paragraphs / tables
    figures: list[tuple[str, Path]] = field(default_factory=list)  # (caption, file)
    claims: list = field(default_factory=list)
    engine: str = ""  # the plant engine of its runs (set by main)
    plant: str = ""  # the plant of its runs: control rate, joint damping (plant_label)


# The engines every claim is checked on. ENGINE is the one the sections run on now: _compare
# passes it as plant.engine.
ENGINES = ("pybullet", "mujoco")
ENGINE: str | None = None


def _engines() -> list[str]:
    names = os.environ.get("BALANCECTL_DEMO_ENGINES", ",".join(ENGINES))
    return [e.strip() for e in names.split(",") if e.strip()]


# The plants each Nava claim runs on (issue 21): the ideal plant (the rigid-body model, 1 kHz, no
# joint damping: the authors' custom MATLAB simulator integrated it with ode15s, the controller
# evaluated continuously) and the authors' Gazebo plant (their 10 ms controller, the 2016 Gazebo
# iCub's 1 N m s/rad joint damping, which their controllers did not compensate). None: the
# scenario's own plant (the authors' set-ups, scenarios/nava_authors_*.yaml).
NAVA_PLANTS: dict[str | None, tuple[str, ...]] = {
    "ideal": ("control_rate=1000", "plant.joint_damping=0"),
    "authors_gazebo": (
        "control_rate=100",
        "plant.joint_damping=1",
        "controller.compensate_joint_damping=false",
    ),
    None: (),
}


def _with_plants(*cases):
    """Each Nava case once per plant it runs on, the plant's name appended: the two-feet cases
    (the authors' Figs. 3, 5 came from Gazebo) on the ideal and the authors' Gazebo plant, the
    one-foot cases (from their MATLAB simulator) on the ideal one, the authors' set-ups on their
    own scenario's plant."""
    for case in cases:
        name = case[0]
        if name.startswith("nava_authors"):
            yield (*case, None)
        else:
            yield (*case, "ideal")
            if "two_feet" in name:
                yield (*case, "authors_gazebo")


def _run_name(name: str, plant: str | None) -> str:
    return name if plant in (None, "ideal") else f"{name}_{plant}"


def plant_label(log_path: Path) -> str:
    """A run's plant as its log records it: control rate, joint damping D and, for a controller
    with the option, whether it compensates D (e.g. '100 Hz, D = 1 N m s/rad, uncompensated')."""
    import yaml

    from balancectl.log import RunLog

    with RunLog(log_path) as log:
        rate = 1.0 / float(log.attrs["dt_control"])
        values = sorted(set(json.loads(log.attrs.get("joint_damping_values", "{}")).values()))
        controller = (yaml.safe_load(log.resolved_yaml) or {}).get("controller", {})
    if not values or values == [0.0]:
        damping = "no joint damping"
    elif len(values) == 1:
        damping = f"D = {values[0]:g} N m s/rad"
    else:
        damping = f"D = {values[0]:g}..{values[-1]:g} N m s/rad"
    if "compensate_joint_damping" in controller and damping != "no joint damping":
        damping += ", compensated" if controller["compensate_joint_damping"] else ", uncompensated"
    return f"{rate:g} Hz, {damping}"


def _scale() -> float:
    return float(os.environ.get("BALANCECTL_DEMO_SCALE", "1"))


def _compare(
    name: str, scenario: str, vary: str, out: Path, duration: float, extra: Sequence[str] = ()
):
    from balancectl.experiments.compare import compare_scenario

    sets = [f"duration={duration * _scale():.6g}", *extra]
    if ENGINE is not None:
        sets.append(f"plant.engine={ENGINE}")
    result = compare_scenario(
        scenarios_dir() / scenario, [vary], sets, out / name, force=True, formats=("png",)
    )
    logs = {o.variant.label.split("=", 1)[-1]: o.variant.log_path for o in result.outcomes}
    return result, logs


def _summary_figure(log_path: Path, out: Path, stem: str) -> Path:
    from balancectl.analysis.plots import figures, save_figures
    from balancectl.log import RunLog

    with RunLog(log_path) as log:
        figs = figures(log, only=["summary"])
        return save_figures({stem: figs["summary"]}, out, ["png"])[0]


def tilt_overlay(logs: dict[str, Path], path: Path, title: str) -> Path:
    """Max sole tilt of the two feet over time, one line per run (Kanamiya Sec. 7's measure)."""
    from matplotlib.figure import Figure

    from balancectl.analysis import claims as C
    from balancectl.log import RunLog

    fig = Figure(figsize=(8, 3.6), layout="constrained")
    ax = fig.add_subplot()
    for label, log_path in logs.items():
        with RunLog(log_path) as log:
            tilt = np.max([C.sole_tilt_deg(log, s) for s in ("left", "right")], axis=0)
            ax.plot(log.time, tilt, lw=1.2, label=f"{label} ({log.status})")
    ax.axhline(C.FLAT_DEG, color="k", lw=0.8, ls=":", label=f"flat ({C.FLAT_DEG} deg)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("max sole tilt [deg]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path


def momentum_split_overlay(logs: dict[str, Path], path: Path) -> Path:
    """|l_C| (centroidal angular momentum) and |H_C dtheta| (coupling part, eq. 2) per RAV mode."""
    from matplotlib.figure import Figure

    from balancectl.log import RunLog

    fig = Figure(figsize=(8, 4.4), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    for label, log_path in logs.items():
        with RunLog(log_path) as log:
            axes[0].semilogy(
                log.time,
                np.linalg.norm(log["momentum/centroidal"][:, 3:], axis=1) + 1e-9,
                label=label,
            )
            axes[1].semilogy(
                log.time, np.linalg.norm(log["controller/l_coupling"], axis=1) + 1e-9, label=label
            )
    axes[0].set_ylabel("|l_C| [kg m^2/s]")
    axes[1].set_ylabel("|H_C dtheta| [kg m^2/s]")
    axes[1].set_xlabel("time [s]")
    axes[0].set_title("ramv_rav_modes: centroidal (top) and coupling (bottom) angular momentum")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path


def _table(result) -> str:
    keys = [
        "status",
        "t_end",
        "joint_error_norm_end",
        "joint_error_norm_max",
        "com_error_rms",
        "momentum_error_rms",
        "joint_limit_fraction",
    ]
    rows = ["| run | " + " | ".join(keys) + " |", "|" + " --- |" * (len(keys) + 1)]
    for i, run in enumerate(result.table.runs):
        cells = []
        for k in keys:
            v = result.table.value(i, k)
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        rows.append(f"| {run.label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _compared(
    sec: Section,
    name: str,
    scenario: str,
    vary: str,
    out: Path,
    duration: float,
    extra: Sequence[str] = (),
):
    """_compare, with its command and metrics table appended to the section's text and its
    plant recorded."""
    result, logs = _compare(name, scenario, vary, out, duration, extra)
    sets = "".join(f" --set {e}" for e in extra)
    sec.text.append(
        f"`balancectl compare scenarios/{scenario} --vary {vary}{sets}`:\n\n" + _table(result)
    )
    sec.plant = plant_label(next(iter(logs.values())))
    return result, logs


def _eigen_text(res: dict) -> str:
    lines = [
        "| variant | spectral abscissa [1/s] | zero eigenvalues (abs < 1e-6) | Hurwitz |",
        "| --- | --- | --- | --- |",
    ]
    for name, c in res["controllers"].items():
        zeros = sum(1 for re, im in c["eigenvalues"] if abs(re) < 1e-6 and abs(im) < 1e-6)
        lines.append(
            f"| {name} | {c['spectral_abscissa']:+.4f} | {zeros} | {'yes' if c['spectral_abscissa'] < 0 else 'no'} |"
        )
    return "\n".join(lines)


# The runs that test the README's explanation of the corrected controller's disagreement, each with
# what it removes of the cause (their claims are the paper's own predictions).
BEYOND = {
    "nava_one_foot_follow_com": "q_j^d follows the CoM",
    "nava_one_foot_no_limits": "joint limits off",
}


# How each run reads Lemma 2 (controller.postural; README, Nava): the name every verdict carries.
READINGS = {
    "classical": "classical (eqs. 12, 15c)",
    "corrected": "corrected, eq. (23) as printed",
    "paper": "corrected, eq. (23) as printed",
    "authors_matlab": "corrected as the authors ran it (MATLAB: damped N_Lambda at q_j(0))",
    "authors_simulink": "corrected as the authors ran it (Simulink: damped Lambda^+)",
    "diagonal": "corrected, integral (22) with diagonal gains (15c)",
}


def _reading(label: str) -> str:
    return READINGS.get(label, label)


def nava_sections(out: Path) -> list[Section]:
    from balancectl.analysis import claims as C
    from balancectl.analysis.linearize import analyze
    from balancectl.log import RunLog
    from balancectl.scenario import load_scenario

    period, ramp = 1.0 / 0.3, 3.33
    t_from = ramp + period
    sections = []
    vary = "controller.variant=classical,corrected"
    for name, scenario, duration, figs, plant in _with_plants(
        ("nava_one_foot", "nava_one_foot.yaml", 60.0, "Figs. 1, 2, 4"),
        (
            "nava_one_foot_uneven",
            "nava_one_foot_uneven.yaml",
            20.0,
            "Sec. III (unstable zero dynamics)",
        ),
        ("nava_two_feet", "nava_two_feet.yaml", 60.0, "Figs. 3, 5"),
        (
            "nava_one_foot_follow_com",
            "nava_one_foot_follow_com.yaml",
            60.0,
            "not in the paper: q_j^d follows the CoM reference (the README's explanation of Figs. 1, 4)",
        ),
        (
            "nava_one_foot_no_limits",
            "nava_one_foot_no_limits.yaml",
            60.0,
            "not in the paper: PyBullet's joint limits off (the README's explanation of Figs. 1, 4)",
        ),
    ):
        beyond = BEYOND.get(name)  # the explanation's tests: the paper's predictions again
        run_name = _run_name(name, plant)
        print(f"[demo] {run_name}: classical vs corrected, {duration * _scale():g} s each")
        sec = Section(f"Nava et al. 2016 — {run_name}", figs)
        if "two_feet" not in name and not beyond:
            res = analyze(load_scenario(scenarios_dir() / scenario).scenario)
            sec.text.append(
                "Linearisation about (q_j^d, 0), left foot welded (`balancectl analyze scenarios/"
                f"{scenario}`):\n\n" + _eigen_text(res)
            )
        result, logs = _compared(sec, run_name, scenario, vary, out, duration, NAVA_PLANTS[plant])
        for f in result.written:
            if f.suffix == ".png" and f.stem in ("compare_errors", "compare_com"):
                sec.figures.append(
                    (f"{run_name}: {f.stem.replace('_', ' ')} (classical vs corrected)", f)
                )
        samples = {}
        for variant, path in logs.items():
            sec.figures.append(
                (
                    f"{name}, {variant}: summary",
                    _summary_figure(path, out / run_name, f"summary_{variant}"),
                )
            )
            with RunLog(path) as log:
                samples[variant] = C.per_period(log, C.joint_error(log), period, t_from)
                ok, rms, scale = C.momentum_to_zero(log)
                if name != "nava_one_foot_uneven":
                    source = f"Nava Fig. {'1' if 'one' in name else '3/5'}"
                    sec.claims.append(
                        C.Claim(
                            f"README (explanation), {beyond}" if beyond else source,
                            f"{_reading(variant)}: the momentum error goes to zero",
                            f"RMS |H~| over the last third {rms:.3g} vs max |H^d| {scale:.3g} "
                            f"(rule < {C.MOMENTUM_ZERO:.0%})",
                            ok,
                        )
                    )
                status = log.status
            s = samples[variant]
            fmt = ", ".join(f"{x:.3f}" for x in s[:: max(1, len(s) // 8)])
            if beyond:  # the paper's predictions again, with the cause of the disagreement removed
                if variant == "classical":
                    claim = "|q_j - q_j^d(t)| keeps growing (unstable zero dynamics, Fig. 2)"
                    ok = C.grows(s)
                else:
                    claim = "|q_j - q_j^d(t)| settles (Lemma 2, Fig. 4)"
                    ok = status == "completed" and C.settles(s) and not C.grows(s)
                fig = f"README (explanation), {beyond}"
            elif variant == "classical":
                claim = "|q_j - q_j^d| keeps growing (unstable zero dynamics)"
                if name == "nava_one_foot_uneven":
                    ok = status == "diverged" or C.grows(s)
                    claim = "diverges (gains beyond the instability threshold)"
                else:
                    ok = C.grows(s)
                fig = {"nava_one_foot": "Fig. 2", "nava_two_feet": "Fig. 3"}.get(name, "Sec. III")
            else:
                claim = "|q_j - q_j^d| settles (Lemma 2)"
                ok = status == "completed" and C.settles(s)
                fig = {"nava_one_foot": "Fig. 4", "nava_two_feet": "Fig. 5"}.get(name, "Lemma 2")
            sec.claims.append(
                C.Claim(
                    fig if beyond else f"Nava {fig}",
                    f"{_reading(variant)}: {claim}",
                    f"status {status}; per-period |q_j - q_j^d| [rad]: {fmt}",
                    ok,
                )
            )
        sections.append(sec)
    return sections


def nava_reading_sections(out: Path) -> list[Section]:
    """Figs. 1-5 per reading of Lemma 2 (controller.postural), with the share of rows on a joint
    limit: eq. (23) as printed, the authors' MATLAB form, the integral correction alone; and the
    authors' own one-foot set-up (their gains, ramp and start posture), classical vs their form."""
    from balancectl.analysis import claims as C
    from balancectl.log import RunLog

    period = 1.0 / 0.3
    forms = "controller.postural=paper,authors_matlab,diagonal"
    cases = (
        (
            "nava_one_foot_readings",
            "nava_one_foot.yaml",
            forms,
            ("controller.variant=corrected",),
            "Figs. 1, 4 per reading of Lemma 2 (public gains)",
            {"momentum": "Nava Fig. 1", "settles": "Nava Fig. 4"},
        ),
        (
            "nava_two_feet_readings",
            "nava_two_feet.yaml",
            forms,
            ("controller.variant=corrected",),
            "Fig. 5 per reading of Lemma 2 (public gains)",
            {"momentum": "Nava Fig. 5", "settles": "Nava Fig. 5"},
        ),
        (
            "nava_authors_one_foot",
            "nava_authors_one_foot.yaml",
            "controller.variant=classical,corrected",
            (),
            "Figs. 1, 2, 4 in the authors' one-foot set-up (their gains, ramp, posture; "
            "corrected = their MATLAB form)",
            {"momentum": "Nava Fig. 1", "settles": "Nava Fig. 4", "grows": "Nava Fig. 2"},
        ),
        (
            "nava_authors_two_feet",
            "nava_authors_two_feet.yaml",
            "controller.variant=classical,corrected",
            (),
            "Figs. 3, 5 in the authors' two-feet set-up on their plant (their Simulink gains and "
            "form, posture, ramp; corrected = their Simulink form)",
            {"momentum": "Nava Fig. 5", "settles": "Nava Fig. 5", "grows": "Nava Fig. 3"},
        ),
    )
    sections = []
    for name, scenario, vary, extra, title, figs, plant in _with_plants(*cases):
        duration = 60.0
        name, extra = _run_name(name, plant), (*extra, *NAVA_PLANTS[plant])
        print(f"[demo] {name}: {vary}, {duration * _scale():g} s each", flush=True)
        sec = Section(f"Nava et al. 2016 — {name}", title)
        result, logs = _compare(name, scenario, vary, out, duration, extra)
        sec.plant = plant_label(next(iter(logs.values())))
        sec.text.append(
            f"`balancectl compare scenarios/{scenario} --vary {vary}"
            + "".join(f" --set {e}" for e in extra)
            + "`:\n\n"
            + _table(result)
        )
        for f in result.written:
            if f.suffix == ".png" and f.stem == "compare_errors":
                sec.figures.append((f"{name}: joint and momentum errors per reading", f))
        for label, path in logs.items():
            authors_form = {
                "nava_authors_one_foot": "authors_matlab",
                "nava_authors_two_feet": "authors_simulink",
            }
            reading = _reading(
                authors_form[name] if name in authors_form and label == "corrected" else label
            )
            with RunLog(path) as log:
                s = C.per_period(log, C.joint_error(log), period, period)
                ok, rms, scale = C.momentum_to_zero(log)
                status = log.status
                limit = float(log.metrics.get("joint_limit_fraction", float("nan")))
            fmt = ", ".join(f"{x:.3f}" for x in s[:: max(1, len(s) // 8)])
            where = f"joints on a limit in {100 * limit:.0f}% of the rows"
            sec.claims.append(
                C.Claim(
                    figs["momentum"],
                    f"{reading}: the momentum error goes to zero",
                    f"RMS |H~| over the last third {rms:.3g} vs max |H^d| {scale:.3g} "
                    f"(rule < {C.MOMENTUM_ZERO:.0%}); {where}",
                    ok,
                )
            )
            if label == "classical":
                statement, ok, fig = "|q_j - q_j^d| keeps growing", C.grows(s), figs["grows"]
            else:
                statement = "|q_j - q_j^d| settles"
                ok, fig = status == "completed" and C.settles(s), figs["settles"]
            sec.claims.append(
                C.Claim(
                    fig,
                    f"{reading}: {statement}",
                    f"status {status}; per-period |q_j - q_j^d| [rad]: {fmt}; {where}",
                    ok,
                )
            )
        sections.append(sec)
    return sections


def _factor_claim(source: str, statement: str, quantity: str, own: float, other: float):
    """A RAV mode keeps ``quantity`` near zero: its RMS ``own`` beats the other mode's ``other``
    by claims.FACTOR or more."""
    from balancectl.analysis import claims as C

    return C.Claim(
        source,
        statement,
        f"RMS {quantity} {own:.3g} vs {other:.3g} kg m^2/s "
        f"(ratio {other / max(own, 1e-12):.0f}, rule >= {C.FACTOR:g})",
        other >= C.FACTOR * own,
    )


# Kanamiya 2018 runs are judged on ensembles: KANAMIYA_ENSEMBLE seeded runs per variant, each
# with its joint angles perturbed by N(0, KANAMIYA_PERTURBATION^2) [rad] (initial_state.perturbation):
# the foot-roll and double-stance runs are chaotic (a 1e-12 rad change grows to millimetres).
KANAMIYA_ENSEMBLE = 3
KANAMIYA_PERTURBATION = 1e-4
KANAMIYA_ACTUATOR = "PD servo (iCub's position gains, sim/actuator.py)"


def _compare_ensemble(
    name: str, scenario: str, vary: str, out: Path, duration: float, extra: Sequence[str] = ()
):
    """``balancectl compare SCENARIO --vary VARY --ensemble N``: (result, {value: [log per seed]})."""
    from balancectl.experiments.compare import compare_scenario

    sets = [
        f"duration={duration * _scale():.6g}",
        f"initial_state.perturbation={KANAMIYA_PERTURBATION:g}",
        *extra,
    ]
    result = compare_scenario(
        scenarios_dir() / scenario,
        [vary],
        sets,
        out / name,
        force=True,
        formats=("png",),
        ensemble=KANAMIYA_ENSEMBLE,
    )
    logs: dict[str, list[Path]] = {}
    for o in result.outcomes:
        logs.setdefault(o.variant.group.split("=", 1)[-1], []).append(o.variant.log_path)
    return result, logs


def _ensemble_text(result, scenario: str, vary: str, extra: Sequence[str]) -> str:
    keys = ["status", "t_end", "com_error_rms", "momentum_error_rms", "joint_limit_fraction"]
    sets = " ".join(f"--set {x}" for x in extra)
    rows = [
        f"`balancectl compare scenarios/{scenario} --vary {vary} --ensemble {KANAMIYA_ENSEMBLE} "
        f"--set initial_state.perturbation={KANAMIYA_PERTURBATION:g} {sets}`"
        f" (median [min, max] of {KANAMIYA_ENSEMBLE} perturbed runs):\n",
        "| run | " + " | ".join(keys) + " |",
        "|" + " --- |" * (len(keys) + 1),
    ]
    for e in result.ensembles:
        rows.append(f"| {e.label} | " + " | ".join(e.text(k) for k in keys) + " |")
    return "\n".join(rows)


def _what(stance: str, n: int) -> str:
    return f"{KANAMIYA_ACTUATOR}, {stance}, {n} perturbed runs"


def kanamiya_sections(out: Path) -> list[Section]:
    from balancectl.analysis import claims as C
    from balancectl.log import RunLog

    sections = []
    vary = "controller.rav=zero_angular_momentum,reaction_null_space"
    print(f"[demo] ramv_rav_modes (ensembles of {KANAMIYA_ENSEMBLE})", flush=True)
    sec = Section("Kanamiya 2018 — RAV modes, eq. (19) vs eq. (20)", "Sec. 6")
    result, logs = _compare_ensemble("ramv_rav_modes", "ramv_rav_modes.yaml", vary, out, 6.0)
    sec.plant = plant_label(next(iter(logs.values()))[0])
    sec.text.append(_ensemble_text(result, "ramv_rav_modes.yaml", vary, ()))
    rms: dict[str, list[tuple[float, float]]] = {}
    for mode, paths in logs.items():
        rms[mode] = []
        for path in paths:
            with RunLog(path) as log:
                rms[mode].append(
                    (
                        C.rms_after(log, log["momentum/centroidal"][:, 3:]),
                        C.rms_after(log, log["controller/l_coupling"]),
                    )
                )
    first = {mode: paths[0] for mode, paths in logs.items()}
    for mode, path in first.items():
        sec.figures.append(
            (
                f"ramv_rav_modes, {mode} (seed 0): summary",
                _summary_figure(path, out / "ramv_rav_modes", f"summary_{mode}"),
            )
        )
    split_png = momentum_split_overlay(first, out / "ramv_rav_modes" / "momentum_split.png")
    sec.figures.insert(
        0, ("RAV modes: centroidal vs coupling angular momentum (eq. 2), seed 0", split_png)
    )
    zam, rns = rms["zero_angular_momentum"], rms["reaction_null_space"]
    n = len(zam)
    for source, statement, quantity, k, own, other in (
        (
            "Kanamiya eq. (19)",
            "zero_angular_momentum keeps the centroidal angular momentum near zero",
            "|l_C|",
            0,
            zam,
            rns,
        ),
        (
            "Kanamiya eq. (20)",
            "reaction_null_space keeps the coupling angular momentum near zero",
            "|H_C dtheta|",
            1,
            rns,
            zam,
        ),
    ):
        ratios = [o[k] / max(m[k], 1e-12) for m, o in zip(own, other, strict=True)]
        ok = [r >= C.FACTOR for r in ratios]
        sec.claims.append(
            C.Claim(
                f"{source}; {_what('double stance', n)}",
                statement,
                f"RMS {quantity} {C.median_range([m[k] for m in own])} vs "
                f"{C.median_range([o[k] for o in other])} kg m^2/s; ratio per seed "
                f"{C.median_range(ratios, '.0f')} (rule >= {C.FACTOR:g} in >= "
                f"{C.ENSEMBLE_SHARE:.0%} of the runs: {C.share(ok):.0%})",
                C.holds_in_ensemble(ok),
            )
        )
    sections.append(sec)

    roll_png = None
    for name, scenario, stance, sides in (
        ("ramv_foot_roll", "ramv_foot_roll.yaml", "double stance", ["left", "right"]),
        ("ramv_foot_roll_single", "ramv_foot_roll_single.yaml", "single stance", ["left"]),
    ):
        vary = "controller.rav=off,roll_noncollocated,roll_collocated"
        print(f"[demo] {name} (ensembles of {KANAMIYA_ENSEMBLE})", flush=True)
        sec = Section(
            f"Kanamiya 2018 — foot roll under way, {stance}",
            "Sec. 7, Fig. 1 (a roll towards a fall)",
        )
        result, logs = _compare_ensemble(name, scenario, vary, out, 5.0)
        sec.plant = plant_label(next(iter(logs.values()))[0])
        sec.text.append(_ensemble_text(result, scenario, vary, ()))
        rows = [
            "| RAV input | statuses | time to flat for good [s] | final tilt [deg] |",
            "| --- | --- | --- | --- |",
        ]
        outcome: dict[str, tuple[list[str], list[float]]] = {}
        for mode, paths in logs.items():
            statuses, flats, tilts = [], [], []
            for path in paths:
                with RunLog(path) as log:
                    statuses.append(log.status)
                    flats.append(C.time_to_flat(log, sides))
                    tilts.append(max(C.sole_tilt_deg(log, sd)[-1] for sd in sides))
            outcome[mode] = (statuses, flats)
            counts = ", ".join(f"{statuses.count(x)} {x}" for x in sorted(set(statuses)))
            rows.append(
                f"| {mode} | {counts} | {C.median_range(flats)} | {C.median_range(tilts)} |"
            )
        sec.text.append("\n".join(rows))
        what = _what(stance, KANAMIYA_ENSEMBLE)
        statuses, flats = outcome["off"]
        sec.claims.append(
            C.Claim(
                f"Kanamiya Sec. 7; {what}",
                "without the RAV term the rolling robot falls",
                f"fell in {statuses.count('fell')}/{len(statuses)} runs "
                f"(rule: >= {C.ENSEMBLE_SHARE:.0%})",
                C.holds_in_ensemble([x == "fell" for x in statuses]),
            )
        )
        for mode, source, statement, want in (
            (
                "roll_collocated",
                "Kanamiya eq. (22)",
                "collocated RAV input: the feet return flat for good and the robot stands",
                True,
            ),
            (
                "roll_noncollocated",
                "Kanamiya eq. (21) (= eq. (19) here: constant base reference)",
                "non-collocated RAV input: rocking that does not converge",
                False,
            ),
        ):
            statuses, flats = outcome[mode]
            recovered = [
                st == "completed" and np.isfinite(f) for st, f in zip(statuses, flats, strict=True)
            ]
            flags = recovered if want else [not r for r in recovered]
            sec.claims.append(
                C.Claim(
                    f"{source}; {what}",
                    statement,
                    f"statuses {', '.join(statuses)}; flat for good in {sum(recovered)}/"
                    f"{len(recovered)} runs, at {C.median_range(flats)} s "
                    f"(rule: the statement holds in >= {C.ENSEMBLE_SHARE:.0%})",
                    C.holds_in_ensemble(flags),
                )
            )
        first = {mode: paths[0] for mode, paths in logs.items()}
        tilt_png = tilt_overlay(
            first, out / name / "foot_tilt.png", f"{name}: sole tilt by RAV input (seed 0)"
        )
        roll_png = roll_png or tilt_png
        sec.figures.insert(
            0, (f"{name}: max sole tilt over time, per RAV input (seed 0)", tilt_png)
        )
        for mode, path in first.items():
            sec.figures.append(
                (
                    f"{name}, {mode} (seed 0): summary",
                    _summary_figure(path, out / name, f"summary_{mode}"),
                )
            )
        sections.append(sec)
    return sections


def replay_section(out: Path, log_path: Path) -> Section:
    from balancectl.analysis.render import render_log

    print("[demo] rendering a replay", flush=True)
    gif = out / "replay_foot_roll_collocated.gif"
    render_log(log_path, gif, fps=12.0, size=(320, 240))
    return Section(
        "Replay",
        "—",
        [f"`balancectl render {log_path.relative_to(out)} --out {gif.name}`"],
        [("foot roll, roll_collocated", gif)],
    )


def model_section(out: Path) -> Section:
    from balancectl.sim.report import format_report, model_report

    report = model_report("icub", engines=tuple(_engines()))
    (out / "model_report.json").write_text(json.dumps(report, indent=2))
    return Section(
        "The model (`balancectl model info icub`)", "—", ["```\n" + format_report(report) + "\n```"]
    )


def _cell(text: str) -> str:
    """Text for a markdown table cell: its pipes escaped (|H~| would split the cell)."""
    return text.replace("|", "\\|")


def _claim_rows(
    sections: list[Section],
) -> tuple[list[str], list[tuple[str, str, str, dict]]]:
    """(engines, rows): the claims merged by (source, statement, plant) over the engines, in the
    order of first appearance; each row's dict maps an engine to its Claim."""
    engines: list[str] = []
    rows: dict[tuple[str, str, str], dict] = {}
    for s in sections:
        for c in s.claims:
            if s.engine and s.engine not in engines:
                engines.append(s.engine)
            rows.setdefault((c.source, c.statement, s.plant or "—"), {})[s.engine] = c
    return engines, [(src, st, plant, by) for (src, st, plant), by in rows.items()]


def _agree_cell(by: dict, engines: list[str]) -> str:
    verdicts = {by[e].verdict for e in engines if e in by}
    if len(engines) < 2 or len(verdicts) == 0 or any(e not in by for e in engines):
        return "—"
    return "yes" if len(verdicts) == 1 else "**no**"


def _not_run(engine: str) -> str:
    return f"not run on {engine}"


def write_index(out: Path, sections: list[Section], wall: float) -> None:
    md = [
        "# balancectl demo",
        "",
        f"Made by `make demo` in {wall / 60:.1f} min. Logs and figures under `results/demo/`.",
        "",
    ]
    engines, rows = _claim_rows(sections)
    head = ["source", "claim", "plant (control rate, joint damping)"]
    for e in engines:
        head += [f"measured ({e})", e]
    head += ["engines agree"]
    md += ["## Claims", "", "| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for source, statement, plant, by in rows:
        cells = [_cell(source), _cell(statement), _cell(plant)]
        for e in engines:
            c = by.get(e)
            cells += [_cell(c.measured), f"**{c.verdict}**"] if c else [_not_run(e), "—"]
        cells.append(_agree_cell(by, engines))
        md.append("| " + " | ".join(cells) + " |")
    for s in sections:
        md += ["", f"## {s.title}", "", f"Reproduces: {s.paper}", ""]
        md += [t + "\n" for t in s.text]
        for caption, path in s.figures:
            md += [f"![{caption}]({path.relative_to(out)})", f"*{caption}*", ""]
    (out / "index.md").write_text("\n".join(md) + "\n")

    h = [
        "<!doctype html><meta charset='utf-8'><title>balancectl demo</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 6px}img{max-width:100%}pre{background:#f4f4f4}</style>",
        f"<h1>balancectl demo</h1><p>Made by <code>make demo</code> in {wall / 60:.1f} min.</p><h2>Claims</h2>",
        "<table><tr>" + "".join(f"<th>{html.escape(x)}</th>" for x in head) + "</tr>",
    ]
    for source, statement, plant, by in rows:
        cells = [html.escape(source), html.escape(statement), html.escape(plant)]
        for e in engines:
            c = by.get(e)
            cells += [html.escape(c.measured), f"<b>{c.verdict}</b>"] if c else [_not_run(e), "—"]
        cells.append(html.escape(_agree_cell(by, engines)).replace("**", ""))
        h.append("<tr>" + "".join(f"<td>{x}</td>" for x in cells) + "</tr>")
    h.append("</table>")
    for s in sections:
        h.append(f"<h2>{html.escape(s.title)}</h2><p>Reproduces: {html.escape(s.paper)}</p>")
        for t in s.text:
            h.append(f"<pre>{html.escape(t)}</pre>")
        for caption, path in s.figures:
            h.append(
                f"<figure><img src='{path.relative_to(out)}'><figcaption>{html.escape(caption)}</figcaption></figure>"
            )
    (out / "index.html").write_text("\n".join(h) + "\n")


def main() -> int:
    global ENGINE
    t0 = time.perf_counter()
    out = results_dir() / "demo"
    out.mkdir(parents=True, exist_ok=True)
    sections = [model_section(out)]
    engines = _engines()
    try:
        for i, engine in enumerate(engines):
            ENGINE = engine
            where = out if i == 0 else out / engine
            where.mkdir(parents=True, exist_ok=True)
            print(f"[demo] engine {engine}", flush=True)
            ran = nava_sections(where) + nava_reading_sections(where) + kanamiya_sections(where)
            for s in ran:
                s.engine = engine
                if i > 0:
                    s.title += f" — {engine}"
            sections += ran
    finally:
        ENGINE = None
    roll_log = out / "ramv_foot_roll"
    logs = sorted(roll_log.rglob("run.h5"))
    collocated = [p for p in logs if "collocated" in str(p) and "noncollocated" not in str(p)]
    if collocated:
        sections.append(replay_section(out, collocated[0]))
    wall = time.perf_counter() - t0
    write_index(out, sections, wall)
    for s in sections:
        for c in s.claims:
            print(
                f"{c.verdict:>9}  [{s.engine}; {s.plant}] {c.source}: {c.statement} — {c.measured}"
            )
    print(f"wrote {out / 'index.md'} and index.html in {wall / 60:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
