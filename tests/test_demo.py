"""`make demo` end to end at a small scale: every section runs, index.md/html list the claims with
computed verdicts and show figures that exist."""

from __future__ import annotations

import re

from balancectl import demo


def _plant_ok(cell: str) -> bool:
    """A plant cell as balancectl.studies.runs.plant_label writes it: '<rate> Hz, <joint damping>'."""
    return re.fullmatch(r" \d+(\.\d+)? Hz, (no joint damping|D = [^|]+) ", cell) is not None


def test_demo_writes_index_with_claims_and_figures(tmp_path, monkeypatch):
    """At BALANCECTL_DEMO_SCALE=0.03 the demo writes index.md and index.html under results/demo,
    with a claims table (each verdict 'agrees' or 'disagrees', none hard-coded: every claim carries
    a measured figure), and every image it links exists."""
    monkeypatch.setenv("BALANCECTL_DEMO_SCALE", "0.03")
    monkeypatch.setattr(demo, "results_dir", lambda: tmp_path)
    assert demo.main(["--fresh"]) == 0
    out = tmp_path / "demo"
    md = (out / "index.md").read_text()
    assert (out / "index.html").read_text().startswith("<!doctype html>")
    rows = [line for line in md.splitlines() if re.match(r"^\| (Nava|Kanamiya|README)", line)]
    cells = [re.split(r"(?<!\\)\|", row)[1:-1] for row in rows]  # split on unescaped pipes
    # source | claim | plant | measured, verdict per engine (pybullet, mujoco) | engines agree
    assert len(rows) >= 12 and all(len(c) == 8 for c in cells)
    raw, cells = cells, [[c[0], c[1], *c[3:]] for c in cells if _plant_ok(c[2])]
    assert len(cells) == len(rows)
    verdicts = ("**agrees**", "**disagrees**")
    assert all(c[2].strip() and c[3].strip() in verdicts for c in cells)
    # every claim has a MuJoCo verdict too (RAM/V's PD servo goes through the torque input)
    assert all(c[4].strip() and c[5].strip() in verdicts for c in cells)
    for c in cells:
        both = c[5].strip() in verdicts
        expected = ("yes" if c[3] == c[5] else "**no**") if both else "—"
        assert c[6].strip() == expected
    # each Nava two-feet claim on the ideal plant and on the authors' Gazebo plant (issue 21)
    plants = {c[2].strip() for c in raw if c[0].strip() in ("Nava Fig. 3", "Nava Fig. 3/5")}
    assert "1000 Hz, no joint damping" in plants
    assert "100 Hz, D = 1 N m s/rad, uncompensated" in plants
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(images) >= 10
    assert all((out / p).exists() for p in images)
    assert any(p.endswith(".gif") for p in images)
    assert "spectral abscissa" in md
    # the first demo ran every run; a second one takes every run from the run cache (no log
    # rewritten) and writes the same claims, saying so per section
    counts = re.findall(r"^(\d+) of (\d+) runs from the cache\.$", md, re.M)
    assert counts and all(c == "0" for c, _ in counts)
    logs = sorted(out.rglob("run.h5"))
    stamps = [(p.stat().st_ino, p.stat().st_mtime_ns) for p in logs]
    assert demo.main([]) == 0
    warm = (out / "index.md").read_text()
    again = re.findall(r"^(\d+) of (\d+) runs from the cache\.$", warm, re.M)
    assert again == [(n, n) for _, n in counts]
    assert [(p.stat().st_ino, p.stat().st_mtime_ns) for p in logs] == stamps
    assert [r for r in warm.splitlines() if r in rows] == rows


def test_a_one_engine_demo_reports_the_model_on_every_engine(tmp_path, monkeypatch):
    """``BALANCECTL_DEMO_ENGINES=pybullet make demo`` runs the claims on PyBullet alone, but its
    model report still covers every engine of the demo: the docs' engine page reads each one's
    agreement figures (``{demo}`model_report.json:agreement.<engine>...```), and a missing key
    fails the docs build that ``make demo`` ends with. The runs and sections are left out here
    (the test above runs them)."""
    import json
    import sys

    from balancectl.paths import REPO_ROOT

    monkeypatch.setenv("BALANCECTL_DEMO_ENGINES", "pybullet")
    monkeypatch.setattr(demo, "results_dir", lambda: tmp_path)
    monkeypatch.setattr(demo, "run_plan", lambda *args, **kw: None)
    monkeypatch.setattr(demo, "build_sections", lambda all_runs, batch: [[] for _ in all_runs])
    assert demo.main([]) == 0
    report = json.loads((tmp_path / "demo" / "model_report.json").read_text())
    assert sorted(report["agreement"]) == sorted(demo.ENGINES)
    sys.path.insert(0, str(REPO_ROOT / "docs" / "_ext"))
    import balancectl_docs as D

    specs = re.findall(
        r"\{demo\}`(model_report\.json:[^`]+)`", (REPO_ROOT / "docs/engines.md").read_text()
    )
    assert specs
    for spec in specs:  # each renders a number (walk_key raises on a missing key)
        text, path = D.demo_value(spec, tmp_path / "demo")
        assert path is not None and re.search(r"\d", text), (spec, text)
