"""The documentation site (``make docs``): it builds with zero warnings, its generated references
cover every key of the scenario schema, and no link of the README or the docs leaves the
repository."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from balancectl.scenario import json_schema

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)\s]+)\)")
OUTSIDE = re.compile(r"\.\./shared|\.\./\.\./")  # a path a clone does not have (DESIGN.md was one)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site built from a copy of docs/ (the build writes docs/_generated/ beside its pages)."""
    work = tmp_path_factory.mktemp("docs")
    src = work / "docs"
    shutil.copytree(ROOT / "docs", src, ignore=shutil.ignore_patterns("_generated", "_build"))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            str(src),
            str(work / "html"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stderr.strip() == "", proc.stderr[-3000:]  # zero warnings, not only no errors
    return work


def _rows(page: Path) -> dict[str, str]:
    """key -> description of every row of the generated scenario table."""
    rows = {}
    for line in page.read_text().splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if len(cells) == 6 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = cells[5]
    return rows


def test_scenario_reference_lists_every_schema_key(built: Path) -> None:
    """Every property of every model of ``balancectl schema`` has a row of its own (the last part
    of its dotted key is the property's name) carrying the property's description."""
    schema = json_schema()
    rows = _rows(built / "docs" / "_generated" / "scenario_keys.md")
    by_leaf: dict[str, list[str]] = {}
    for key, desc in rows.items():
        by_leaf.setdefault(re.split(r"[.\]]", key)[-1], []).append(desc)
    models = [schema, *schema["$defs"].values()]
    missing = []
    n = 0
    for model in models:
        for name, prop in model.get("properties", {}).items():
            n += 1
            desc = " ".join((prop.get("description") or "").split())
            if not any(d.replace("\\|", "|") == desc for d in by_leaf.get(name, [])):
                missing.append(f"{model.get('title')}.{name}")
    assert n > 100  # the walk saw the whole schema
    assert missing == []


def _text(page: Path) -> str:
    """The visible text of an HTML page: tags dropped, entities decoded, spaces collapsed."""
    import html

    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", page.read_text())).split())


def test_reference_pages_are_in_the_site(built: Path) -> None:
    """The generated pages are rendered: the CLI page names every command, the log page every
    standard signal."""
    from balancectl.log import schema

    cli = _text(built / "html" / "reference" / "cli.html")
    for command in (
        "balancectl run",
        "balancectl compare",
        "balancectl validate",
        "balancectl plot",
    ):
        assert command in cli
    log = _text(built / "html" / "reference" / "log-format.html")
    for path in schema.SIGNAL_SPECS:
        assert path in log
    api = (built / "html" / "reference" / "api.html").read_text()
    for name in ("load_scenario", "run", "compare", "RunLog"):
        assert f"balancectl.api.{name}" in api


def test_no_link_leaves_the_repository() -> None:
    """README and docs: every link is a path inside the checkout that exists (or an anchor)."""
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    bad = []
    for page in pages:
        if "_generated" in page.parts:
            continue
        for target in LINK.findall(page.read_text()):
            if target.startswith("#"):
                continue
            path = target.split("#", 1)[0]
            resolved = (page.parent / path).resolve()
            if "://" in target or not resolved.is_relative_to(ROOT) or not resolved.exists():
                bad.append(f"{page.relative_to(ROOT)}: {target}")
        bad += [f"{page.relative_to(ROOT)}: {m}" for m in OUTSIDE.findall(page.read_text())]
    assert bad == []


def test_readme_is_a_front_door():
    """README.md: at most 200 lines, and every doc page it points to is in the site's toctree
    (docs/index.md), so the built site holds what the README promises."""
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    index = (ROOT / "docs" / "index.md").read_text()
    for target in LINK.findall(readme):
        if target.startswith("docs/") and target.endswith(".md") and "/reference/" not in target:
            assert target[len("docs/") : -len(".md")] in index, target


def test_paper_pages_take_their_verdicts_from_the_demo(tmp_path):
    """The paper pages' verdict tables are generated from ``make demo``'s claims.json (written by
    the demo's report beside index.md), each claim on its paper's page, never copied by hand."""
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    import balancectl_docs

    from balancectl.studies.claims import Claim
    from balancectl.studies.report import claims_data, write_claims_json
    from balancectl.studies.runs import Section

    nava = Claim("Nava Fig. 3", "classical grows", "0.096 -> 0.239 rad", True)
    kana = Claim("Kanamiya Sec. 7", "collocated flattens", "diverged 5/5", False)
    sections = [
        Section("Two feet", "Fig. 3", claims=[nava], engine="pybullet", plant="1000 Hz, none"),
        Section("Two feet", "Fig. 3", claims=[nava], engine="mujoco", plant="1000 Hz, none"),
        Section("Roll", "Sec. 7", claims=[kana], engine="pybullet", plant="1000 Hz, D = 1"),
    ]
    path = tmp_path / "claims.json"
    write_claims_json(path, claims_data(sections, 600.0))
    page = balancectl_docs.claims_markdown("nava2016", path)
    assert "| Nava Fig. 3 | classical grows (Two feet) | 1000 Hz, none |" in page
    assert page.count("**agrees**") == 2 and "Kanamiya" not in page and "| yes |" in page
    other = balancectl_docs.claims_markdown("kanamiya2018", path)
    assert "**disagrees**" in other and "not run" in other and "Nava" not in other
    assert "No `make demo` output" in balancectl_docs.claims_markdown("nava2016", tmp_path / "x")
