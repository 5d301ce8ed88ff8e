"""``balancectl scorecard`` (balancectl/experiments/scorecard.py, suite.py): a tiny suite end to
end through the CLI, its table against the logs and the max-push results, bad suite files with
file:line, unknown controllers, and the default suite resolved without running."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from balancectl.cli import app
from balancectl.experiments.suite import SuiteError, load_suite
from balancectl.log import RunLog

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
DEFAULT_SUITE = SCENARIOS / "suites" / "balance.yaml"

TINY = """\
name: tiny
stances:
  two_feet:
    scenario: {stand}
    set: {{stop.max_joint_error: 10.0, log.rate: 100}}
controllers:
  classical:
    controller: {{type: momentum, variant: classical}}
trials:
  stand: {{stance: two_feet, duration: 0.3}}
  nudged:
    stance: two_feet
    duration: 0.8
    set:
      pushes: [{{link: torso, t_start: 0.05, duration: 0.05, force: [100, 0, 0]}}]
  push_forward:
    stance: two_feet
    duration: 0.6
    max_push: {{link: torso, direction: x, duration: 0.1, t_start: 0.2, low: 20, high: 400,
                tol: 400, verify: 0}}
  roll_toe:
    stance: two_feet
    duration: 0.3
    set:
      initial_state.foot_roll: {{feet: both, edge: toe, angle_deg: 3.0, rate_deg_s: 10.0}}
    ensemble: 2
    perturbation: 1.0e-3
"""


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run(
        [sys.executable, "-m", "balancectl.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def test_a_tiny_suite_end_to_end_matches_its_logs_and_the_push_search(tmp_path):
    """Two built-in controllers (a preset and a bare controller type) through the CLI: every
    row's status and metrics are what its logs say (the final posture error and the CoM RMS
    error recomputed from the logged time series), an ensemble's figures are the medians of its
    members that completed, every row's time to settle counts from the end of its last push (a
    plain trial's too, from the log's pushes table), the push bound is max-push's; a rerun takes
    every run from the caches."""
    suite = tmp_path / "tiny.yaml"
    suite.write_text(TINY.format(stand=SCENARIOS / "stand.yaml"))
    out = tmp_path / "card"
    args = ["scorecard", str(suite), "--controller", "classical", "--controller", "posture_pd"]
    r = _cli(*args, "--workers", "2", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr
    card = json.loads(r.stdout)
    assert card == json.loads((out / "scorecard.json").read_text())
    rows = {(row["trial"], row["controller"]): row for row in card["rows"]}
    trial_names = ("stand", "nudged", "push_forward", "roll_toe")
    assert set(rows) == {(t, c) for t in trial_names for c in ("classical", "posture_pd")}
    for (trial, _), row in rows.items():
        _check_settle_time(row)
        if trial == "push_forward":
            continue
        statuses, je_end, com_rms = [], [], []
        for log_path in row["logs"]:
            with RunLog(log_path) as log:
                statuses.append(log.status)
                q, q_d = log["state/joint_positions"], log["control/joint_positions_desired"]
                c, c_d = log["com/position"], log["com/position_desired"]
            je_end.append(float(np.linalg.norm(q[-1] - q_d[-1])))
            e = np.linalg.norm(c - c_d, axis=1)
            com_rms.append(math.nan if np.isnan(e).all() else float(np.sqrt(np.nanmean(e**2))))
        assert row["statuses"] == statuses
        assert len(statuses) == (2 if trial == "roll_toe" else 1)
        assert row["survived"] == sum(s == "completed" for s in statuses) / len(statuses)
        over = [i for i, s in enumerate(statuses) if s == "completed"] or range(len(statuses))
        je_median = float(np.median([je_end[i] for i in over]))
        assert row["joint_error_norm_end"] == pytest.approx(je_median, rel=1e-9)
        if math.isnan(com_rms[0]):
            assert row["com_error_rms"] is None  # the posture baseline has no CoM reference
        else:
            com_median = float(np.median([com_rms[i] for i in over]))
            assert row["com_error_rms"] == pytest.approx(com_median, rel=1e-9)
    # the push bound: the largest force survived below the smallest failure, from the search's
    # own table and from the statuses of its trials' logs
    searches = json.loads((out / "max-push" / "push_forward" / "max_push.json").read_text())
    for v in searches["variants"]:
        row = rows[("push_forward", v["label"])]
        assert row["max_force_N"] == v["max_force_N"]
        assert row["max_impulse_Ns"] == pytest.approx(v["max_force_N"] * 0.1)
        trials = [(t["force_N"], RunLog(t["log"]).status) for t in v["trials"]]
        failed = [f for f, s in trials if s != "completed"]
        survived = [f for f, s in trials if s == "completed" and f < min(failed, default=1e9)]
        assert row["max_force_N"] == max(survived)
        with RunLog(v["survived_log"]) as log:
            assert row["cop_margin_min"] == pytest.approx(log.metrics["cop_margin_min"])
    # the CSV and Markdown tables hold the same rows; the page is self-contained
    with open(out / "scorecard.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [(t["trial"], t["controller"]) for t in table] == list(rows)
    md = (out / "scorecard.md").read_text()
    push = rows[("push_forward", "classical")]
    assert f"| push_forward | {push['outcome']} |" in md
    page = (out / "scorecard.html").read_text()
    assert "http://" not in page and "https://" not in page and "<script" not in page
    assert "roll_toe" in page and "data:image/png;base64," in page
    again = _cli(*args, "--workers", "2", "--out", str(out))
    assert again.returncode == 0, again.stderr
    n = card["runs"]
    assert f"{n} run(s) ({n} from the cache)" in again.stderr


def _check_settle_time(row: dict) -> None:
    """A row's time to settle against its logs: each run's logged settle time (from t = 0) less
    the end of its last push (the log's /disturbances/pushes table), +inf for a run with a CoM
    reference that did not settle; the median over all the runs (JSON: null when not finite)."""
    logs = row["logs"][:1] if row["kind"] == "max_push" else row["logs"]
    each = []
    for log_path in logs:
        with RunLog(log_path) as log:
            end = max((p["t_start"] + p["duration"] for p in log.pushes), default=0.0)
            settle, com = log.metrics["settle_time"], log.metrics["com_error_rms"]
        if row["trial"] in ("nudged", "push_forward"):
            assert end > 0
        if row["trial"] == "nudged" and row["controller"] == "classical":
            assert math.isfinite(settle) and settle > end  # leaves the band, and settles
        if math.isfinite(settle):
            each.append(max(0.0, settle - end))
        elif math.isfinite(com):
            each.append(math.inf)
    if not each:  # no CoM reference: n/a
        assert row["settle_time"] is None and row["settled"] is None
        return
    median = float(np.median(each))
    assert row["settled"] == sum(math.isfinite(v) for v in each)
    if math.isfinite(median):
        assert row["settle_time"] == pytest.approx(median, rel=1e-9, abs=1e-12)
    else:
        assert row["settle_time"] is None


def test_an_ensembles_settle_time_ranks_a_member_that_did_not_settle_last():
    """Members settled at 0.8 s and not at all (+inf: outside the band at the end, or fell): the
    median is 'not settled' when fewer than half settled, and the cell says how many did; the
    other metrics are the medians of the members that completed."""
    from balancectl.experiments.scorecard import ScorecardRow, _metric_text, _summarise

    def row(statuses, settle, com):
        r = ScorecardRow("t", "c", "pybullet", "ensemble", statuses=list(statuses))
        r.members = {
            "settle_time": list(settle),
            "com_error_rms": list(com),
            "joint_error_norm_end": list(com),
            "cop_margin_min": list(com),
        }
        _summarise(r)
        return r

    inf = math.inf
    r = row(["completed", "completed", "fell"], [0.8, inf, inf], [0.01, 0.03, 0.5])
    assert r.value("settle_time") == inf and r.settled == 1
    assert _metric_text(r, "settle_time") == "not settled (1/3 settled)"
    assert r.value("com_error_rms") == pytest.approx(0.02)  # the fallen member's 0.5 left out
    assert "median of the 2 of 3 members that completed" in r.note
    r = row(["completed"] * 3, [0.8, 1.2, inf], [0.01, 0.02, 0.03])
    assert r.value("settle_time") == 1.2 and _metric_text(r, "settle_time") == "1.2 (2/3 settled)"
    r = row(["fell", "fell"], [inf, inf], [0.4, 0.6])
    assert r.value("com_error_rms") == pytest.approx(0.5) and "none completed" in r.note
    nan = math.nan
    r = row(["completed"] * 2, [nan, nan], [nan, nan])  # no CoM reference
    assert r.settled is None and _metric_text(r, "settle_time") == "n/a"


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (
            "name: s\nstances: {a: {scenario: x.yaml}}\ntrials:\n  t: {stance: a, durationn: 1}\n",
            ":4 trials.t.durationn: unknown key 'durationn'; valid keys: ['stance', 'duration'",
        ),
        (
            "name: s\nstances:\n  a: {scenario: STAND}\ntrials:\n  t:\n    stance: b\n"
            "    duration: 1\n",
            ":6 trials.t.stance: unknown stance 'b'",
        ),
        (
            "name: s\nstances:\n  a:\n    scenario: nowhere.yaml\ntrials:\n  t: {stance: a, "
            "duration: 1}\n",
            ":4 stances.a.scenario: no such scenario file",
        ),
        (
            "name: s\nstances: {a: {scenario: STAND}}\ntrials:\n  t:\n    stance: a\n"
            "    duration: 1\n    ensemble: 3\n",
            ":4 trials.t: ensemble 3 needs perturbation > 0",
        ),
        (
            "name: s\nstances: {a: {scenario: STAND}}\ntrials:\n  t:\n    stance: a\n"
            "    duration: soon\n",
            ":6 trials.t.duration:",
        ),
        (
            "name: s\nstances: {a: {scenario: STAND}}\ntrials:\n  t:\n    stance: a\n"
            "    duration: 1\n    max_push: {t_start: 0.95}\n",
            ":7 trials.t.max_push: the push (0.1 s at t = 0.95 s) ends after the run",
        ),
        (
            "name: s\nstances:\n  a:\n    scenario: STAND\n    set: {duration: -1}\n"
            "trials:\n  t: {stance: a, duration: 1}\n",
            ":3 stances.a: invalid base scenario",
        ),
    ],
)
def test_bad_suite_files_name_the_file_line_and_key(tmp_path, text, where):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("STAND", str(SCENARIOS / "stand.yaml")))
    with pytest.raises(SuiteError) as info:
        load_suite(bad)
    assert any(where in str(issue) for issue in info.value.issues), str(info.value)
    assert all(str(issue).startswith("bad.yaml") for issue in info.value.issues)


def test_unknown_controller_and_missing_controller_type_error_before_running(tmp_path):
    """An unknown --controller names the suite file and the known names; a preset whose type is
    not installed is refused with its line; exit 2, nothing written."""
    r = CliRunner().invoke(app, ["scorecard", str(DEFAULT_SUITE), "--controller", "nope"])
    assert r.exit_code == 2
    assert "--controller 'nope': unknown" in r.output and "balance.yaml" in r.output
    assert "'classical'" in r.output and "'posture_pd'" in r.output
    suite = tmp_path / "s.yaml"
    suite.write_text(
        f"name: s\nstances: {{a: {{scenario: {SCENARIOS / 'stand.yaml'}}}}}\ncontrollers:\n"
        "  mine:\n    controller: {type: not_installed_here}\ntrials:\n"
        "  t: {stance: a, duration: 1}\n"
    )
    r = CliRunner().invoke(app, ["scorecard", str(suite), "--controller", "mine", "--out", "o"])
    assert r.exit_code == 2
    assert "s.yaml:4 controllers.mine: controller type 'not_installed_here' is not installed" in (
        r.output
    )
    assert not (tmp_path / "o").exists()


def test_the_default_suite_resolves_and_counts_its_runs():
    """``--check`` resolves and checks every trial's scenario for four controllers without running
    one, and counts the runs: each trial's ensemble (1 when none) and, for a push search,
    2 + ceil(log2((high - low) / tol)) + verify trials, for each controller. The estimate bound
    checks only the suite's size against the plan's cost model (plan.py's STEP_COST_MS per
    physics step, RUN_OVERHEAD_S per run: what the 15 min budget allows); it is no measurement,
    the real wall time is ``make bench-scorecard``'s (benchmarks/scorecard.py)."""
    names = ["classical", "corrected_paper", "corrected_simulink", "ramv"]
    args = ["scorecard", str(DEFAULT_SUITE), "--check", "--json"]
    r = CliRunner().invoke(app, [*args, *(a for n in names for a in ("--controller", n))])
    assert r.exit_code == 0, r.output
    plan = json.loads(r.stdout)
    trials = yaml.safe_load(DEFAULT_SUITE.read_text())["trials"]
    plain = sum(t.get("ensemble", 1) for t in trials.values() if "max_push" not in t)
    push = sum(
        2 + math.ceil(math.log2((p["high"] - p["low"]) / p["tol"])) + p["verify"]
        for p in (t["max_push"] for t in trials.values() if "max_push" in t)
    )
    assert plan["plain_runs"] == 4 * plain and plan["push_trials_expected"] == 4 * push
    assert plan["runs_expected"] == 4 * (plain + push)
    assert 0 < plan["estimate_s"] < 15 * 60
