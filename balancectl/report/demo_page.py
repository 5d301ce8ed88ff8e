"""The demo's ``index.html`` (``make demo``), built by :mod:`balancectl.report.html`: the claims
table with coloured verdicts, a table of contents, one section per experiment with its own claims
(source, statement, measured, verdict per engine), its Markdown text rendered (tables as tables)
and its figures (linked: they sit beside the page in results/demo/)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from balancectl.report.html import Cell, Figure, Page, Section, Table, verdict_class, write


def demo_page(
    out: Path,
    sections: Sequence[Any],
    engines: Sequence[str],
    claim_rows: Sequence[tuple[str, str, str, dict]],
    wall: float,
) -> Page:
    """``sections``: the demo's sections (``title``, ``paper``, ``text``, ``figures`` as
    (caption, path), ``claims``, ``engine``, ``plant``); ``claim_rows``: (source, statement,
    plant, engine -> claim) as merged over the engines."""
    header = ["source", "claim", "plant (control rate, joint damping)"]
    for e in engines:
        header += [f"measured ({e})", e]
    if len(engines) > 1:
        header.append("engines agree")
    rows: list[list[Cell | str]] = []
    for source, statement, plant, by in claim_rows:
        row: list[Cell | str] = [source, statement, plant]
        for e in engines:
            c = by.get(e)
            row += (
                [Cell(c.measured), Cell(c.verdict, verdict_class(c.verdict))]
                if c
                else [
                    Cell(f"not run on {e}", "warn"),
                    "—",
                ]
            )
        if len(engines) > 1:
            verdicts = {by[e].verdict for e in engines if e in by}
            if len(verdicts) == 0 or any(e not in by for e in engines):
                row.append("—")
            else:
                row.append(Cell("yes", "good") if len(verdicts) == 1 else Cell("no", "bad"))
        rows.append(row)
    page_sections = [Section("Claims", tables=[Table(header, rows, id="claims")])]
    for s in sections:
        engine = getattr(s, "engine", "")
        title = f"{s.title} ({engine})" if engine and not s.title.endswith(engine) else s.title
        claims = [
            [
                c.source,
                c.statement,
                getattr(s, "plant", "") or "—",
                Cell(c.measured),
                Cell(c.verdict, verdict_class(c.verdict)),
            ]
            for c in s.claims
        ]
        page_sections.append(
            Section(
                title,
                text=[f"Reproduces: {s.paper}", *s.text],
                tables=[Table(["source", "claim", "plant", "measured", "verdict"], claims)]
                if claims
                else [],
                figures=[Figure(caption, Path(path)) for caption, path in s.figures],
            )
        )
    return Page(
        "balancectl demo",
        intro=[f"Made by `make demo` in {wall / 60:.1f} min. Logs and figures under `{out}`."],
        sections=page_sections,
        embed_figures=False,
    )


def write_demo_index(
    out: Path,
    sections: Sequence[Any],
    engines: Sequence[str],
    claim_rows: Sequence[tuple[str, str, str, dict]],
    wall: float,
) -> Path:
    return write(demo_page(out, sections, engines, claim_rows, wall), out / "index.html")
