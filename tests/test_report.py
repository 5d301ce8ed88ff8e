"""``report.html``: the renderer's Markdown subset, and ``compare --ensemble 3``'s report read back
by a real headless Chromium (``--dump-dom``, ``--screenshot``) and checked against compare.json."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from balancectl.report.html import Cell, Page, Section, Table, markdown, render
from tests.chromium import FLAGS, require_chromium

ROOT = Path(__file__).resolve().parents[1]


class _Tables(HTMLParser):
    """Every ``<table id=...>``'s rows as lists of (text, class) cells."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: dict[str, list[list[tuple[str, str]]]] = {}
        self._table: str | None = None
        self._cell: list[str] | None = None
        self._css = ""
        self.srcs: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table" and a.get("id"):
            self._table = a["id"]
            self.tables[self._table] = []
        elif tag == "tr" and self._table:
            self.tables[self._table].append([])
        elif tag in ("td", "th") and self._table:
            self._cell, self._css = [], a.get("class") or ""
        if tag in ("img", "script", "link") and (a.get("src") or a.get("href")):
            self.srcs.append(a.get("src") or a.get("href") or "")

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None and self._table:
            self.tables[self._table][-1].append(("".join(self._cell).strip(), self._css))
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def test_markdown_tables_lists_and_escaping():
    """A Markdown table becomes an HTML table (verdicts coloured, numbers right-aligned, escaped
    pipes kept), a list a <ul>, fenced code a <pre>; HTML in the text is escaped."""
    text = (
        "| claim | measured | verdict |\n| --- | --- | --- |\n"
        "| \\|H~\\| small | 0.0011 | agrees |\n| x | <b>2</b> | disagrees |"
    )
    out = markdown(text)
    parser = _Tables()
    parser.feed(out.replace("<table>", "<table id='t'>"))
    rows = parser.tables["t"]
    assert [c[0] for c in rows[0]] == ["claim", "measured", "verdict"]
    assert rows[1] == [("|H~| small", ""), ("0.0011", "num"), ("agrees", "good")]
    assert rows[2][1] == ("<b>2</b>", "") and rows[2][2] == ("disagrees", "bad")
    assert "<ul><li><code>a</code> and <b>b</b></li></ul>" in markdown("- `a` and **b**")
    assert "<pre>x &lt; 1\n</pre>" in markdown("```\nx < 1\n```").replace("1</pre>", "1\n</pre>")
    assert "<script>" not in render(Page("t", intro=["<script>alert(1)</script>"]))


def test_page_has_contents_and_no_external_resources(tmp_path):
    """Several sections: a table of contents linking each; figures embedded as data: URIs."""
    from PIL import Image

    png = tmp_path / "f.png"
    Image.new("RGB", (4, 4), (255, 0, 0)).save(png)
    from balancectl.report.html import Figure

    page = Page(
        "p",
        sections=[
            Section("A", tables=[Table(["x"], [[Cell("completed", "good")]], id="a")]),
            Section("B", figures=[Figure("red", png)]),
        ],
    )
    out = render(page, tmp_path)
    assert "<nav class='toc'>" in out and "href='#a'" in out and "href='#b'" in out
    assert re.findall(r"src='([^']{0,22})", out) == ["data:image/png;base64,"]
    assert "http://" not in out and "https://" not in out


def _number(text: str) -> float:
    return math.nan if text == "nan" else float(text)


@pytest.mark.slow
def test_compare_ensemble_report_matches_compare_json(tmp_path):
    """``compare --ensemble 3`` (2 variants x 3 seeds, 0.2 s) writes report.html beside
    compare.json. Chromium's DOM of it holds the metric table with one column per run of
    compare.json and one row per metric (units in the name), every value equal to the JSON's to
    the 4 significant digits shown, the statuses coloured; the ensembles' table has a column per
    variant; nothing is loaded from elsewhere; the screenshot shows the green status cells."""
    chromium = require_chromium()
    out = tmp_path / "cmp"
    cmd = [sys.executable, "-m", "balancectl.cli", "compare", "scenarios/nava_two_feet.yaml"]
    cmd += ["--vary", "controller.variant=classical,corrected", "--ensemble", "3"]
    cmd += ["--set", "duration=0.2", "--set", "initial_state.perturbation=1e-3"]
    cmd += ["--workers", "2", "--out", str(out)]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    report = out / "report.html"
    assert f"wrote {report}" in done.stdout + done.stderr
    data = json.loads((out / "compare.json").read_text())

    browser = [chromium, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}"]
    dom = subprocess.run(
        [*browser, "--dump-dom", report.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout
    parser = _Tables()
    parser.feed(dom)
    assert all(s.startswith("data:image/png;base64,") for s in parser.srcs) and parser.srcs
    rows = parser.tables["metrics"]
    assert [c[0] for c in rows[0]] == ["metric", *(r["label"] for r in data["runs"])]
    assert len(data["runs"]) == 6
    from balancectl.report.compare_page import metric_label

    assert [r[0][0] for r in rows[1:]] == [metric_label(m) for m in data["metrics"]]
    assert "t_end [s]" in [r[0][0] for r in rows] and "cop_margin_min [m]" in [
        r[0][0] for r in rows
    ]
    for row, metric in zip(rows[1:], data["metrics"], strict=True):
        for (text, css), run in zip(row[1:], data["runs"], strict=True):
            value = run["metrics"].get(metric)
            if value is None:
                assert text == "—", (metric, text)
            elif isinstance(value, bool):
                assert text == str(value).lower(), (metric, text)
            elif isinstance(value, (int, float)):
                assert np.isclose(_number(text), value, rtol=5e-4, atol=0), (metric, text, value)
                assert css == "num"
            else:
                assert text == str(value), (metric, text, value)
            if metric == "status":
                assert css == ("good" if value == "completed" else css) and text == value
    from balancectl.log.reader import RunLog

    with RunLog(data["runs"][0]["path"]) as log:
        attrs = log.attrs
    for label, key in (
        ("commit", "git_commit"),
        ("engine", "plant_engine"),
        ("dirty", "git_dirty"),
    ):
        if key in attrs:
            value = str(attrs[key]).lower() if key == "git_dirty" else str(attrs[key])
            assert f"<dt>{label}</dt><dd>{value}</dd>" in dom, label
    assert "controller.variant=classical" in dom  # the overrides of the runs
    ens = parser.tables["ensembles"]
    assert [c[0] for c in ens[0]] == [
        "metric",
        "variant=classical (N=3)",
        "variant=corrected (N=3)",
    ]

    png = tmp_path / "report.png"
    subprocess.run(
        [*browser, f"--screenshot={png}", "--window-size=1200,900", report.as_uri()],
        capture_output=True,
        timeout=120,
    )
    from PIL import Image

    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)
    green = np.abs(rgb - np.array([0xD9, 0xF2, 0xDC])).max(axis=-1) < 6  # td.good
    assert green.sum() > 500


def test_demo_index_renders_tables_contents_and_verdict_colours(tmp_path):
    """The demo's index.html: the claims table with each verdict coloured and the engines'
    agreement, a table of contents with one entry per section, each section's Markdown table
    rendered as a table (not as text in <pre>), its claims in a table, figures linked beside."""
    from types import SimpleNamespace as NS

    from balancectl.report.demo_page import write_demo_index

    ok = NS(source="Nava 2016 Fig. 2", statement="|H~| -> 0", measured="0.0011", verdict="agrees")
    bad = NS(
        source="Nava 2016 Fig. 4", statement="x_G bounded", measured="2.1", verdict="disagrees"
    )
    sections = [
        NS(
            title="One foot",
            paper="Figs. 1, 2",
            text=["Eigenvalues:\n\n| variant | max Re |\n| --- | --- |\n| classical | -0.5 |"],
            figures=[("fig 2", tmp_path / "one" / "fig2.png")],
            claims=[ok, bad],
            engine="pybullet",
            plant="1000 Hz, URDF damping",
        ),
        NS(title="Two feet", paper="Fig. 3", text=[], figures=[], claims=[], engine="pybullet"),
    ]
    claims = {
        "wall_time_min": 1.0,
        "engines": ["pybullet", "mujoco"],
        "claims": [
            {
                "source": c.source,
                "claim": c.statement,
                "plant": "1000 Hz",
                "engines": {
                    e: {"measured": c.measured, "verdict": c.verdict}
                    for e in ("pybullet", "mujoco")
                },
                "engines_agree": "yes",
            }
            for c in (ok, bad)
        ],
    }
    (tmp_path / "claims.json").write_text(json.dumps(claims))
    path = write_demo_index(tmp_path, sections, tmp_path / "claims.json")
    text = path.read_text()
    parser = _Tables()
    parser.feed(text)
    claims = parser.tables["claims"]
    assert [c[0] for c in claims[0]][-1] == "engines agree"
    assert claims[1][4] == ("agrees", "good") and claims[2][4] == ("disagrees", "bad")
    assert claims[1][-1] == ("yes", "good")
    assert "<nav class='toc'>" in text and text.count("<li><a href='#") == 3
    assert "<pre>" not in text and "<td class='num'>-0.5</td>" in text
    assert "src='one/fig2.png'" in text


def test_compare_page_links_replay_recordings_beside_the_logs(tmp_path):
    """A run whose log folder holds a .viser recording gets it in the runs table; a run without
    gets '—'; an unreadable log is a provenance note, not an error."""
    from balancectl.report.compare_page import compare_page

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "run.viser").write_bytes(b"x")
    runs = [
        {
            "label": name,
            "path": str(tmp_path / name / "run.h5"),
            "status": "completed",
            "reason": "",
            "overrides": [],
            "metrics": {"t_end": 1.0},
        }
        for name in ("a", "b")
    ]
    page = compare_page({"metrics": ["t_end"], "runs": runs}, tmp_path)
    parser = _Tables()
    parser.feed(render(page, tmp_path))
    rows = parser.tables["runs"]
    assert rows[1][-1][0] == "a/run.viser" and rows[2][-1][0] == "—"
    assert rows[1][1] == ("completed", "good")
    assert parser.tables["metrics"][1][0][0] == "t_end [s]"


def _md_table(lines: list[str], head: str) -> list[list[str]]:
    """The Markdown table whose header row starts with ``head``: its rows' cells, the header's
    too, ``**`` and escaped pipes undone (the separator row left out)."""
    start = next(i for i, ln in enumerate(lines) if ln.startswith(head))
    rows = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        cells = [c.strip().replace("\\|", "|").strip("*") for c in re.split(r"(?<!\\)\|", ln)]
        if not set("".join(cells)) <= set("- "):
            rows.append(cells[1:-1])
    return rows


def test_demo_index_md_html_and_claims_json_are_one_table(tmp_path):
    """The demo's claims table is computed once (studies/report.py claims_data -> claims.json):
    index.md and index.html show the same cells (the engines' agreement included, a split claim
    'no' in both), and index.html reads claims.json rather than judging again (an edited file
    shows in the page)."""
    from balancectl.report.demo_page import write_demo_index
    from balancectl.studies.claims import Claim
    from balancectl.studies.report import write_index
    from balancectl.studies.runs import Section

    same = Claim("Nava 2016 Fig. 2", "|H~| -> 0", "0.0011", True)
    split = {e: Claim("Kanamiya Sec. 7", "x_G bounded", m, ok) for e, m, ok in
             (("pybullet", "2.1 cm", False), ("mujoco", "0.4 cm", True))}  # fmt: skip
    sections = [
        Section("One foot", "Fig. 2", claims=[same, split[e]], engine=e, plant="1000 Hz")
        for e in ("pybullet", "mujoco")
    ] + [Section("Only PyBullet", "Fig. 5", claims=[same], engine="pybullet", plant="200 Hz")]
    for i, s in enumerate(sections):
        s.from_cache = (i, 2)
    write_index(tmp_path, sections, 95.0)
    data = json.loads((tmp_path / "claims.json").read_text())
    assert [c["engines_agree"] for c in data["claims"]] == ["yes", "no", "—"]
    md = _md_table((tmp_path / "index.md").read_text().splitlines(), "| source |")
    parser = _Tables()
    parser.feed((tmp_path / "index.html").read_text())
    html = [[text for text, _ in row] for row in parser.tables["claims"]]
    assert md == html
    assert html[2][-1] == "no" and parser.tables["claims"][2][-1][1] == "bad"
    assert html[3][5:] == ["not run on mujoco", "—", "—"]
    data["claims"][1]["engines_agree"] = "yes"
    (tmp_path / "claims.json").write_text(json.dumps(data))
    parser = _Tables()
    parser.feed(write_demo_index(tmp_path, sections, tmp_path / "claims.json").read_text())
    assert parser.tables["claims"][2][-1] == ("yes", "good")


def test_demo_html_says_how_many_runs_came_from_the_cache(tmp_path):
    """index.html carries index.md's "N of M runs from the cache": the whole demo's (from
    claims.json) in the line that opens both, and each section's under its title."""
    from balancectl.studies.claims import Claim
    from balancectl.studies.report import write_index
    from balancectl.studies.runs import Section

    c = Claim("Nava 2016 Fig. 2", "|H~| -> 0", "0.0011", True)
    sections = [
        Section("One foot", "Fig. 2", claims=[c], engine="pybullet", from_cache=(3, 4)),
        Section("Two feet", "Fig. 3", claims=[c], engine="pybullet", from_cache=(0, 2)),
        Section("The model", "—"),
    ]
    write_index(tmp_path, sections, 95.0)
    md = (tmp_path / "index.md").read_text()
    html = (tmp_path / "index.html").read_text()
    assert json.loads((tmp_path / "claims.json").read_text())["runs_from_cache"] == [3, 6]
    made = "Made by `make demo` in 1.6 min (3 of 6 runs from the cache)"
    assert made in md
    assert "Made by <code>make demo</code> in 1.6 min (3 of 6 runs from the cache)" in html
    for line in ("3 of 4 runs from the cache.", "0 of 2 runs from the cache."):
        assert md.count(line) == 1 and html.count(line) == 1
