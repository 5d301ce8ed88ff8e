"""One self-contained HTML page from plain data: ``compare``'s ``report.html`` and the demo's
``index.html``.

    from balancectl.report.html import Page, Section, Table, Cell, render
    page = Page("compare", sections=[Section("Metrics", tables=[Table(["metric", "a"], rows)])])
    Path("report.html").write_text(render(page))

No network and nothing beside the file: the style sheet is inline, figures are embedded as base64
data: URIs (a PDF is linked instead; ``Page.embed_figures=False`` links the images beside the page),
there is no JavaScript. Verdicts and run statuses get a
colour (:data:`VERDICT_CLASSES`), every section a table-of-contents entry. Section text is a small
Markdown subset (:func:`markdown`): paragraphs, ``|`` tables, ``-`` lists, fenced code,
`` `code` ``, ``**bold**``, ``*italic*`` and ``[links](url)``.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

# A verdict or status (lower case) -> its CSS class; the colours are in STYLE.
VERDICT_CLASSES = {
    "agrees": "good",
    "completed": "good",
    "yes": "good",
    "true": "bad",  # the metric 'fell'
    "disagrees": "bad",
    "fell": "bad",
    "diverged": "bad",
    "error": "bad",
    "no": "bad",
    "interrupted": "warn",
    "false": "good",
}

STYLE = """
body{font-family:system-ui,sans-serif;max-width:1250px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.6em 0;font-size:.92em}
td,th{border:1px solid #ccc;padding:3px 7px;vertical-align:top}
th{background:#f0f0f4;text-align:left}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
td.good,span.good{background:#d9f2dc;color:#13581c;font-weight:600}
td.bad,span.bad{background:#f9d6d5;color:#8a1410;font-weight:600}
td.warn,span.warn{background:#fdefc8;color:#6b4e00;font-weight:600}
div.wide{overflow-x:auto}
img{max-width:100%;border:1px solid #eee}
figure{margin:1em 0}figcaption{color:#555;font-size:.9em}
pre{background:#f4f4f6;padding:.6em;overflow-x:auto;font-size:.85em}
nav.toc{background:#f8f8fa;border:1px solid #e4e4ea;padding:.4em 1em;display:inline-block}
nav.toc ol{margin:.2em 0;padding-left:1.4em}
dl.kv{display:grid;grid-template-columns:max-content auto;gap:2px 12px}
dl.kv dt{font-weight:600}dl.kv dd{margin:0;font-family:monospace}
""".strip()


@dataclass
class Cell:
    """A table cell: its text and, optionally, a CSS class (``good``/``bad``/``warn``/``num``)
    and a tooltip."""

    text: str
    css: str = ""
    title: str = ""


@dataclass
class Table:
    header: list[str]
    rows: list[list[Cell | str]]
    caption: str = ""
    id: str = ""


@dataclass
class Figure:
    caption: str
    path: Path  # PNG embedded; any other format linked (relative to the page's folder)


@dataclass
class Section:
    title: str
    text: list[str] = field(default_factory=list)  # Markdown-subset paragraphs
    tables: list[Table] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    facts: list[tuple[str, str]] = field(default_factory=list)  # a key: value list
    code: list[tuple[str, str]] = field(default_factory=list)  # (caption, text) blocks
    id: str = ""


@dataclass
class Page:
    title: str
    intro: list[str] = field(default_factory=list)  # Markdown-subset paragraphs
    sections: list[Section] = field(default_factory=list)
    embed_figures: bool = True  # False: <img> links to the PNG files beside the page


def verdict_class(text: str) -> str:
    """The CSS class of a verdict or status text ('' for anything else)."""
    return VERDICT_CLASSES.get(text.strip().strip("*").lower(), "")


def slug(text: str, used: set[str]) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
    name, k = base, 2
    while name in used:
        name, k = f"{base}-{k}", k + 1
    used.add(name)
    return name


# ------------------------------------------------------------------------- markdown subset
_INLINE = [
    (re.compile(r"`([^`]+)`"), r"<code>\1</code>"),
    (re.compile(r"\*\*([^*]+)\*\*"), r"<b>\1</b>"),
    (re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])"), r"<i>\1</i>"),
    (re.compile(r"\[([^\]]+)\]\(([^)\s]+)\)"), r"<a href='\2'>\1</a>"),
]


def inline(text: str) -> str:
    """Escape ``text`` and apply the inline Markdown subset (code spans are left as they are)."""
    parts = re.split(r"(`[^`]+`)", text)
    out = []
    for part in parts:
        if part.startswith("`") and part.endswith("`") and len(part) > 1:
            out.append(f"<code>{html.escape(part[1:-1])}</code>")
            continue
        s = html.escape(part, quote=False)
        for pattern, repl in _INLINE[1:]:
            s = pattern.sub(repl, s)
        out.append(s)
    return "".join(out)


def _split_row(line: str) -> list[str]:
    """A Markdown table row's cells (``\\|`` is a literal pipe)."""
    line = line.strip()
    line = line[1:] if line.startswith("|") else line
    line = line[:-1] if line.endswith("|") and not line.endswith("\\|") else line
    cells = re.split(r"(?<!\\)\|", line)
    return [c.strip().replace("\\|", "|") for c in cells]


def _md_table(lines: list[str]) -> str:
    rows = [_split_row(x) for x in lines]
    is_rule = len(rows) > 1 and all(re.fullmatch(r":?-{3,}:?", c) for c in rows[1] if c)
    header, body = (rows[0], rows[2:]) if is_rule else ([], rows)
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{inline(c)}</th>" for c in header) + "</tr>")
    for row in body:
        out.append("<tr>" + "".join(_md_cell(c) for c in row) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _md_cell(text: str) -> str:
    css = verdict_class(text) or ("num" if _is_number(text) else "")
    return f"<td class='{css}'>{inline(text)}</td>" if css else f"<td>{inline(text)}</td>"


def _is_number(text: str) -> bool:
    return bool(re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?( \S+)?", text.strip()))


def markdown(text: str) -> str:
    """The Markdown subset as HTML: blank-line separated blocks, each a table (every line starts
    with ``|``), a list (``- ``), a fenced code block, a heading (``#``) or a paragraph."""
    out: list[str] = []
    blocks: list[list[str]] = []
    cur: list[str] = []
    fence = False
    for line in text.splitlines():
        if line.strip().startswith("```"):
            cur.append(line)
            fence = not fence
            if not fence:
                blocks.append(cur)
                cur = []
            continue
        if not fence and not line.strip():
            if cur:
                blocks.append(cur)
            cur = []
            continue
        cur.append(line)
    if cur:
        blocks.append(cur)
    for block in blocks:
        first = block[0].strip()
        if first.startswith("```"):
            body = "\n".join(block[1:-1] if block[-1].strip().startswith("```") else block[1:])
            out.append(f"<pre>{html.escape(body)}</pre>")
        elif all(x.strip().startswith("|") for x in block):
            out.append(_md_table(block))
        elif all(x.strip().startswith(("- ", "* ")) for x in block):
            items = "".join(f"<li>{inline(x.strip()[2:])}</li>" for x in block)
            out.append(f"<ul>{items}</ul>")
        elif first.startswith("#"):
            level = min(6, len(first) - len(first.lstrip("#")) + 2)
            out.append(f"<h{level}>{inline(first.lstrip('#').strip())}</h{level}>")
            if len(block) > 1:
                out.append(markdown("\n".join(block[1:])))
        else:
            out.append(f"<p>{inline(' '.join(x.strip() for x in block))}</p>")
    return "\n".join(out)


# ----------------------------------------------------------------------------- rendering
def _cell(c: Cell | str) -> str:
    if not isinstance(c, Cell):
        c = Cell(str(c), verdict_class(str(c)))
    attrs = f" class='{c.css}'" if c.css else ""
    if c.title:
        attrs += f" title='{html.escape(c.title)}'"
    return f"<td{attrs}>{html.escape(c.text)}</td>"


def render_table(t: Table) -> str:
    out = ["<div class='wide'>", f"<table id='{html.escape(t.id)}'>" if t.id else "<table>"]
    if t.caption:
        out.append(f"<caption>{inline(t.caption)}</caption>")
    out.append("<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in t.header) + "</tr>")
    for row in t.rows:
        out.append("<tr>" + "".join(_cell(c) for c in row) + "</tr>")
    out.append("</table></div>")
    return "\n".join(out)


IMAGE_TYPES = {
    ".png": "image/png",
    ".gif": "image/gif",
    ".jpg": "image/jpeg",
    ".svg": "image/svg+xml",
}


def render_figure(f: Figure, base: Path | None, embed: bool = True) -> str:
    """An image embedded as a data: URI (``embed``), or an <img> of the file beside the page; a
    file a browser does not show (PDF, MP4) is linked."""
    cap = f"<figcaption>{inline(f.caption)}</figcaption>"
    path = Path(f.path)
    kind = IMAGE_TYPES.get(path.suffix.lower())
    alt = html.escape(f.caption)
    if kind is not None and embed and path.is_file():
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f"<figure><img alt='{alt}' src='data:{kind};base64,{data}'>{cap}</figure>"
    href = html.escape(str(_relative(path, base)))
    if kind is not None:
        return f"<figure><img alt='{alt}' src='{href}'>{cap}</figure>"
    return f"<figure><a href='{href}'>{html.escape(path.name)}</a>{cap}</figure>"


def _relative(path: Path, base: Path | None) -> Path:
    if base is None:
        return path
    try:
        return path.resolve().relative_to(base.resolve())
    except ValueError:
        return path


def render(page: Page, base: Path | None = None) -> str:
    """The page as one HTML document; ``base`` is the folder the page is written to (links to
    files that are not embedded are made relative to it)."""
    used: set[str] = set()
    ids = [s.id or slug(s.title, used) for s in page.sections]
    h = [
        "<!doctype html>",
        "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(page.title)}</title>",
        f"<style>{STYLE}</style></head><body>",
        f"<h1>{html.escape(page.title)}</h1>",
    ]
    h += [markdown(p) for p in page.intro]
    if len(page.sections) > 1:
        items = "".join(
            f"<li><a href='#{i}'>{html.escape(s.title)}</a></li>"
            for i, s in zip(ids, page.sections, strict=True)
        )
        h.append(f"<nav class='toc'><b>Contents</b><ol>{items}</ol></nav>")
    for i, s in zip(ids, page.sections, strict=True):
        h.append(f"<section id='{i}'><h2>{html.escape(s.title)}</h2>")
        h += [markdown(p) for p in s.text]
        if s.facts:
            h.append(
                "<dl class='kv'>"
                + "".join(f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in s.facts)
                + "</dl>"
            )
        h += [render_table(t) for t in s.tables]
        for caption, text in s.code:
            h.append(f"<p>{inline(caption)}</p><pre>{html.escape(text)}</pre>")
        h += [render_figure(f, base, page.embed_figures) for f in s.figures]
        h.append("</section>")
    h.append("</body></html>")
    return "\n".join(h) + "\n"


def write(page: Page, path: str | Path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(page, out.parent), encoding="utf-8")
    return out


def number_text(value: object, fmt: str = ".4g") -> str:
    """A metric value as the report shows it (NaN and None as 'nan' and '—')."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return format(value, fmt) if value == value else "nan"
    if isinstance(value, Sequence) and not isinstance(value, str):
        return ", ".join(number_text(v, fmt) for v in value)
    return str(value)
