"""The command line as a new user meets it: ``--version`` alone, shell completion, ``--json`` on
stdout and nothing else there, ``log info``, metrics with units and ``n/a``, where runs go, and
the Python API."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import balancectl
from balancectl.cli import app
from balancectl.log.metric_units import METRIC_UNITS, format_metric
from balancectl.paths import REPO_ROOT, results_dir

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
CLI = [sys.executable, "-m", "balancectl.cli"]
LIMIT = 120  # [s] of one subprocess


def _cli(
    *args: str, cwd: Path | None = None, env: dict | None = None
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*CLI, *args], capture_output=True, text=True, timeout=LIMIT, cwd=cwd, env=env
    )


def test_version_alone_prints_the_version():
    """``balancectl --version`` with no command: the package version, exit 0 (it said 'Missing
    command', exit 2)."""
    proc = _cli("--version")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == balancectl.__version__


def test_shell_completion_is_on():
    """``--install-completion`` is an option of the root command, and ``--show-completion bash``
    prints a completion script naming the program."""
    r = CliRunner().invoke(app, ["--help"])
    assert "--install-completion" in r.output
    proc = _cli(
        "--show-completion",
        "bash",
        env={**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"},
    )
    assert proc.returncode == 0, proc.stderr
    assert "complete" in proc.stdout and "COMP_WORDS" in proc.stdout


@pytest.fixture(scope="module")
def short_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """One 0.2 s run of stand.yaml through ``run --json``: its log and the parsed stdout."""
    out = tmp_path_factory.mktemp("run") / "run.h5"
    proc = _cli(
        "run", str(SCENARIOS / "stand.yaml"), "--set", "duration=0.2", "--out", str(out), "--json"
    )
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(proc.stdout)  # stdout is the JSON and nothing else


def test_run_json_is_the_result_alone(short_log):
    """``run --json``: stdout parses as one JSON object (progress went to stderr) holding the
    status, the log path and the metrics, NaN as null."""
    out, data = short_log
    assert data["status"] == "completed"
    assert Path(data["log"]) == out
    assert data["metrics"]["t_end"] == pytest.approx(0.2)
    assert data["metrics"]["fall_time"] is None  # NaN: no fall


def test_log_info_lists_every_signal_with_shape_and_units(short_log):
    """``log info``: status, rows and one line per signal with its shape and units; ``--json``
    carries the same signals as the log."""
    from balancectl.log import RunLog

    out, _ = short_log
    text = CliRunner().invoke(app, ["log", "info", str(out)])
    assert text.exit_code == 0, text.output
    assert "completed" in text.output
    with RunLog(out) as log:
        rows = len(log)
        signals = log.signals()
        assert f"{'rows':<18} {rows}" in text.output
        for key in signals:
            line = next(ln for ln in text.output.splitlines() if ln.split()[:1] == [key])
            assert str((rows, *log.shape(key)[1:])) in line
            assert f"[{log.units(key)}]" in line
    js = CliRunner().invoke(app, ["log", "info", str(out), "--json"])
    data = json.loads(js.stdout)
    assert {s["path"] for s in data["signals"]} == {"time", *signals}
    assert data["rows"] == rows and data["status"] == "completed"


def test_log_info_of_a_foreign_file_exits_2(tmp_path):
    """A file that is not a run log: one line naming it, exit 2."""
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5" * 100)
    r = CliRunner().invoke(app, ["log", "info", str(bad)])
    assert r.exit_code == 2
    assert str(bad) in r.output


def test_validate_json(tmp_path):
    """``validate --json``: {valid, files, issues} with file, line, key and message; exit 2 when
    invalid."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration: -1\ncontroller:\n  type: posture_pd\n")
    r = CliRunner().invoke(app, ["validate", str(bad), "--json"])
    assert r.exit_code == 2
    data = json.loads(r.stdout)
    assert data["valid"] is False
    assert data["issues"][0]["line"] == 2 and data["issues"][0]["key"] == "duration"
    ok = CliRunner().invoke(app, ["validate", str(SCENARIOS / "stand.yaml"), "--json"])
    assert ok.exit_code == 0 and json.loads(ok.stdout)["valid"] is True


def test_metrics_print_with_units_and_na():
    """Every metric the runner writes has its units declared; a NaN prints as n/a, a length in
    metres with its unit."""
    from balancectl.analysis import metrics

    source = Path(metrics.__file__).read_text()
    written = {k for k in METRIC_UNITS if f'"{k}":' in source}
    assert written >= {"cop_margin_min", "com_error_rms", "t_end", "joint_error_norm_end"}
    assert format_metric("cop_margin_min", 0.01996) == "0.01996 m"
    assert format_metric("fall_time", math.nan) == "n/a"
    assert format_metric("fell", False) == "no"


def test_results_go_to_the_working_folder_outside_the_checkout(tmp_path, monkeypatch):
    """Without BALANCECTL_RESULTS: inside the checkout, its results/; anywhere else, ./results
    of the working folder (never silently into the checkout)."""
    monkeypatch.delenv("BALANCECTL_RESULTS")
    assert results_dir() == tmp_path.resolve() / "results"  # conftest chdirs into tmp_path
    monkeypatch.chdir(REPO_ROOT / "scenarios")
    assert results_dir() == REPO_ROOT / "results"
    monkeypatch.setenv("BALANCECTL_RESULTS", str(tmp_path / "mine"))
    assert results_dir() == tmp_path / "mine"


def test_python_api_names():
    """``from balancectl import load_scenario, run, compare, RunLog`` works, and the package
    import itself stays light (no pinocchio, pybullet, mujoco or matplotlib)."""
    code = (
        "import sys, balancectl; heavy = [m for m in ('pinocchio', 'pybullet', 'mujoco', "
        "'matplotlib', 'h5py') if m in sys.modules]; assert not heavy, heavy; "
        "from balancectl import load_scenario, run, compare, RunLog; print('ok')"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=LIMIT
    )
    assert proc.returncode == 0, proc.stderr


def test_compare_json_is_the_table_alone(short_log, tmp_path):
    """``compare --json`` on two logs: stdout is compare.json's table and nothing else; the
    human table (without --json) prints metrics with units in their labels and n/a for NaN."""
    out, _ = short_log
    proc = _cli("compare", str(out), str(out), "--out", str(tmp_path / "c"), "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    written = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert data == written
    text = _cli("compare", str(out), str(out), "--out", str(tmp_path / "d"))
    assert "cop_margin_min [m]" in text.stdout and "n/a" in text.stdout
    assert " nan " not in text.stdout
