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
    """(engines, rows): the claims merged over the engines by (source, statement, plant, section)
    in the order of first appearance, each statement naming its section (two sections may judge
    the same claim on different runs: the public gains and the authors' set-up, say); each row's
    dict maps an engine to its Claim."""
    engines: list[str] = []
    rows: dict[tuple[str, str, str], dict] = {}
    for s in sections:
        base = s.title.removesuffix(f" — {s.engine}") if s.engine else s.title
        where = base.rsplit(" — ", 1)[-1]
        for c in s.claims:
            if s.engine and s.engine not in engines:
                engines.append(s.engine)
            key = (c.source, f"{c.statement} ({where})", s.plant or "—")
            rows.setdefault(key, {})[s.engine] = c
    return engines, [(src, st, plant, by) for (src, st, plant), by in rows.items()]


def _agree_cell(by: dict, engines: list[str]) -> str:
    verdicts = {by[e].verdict for e in engines if e in by}
    if len(engines) < 2 or len(verdicts) == 0 or any(e not in by for e in engines):
        return "—"
    return "yes" if len(verdicts) == 1 else "**no**"


def _not_run(engine: str) -> str:
    return f"not run on {engine}"


CLAIMS_JSON = "claims.json"  # beside index.md: the claims table as data (the docs' paper pages)


def write_claims_json(path: Path, engines: list[str], rows: list, wall: float) -> None:
    """The claims table as JSON: per row its source, claim, plant and, per engine, what was
    measured and the verdict; the docs build reads it into each paper's page
    (docs/_ext/balancectl_docs.py), so that no verdict there is copied by hand."""
    import json

    data = {
        "wall_time_min": round(wall / 60, 2),
        "engines": engines,
        "claims": [
            {
                "source": source,
                "claim": statement,
                "plant": plant,
                "engines": {
                    e: {"measured": c.measured, "verdict": c.verdict}
                    for e, c in by.items()
                    if e in engines
                },
                "engines_agree": _agree_cell(by, engines).strip("*"),
            }
            for source, statement, plant, by in rows
        ],
    }
    path.write_text(json.dumps(data, indent=2, ensure_ascii=False) + "\n")


def cache_line(s: Section) -> str:
    """``"3 of 6 runs from the cache"`` (the demo's plan found their logs from the same runs), or
    '' for a section without runs."""
    if s.from_cache is None:
        return ""
    cached, total = s.from_cache
    return f"{cached} of {total} runs from the cache"


def cache_summary(sections: list[Section]) -> str:
    """The whole demo's :func:`cache_line`."""
    counts = [s.from_cache for s in sections if s.from_cache is not None]
    if not counts:
        return ""
    return f"{sum(c for c, _ in counts)} of {sum(n for _, n in counts)} runs from the cache"


def write_index(out: Path, sections: list[Section], wall: float) -> None:
    summary = cache_summary(sections)
    made = f"Made by `make demo` in {wall / 60:.1f} min" + (f" ({summary})" if summary else "")
    md = ["# balancectl demo", "", f"{made}. Logs and figures under `results/demo/`.", ""]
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
        if cache_line(s):
            md += [cache_line(s) + ".", ""]
        md += [t + "\n" for t in s.text]
        for caption, path in s.figures:
            md += [f"![{caption}]({path.relative_to(out)})", f"*{caption}*", ""]
    (out / "index.md").write_text("\n".join(md) + "\n")
    write_claims_json(out / CLAIMS_JSON, engines, rows, wall)

    from balancectl.report.demo_page import write_demo_index

    write_demo_index(out, sections, engines, rows, wall)
