"""The demo's report: ``index.md`` and ``index.html`` from the studies' sections, each figure beside
the paper figure it reproduces, and a claims table with one verdict column per plant engine and a
column "engines agree"."""

from __future__ import annotations

from pathlib import Path

from balancectl.studies.runs import Section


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

    from balancectl.report.demo_page import write_demo_index

    write_demo_index(out, sections, engines, rows, wall)
