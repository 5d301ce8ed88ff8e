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
foot-roll recovery (Sec. 7); a rendered replay. ``BALANCECTL_DEMO_SCALE`` (default 1) scales
the simulated durations (the tests run the demo at a small scale).

One plan for the whole demo: every run of every section on every engine is collected first (each
study's ``demo_compares``), the runs the run cache already holds are taken from it
(:mod:`balancectl.experiments.cache`: a log at the run's path from the same resolved scenario,
code and engine versions, ended by itself), the others go to one batch engine (a process per
core) longest first, with one progress line per run for the whole plan (runs done / total, time
left); then the sections are built from the logs on the same batch engine, a task per section
(each study's ``demo_builds``, whose compares find every run in the cache). ``--fresh``
(``python -m balancectl.demo --fresh``) or ``BALANCECTL_DEMO_FRESH=1`` runs every run again.
index.md says, per section, how many of its runs came from the cache.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from balancectl.errors import BalancectlError
from balancectl.experiments.engine import BatchEngine, Task, TaskResult
from balancectl.paths import results_dir, scenarios_dir
from balancectl.studies import kanamiya2018, nava2016
from balancectl.studies.runs import DemoRuns, Section

# The plant engines every claim is checked on.
ENGINES = ("pybullet", "mujoco")
# The studies (each with demo_compares and demo_builds), in the order of index.md.
STUDIES = (nava2016, kanamiya2018)


def engines() -> list[str]:
    names = os.environ.get("BALANCECTL_DEMO_ENGINES", ",".join(ENGINES))
    return [e.strip() for e in names.split(",") if e.strip()]


def scale() -> float:
    return float(os.environ.get("BALANCECTL_DEMO_SCALE", "1"))


def fresh(argv: list[str]) -> bool:
    """``--fresh`` or ``BALANCECTL_DEMO_FRESH=1``: run every run again, ignoring the run cache."""
    return "--fresh" in argv or os.environ.get("BALANCECTL_DEMO_FRESH", "") not in ("", "0")


def run_plan(all_runs: list[DemoRuns], batch: BatchEngine, reuse: bool) -> None:
    """Run every study's runs on every engine as one plan (module docstring); record per compare
    how many came from the cache in each DemoRuns' ``from_cache``."""
    from balancectl.experiments import plan

    items, owners = [], []
    for runs in all_runs:
        for study in STUDIES:
            for spec in study.demo_compares(runs):
                for variant in runs.variants(spec):
                    items.append((scenarios_dir() / spec.scenario, variant))
                    owners.append((runs, spec.name))
    planned = plan.plan_runs(items)
    slots = batch.slots()
    unique = {r.key.digest: r.estimate for r in planned}
    print(
        f"[demo] plan: {len(planned)} runs ({len(planned) - len(unique)} the same run as another),"
        f" ~{sum(unique.values()) / slots / 60:.1f} min on {slots} process(es) if none is in the"
        " cache" + ("" if reuse else " (--fresh: the cache is not used)"),
        flush=True,
    )
    progress = plan.ProgressLine(planned, slots, "[demo]")
    outcomes = plan.run_plan(planned, batch, force=True, progress=progress, reuse=reuse)
    for runs in all_runs:
        runs.from_cache.clear()
        runs.run_keys.clear()
    for (runs, name), run, outcome in zip(owners, planned, outcomes, strict=True):
        cached, total = runs.from_cache.get(name, (0, 0))
        runs.from_cache[name] = (cached + outcome.cached, total + 1)
        runs.run_keys.setdefault(name, []).append(run.key.digest)


def model_section(out: Path, plants: list[str], reuse: bool) -> Section:
    """``balancectl model info icub`` on each engine, kept in model_report.json, and beside it
    (model_report.key) the code it was made by (the run cache's code key: the package's and
    models' files, Python, the installed versions) and the engines; read back when that is the
    code running now and ``reuse``."""
    from balancectl.experiments.cache import current_code
    from balancectl.sim.report import format_report, model_report

    store, key_file = out / "model_report.json", out / "model_report.key"
    key = json.dumps([list(current_code()), plants])
    report = None
    if reuse and store.is_file() and key_file.is_file() and key_file.read_text() == key:
        report = json.loads(store.read_text())
        print("[demo] the model report is up to date", flush=True)
    if report is None:
        key_file.unlink(missing_ok=True)
        report = model_report("icub", engines=tuple(plants))
        store.write_text(json.dumps(report, indent=2))
        key_file.write_text(key)
    return Section(
        "The model (`balancectl model info icub`)", "—", ["```\n" + format_report(report) + "\n```"]
    )


def build_sections(all_runs: list[DemoRuns], batch: BatchEngine) -> list[list[Section]]:
    """Every study's sections on each DemoRuns' engine, built from the plan's logs on the batch
    engine (a task per section, :func:`balancectl.studies.runs.build_section`; the sections
    reading most runs first); per DemoRuns, its sections in the studies' order. A section that
    cannot be built stops the demo, naming it."""
    from dataclasses import replace

    from balancectl.studies.runs import build_section, section_from_json

    tasks, names = [], []
    for runs in all_runs:
        worker_runs = replace(runs, batch=None)  # plain data: the plan's from_cache and run_keys
        for study in STUDIES:
            for name, build in study.demo_builds():
                tasks.append(Task(build_section, (worker_runs, name, build), "section", "section"))
                names.append((runs, name))
    order = sorted(range(len(tasks)), key=lambda i: -len(names[i][0].run_keys.get(names[i][1], ())))
    print(f"[demo] building {len(tasks)} sections on {batch.slots()} process(es)", flush=True)
    t0 = time.perf_counter()

    def done(k: int, result: TaskResult) -> None:
        runs, name = names[order[k]]
        what = "built" if result.error is None else f"failed: {result.error}"
        print(f"[demo] {runs.plant}: section {name} {what} ({time.perf_counter() - t0:.0f} s)")

    results = batch.run([tasks[i] for i in order], done)
    by_task: dict[int, Section] = {}
    for k, result in enumerate(results):
        runs, name = names[order[k]]
        if result.data is None:
            raise BalancectlError(f"demo section {name} on {runs.plant}: {result.error}")
        sec = section_from_json(result.data["section"])
        sec.engine = runs.plant or ""
        by_task[order[k]] = sec
    out: list[list[Section]] = []
    for runs in all_runs:
        out.append([by_task[i] for i in range(len(tasks)) if names[i][0] is runs])
    return out


def main(argv: list[str] | None = None) -> int:
    from balancectl.experiments.engine import LocalEngine
    from balancectl.studies.kanamiya2018.sections import replay_section
    from balancectl.studies.report import write_index

    argv = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    out = results_dir() / "demo"
    out.mkdir(parents=True, exist_ok=True)
    plants = engines()
    # the model against every engine the demo knows, whichever it runs the claims on (4 s; the
    # docs' engine page reads both: BALANCECTL_DEMO_ENGINES=pybullet make demo built no docs)
    sections = [model_section(out, list(ENGINES), reuse=not fresh(argv))]
    with LocalEngine() as batch:
        all_runs = []
        for i, plant in enumerate(plants):
            where = out if i == 0 else out / plant
            where.mkdir(parents=True, exist_ok=True)
            all_runs.append(DemoRuns(where, plant, scale(), batch))
        run_plan(all_runs, batch, reuse=not fresh(argv))
        for i, (runs, ran) in enumerate(
            zip(all_runs, build_sections(all_runs, batch), strict=True)
        ):
            for s in ran if i > 0 else ():
                s.title += f" — {runs.plant}"
            sections += ran
    logs = sorted((out / "ramv_foot_roll").rglob("run.h5"))
    collocated = [p for p in logs if "collocated" in str(p) and "noncollocated" not in str(p)]
    if collocated:
        cached, total = all_runs[0].from_cache.get("ramv_foot_roll", (0, -1))
        sections.append(replay_section(out, collocated[0], reuse=cached == total))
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
