"""`balancectl max-push`: variants, directions, the bisection plan, and one short real search."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from balancectl.cli import app
from balancectl.errors import ScenarioError
from balancectl.experiments import maxpush
from balancectl.experiments.sweep import PointOutcome, SweepPoint
from balancectl.log import RunLog
from balancectl.studies import PRESETS

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
MAX_PUSH = SCENARIOS / "max_push_two_feet.yaml"


def test_variants_are_presets_or_labelled_overrides():
    """The studies' preset names expand to their overrides; `LABEL: K=V; K=V` keeps the label; a
    bare override is labelled by its key and value; nonsense lists the presets given (the tool
    has none of its own)."""
    corrected = maxpush.parse_variant("corrected", PRESETS)
    assert corrected.overrides == ("controller.variant=corrected",)
    ramv = maxpush.parse_variant("ramv", PRESETS)
    assert ramv.overrides == ("controller={type: ramv, rav: reaction_null_space}",)
    v = maxpush.parse_variant("soft: controller.gains.kp_com=5; controller.variant=corrected")
    assert v.label == "soft"
    assert v.overrides == ("controller.gains.kp_com=5", "controller.variant=corrected")
    v = maxpush.parse_variant("controller={type: ramv, rav: off}")
    assert v.label == "controller={type: ramv, rav: off}"
    with pytest.raises(ScenarioError, match=r"expected a preset \['classical', 'corrected'"):
        maxpush.parse_variant("fancy", PRESETS)
    with pytest.raises(ScenarioError, match=r"expected \[LABEL:\] KEY=VALUE"):
        maxpush.parse_variant("corrected", {})


def test_directions_are_unit_vectors():
    """Axis names (signed) and number triples give unit vectors; a zero vector is refused."""
    assert maxpush.parse_direction("x") == (1.0, 0.0, 0.0)
    assert maxpush.parse_direction("-y") == (0.0, -1.0, 0.0)
    u = maxpush.parse_direction("[1, 1, 0]")
    assert math.isclose(u[0], math.sqrt(0.5)) and math.isclose(u[1], u[0]) and u[2] == 0
    with pytest.raises(ScenarioError, match="--direction '0,0,0'"):
        maxpush.parse_direction("0,0,0")


def test_push_override_replaces_the_pushes():
    """The trial's override is one push of F u on the link, read back as YAML."""
    text = maxpush.push_override("torso", 1.0, 0.1, (0.0, -1.0, 0.0), 12.34567)
    key, value = text.split("=", 1)
    assert key == "pushes"
    assert yaml.safe_load(value) == [
        {
            "link": "torso",
            "t_start": 1.0,
            "duration": 0.1,
            "force": [0.0, -12.346, 0.0],
            "point": [0, 0, 0],
        }
    ]


def _search(label: str, results: dict[float, str]) -> maxpush.VariantSearch:
    s = maxpush.VariantSearch(maxpush.PushVariant(label, ()))
    for f, status in results.items():
        point = SweepPoint(0, (), (), label, "x", "", None)
        s.add(maxpush.Trial(f, PointOutcome(point, status)))
    return s


def test_a_round_fills_whole_waves_of_the_workers():
    """Three open brackets on two worker slots: two waves, so four trials, the extra one to
    the widest bracket; a bracket within tolerance, or one that failed at the lowest force,
    gets none; a variant that survived `high` doubles it."""
    searches = [
        _search("wide", {0: "completed", 400: "fell"}),
        _search("mid", {0: "completed", 100: "diverged"}),
        _search("narrow", {0: "completed", 40: "completed", 60: "fell"}),
        _search("done", {50: "completed", 51: "fell"}),
        _search("weak", {0: "fell", 400: "fell"}),
    ]
    plan = maxpush._plan_round(searches, slots=2, max_force=3200, tol=2)
    checks = maxpush._check_round(searches, verify=2, step=0.05)
    assert checks == {0: [420.0, 440.0], 1: [105.0, 110.0], 2: [63.0, 66.0], 3: [53.55, 56.1]}
    assert plan == {0: [133.333, 266.667], 1: [50.0], 2: [50.0]}
    strong = [_search("strong", {0: "completed", 400: "completed"})]
    assert maxpush._plan_round(strong, slots=2, max_force=3200, tol=2) == {0: [800.0]}
    capped = [_search("strong", {0: "completed", 3200: "completed"})]
    assert maxpush._plan_round(capped, slots=2, max_force=3200, tol=2) == {}


def test_bracket_ignores_a_survival_above_a_failure():
    """Non-monotone trials: the bound is the largest survival below the smallest failure, and
    the contradiction is noted."""
    s = _search("odd", {0: "completed", 100: "fell", 150: "completed", 200: "fell"})
    row = maxpush._row(s, 0.1, 2.0, 0.0, 3200.0)
    assert (row.max_force, row.fail_force) == (0, 100)
    assert "not monotone: survived 150 N above the failure at 100 N" in row.note


def _run_search(out_dir, seen: list, **kw):
    """Classical vs RAM/V, 1 s runs pushed at 0.1 s, bracket of 200 N, into ``out_dir``."""
    return maxpush.max_push(
        MAX_PUSH,
        "torso",
        "x",
        0.1,
        ["classical", "ramv"],
        ["duration=1.0"],
        t_start=0.1,
        high=400,
        tol=200,
        out_dir=out_dir,
        workers=2,
        progress=lambda *args: seen.append(args),
        verify=1,
        presets=PRESETS,
        **kw,
    )


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    """The search of _run_search: three trials each."""
    seen: list = []
    return _run_search(tmp_path_factory.mktemp("maxpush"), seen), seen


def test_search_brackets_each_variant_with_the_deciding_logs(searched):
    """Each variant ends with a bracket no wider than the tolerance, then one check 5 % above
    its failure; the survived bound's log completed and the failed bound's log fell or
    diverged, under the pushes tried."""
    report, seen = searched
    assert report.rounds == 3 and len(seen) == 8
    assert [r.label for r in report.rows] == ["classical", "ramv"]
    for row in report.rows:
        assert row.error is None, row.error
        assert row.fail_force - row.max_force <= 200
        assert math.isclose(row.max_impulse, 0.1 * row.max_force)
        with RunLog(row.survived_log) as log:
            assert log.status == "completed"
            assert log.pushes[0]["force"][0] == pytest.approx(row.max_force)
        with RunLog(row.failed_log) as log:
            assert log.status in ("fell", "diverged") and log.status == row.failed_status
            assert log.pushes[0]["force"][0] == pytest.approx(row.fail_force)
        search = report.searches[report.rows.index(row)]
        assert round(1.05 * row.fail_force, 3) in [t.force for t in search.trials]
    data = json.loads((report.out_dir / "max_push.json").read_text())
    assert [v["max_force_N"] for v in data["variants"]] == [r.max_force for r in report.rows]
    assert (report.out_dir / "max_push.csv").is_file() and (
        report.out_dir / "max_push.png"
    ).is_file()


def test_repeated_search_reuses_its_runs(searched):
    """The same search again: every trial is found done, nothing runs, the same table."""
    report, _ = searched
    seen: list = []
    again = _run_search(report.out_dir, seen, figure=False)
    assert all(outcome.skipped for *_, outcome in seen) and len(seen) == 8
    assert [r.max_force for r in again.rows] == [r.max_force for r in report.rows]


def test_a_trial_run_by_other_code_is_run_again(searched):
    """The run cache's rule: a trial whose log records another code digest (as after an edit of
    the package) runs again in a repeated search; every other trial is found done."""
    from balancectl.experiments import cache
    from balancectl.log import schema
    from tests.test_cache import _set_attr

    report, _ = searched
    stale = report.rows[0].survived_log
    _set_attr(stale, schema.PROVENANCE_GROUP, "code_sha256", "0" * 64)
    seen: list = []
    again = _run_search(report.out_dir, seen, figure=False)
    rerun = [outcome.point.log_path for *_, outcome in seen if not outcome.skipped]
    assert rerun == [stale] and len(seen) == 8
    with RunLog(stale) as log:
        assert log.provenance["code_sha256"] == cache.current_code()[0]
    assert [r.max_force for r in again.rows] == [r.max_force for r in report.rows]


def test_cli_rejects_bad_input_before_running(tmp_path):
    """A bad direction or a push past the end of the run: exit 2 with the reason."""
    runner = CliRunner()
    args = ["max-push", str(MAX_PUSH), "--link", "torso", "--out", str(tmp_path)]
    r = runner.invoke(app, [*args, "--direction", "sideways"])
    assert r.exit_code == 2 and "--direction 'sideways'" in r.output
    r = runner.invoke(app, [*args, "--t-start", "3.95"])
    assert r.exit_code == 2 and "ends after the run" in r.output
