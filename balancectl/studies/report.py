"""The demo's report: ``index.md`` and ``index.html`` from the studies' sections, each figure beside
the paper figure it reproduces, and a claims table with one verdict column per plant engine and a
column "engines agree"."""

from __future__ import annotations

import html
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

    h = [
        "<!doctype html><meta charset='utf-8'><title>balancectl demo</title>",
        "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 6px}img{max-width:100%}pre{background:#f4f4f4}</style>",
        f"<h1>balancectl demo</h1><p>{html.escape(made).replace('`make demo`', '<code>make demo</code>')}.</p>"
        "<h2>Claims</h2>",
        "<table><tr>" + "".join(f"<th>{html.escape(x)}</th>" for x in head) + "</tr>",
    ]
    for source, statement, plant, by in rows:
        cells = [html.escape(source), html.escape(statement), html.escape(plant)]
        for e in engines:
            c = by.get(e)
            cells += [html.escape(c.measured), f"<b>{c.verdict}</b>"] if c else [_not_run(e), "—"]
        cells.append(html.escape(_agree_cell(by, engines)).replace("**", ""))
        h.append("<tr>" + "".join(f"<td>{x}</td>" for x in cells) + "</tr>")
    h.append("</table>")
    for s in sections:
        h.append(f"<h2>{html.escape(s.title)}</h2><p>Reproduces: {html.escape(s.paper)}</p>")
        if cache_line(s):
            h.append(f"<p>{html.escape(cache_line(s))}.</p>")
        for t in s.text:
            h.append(f"<pre>{html.escape(t)}</pre>")
        for caption, path in s.figures:
            h.append(
                f"<figure><img src='{path.relative_to(out)}'><figcaption>{html.escape(caption)}</figcaption></figure>"
            )
    (out / "index.html").write_text("\n".join(h) + "\n")
