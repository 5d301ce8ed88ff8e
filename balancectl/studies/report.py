"""The demo's report: ``claims.json``, ``index.md`` and ``index.html`` from the studies' sections,
each figure beside the paper figure it reproduces, and a claims table with one verdict column per
plant engine and a column "engines agree".

The claims table is computed once (:func:`claims_data`: the claims merged over the engines, the
engines' agreement, the runs taken from the run cache) and written as ``claims.json``; ``index.md``
is rendered from that data and ``index.html`` (:mod:`balancectl.report.demo_page`) reads the
file, so the Markdown, the HTML page and the docs' paper pages cannot disagree."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from balancectl.report.demo_page import NOT_AGREED, cache_line, not_run
from balancectl.studies.runs import Section

CLAIMS_JSON = "claims.json"  # beside index.md: the claims table as data (the docs' paper pages)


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


def engines_agree(by: dict, engines: list[str]) -> str:
    """``yes`` when every engine judged the claim and all gave one verdict, ``no`` when they
    differ, ``—`` with fewer than two engines or an engine that did not judge it."""
    verdicts = {by[e].verdict for e in engines if e in by}
    if len(engines) < 2 or len(verdicts) == 0 or any(e not in by for e in engines):
        return "—"
    return "yes" if len(verdicts) == 1 else NOT_AGREED


def cache_counts(sections: list[Section]) -> tuple[int, int] | None:
    """(runs taken from the run cache, runs) of the whole demo's plan; None without runs."""
    counts = [s.from_cache for s in sections if s.from_cache is not None]
    if not counts:
        return None
    return sum(c for c, _ in counts), sum(n for _, n in counts)


def claims_data(sections: list[Section], wall: float) -> dict[str, Any]:
    """The claims table as data (``claims.json``): per row its source, claim, plant, per engine
    what was measured and the verdict, and whether the engines agree; the demo's wall time and
    the runs taken from the run cache. The one computation index.md, index.html and the docs'
    paper pages (docs/_ext/balancectl_docs.py) read."""
    engines, rows = _claim_rows(sections)
    cached = cache_counts(sections)
    return {
        "wall_time_min": round(wall / 60, 2),
        "engines": engines,
        "runs_from_cache": list(cached) if cached is not None else None,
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
                "engines_agree": engines_agree(by, engines),
            }
            for source, statement, plant, by in rows
        ],
    }


def write_claims_json(path: Path, data: dict[str, Any]) -> None:
    """:func:`claims_data` as JSON."""
    path.write_text(json.dumps(data, indent=2, ensure_ascii=False) + "\n")


def cache_summary(sections: list[Section]) -> str:
    """The whole demo's :func:`balancectl.report.demo_page.cache_line`."""
    return cache_line(cache_counts(sections))


def claims_markdown(data: dict[str, Any]) -> list[str]:
    """The claims table of :func:`claims_data` as Markdown lines."""
    engines = data["engines"]
    head = ["source", "claim", "plant (control rate, joint damping)"]
    for e in engines:
        head += [f"measured ({e})", e]
    head += ["engines agree"]
    md = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for row in data["claims"]:
        cells = [_cell(row["source"]), _cell(row["claim"]), _cell(row["plant"])]
        for e in engines:
            c = row["engines"].get(e)
            cells += [_cell(c["measured"]), f"**{c['verdict']}**"] if c else [not_run(e), "—"]
        agree = row["engines_agree"]
        cells.append(f"**{agree}**" if agree == NOT_AGREED else agree)
        md.append("| " + " | ".join(cells) + " |")
    return md


def write_index(out: Path, sections: list[Section], wall: float) -> None:
    """claims.json, then index.md from its data and index.html from the file."""
    data = claims_data(sections, wall)
    write_claims_json(out / CLAIMS_JSON, data)
    summary = cache_line(data["runs_from_cache"])
    made = f"Made by `make demo` in {data['wall_time_min']:.1f} min"
    made += f" ({summary})" if summary else ""
    md = ["# balancectl demo", "", f"{made}. Logs and figures under `results/demo/`.", ""]
    md += ["## Claims", "", *claims_markdown(data)]
    for s in sections:
        md += ["", f"## {s.title}", "", f"Reproduces: {s.paper}", ""]
        if cache_line(s.from_cache):
            md += [cache_line(s.from_cache) + ".", ""]
        md += [t + "\n" for t in s.text]
        for caption, path in s.figures:
            md += [f"![{caption}]({path.relative_to(out)})", f"*{caption}*", ""]
    (out / "index.md").write_text("\n".join(md) + "\n")

    from balancectl.report.demo_page import write_demo_index

    write_demo_index(out, sections, out / CLAIMS_JSON)
