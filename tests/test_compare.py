"""`balancectl compare`: variants run in parallel, a table read from the logs, overlays."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from balancectl.cli import app
from balancectl.errors import ScenarioError
from balancectl.experiments import compare, variants
from balancectl.log import RunLog

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
ONE_FOOT = SCENARIOS / "nava_one_foot.yaml"


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """The two Nava et al. variants of the one-foot scenario, 0.3 s each, on two processes."""
    out = tmp_path_factory.mktemp("compare")
    return compare.compare_scenario(
        ONE_FOOT,
        ["controller.variant=classical,corrected"],
        ["duration=0.3"],
        out_dir=out,
        workers=2,
    )


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b and type(a) is type(b)


def test_each_variant_runs_into_its_own_log(compared):
    """Two variants, two logs in one folder, each holding its own controller.variant."""
    assert [o.error for o in compared.outcomes] == [None, None]
    paths = [r.path for r in compared.runs.entries]
    assert [p.parent.parent for p in paths] == [compared.out_dir] * 2
    assert [r.label for r in compared.runs.entries] == ["variant=classical", "variant=corrected"]
    for path, variant in zip(paths, ("classical", "corrected"), strict=True):
        with RunLog(path) as log:
            assert yaml.safe_load(log.resolved_yaml)["controller"]["variant"] == variant
            assert log.status == "completed"


def test_table_equals_the_logs_metrics(compared):
    """Every value of the table, of compare.json and of compare.csv is the log's /metrics value
    (NaN as null in JSON, repr floats in CSV)."""
    data = json.loads((compared.out_dir / "compare.json").read_text())
    with (compared.out_dir / "compare.csv").open() as f:
        rows = {row[0]: row[1:] for row in csv.reader(f)}
    for i, entry in enumerate(compared.runs.entries):
        with RunLog(entry.path) as log:
            metrics = log.metrics
        assert metrics, "the log has /metrics"
        assert set(compared.runs.metric_names) == set(metrics)
        for name, value in metrics.items():
            assert _same(compared.runs.value(i, name), value), name
            in_json = data["runs"][i]["metrics"][name]
            if isinstance(value, float) and math.isnan(value):
                assert in_json is None
            else:
                assert in_json == value, name
            cell = rows[name][i]
            if isinstance(value, bool):
                assert cell == str(value)
            elif isinstance(value, float):
                assert _same(float(cell), value), name
            else:
                assert cell == str(value)
        assert rows["log"][i] == str(entry.path)


def test_overlay_figures_put_every_run_on_the_same_axes(compared):
    """compare_errors has one |q_j - q_j^d| line per run, labelled with the variant; compare_com
    has CoM y actual and desired for both; both PNGs are written."""
    runs = compared.runs.entries
    figs = compare.overlay_figures([r.path for r in runs], [r.label for r in runs])
    assert set(figs) == {"compare_errors", "compare_com"}
    q_ax = figs["compare_errors"].axes[0]
    assert [ln.get_label() for ln in q_ax.get_lines()] == [r.label for r in runs]
    assert q_ax.get_ylabel() == "|q_j − q_j^d| [rad]"
    legend = [t.get_text() for t in figs["compare_errors"].axes[1].get_legend().get_texts()]
    assert legend[:2] == [r.label for r in runs]
    assert len(figs["compare_com"].axes[1].get_lines()) == 4
    for stem in figs:
        assert (compared.out_dir / f"{stem}.png").is_file()


def test_compare_logs_cli_prints_the_table_and_writes_csv_json(compared, tmp_path):
    """`balancectl compare LOG LOG`: exit 0, the metrics side by side, CSV/JSON in --out."""
    paths = [str(r.path) for r in compared.runs.entries]
    r = CliRunner().invoke(app, ["compare", *paths, "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "joint_error_norm_max" in r.output and "variant=corrected" in r.output
    assert (tmp_path / "compare.csv").is_file() and (tmp_path / "compare.json").is_file()


def test_a_bad_variant_fails_with_exit_2_before_anything_runs(tmp_path):
    """An invalid value in --vary is reported with its key and value; no log is written."""
    out = tmp_path / "cmp"
    r = CliRunner().invoke(
        app,
        [
            "compare",
            str(ONE_FOOT),
            "--vary",
            "controller.variant=classical,bogus",
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 2
    assert "controller.variant" in r.output and "'bogus'" in r.output
    assert not out.exists()


def test_compare_needs_vary_for_a_scenario_and_no_vary_for_logs(compared):
    """A scenario without --vary, or logs with --vary: exit 2 with what to do."""
    r = CliRunner().invoke(app, ["compare", str(ONE_FOOT)])
    assert r.exit_code == 2 and "--vary" in r.output
    log = str(compared.runs.entries[0].path)
    r = CliRunner().invoke(app, ["compare", log, log, "--vary", "duration=1,2"])
    assert r.exit_code == 2 and "not to logs" in r.output


def test_one_process_runs_variants_in_order(tmp_path):
    """workers=1 runs in this process; outcomes come back in the order of the variants, each
    variant the Cartesian product of the --vary lists."""
    variants, _ = compare.plan_variants(
        ONE_FOOT, ["duration=0.02,0.03"], ["controller.variant=corrected"], tmp_path
    )
    outcomes = compare.run_variants(ONE_FOOT, variants, workers=1)
    assert [o.status for o in outcomes] == ["completed", "completed"]
    t_ends = []
    for o in outcomes:
        with RunLog(o.variant.log_path) as log:
            t_ends.append(log.t_end)
    assert t_ends == pytest.approx([0.02, 0.03])


def test_vary_lists_split_on_top_level_commas_only():
    """Commas inside brackets do not split a --vary list; a repeated value is refused."""
    assert variants.parse_vary("pushes.0.force=[20,0,0],[40,0,0]") == (
        "pushes.0.force",
        ["[20,0,0]", "[40,0,0]"],
    )
    with pytest.raises(ScenarioError, match="repeated"):
        variants.parse_vary("duration=1,1")
    with pytest.raises(ScenarioError, match="expected KEY=v1,v2"):
        variants.parse_vary("duration")


def test_compare_runs_on_dask_where_asked(tmp_path):
    """``--scheduler dask``: the same variants on a local Dask cluster (TLS), their logs and
    table as on the default local processes."""
    stand = SCENARIOS / "stand.yaml"
    args = ["compare", str(stand), "--vary", "seed=1,2", "--set", "duration=0.05"]
    r = CliRunner().invoke(
        app, [*args, "--scheduler", "dask", "--workers", "1", "--out", str(tmp_path)]
    )
    assert r.exit_code == 0, r.output
    for seed in (1, 2):
        with RunLog(tmp_path / f"seed-{seed}" / "run.h5") as log:
            assert log.status == "completed"
    data = json.loads((tmp_path / "compare.json").read_text())
    assert [run["label"] for run in data["runs"]] == ["seed=1", "seed=2"]


def test_ensemble_members_share_a_colour_median_and_band(compared):
    """Runs labelled as members of one ensemble ("<variant> #<seed>") are drawn as one median line
    and one min-max band, both in that variant's colour; the median and band are those of the
    members' |q_j - q_j^d| on the rows they share, and the legend names exactly these."""
    import numpy as np
    from matplotlib.collections import PolyCollection

    from balancectl.analysis import plots
    from balancectl.log.reader import RunLog

    runs = compared.runs.entries
    labels = ["both #0", "both #1"]
    figs = compare.overlay_figures([r.path for r in runs], labels, log_y=False)
    ax = figs["compare_errors"].axes[0]
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["both"]
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 1
    series = []
    for r in runs:
        with RunLog(r.path) as log:
            series.append(plots.joint_error_norm(plots.RunData(log, r.label)))
    n = min(len(s) for s in series)
    stack = np.vstack([s[:n] for s in series])
    np.testing.assert_allclose(lines[0].get_ydata(), np.median(stack, axis=0))
    ys = bands[0].get_paths()[0].vertices[:, 1]
    assert np.isclose(ys.max(), stack.max()) and np.isclose(ys.min(), stack.min())
    legend = [t.get_text() for t in figs["compare_errors"].axes[1].get_legend().get_texts()]
    assert legend == ["both: median", "both: min–max of 2 runs"]


def test_log_y_when_curves_differ_by_more_than_100x():
    """The automatic log axis: RMS 0.0011 beside 0.28 (Nava's |H~| on the two variants) is
    log; 0.01 beside 0.5 is not."""
    import numpy as np

    t = np.linspace(0, 1, 50)
    assert compare.needs_log_y([0.0011 * np.ones_like(t), 0.28 * np.sin(t)])
    assert not compare.needs_log_y([0.01 * np.ones_like(t), 0.5 * np.ones_like(t)])
    assert not compare.needs_log_y([np.zeros_like(t), np.ones_like(t)])
    assert compare.variant_groups(["a #0", "b", "a #1"]) == [("a", [0, 2]), ("b", [1])]
