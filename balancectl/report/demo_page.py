"""The demo's ``index.html`` (``make demo``), built by :mod:`balancectl.report.html`: the claims
table with coloured verdicts, a table of contents, one section per experiment with its own claims
(source, statement, measured, verdict per engine), its Markdown text rendered (tables as tables)
and its figures (linked: they sit beside the page in results/demo/).

The claims table, the engines' agreement, the wall time and the runs taken from the run cache are
read from the ``claims.json`` the studies' report wrote (:mod:`balancectl.studies.report`
``claims_data``), never computed here: the page says what index.md says."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from balancectl.report.html import Cell, Figure, Page, Section, Table, verdict_class, write

NOT_AGREED = "no"  # claims.json's engines_agree when the engines' verdicts differ
AGREE_CLASS = {"yes": "good", NOT_AGREED: "bad"}


def not_run(engine: str) -> str:
    return f"not run on {engine}"


def cache_line(counts: Sequence[int] | None) -> str:
    """``"3 of 6 runs from the cache"`` for (runs taken from the run cache, runs), '' for None."""
    if counts is None:
        return ""
    cached, total = counts
    return f"{cached} of {total} runs from the cache"


def _claims_table(data: dict[str, Any]) -> Table:
    engines = data["engines"]
    header = ["source", "claim", "plant (control rate, joint damping)"]
    for e in engines:
        header += [f"measured ({e})", e]
    if len(engines) > 1:
        header.append("engines agree")
    rows: list[list[Cell | str]] = []
    for claim in data["claims"]:
        row: list[Cell | str] = [claim["source"], claim["claim"], claim["plant"]]
        for e in engines:
            c = claim["engines"].get(e)
            row += (
                [Cell(c["measured"]), Cell(c["verdict"], verdict_class(c["verdict"]))]
                if c
                else [Cell(not_run(e), "warn"), "—"]
            )
        if len(engines) > 1:
            agree = claim["engines_agree"]
            row.append(Cell(agree, AGREE_CLASS[agree]) if agree in AGREE_CLASS else agree)
        rows.append(row)
    return Table(header, rows, id="claims")


def _section(s: Any) -> Section:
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
    cached = cache_line(getattr(s, "from_cache", None))
    return Section(
        title,
        text=[f"Reproduces: {s.paper}", *([cached + "."] if cached else []), *s.text],
        tables=[Table(["source", "claim", "plant", "measured", "verdict"], claims)]
        if claims
        else [],
        figures=[Figure(caption, Path(path)) for caption, path in s.figures],
    )


def demo_page(out: Path, sections: Sequence[Any], claims: dict[str, Any]) -> Page:
    """``sections``: the demo's sections (``title``, ``paper``, ``text``, ``figures`` as
    (caption, path), ``claims``, ``engine``, ``plant``, ``from_cache``); ``claims``: the data
    of ``claims.json``."""
    summary = cache_line(claims.get("runs_from_cache"))
    made = f"Made by `make demo` in {claims['wall_time_min']:.1f} min"
    made += f" ({summary})" if summary else ""
    return Page(
        "balancectl demo",
        intro=[f"{made}. Logs and figures under `{out}`."],
        sections=[
            Section("Claims", tables=[_claims_table(claims)]),
            *(_section(s) for s in sections),
        ],
        embed_figures=False,
    )


def write_demo_index(out: Path, sections: Sequence[Any], claims_json: Path) -> Path:
    """``out/index.html`` from the sections and the ``claims.json`` at ``claims_json``."""
    claims = json.loads(claims_json.read_text(encoding="utf-8"))
    return write(demo_page(out, sections, claims), out / "index.html")
