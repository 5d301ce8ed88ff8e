"""`balancectl run`, `validate` and `schema` through the CLI: exit codes and what is printed."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from balancectl.cli import app
from balancectl.log import RunLog

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_validate_accepts_the_shipped_scenarios():
    """Every scenario shipped in scenarios/ is valid: exit 0."""
    files = sorted(str(p) for p in SCENARIOS.glob("*.yaml"))
    r = CliRunner().invoke(app, ["validate", *files])
    assert r.exit_code == 0, r.output
    assert f"{len(files)} file(s) valid" in r.output


def test_validate_prints_every_error_with_line_and_exits_2(tmp_path):
    """Two errors in one file: both printed as file:line key: message, exit 2."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: bad\nduration: -1\ncontroller:\n  type: posture_pd\nstance:\n  feet: middle\n"
    )
    r = CliRunner().invoke(app, ["validate", str(bad)])
    assert r.exit_code == 2
    assert "bad.yaml:2 duration:" in r.output
    assert (
        "bad.yaml:6 stance.feet: expected one of 'both', 'left', 'right', got 'middle'" in r.output
    )


def test_schema_prints_json_schema_with_descriptions():
    """`balancectl schema` prints a JSON schema naming the controller types."""
    r = CliRunner().invoke(app, ["schema"])
    assert r.exit_code == 0
    schema = json.loads(r.output)
    text = json.dumps(schema)
    assert "posture_pd" in text and "momentum" in text and "description" in text


def test_run_prints_summary_and_writes_log(tmp_path):
    """A short run exits 0, prints status, metrics and the log path; the log exists."""
    r = CliRunner().invoke(
        app, ["run", str(SCENARIOS / "stand.yaml"), "--out", str(tmp_path), "--set", "duration=0.1"]
    )
    assert r.exit_code == 0, r.output
    assert "status      completed" in r.output and str(tmp_path / "run.h5") in r.output
    assert RunLog(tmp_path / "run.h5").status == "completed"
    again = CliRunner().invoke(
        app, ["run", str(SCENARIOS / "stand.yaml"), "--out", str(tmp_path), "--set", "duration=0.1"]
    )
    assert again.exit_code == 2 and "--force" in again.output


def test_run_bad_override_exits_2_naming_the_key(tmp_path):
    """A bad --set value exits 2 with the key and what was expected; nothing is written."""
    r = CliRunner().invoke(
        app, ["run", str(SCENARIOS / "stand.yaml"), "--out", str(tmp_path), "--set", "duration=abc"]
    )
    assert r.exit_code == 2
    assert "--set duration: expected a number, got 'abc'" in r.output
    assert not (tmp_path / "run.h5").exists()


def test_run_fail_on_fall_exits_1(tmp_path):
    """A run that diverges is a result (exit 0), but exit 1 with --fail-on-fall."""
    args = [
        "run",
        str(SCENARIOS / "stand.yaml"),
        "--set",
        "duration=1",
        "--set",
        "controller.gains.kp=1e9",
    ]
    r0 = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "a")])
    assert r0.exit_code == 0 and "status      diverged" in r0.output
    r1 = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "b"), "--fail-on-fall"])
    assert r1.exit_code == 1


def test_analyze_json_reports_eigenvalues_per_variant():
    """`balancectl analyze nava_one_foot.yaml --json`: per variant, eigenvalues as [re, im] pairs
    and the spectral abscissa; classical has 3 zero eigenvalues at the public gains, corrected is
    Hurwitz."""
    r = CliRunner().invoke(app, ["analyze", str(SCENARIOS / "nava_one_foot.yaml"), "--json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    classical, corrected = data["controllers"]["classical"], data["controllers"]["corrected"]
    ev = classical["eigenvalues"]
    assert len(ev) == 46 and all(len(z) == 2 for z in ev)
    assert sum(1 for re, im in ev if abs(re) < 1e-6 and abs(im) < 1e-6) == 3
    assert abs(classical["spectral_abscissa"]) < 1e-6
    assert corrected["spectral_abscissa"] < -0.4


def test_analyze_rejects_an_unknown_variant():
    """An unknown controller variant exits 2 and lists the valid ones."""
    r = CliRunner().invoke(
        app, ["analyze", str(SCENARIOS / "nava_one_foot.yaml"), "--controllers", "fancy"]
    )
    assert r.exit_code == 2 and "classical" in r.output
