"""Nava et al. 2016's demo sections: each :data:`~.claims.CASES` entry run as a ``balancectl
compare`` (:func:`compares`: the runs, for the demo's plan), its table and figures, and its claims
judged by their rules (:func:`sections`: built from the logs)."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path

from balancectl.paths import scenarios_dir
from balancectl.studies.claims import Claim
from balancectl.studies.nava2016.claims import (
    CASES,
    PERIOD,
    READINGS,
    RULES,
    Case,
    Measure,
    joint_error,
    measured,
    momentum_to_zero,
    per_period,
)
from balancectl.studies.runs import (
    CompareSpec,
    DemoRuns,
    Section,
    metrics_table,
    plant_label,
)


def eigen_text(res: dict) -> str:
    """The appendix's eigenvalues (eq. 30) per variant, as a Markdown table."""
    lines = [
        "| variant | spectral abscissa [1/s] | zero eigenvalues (abs < 1e-6) | Hurwitz |",
        "| --- | --- | --- | --- |",
    ]
    for name, c in res["controllers"].items():
        zeros = sum(1 for re, im in c["eigenvalues"] if abs(re) < 1e-6 and abs(im) < 1e-6)
        hurwitz = "yes" if c["spectral_abscissa"] < 0 else "no"
        lines.append(f"| {name} | {c['spectral_abscissa']:+.4f} | {zeros} | {hurwitz} |")
    return "\n".join(lines)


def measure(path: Path, case: Case) -> Measure:
    """What the claims of ``case`` read from one run's log."""
    from balancectl.log import RunLog

    with RunLog(path) as log:
        return Measure(
            log.status,
            per_period(log, joint_error(log), PERIOD, case.t_from),
            momentum_to_zero(log),
            float(log.metrics.get("joint_limit_fraction", float("nan"))),
        )


def judge(case: Case, variant: str, m: Measure) -> list[Claim]:
    """The verdicts of the case's claims on ``variant``, in the order of the claims."""
    claims = []
    for spec in case.claims:
        if spec.variant not in ("*", variant):
            continue
        reading = READINGS.get(spec.reading or variant, spec.reading or variant)
        text = measured(spec.metric, m, case.limits)
        claims.append(Claim(spec.source, f"{reading}: {spec.statement}", text, RULES[spec.rule](m)))
    return claims


def compare_spec(case: Case) -> CompareSpec:
    """The compare of ``case``."""
    return CompareSpec(
        case.name,
        case.scenario,
        case.vary,
        case.duration,
        case.extra,
        figures=tuple(stem for stem, _ in case.figures),
    )


def compares(runs: DemoRuns) -> list[CompareSpec]:
    """The compares of every Nava section, in order (the runs they read)."""
    return [compare_spec(case) for case in CASES]


def case_section(case: Case, runs: DemoRuns) -> Section:
    """Run ``case`` and judge its claims: the section of index.md."""
    from balancectl.analysis.linearize import analyze
    from balancectl.scenario import load_scenario

    print(f"[demo] {case.name}: {case.vary}, {case.duration * runs.scale:g} s each", flush=True)
    sec = Section(f"Nava et al. 2016 — {case.name}", case.reproduces)
    if case.linearise:
        res = analyze(load_scenario(scenarios_dir() / case.scenario).scenario)
        sec.text.append(
            "Linearisation about (q_j^d, 0), left foot welded (`balancectl analyze scenarios/"
            f"{case.scenario}`):\n\n" + eigen_text(res)
        )
    result = runs.compare(compare_spec(case))
    sec.from_cache = runs.from_cache.get(case.name)
    sets = "".join(f" --set {e}" for e in case.extra)
    sec.text.append(
        f"`balancectl compare scenarios/{case.scenario} --vary {case.vary}{sets}`:\n\n"
        + metrics_table(result)
    )
    captions = dict(case.figures)
    for f in result.written:
        if f.suffix == ".png" and f.stem in captions:
            sec.figures.append((captions[f.stem], f))
    logs = runs.logs(result)
    sec.plant = plant_label(next(iter(logs.values())))
    for variant, path in logs.items():
        if case.summaries:
            figure = runs.summary_figure(path, case.name, f"summary_{variant}")
            sec.figures.append((f"{case.name}, {variant}: summary", figure))
        sec.claims += judge(case, variant, measure(path, case))
    return sec


def builds() -> list[tuple[str, Callable[[DemoRuns], Section]]]:
    """(name, build) of every Nava section (:data:`~.claims.CASES`), in order: ``build(runs)``
    reads the logs of the compare ``name`` and makes its section (the demo runs each in a worker
    process: module-level functions of plain data)."""
    return [(case.name, partial(case_section, case)) for case in CASES]
