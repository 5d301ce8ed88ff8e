"""`balancectl sweep`: a grid of runs on a Dask LocalCluster, identical to runs made one by one,
resumable, with invalid points and dead workers reported per point."""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from balancectl.cli import app
from balancectl.errors import ScenarioError
from balancectl.experiments import sweep
from balancectl.log import RunLog, dataset_digest
from balancectl.log.schema import WALL_CLOCK_SIGNALS

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
MAX_PUSH = SCENARIOS / "max_push_two_feet.yaml"
# 0.3 s of the momentum controller on two feet, pushed at 0.1 s: short, but the push matters.
SETS = ["duration=0.3", "pushes.0.t_start=0.1"]
GRID = ["pushes.0.force.0=30,80", "controller.variant=classical,corrected"]
DIE_MARKER = "die-in-the-worker"


def die_or_run(resolved_yaml: str, source_yaml: str, log_path: str) -> dict:
    """A test task: the worker process exits (as in a crash) for a point whose scenario holds
    DIE_MARKER; any other point runs as usual."""
    if DIE_MARKER in resolved_yaml:
        os._exit(13)
    return sweep.run_point(resolved_yaml, source_yaml, log_path)


@pytest.fixture(scope="module")
def engine():
    """The default engine, 2 local worker processes, for the module."""
    with sweep.LocalEngine(workers=2) as eng:
        yield eng


@pytest.fixture(scope="module")
def swept(engine, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    return sweep.run_sweep(
        MAX_PUSH, GRID, SETS, out, engine=engine, plots=("survived", "joint_error_norm_max")
    )


def test_grid_values_and_ranges_parse():
    """Lists split on top-level commas, ranges are inclusive, and bad syntax names the option."""
    assert sweep.parse_grid("pushes.0.force=[20,0,0],[40,0,0]").values == ("[20,0,0]", "[40,0,0]")
    assert sweep.parse_grid("k=10:30:10") == sweep.GridAxis("k", ("10", "20", "30"))
    assert sweep.parse_grid("k=0:0.3:0.1").values == ("0", "0.1", "0.2", "0.3")
    with pytest.raises(ScenarioError, match="--grid 'k=3:1:1'"):
        sweep.parse_grid("k=3:1:1")
    with pytest.raises(ScenarioError, match="expected KEY=v1,v2"):
        sweep.parse_grid("novalues")


def test_sweep_file_plans_every_point_named_by_its_hash(tmp_path):
    """The example sweep file gives the 5 x 4 product; each log path is runs/<hash of the
    resolved scenario>/run.h5, all distinct."""
    spec = sweep.load_sweep_file(SCENARIOS / "sweeps" / "sweep_push.yaml")
    assert spec.scenario.resolve() == MAX_PUSH
    plan = sweep.plan_sweep(spec.scenario, spec.grid, spec.sets, tmp_path)
    assert len(plan.points) == 20 and not plan.invalid
    for p in plan.points:
        assert p.log_path == tmp_path / "runs" / sweep.point_id(p.resolved_yaml) / "run.h5"
    assert len({p.id for p in plan.points}) == 20


def test_sweep_file_errors_name_the_file_and_key(tmp_path):
    """An unknown key in a sweep file is reported with the file, line and the valid keys."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario: x.yaml\ngrid: {duration: [1]}\nworkerz: 2\n")
    with pytest.raises(ScenarioError, match=r"bad.yaml:3 workerz: unknown key; valid keys"):
        sweep.load_sweep_file(bad)


def test_logs_equal_runs_made_one_by_one(swept, tmp_path):
    """Each point's log has the same digest, dataset by dataset (wall-clock signals excluded),
    as `balancectl run` of the same scenario and overrides."""
    assert "controller/qp_solve_time" in WALL_CLOCK_SIGNALS
    assert [o.status for o in swept.outcomes] == ["completed"] * 4
    runner = CliRunner()
    for o in swept.outcomes:
        out = tmp_path / o.point.id
        args = ["run", str(MAX_PUSH), "--out", str(out)]
        for override in o.point.overrides:
            args += ["--set", override]
        r = runner.invoke(app, args)
        assert r.exit_code == 0, r.output
        one, swept_digest = dataset_digest(out / "run.h5"), dataset_digest(o.point.log_path)
        assert "controller/qp_solve_time" not in one and "state/joint_positions" in one
        assert one == swept_digest, o.point.label


def test_table_holds_every_point_from_its_log(swept):
    """sweep.csv and sweep.json: one row per point with its grid values and its log's
    /metrics; a heatmap per metric."""
    out = swept.plan.out_dir
    data = json.loads((out / "sweep.json").read_text())
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(data["points"]) == len(rows) == 4
    for point, row, o in zip(data["points"], rows, swept.outcomes, strict=True):
        with RunLog(o.point.log_path) as log:
            metrics = log.metrics
        assert point["params"] == {
            "pushes.0.force.0": float(o.point.assignments[0][1]),
            "controller.variant": o.point.assignments[1][1],
        }
        assert row["controller.variant"] == o.point.assignments[1][1]
        assert row["id"] == point["id"] == o.point.id and row["status"] == "completed"
        for name, value in metrics.items():
            if name == "status":
                continue
            if isinstance(value, float) and math.isnan(value):
                assert point["metrics"][name] is None
            else:
                assert point["metrics"][name] == value, name
    assert (out / "sweep_survived.png").is_file()
    assert (out / "sweep_joint_error_norm_max.png").is_file()


def test_rerun_skips_complete_points_and_resumes_an_interrupted_one(swept, engine):
    """A second sweep runs nothing; a point whose log says `interrupted` (as a killed run
    leaves it) is the only one run again, and its new log equals the first."""
    again = sweep.run_sweep(MAX_PUSH, GRID, SETS, swept.plan.out_dir, engine=engine, plots=())
    assert all(o.skipped for o in again.outcomes)
    victim = swept.outcomes[2].point
    before = dataset_digest(victim.log_path)
    with h5py.File(victim.log_path, "r+") as f:
        f["status"].attrs["status"] = "interrupted"
    resumed = sweep.run_sweep(MAX_PUSH, GRID, SETS, swept.plan.out_dir, engine=engine, plots=())
    assert [o.skipped for o in resumed.outcomes] == [True, True, False, True]
    assert resumed.outcomes[2].status == "completed"
    assert dataset_digest(victim.log_path) == before


def test_a_point_run_by_other_code_is_run_again(swept, engine):
    """The run cache's rule: a finished point whose log records another code digest (as after
    an edit of the package) runs again, with this code's digest; the others are skipped."""
    from balancectl.experiments import cache
    from balancectl.log import schema
    from tests.test_cache import _set_attr

    victim = swept.outcomes[1].point
    _set_attr(victim.log_path, schema.PROVENANCE_GROUP, "code_sha256", "0" * 64)
    assert not sweep.log_is_complete(victim.log_path, victim.resolved_yaml)
    again = sweep.run_sweep(MAX_PUSH, GRID, SETS, swept.plan.out_dir, engine=engine, plots=())
    assert [o.skipped for o in again.outcomes] == [True, False, True, True]
    assert again.outcomes[1].status == swept.outcomes[1].status
    with RunLog(victim.log_path) as log:
        assert log.provenance["code_sha256"] == cache.current_code()[0]
    assert sweep.log_is_complete(victim.log_path, victim.resolved_yaml)


def test_an_invalid_point_is_reported_and_the_rest_finish(tmp_path):
    """`balancectl sweep` with one invalid value: exit 2, the invalid point named with its
    scenario error, the valid point run (a table row each)."""
    r = CliRunner().invoke(
        app,
        [
            "sweep",
            str(MAX_PUSH),
            "--grid",
            "duration=0.2,-1",
            "--set",
            "pushes=[]",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
            "--plot",
            "survived",
        ],
    )
    assert r.exit_code == 2, r.output
    assert "invalid point duration=-1: --set duration: expected a number > 0, got -1" in r.output
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert [p["status"] for p in data["points"]] == ["completed", "invalid"]
    assert data["points"][1]["log"] is None and "duration" in data["points"][1]["error"]


def test_a_worker_that_dies_fails_its_point_not_the_sweep(engine, tmp_path):
    """The worker running one point exits; that point gets a recorded error, the other point
    completes, and the engine still runs points afterwards."""
    result = sweep.run_sweep(
        MAX_PUSH,
        [f"description=fine,{DIE_MARKER}"],
        [*SETS[:1], "duration=0.1"],
        tmp_path,
        engine=engine,
        plots=(),
        task=die_or_run,
    )
    ok, dead = result.outcomes
    assert ok.status == "completed" and ok.error is None
    assert dead.status is None and "the worker running this point died" in dead.error
    assert [o.point for o in result.failed] == [dead.point]
    rows = json.loads((tmp_path / "sweep.json").read_text())["points"]
    assert rows[1]["status"] == "failed" and "died" in rows[1]["error"]
    after = sweep.run_sweep(MAX_PUSH, ["duration=0.05"], [], tmp_path / "after", engine=engine)
    assert after.outcomes[0].status == "completed"


def test_a_dask_worker_that_dies_fails_its_point_on_a_tls_cluster(tmp_path):
    """``scheduler="dask"``: a local Dask cluster whose scheduler speaks TLS only (temporary
    credentials: another local user cannot submit tasks); a worker that dies fails its point."""
    with sweep.make_engine(1, "dask") as engine:
        assert isinstance(engine, sweep.DaskEngine)
        assert engine.cluster.scheduler_address.startswith("tls://127.0.0.1:")
        assert engine.client.security.require_encryption
        result = sweep.run_sweep(
            MAX_PUSH,
            [f"description={DIE_MARKER},fine"],
            [*SETS[:1], "duration=0.05"],
            tmp_path,
            engine=engine,
            plots=(),
            task=die_or_run,
        )
    dead, ok = result.outcomes
    assert "the worker running this point died" in dead.error
    assert ok.status == "completed"
