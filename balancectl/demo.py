"""``make demo``: the main job. Reproduces both papers' results from a fresh clone into
results/demo/, with ``index.md`` and ``index.html`` showing each figure beside the paper figure it
reproduces, the key numbers and, for each claim, whether the simulation agrees (the claims, their
rules and the sections live in the studies: :mod:`balancectl.studies.nava2016`,
:mod:`balancectl.studies.kanamiya2018`; this module only drives them).

Every claim is checked on each plant engine of :data:`ENGINES` (``BALANCECTL_DEMO_ENGINES``,
comma separated, overrides it): the sections run once per engine (the first engine's files in
results/demo/, the others' in results/demo/<engine>/), and the claims table has one verdict column
per engine and a column "engines agree". RAM/V's joint servo is the PD servo of
sim/actuator.py, through each plant's torque input, so the Kanamiya sections run on every engine
too (PyBullet's own rigid servo, ``rigid_engine``, is not in the demo).

Sections: the model report; Nava et al. 2016 one foot (Figs. 1, 2, 4, with the appendix's
eigenvalues), uneven postural gains, two feet (Figs. 3, 5); Kanamiya 2018 RAV modes (Sec. 6) and
foot-roll recovery (Sec. 7); a rendered replay. Every run goes through ``balancectl compare``'s
engine, on one batch engine for the whole demo (a process per core). ``BALANCECTL_DEMO_SCALE``
(default 1) scales the simulated durations (the tests run the demo at a small scale).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from balancectl.paths import results_dir
from balancectl.studies import kanamiya2018, nava2016
from balancectl.studies.runs import DemoRuns, Section

# The plant engines every claim is checked on.
ENGINES = ("pybullet", "mujoco")
# The studies' demo sections, in the order of index.md.
STUDIES = (nava2016.demo_sections, kanamiya2018.demo_sections)


def engines() -> list[str]:
    names = os.environ.get("BALANCECTL_DEMO_ENGINES", ",".join(ENGINES))
    return [e.strip() for e in names.split(",") if e.strip()]


def scale() -> float:
    return float(os.environ.get("BALANCECTL_DEMO_SCALE", "1"))


def model_section(out: Path, plants: list[str]) -> Section:
    from balancectl.sim.report import format_report, model_report

    report = model_report("icub", engines=tuple(plants))
    (out / "model_report.json").write_text(json.dumps(report, indent=2))
    return Section(
        "The model (`balancectl model info icub`)", "—", ["```\n" + format_report(report) + "\n```"]
    )


def study_sections(runs: DemoRuns) -> list[Section]:
    """Every study's sections on ``runs.plant``."""
    print(f"[demo] engine {runs.plant}", flush=True)
    sections = [s for study in STUDIES for s in study(runs)]
    for s in sections:
        s.engine = runs.plant or ""
    return sections


def main() -> int:
    from balancectl.experiments.engine import LocalEngine
    from balancectl.studies.kanamiya2018.sections import replay_section
    from balancectl.studies.report import write_index

    t0 = time.perf_counter()
    out = results_dir() / "demo"
    out.mkdir(parents=True, exist_ok=True)
    plants = engines()
    sections = [model_section(out, plants)]
    with LocalEngine() as batch:
        for i, plant in enumerate(plants):
            where = out if i == 0 else out / plant
            where.mkdir(parents=True, exist_ok=True)
            ran = study_sections(DemoRuns(where, plant, scale(), batch))
            for s in ran if i > 0 else ():
                s.title += f" — {plant}"
            sections += ran
    logs = sorted((out / "ramv_foot_roll").rglob("run.h5"))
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
