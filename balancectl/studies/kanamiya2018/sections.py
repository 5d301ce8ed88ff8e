"""Kanamiya 2018's demo sections: the RAV modes (Sec. 6) and the foot roll under way in double and
single stance (Sec. 7), each an ensemble ``balancectl compare`` (:data:`~.claims.CASES`), with its
claims judged on the ensemble; and a rendered replay of the collocated recovery."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from balancectl.studies.claims import (
    ENSEMBLE_SHARE,
    Claim,
    ClaimSpec,
    holds_in_ensemble,
    median_range,
    share,
)
from balancectl.studies.kanamiya2018.claims import (
    ENSEMBLE,
    FACTOR,
    FLAT_DEG,
    FOOT_ROLL,
    PERTURBATION,
    RAV_MODES,
    Case,
    rms_after,
    sole_tilt_deg,
    time_to_flat,
)
from balancectl.studies.runs import (
    CompareSpec,
    DemoRuns,
    Section,
    actuator_label,
    ensemble_table,
    plant_label,
)


def tilt_overlay(logs: dict[str, Path], path: Path, title: str) -> Path:
    """Max sole tilt of the two feet over time, one line per run (Kanamiya Sec. 7's measure)."""
    from matplotlib.figure import Figure

    from balancectl.log import RunLog

    fig = Figure(figsize=(8, 3.6), layout="constrained")
    ax = fig.add_subplot()
    for label, log_path in logs.items():
        with RunLog(log_path) as log:
            tilt = np.max([sole_tilt_deg(log, s) for s in ("left", "right")], axis=0)
            ax.plot(log.time, tilt, lw=1.2, label=f"{label} ({log.status})")
    ax.axhline(FLAT_DEG, color="k", lw=0.8, ls=":", label=f"flat ({FLAT_DEG} deg)")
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
            l_C = np.linalg.norm(log["momentum/centroidal"][:, 3:], axis=1)
            coupling = np.linalg.norm(log["controller/l_coupling"], axis=1)
            axes[0].semilogy(log.time, l_C + 1e-9, label=label)
            axes[1].semilogy(log.time, coupling + 1e-9, label=label)
    axes[0].set_ylabel("|l_C| [kg m^2/s]")
    axes[1].set_ylabel("|H_C dtheta| [kg m^2/s]")
    axes[1].set_xlabel("time [s]")
    axes[0].set_title("ramv_rav_modes: centroidal (top) and coupling (bottom) angular momentum")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    return path


def _what(case: Case, n: int, actuator: str) -> str:
    """What a verdict names: the actuator (as the logs record it), the stance, the ensemble."""
    return f"{actuator}, {case.stance}, {n} perturbed runs"


PERTURBED = f"initial_state.perturbation={PERTURBATION:g}"  # the --set of every ensemble


def compare_spec(case: Case) -> CompareSpec:
    """The ensemble compare of ``case``."""
    return CompareSpec(
        case.name, case.scenario, case.vary, case.duration, (PERTURBED,), ensemble=ENSEMBLE
    )


def compares(runs: DemoRuns) -> list[CompareSpec]:
    """The compares of every Kanamiya section, in order (the runs they read)."""
    return [compare_spec(case) for case in (RAV_MODES, *FOOT_ROLL)]


def _ensemble(case: Case, runs: DemoRuns) -> tuple[Section, dict[str, list[Path]], str]:
    """Run the case's ensembles; the section with its table, {variant: [log per seed]} and the
    runs' actuator as their logs record it (:func:`actuator_label`; several joined by '; ')."""
    print(f"[demo] {case.name} (ensembles of {ENSEMBLE})", flush=True)
    sec = Section(case.title, case.reproduces)
    result = runs.compare(compare_spec(case))
    sec.from_cache = runs.from_cache.get(case.name)
    head = (
        f"`balancectl compare scenarios/{case.scenario} --vary {case.vary} --ensemble {ENSEMBLE} "
        f"--set {PERTURBED} `"
        f" (median [min, max] of {ENSEMBLE} perturbed runs):\n"
    )
    sec.text.append("\n".join([head, *ensemble_table(result)]))
    logs = runs.ensemble_logs(result)
    sec.plant = plant_label(next(iter(logs.values()))[0])
    actuator = "; ".join(sorted({actuator_label(p) for paths in logs.values() for p in paths}))
    return sec, logs, actuator


def _summaries(sec: Section, case: Case, first: dict[str, Path], runs: DemoRuns) -> None:
    for mode, path in first.items():
        figure = runs.summary_figure(path, case.name, f"summary_{mode}")
        sec.figures.append((f"{case.name}, {mode} (seed 0): summary", figure))


def _beats(
    case: Case, spec: ClaimSpec, rms: dict[str, list[tuple[float, float]]], actuator: str
) -> Claim:
    """Rule ``beats_the_other_mode``: the variant's RMS of its own quantity (after 1 s) beats the
    other mode's by FACTOR or more, in >= ENSEMBLE_SHARE of the seeds."""
    k = 0 if spec.metric == "|l_C|" else 1
    own = [m[k] for m in rms[spec.variant]]
    (other_mode,) = [mode for mode in rms if mode != spec.variant]
    other = [o[k] for o in rms[other_mode]]
    ratios = [o / max(m, 1e-12) for m, o in zip(own, other, strict=True)]
    ok = [r >= FACTOR for r in ratios]
    return Claim(
        f"{spec.source}; {_what(case, len(own), actuator)}",
        spec.statement,
        f"RMS {spec.metric} {median_range(own)} vs {median_range(other)} kg m^2/s; ratio per seed "
        f"{median_range(ratios, '.0f')} (rule >= {FACTOR:g} in >= "
        f"{ENSEMBLE_SHARE:.0%} of the runs: {share(ok):.0%})",
        holds_in_ensemble(ok),
    )


def rav_modes_section(runs: DemoRuns, case: Case = RAV_MODES) -> Section:
    """Sec. 6: eq. (19) against eq. (20), each on the other's quantity."""
    from balancectl.log import RunLog

    sec, logs, actuator = _ensemble(case, runs)
    rms: dict[str, list[tuple[float, float]]] = {}
    for mode, paths in logs.items():
        rms[mode] = []
        for path in paths:
            with RunLog(path) as log:
                l_C = rms_after(log, log["momentum/centroidal"][:, 3:])
                rms[mode].append((l_C, rms_after(log, log["controller/l_coupling"])))
    first = {mode: paths[0] for mode, paths in logs.items()}
    _summaries(sec, case, first, runs)
    split_png = momentum_split_overlay(first, runs.out / case.name / "momentum_split.png")
    caption = "RAV modes: centroidal vs coupling angular momentum (eq. 2), seed 0"
    sec.figures.insert(0, (caption, split_png))
    sec.claims += [_beats(case, spec, rms, actuator) for spec in case.claims]
    return sec


def _roll_claim(
    case: Case, spec: ClaimSpec, statuses: list[str], flats: list[float], actuator: str
) -> Claim:
    """Rules ``falls`` (fell in >= ENSEMBLE_SHARE of the runs), ``recovers`` (completed and flat
    for good) and ``does_not_recover`` (its negation), each in >= ENSEMBLE_SHARE of the runs."""
    source = f"{spec.source}; {_what(case, ENSEMBLE, actuator)}"
    if spec.rule == "falls":
        measured = (
            f"fell in {statuses.count('fell')}/{len(statuses)} runs (rule: >= {ENSEMBLE_SHARE:.0%})"
        )
        return Claim(
            source, spec.statement, measured, holds_in_ensemble([x == "fell" for x in statuses])
        )
    recovered = [
        st == "completed" and np.isfinite(f) for st, f in zip(statuses, flats, strict=True)
    ]
    flags = recovered if spec.rule == "recovers" else [not r for r in recovered]
    measured = (
        f"statuses {', '.join(statuses)}; flat for good in {sum(recovered)}/"
        f"{len(recovered)} runs, at {median_range(flats)} s "
        f"(rule: the statement holds in >= {ENSEMBLE_SHARE:.0%})"
    )
    return Claim(source, spec.statement, measured, holds_in_ensemble(flags))


def foot_roll_section(case: Case, runs: DemoRuns) -> Section:
    """Sec. 7: a roll under way, without the RAV term and with each RAV input."""
    from balancectl.log import RunLog

    sec, logs, actuator = _ensemble(case, runs)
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
                flats.append(time_to_flat(log, list(case.sides)))
                tilts.append(max(sole_tilt_deg(log, sd)[-1] for sd in case.sides))
        outcome[mode] = (statuses, flats)
        counts = ", ".join(f"{statuses.count(x)} {x}" for x in sorted(set(statuses)))
        rows.append(f"| {mode} | {counts} | {median_range(flats)} | {median_range(tilts)} |")
    sec.text.append("\n".join(rows))
    sec.claims += [
        _roll_claim(case, spec, *outcome[spec.variant], actuator) for spec in case.claims
    ]
    first = {mode: paths[0] for mode, paths in logs.items()}
    title = f"{case.name}: sole tilt by RAV input (seed 0)"
    tilt_png = tilt_overlay(first, runs.out / case.name / "foot_tilt.png", title)
    sec.figures.insert(
        0, (f"{case.name}: max sole tilt over time, per RAV input (seed 0)", tilt_png)
    )
    _summaries(sec, case, first, runs)
    return sec


def builds() -> list[tuple[str, Callable[[DemoRuns], Section]]]:
    """(name, build) of every Kanamiya section, in order: ``build(runs)`` reads the logs of the
    compare ``name`` and makes its section (the demo runs each in a worker process)."""
    rolls = [(c.name, partial(foot_roll_section, c)) for c in FOOT_ROLL]
    return [(RAV_MODES.name, rav_modes_section), *rolls]


def replay_section(out: Path, log_path: Path, reuse: bool = False) -> Section:
    """A rendered replay of ``log_path`` (the collocated foot-roll recovery). ``reuse`` (the log
    came from the run cache, so from this code): a replay rendered after the log was written is
    kept (any change of the code would have run the log again, after that replay)."""
    from balancectl.analysis.render import render_log

    gif = out / "replay_foot_roll_collocated.gif"
    if reuse and gif.is_file() and gif.stat().st_mtime_ns > log_path.stat().st_mtime_ns:
        print(f"[demo] the replay of {log_path} is up to date", flush=True)
    else:
        print("[demo] rendering a replay", flush=True)
        render_log(log_path, gif, fps=12.0, size=(320, 240))
    return Section(
        "Replay",
        "—",
        [f"`balancectl render {log_path.relative_to(out)} --out {gif.name}`"],
        [("foot roll, roll_collocated", gif)],
    )
