"""`make demo` end to end at a small scale: every section runs, index.md/html list the claims with
computed verdicts and show figures that exist."""

from __future__ import annotations

import re

from balancectl import demo


def test_demo_writes_index_with_claims_and_figures(tmp_path, monkeypatch):
    """At BALANCECTL_DEMO_SCALE=0.03 the demo writes index.md and index.html under results/demo,
    with a claims table (each verdict 'agrees' or 'disagrees', none hard-coded: every claim carries
    a measured figure), and every image it links exists."""
    monkeypatch.setenv("BALANCECTL_DEMO_SCALE", "0.03")
    monkeypatch.setattr(demo, "results_dir", lambda: tmp_path)
    assert demo.main() == 0
    out = tmp_path / "demo"
    md = (out / "index.md").read_text()
    assert (out / "index.html").read_text().startswith("<!doctype html>")
    rows = [line for line in md.splitlines() if re.match(r"^\| (Nava|Kanamiya|README)", line)]
    cells = [re.split(r"(?<!\\)\|", row)[1:-1] for row in rows]  # split on unescaped pipes
    # source | claim | measured, verdict per engine (pybullet, mujoco) | engines agree
    assert len(rows) >= 12 and all(len(c) == 7 for c in cells)
    verdicts = ("**agrees**", "**disagrees**")
    assert all(c[2].strip() and c[3].strip() in verdicts for c in cells)
    # every claim has a MuJoCo verdict too (RAM/V's PD servo goes through the torque input)
    assert all(c[4].strip() and c[5].strip() in verdicts for c in cells)
    for c in cells:
        both = c[5].strip() in verdicts
        expected = ("yes" if c[3] == c[5] else "**no**") if both else "—"
        assert c[6].strip() == expected
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(images) >= 10
    assert all((out / p).exists() for p in images)
    assert any(p.endswith(".gif") for p in images)
    assert "spectral abscissa" in md
