"""The documentation site (``make docs``): it builds with zero warnings, its generated references
cover every key of the scenario schema, and no link of the README or the docs leaves the
repository."""

from __future__ import annotations

import json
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


def _copy_site(src: Path) -> None:
    """docs/ into ``src``, and plugins/ beside it (docs/own_controller.md includes the TSID
    plug-in's source by ../plugins/...)."""
    shutil.copytree(ROOT / "docs", src, ignore=shutil.ignore_patterns("_generated", "_build"))
    shutil.copytree(
        ROOT / "plugins",
        src.parent / "plugins",
        ignore=shutil.ignore_patterns("*.egg-info", "__pycache__"),
    )


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site built from a copy of docs/ (the build writes docs/_generated/ beside its pages)."""
    import os

    work = tmp_path_factory.mktemp("docs")
    src = work / "docs"
    env = {  # a fresh checkout: no demo or bench output, whatever this machine has in results/
        **os.environ,
        "BALANCECTL_DEMO_RESULTS": str(work / "no-demo"),
        "BALANCECTL_BENCH_JSON": str(work / "no-bench.json"),
    }
    _copy_site(src)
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
        env=env,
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


# --- the study pages' figures come from the outputs, never from the page -------------------------

STUDY_PAGES = ("papers/nava2016.md", "papers/kanamiya2018.md", "engines.md", "performance.md")
FENCE = re.compile(r"^(```|~~~).*?^\1\s*$", re.DOTALL | re.MULTILINE)
ROLE = re.compile(r"\{[\w-]+\}`[^`]*`")
CODE = re.compile(r"`[^`]*`")
# an equation, figure or section number (``Sec. 3.2``) is not a figure; a version string neither
REFERENCE = re.compile(r"\b(?:[Ee]qs?\.|Figs?\.|Sec\.|Section|Table|Lemma)\s*\(?\d+(?:\.\d+)*")
VERSION = re.compile(r"\b\d+\.\d+\.\d+\b")
DECIMAL = re.compile(r"(?<![\w.^])[-−+]?(?:\d+\.\d+|\d*\.?\d+[eE][-−+]?\d+)\b")
ALLOWED: dict[str, set[str]] = {}  # page -> reviewed bare numbers (none needed today)


def bare_numbers(text: str) -> list[str]:
    """The decimal figures of a page's prose: code blocks, roles, code spans, equation / figure /
    section references and version strings taken out first."""
    text = FENCE.sub(" ", text)
    text = ROLE.sub(" ", text)
    text = CODE.sub(" ", text)
    text = REFERENCE.sub(" ", text)
    text = VERSION.sub(" ", text)
    return DECIMAL.findall(text)


def test_scan_finds_a_hand_number():
    """The scan itself: a figure typed into prose is found, the forms that are not figures are not."""
    page = (
        "RMS 0.0018 and 3e-5; eq. (15), Sec. 3.2, Figs. 4, 5, {demo}`a.json:b;.2f`, {paper}`K = 1.5`,"
        " `--set x=0.5`, icub-models 3.2.0, ×1.5\n```\nrun 2.5\n```\n"
    )
    assert bare_numbers(page) == ["0.0018", "3e-5", "1.5"]


@pytest.mark.parametrize("page", STUDY_PAGES)
def test_study_pages_carry_no_hand_numbers(page: str) -> None:
    """Every decimal figure on the study pages is read from ``make demo`` / ``make bench`` output
    or a scenario file by a role ({demo}, {bench}, {scenario}), or is a paper's printed value
    ({paper}); a bare one is a number typed by hand, which drifts."""
    found = bare_numbers((ROOT / "docs" / page).read_text())
    assert [n for n in found if n not in ALLOWED.get(page, set())] == []


def _fake_demo(root: Path) -> None:
    """A small results/demo folder: claims.json, one section with a compare, and a figure."""
    import json

    (root / "sec").mkdir(parents=True)
    claims = {"wall_time_min": 1.5, "engines": ["pybullet"], "claims": []}
    (root / "claims.json").write_text(json.dumps(claims))
    section = {
        "section": {
            "claims": [
                {
                    "source": "Nava Fig. 2",
                    "measured": "status completed; per-period [rad]: "
                    "0.125, 0.5, 0.25; joints on a limit in 7% of the rows",
                }
            ]
        }
    }
    (root / "sec" / "section.json").write_text(json.dumps(section))
    compare = {
        "runs": [
            {
                "label": "variant=classical",
                "metrics": {
                    "momentum_error_rms": 0.004321,
                    "joint_limit_fraction": 0.25,
                    "cop_margin_min": None,
                },
            }
        ]
    }
    (root / "sec" / "compare.json").write_text(json.dumps(compare))
    ensemble = {
        "variants": [
            {
                "label": "rav=off",
                "status": {"fell": 3},
                "metrics": {"t_end": {"median": 1.5, "min": 1.25, "max": 1.75}},
            }
        ]
    }
    (root / "sec" / "compare_ensemble.json").write_text(json.dumps(ensemble))
    import shutil as _shutil

    _shutil.copyfile(ROOT / "docs" / "_ext" / "balancectl_docs.py", root / "sec" / "fig.png")


def test_demo_roles_read_a_results_folder(tmp_path: Path, monkeypatch) -> None:
    """The roles' values are the folder's: picked by label, by index and by number in a text;
    formatted by the spec; an ensemble as median [min, max]; n/a for null; without the folder,
    the "(run make demo)" placeholder; a key the folder lacks is an error."""
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    import balancectl_docs as D

    demo = tmp_path / "demo"
    _fake_demo(demo)
    monkeypatch.setenv(D.DEMO_ENV, str(demo))
    value = lambda spec: D.demo_value(spec)[0]  # noqa: E731
    assert value("sec/compare.json:runs[variant=classical].metrics.momentum_error_rms;.2g") == (
        "0.0043"
    )
    assert value("sec/compare.json:runs[0].metrics.joint_limit_fraction;.0%") == "25%"
    assert value("sec/compare.json:runs[0].metrics.cop_margin_min") == "n/a"
    measured = "sec/section.json:section.claims[Nava Fig. 2].measured"
    assert [value(measured + k) for k in ("#0", "#-1", "#min", "#max", "#2:0")] == [
        "0.125",
        "0.25",
        "0.125",
        "0.5",
        "7",
    ]
    assert value("sec/compare_ensemble.json:variants[rav=off].metrics.t_end") == "1.5 [1.25, 1.75]"
    assert value("sec/compare_ensemble.json:variants[rav=off].status") == "3 fell"
    assert value("other/compare.json:runs") == D.NOT_IN_RUN  # a section this run did not make
    with pytest.raises(D.SpecError, match="no key"):
        value("sec/compare.json:runs[0].metrics.no_such_metric")
    assert "1.5 min" in D.provenance()
    monkeypatch.setenv(D.DEMO_ENV, str(tmp_path / "none"))
    assert value("sec/compare.json:runs[0].metrics.joint_limit_fraction") == D.MISSING_DEMO
    assert "No `make demo` output" in D.provenance()
    bench = tmp_path / "bench.json"
    bench.write_text('{"loop_ratio_median": {"ramv@mujoco": 2.345}}')
    assert D.bench_value("loop_ratio_median[ramv@mujoco];.2f", bench)[0] == "2.35"
    assert D.bench_value("x", tmp_path / "no.json")[0] == D.MISSING_BENCH
    assert D.scenario_value("nava_one_foot:references.com.frequency;g")[0] == "0.3"


def test_site_shows_the_demo_figures_and_values(tmp_path: Path) -> None:
    """A docs build pointed at a fake demo folder renders its values and copies its figures in
    (no warning); the same page built without it says "(run make demo)" (checked by ``built``)."""
    demo = tmp_path / "demo"
    _fake_demo(demo)
    src = tmp_path / "docs"
    _copy_site(src)
    (src / "probe.md").write_text(
        "---\norphan: true\n---\n# probe\n\n```{demo-source}\n```\n\n"
        "rms {demo}`sec/compare.json:runs[variant=classical].metrics.momentum_error_rms;.3f`\n\n"
        "```{demo-figure} sec/fig.png\nthe figure\n```\n\n```{demo-figure} sec/absent.png\ngone\n```\n"
    )
    env = {**__import__("os").environ, "BALANCECTL_DEMO_RESULTS": str(demo)}
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", str(src), str(tmp_path / "h")],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert proc.returncode == 0 and proc.stderr.strip() == "", proc.stderr[-3000:]
    page = _text(tmp_path / "h" / "probe.html")
    assert "rms 0.004" in page and "1.5 min" in page and "not present when this site" in page
    assert list((tmp_path / "h" / "_images").glob("fig*.png"))


def test_study_pages_without_demo_output(built: Path) -> None:
    """Built with no demo folder (CI), the study pages say so once at the top and show the
    placeholder where a figure would be."""
    for name in ("papers/nava2016.html", "papers/kanamiya2018.html", "engines.html"):
        page = _text(built / "html" / name)
        assert page.count("No `make demo` output was found when this page") <= 1
        assert "No make demo output was found when this page" in page
        assert "(run make demo)" in page


SCORECARD_BLOCK = re.compile(
    r"<!-- scorecard: (?P<cmd>.+?) -->\n(?P<body>.*?)<!-- /scorecard -->", re.S
)
OUTCOME = re.compile(  # balancectl/experiments/scorecard.py TrialResult.outcome ("error" is not)
    r"^(completed|fell|diverged|\d+/\d+ survived|falls at the lowest push"
    r"|(>= )?[0-9.]+ N \([0-9.]+ N s\))$"
)


def _first_table(text: str) -> list[str]:
    """The rows of the first Markdown table in ``text``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return lines[start:end]


def test_the_readme_scorecard_is_the_default_suites_table():
    """README's scorecard block is ``scorecard.md``'s summary table as the command it names
    writes it: the trials of scenarios/suites/balance.yaml in order, a column per preset named
    in the command, every cell an outcome. With that command's output at hand
    (``BALANCECTL_SCORECARD_MD``, or results/scorecard/balance/scorecard.md), the table must be
    that output's, cell for cell."""
    import os

    from balancectl.experiments.suite import load_suite

    block = SCORECARD_BLOCK.search((ROOT / "README.md").read_text())
    assert block, "README.md has no <!-- scorecard: COMMAND --> ... <!-- /scorecard --> block"
    suite = load_suite(ROOT / "scenarios" / "suites" / "balance.yaml")
    named = re.findall(r"--controller (\S+)", block["cmd"])
    assert block["cmd"].startswith("balancectl scorecard scenarios/suites/balance.yaml")
    assert named and set(named) <= set(suite.spec.controllers)
    rows = [[c.strip() for c in row.strip("|").split("|")] for row in _first_table(block["body"])]
    assert rows[0] == ["trial", *named]
    assert [r[0] for r in rows[2:]] == list(suite.spec.trials)
    assert all(OUTCOME.match(cell) for r in rows[2:] for cell in r[1:]), rows
    output = Path(
        os.environ.get("BALANCECTL_SCORECARD_MD", ROOT / "results/scorecard/balance/scorecard.md")
    )
    if output.is_file():
        assert _first_table(block["body"]) == _first_table(output.read_text())


DEMO_TIME_BLOCK = re.compile(
    r"<!-- demo-time: make bench-demo -->\n(?P<body>.*?)<!-- /demo-time -->", re.S
)
DEMO_TIME_ROW = re.compile(
    r"\| (cold|warm) \| (pybullet, mujoco|pybullet) \| \d+(\.\d)? (min|s) \| (none|\d+ of \d+ runs"
    r" from the cache) \| (—|yes|\*\*no\*\*) \| \d+\.\d\d, \d+\.\d\d \|"
)


def test_the_readme_demo_time_is_make_bench_demos_output():
    """README's ``make demo`` times are the table ``make bench-demo`` prints (its
    ``readme_table``): cold and warm on both engines and on PyBullet alone, each with its load
    average. With that command's output at hand (``BALANCECTL_BENCH_DEMO_JSON``, or
    results/bench_demo.json, at full scale), the block must be that output's, line for line."""
    import os

    from benchmarks.demo import readme_table

    block = DEMO_TIME_BLOCK.search((ROOT / "README.md").read_text())
    assert block, "README.md has no <!-- demo-time: make bench-demo --> ... block"
    body = block["body"].strip()
    rows = _first_table(body)
    assert len(rows) == 6 and all(DEMO_TIME_ROW.fullmatch(r) for r in rows[2:]), rows
    assert [r.split("|")[1:3] for r in rows[2:]] == [
        [" cold ", " pybullet, mujoco "],
        [" warm ", " pybullet, mujoco "],
        [" cold ", " pybullet "],
        [" warm ", " pybullet "],
    ]
    output = Path(os.environ.get("BALANCECTL_BENCH_DEMO_JSON", ROOT / "results/bench_demo.json"))
    if output.is_file():
        figures = json.loads(output.read_text())
        if figures.get("scale") == 1 and len(figures.get("demo", {})) == 2:
            assert body == readme_table(figures)


def test_the_pages_say_when_demo_logs_come_from_other_code(tmp_path):
    """The demo's provenance sentence counts the logs whose code digest is not this code's (the
    run cache keeps logs across commits of the same code, so a commit alone does not say)."""
    import h5py

    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    import balancectl_docs as D

    from balancectl.log.provenance import code_digest

    logs = []
    for name, digest in (("a", code_digest()), ("b", "0" * 64), ("c", None)):
        path = tmp_path / name / "run.h5"
        path.parent.mkdir()
        with h5py.File(path, "w") as f:
            group = f.create_group("provenance")
            if digest is not None:
                group.attrs["code_sha256"] = digest
        logs.append(path)
    assert D._staleness(logs[:1]) == " Every log was made by this checkout's code."
    assert D._staleness(logs).startswith(" 2 of its 3 logs were made by other code")
