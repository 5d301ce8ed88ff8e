"""``report.html`` of ``balancectl compare``: the table of compare.json as HTML, with units and
coloured statuses, the ensembles' median [min, max], the overlay figures, the scenario and its
overrides, the provenance of the logs, and links to their replay recordings.

Built from plain data (``CompareRuns.table().to_json_data()``, what compare.json holds; the
ensembles' summaries; figure paths) by :mod:`balancectl.report.html`; every number is the one
compare.json holds, formatted.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from balancectl.log.metric_units import metric_units
from balancectl.report.html import Cell, Figure, Page, Section, Table, number_text, verdict_class
from balancectl.report.html import write as write_page

REPORT_NAME = "report.html"


def metric_label(name: str) -> str:
    units = metric_units(name)
    return f"{name} [{units}]" if units else name


def _value_cell(metric: str, value: Any) -> Cell:
    text = number_text(value)
    css = verdict_class(text) if metric in ("status", "fell") else ""
    if not css and isinstance(value, (int, float)) and not isinstance(value, bool):
        css = "num"
    return Cell(text, css)


def _provenance(paths: Sequence[Path]) -> tuple[list[tuple[str, str]], str, list[str]]:
    """(facts, scenario source text, notes) read from the logs' attributes."""
    from balancectl.errors import BalancectlError
    from balancectl.log.reader import RunLog

    facts: dict[str, set[str]] = {}
    source = ""
    notes: list[str] = []
    keys = (
        ("scenario_name", "scenario"),
        ("robot", "robot"),
        ("controller", "controller"),
        ("plant_engine", "engine"),
        ("git_commit", "commit"),
        ("git_dirty", "dirty"),
        ("balancectl_version", "balancectl"),
        ("pinocchio_version", "pinocchio"),
        ("hostname", "host"),
    )
    for p in paths:
        try:
            with RunLog(p) as log:
                attrs = log.attrs
                if not source:
                    source = log.source_yaml
        except (BalancectlError, OSError) as exc:
            notes.append(f"{p}: {exc}")
            continue
        for key, label in keys:
            if key in attrs:
                facts.setdefault(label, set()).add(number_text(attrs[key]))
            elif key == "plant_engine":
                facts.setdefault(label, set()).add("pybullet (not logged)")
    rows = [(label, ", ".join(sorted(facts[label]))) for _, label in keys if label in facts]
    return rows, source, notes


def compare_page(
    table: dict[str, Any],
    out_dir: Path,
    figures: Sequence[Path] = (),
    ensembles: Sequence[dict[str, Any]] = (),
) -> Page:
    """The page of one compare. ``table`` is compare.json's data; ``ensembles`` one dict per
    variant: ``label``, ``n``, ``cells`` (metric -> "median [min, max]" text)."""
    runs = table["runs"]
    metrics = table["metrics"]
    sections = []
    header = ["metric", *(r["label"] for r in runs)]
    rows: list[list[Cell | str]] = []
    for m in metrics:
        row: list[Cell | str] = [Cell(metric_label(m))]
        rows.append(row + [_value_cell(m, r["metrics"].get(m)) for r in runs])
    sections.append(
        Section(
            "Metrics",
            text=[
                f"{len(runs)} run(s): each log's `/metrics`, as `compare.json` holds them"
                " (NaN: not defined for the run, e.g. no desired value logged)."
            ],
            tables=[Table(header, rows, id="metrics")],
        )
    )
    if ensembles:
        names = [m for m in metrics if m in ensembles[0]["cells"]]
        e_rows: list[list[Cell | str]] = []
        for m in names:
            e_row: list[Cell | str] = [Cell(metric_label(m))]
            e_rows.append(
                e_row + [Cell(e["cells"][m], "num" if m != "status" else "") for e in ensembles]
            )
        sections.append(
            Section(
                "Ensembles",
                text=["Each variant's seeded runs: median [min, max] of every metric."],
                tables=[
                    Table(
                        ["metric", *(f"{e['label']} (N={e['n']})" for e in ensembles)],
                        e_rows,
                        id="ensembles",
                    )
                ],
            )
        )
    if figures:
        sections.append(Section("Figures", figures=[Figure(_caption(p), Path(p)) for p in figures]))
    paths = [Path(r["path"]) for r in runs]
    facts, source, notes = _provenance(paths)
    run_rows: list[list[Cell | str]] = []
    for r in runs:
        log = Path(r["path"])
        recordings = sorted(log.parent.glob("*.viser"))
        link = ", ".join(str(_rel(p, out_dir)) for p in recordings) or "—"
        status = r["status"]
        run_rows.append(
            [
                r["label"],
                Cell(status, verdict_class(status), r.get("reason", "")),
                " ".join(r.get("overrides", [])) or "—",
                str(_rel(log, out_dir)),
                link,
            ]
        )
    scenario = Section(
        "Scenario and runs",
        text=[
            "Replay a run in 3-D: `balancectl replay <log>` (a browser viewer on 127.0.0.1)."
            " A recording (`compare --replay`, or `balancectl replay <log> --save <log"
            " folder>/run.viser`) is linked here; play it with `balancectl replay --play <file>`"
            " (viser's static client, offline)."
        ],
        tables=[
            Table(["run", "status", "overrides", "log", "replay recording"], run_rows, id="runs")
        ],
        code=[("The scenario file as given (from the first log):", source)] if source else [],
    )
    sections.append(scenario)
    sections.append(Section("Provenance", facts=facts, text=[f"- {n}" for n in notes]))
    page = Page(
        "balancectl compare",
        intro=[f"Folder `{out_dir}`: `compare.csv`, `compare.json` and the figures below."],
        sections=sections,
    )
    return page


def _rel(path: Path, base: Path) -> Path:
    try:
        return path.resolve().relative_to(base.resolve())
    except ValueError:
        return path


def _caption(path: Path) -> str:
    captions = {
        "compare_errors": "Tracking errors of every run (push windows shaded).",
        "compare_com": "Centre of mass per axis (desired dashed).",
        "compare_ramv": "RAM/V relative angular velocity (reference dashed).",
    }
    return captions.get(Path(path).stem, Path(path).stem)


def write_compare_report(result: Any) -> Path:
    """``report.html`` in ``result.out_dir`` from a ``CompareResult``: its table, ensembles and
    figures."""
    out = Path(result.out_dir)
    from balancectl.report.html import IMAGE_TYPES

    # one image per figure: its PNG, else its SVG (PDF is not shown by browsers inline)
    by_stem: dict[str, Path] = {}
    for p in map(Path, result.written):
        if p.suffix.lower() in IMAGE_TYPES and p.stem.startswith("compare_"):
            if p.stem not in by_stem or p.suffix.lower() == ".png":
                by_stem[p.stem] = p
    figures = list(by_stem.values())
    ensembles = [
        {"label": e.label, "n": e.n, "cells": {m: e.text(m) for m in e.values}}
        for e in result.ensembles
    ]
    page = compare_page(result.runs.table().to_json_data(), out, figures, ensembles)
    return write_page(page, out / REPORT_NAME)
