"""The run cache (``compare --reuse``, ``make demo``): a run whose log at its path is the same run
(resolved scenario, code, engine versions; ended by itself, /metrics there) is not run again;
anything else at its path is."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
import yaml
from typer.testing import CliRunner

from balancectl.cli import app
from balancectl.experiments import cache, compare
from balancectl.experiments.engine import LocalEngine
from balancectl.experiments.plan import plan_runs, run_plan
from balancectl.experiments.variants import Variant, VariantOutcome
from balancectl.log import RunLog, provenance, schema
from balancectl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
ONE_FOOT = SCENARIOS / "nava_one_foot.yaml"
VARY = ["controller.variant=classical,corrected"]
SETS = ["duration=0.05"]


def _stamp(path: Path) -> tuple[int, int, int]:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns, st.st_size


def _same(a: dict, b: dict) -> bool:
    def eq(x, y):
        return (isinstance(x, float) and math.isnan(x) and math.isnan(y)) or x == y

    return a.keys() == b.keys() and all(eq(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """The two Nava variants, 0.05 s each, run once in this process."""
    out = tmp_path_factory.mktemp("pristine") / "cmp"
    return compare.compare_scenario(ONE_FOOT, VARY, SETS, out, workers=1, figures=False)


@pytest.fixture()
def first(pristine, tmp_path):
    """A copy of the pristine compare's folder, read as a compare with --reuse (the copies are
    the same runs: none is run)."""
    shutil.copytree(pristine.out_dir, tmp_path / "cmp")
    result = _again(tmp_path / "cmp")
    assert [o.cached for o in result.outcomes] == [True, True]
    return result


def _again(out: Path, sets=SETS):
    return compare.compare_scenario(ONE_FOOT, VARY, sets, out, workers=1, figures=False, reuse=True)


def test_a_reused_run_is_not_simulated_again_and_gives_the_same_metrics(pristine, first):
    """Every log is the same run: none is re-run (same inode, mtime, size), and the metrics are
    those of the run that made it."""
    logs = [r.path for r in first.runs.entries]
    before = [_stamp(p) for p in logs]
    again = _again(first.out_dir)
    assert [o.cached for o in again.outcomes] == [True, True]
    assert [o.status for o in again.outcomes] == ["completed", "completed"]
    assert [_stamp(p) for p in logs] == before
    for a, b in zip(pristine.runs.entries, again.runs.entries, strict=True):
        assert _same(a.metrics, b.metrics)
    assert not compare.compare_scenario(  # without --reuse nothing is taken from the cache
        ONE_FOOT, VARY, SETS, first.out_dir, workers=1, figures=False, force=True
    ).cached


def test_another_set_reruns_and_the_cli_says_how_many_came_from_the_cache(first):
    """A changed --set gain is another run: both variants run again (their logs replaced); then
    the CLI with --reuse takes both from the cache and says so."""
    logs = [r.path for r in first.runs.entries]
    before = [_stamp(p) for p in logs]
    again = _again(first.out_dir, [*SETS, "controller.gains.kp_com=[40,40,40]"])
    assert [o.cached for o in again.outcomes] == [False, False]
    assert all(_stamp(p) != b for p, b in zip(logs, before, strict=True))
    with RunLog(logs[0]) as log:
        assert "kp_com" in "".join(log.provenance["overrides"])
    args = ["compare", str(ONE_FOOT), "--vary", VARY[0], "--out", str(first.out_dir), "--reuse"]
    args += [x for s in SETS for x in ("--set", s)]
    args += ["--set", "controller.gains.kp_com=[40,40,40]", "--workers", "1"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert "2 of 2 runs from the cache" in r.output


def _scenario_copy(folder: Path, name: str) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(ONE_FOOT.read_text().replace("name: nava_one_foot", f"name: {name}"))
    return path


def test_changing_one_scenarios_gain_reruns_only_its_runs(tmp_path):
    """A plan of two scenario files (two runs each); one file's gain is edited: only its two
    runs run again, the other file's logs are untouched."""
    a = _scenario_copy(tmp_path, "a")
    b = _scenario_copy(tmp_path, "b")

    def items():
        out = []
        for sc in (a, b):
            for v in ("classical", "corrected"):
                overrides = (*SETS, f"controller.variant={v}")
                log = tmp_path / "logs" / sc.stem / v / "run.h5"
                out.append((sc, Variant((("variant", v),), overrides, log)))
        return out

    with LocalEngine(1, in_process=True) as engine:
        ran = run_plan(plan_runs(items()), engine, reuse=True)
        assert [o.cached for o in ran] == [False] * 4
        stamps = [_stamp(o.variant.log_path) for o in ran]
        gain = "  variant: classical\n  gains:\n    kp_com: [40, 40, 40]\n"
        b.write_text(b.read_text().replace("  variant: classical\n", gain))
        again = run_plan(plan_runs(items()), engine, reuse=True)
    assert [o.cached for o in again] == [True, True, False, False]
    after = [_stamp(o.variant.log_path) for o in again]
    assert after[:2] == stamps[:2] and all(
        x != y for x, y in zip(after[2:], stamps[2:], strict=True)
    )
    with RunLog(again[2].variant.log_path) as log:
        assert yaml.safe_load(log.resolved_yaml)["controller"]["gains"]["kp_com"] == [40] * 3


def _set_attr(path: Path, group: str, key: str, value: str) -> None:
    """Change one attribute of a closed log as a writer would have written it (the attributes'
    checksum stored again, log/checksum.py), so that only the attribute differs."""
    from balancectl.log.checksum import seal_attrs

    with h5py.File(path, "r+") as f:
        (f[group] if group else f).attrs[key] = value
        seal_attrs(f)


def _flip_a_byte(path: Path) -> None:
    with h5py.File(path, "r") as f:
        ds = f[schema.TIME]
        offset = ds.id.get_chunk_info(0).byte_offset
    with path.open("r+b") as fh:
        fh.seek(offset + 3)
        byte = fh.read(1)
        fh.seek(offset + 3)
        fh.write(bytes([byte[0] ^ 0xFF]))


@pytest.mark.parametrize(
    "spoil",
    [
        "interrupted",
        "damaged",
        "other_code",
        "no_code_digest",
        "other_python",
        "other_environment",
        "no_metrics",
    ],
)
def test_a_log_that_is_not_the_same_finished_run_is_run_again(first, tmp_path, spoil):
    """Interrupted, damaged, made by other code (another code digest, none recorded, another
    Python, another BALANCECTL_* environment), or without /metrics: run again (the other
    variant's log is reused)."""
    log = first.runs.entries[0].path
    if spoil == "interrupted":
        _set_attr(log, schema.STATUS_GROUP, schema.STATUS_ATTR_STATUS, "interrupted")
    elif spoil == "damaged":
        _flip_a_byte(log)
        with pytest.raises(Exception, match="damaged log"):
            RunLog(log)
    elif spoil == "other_code":
        _set_attr(log, schema.PROVENANCE_GROUP, "code_sha256", "0" * 64)
    elif spoil == "no_code_digest":
        with h5py.File(log, "r+") as f:
            del f[schema.PROVENANCE_GROUP].attrs["code_sha256"]
    elif spoil == "other_python":
        _set_attr(log, schema.PROVENANCE_GROUP, "python_version", "3.0.0")
    elif spoil == "other_environment":
        _set_attr(log, schema.PROVENANCE_GROUP, "code_environment", '{"BALANCECTL_X": "1"}')
    else:
        with h5py.File(log, "r+") as f:
            del f[schema.METRICS_GROUP]
    key = plan_runs([(ONE_FOOT, first.outcomes[0].variant)])[0].key
    verdict = cache.reusable(log, key)
    assert not verdict.ok
    keep = tmp_path / "spoiled.h5"
    shutil.copy(log, keep)
    again = _again(first.out_dir)
    assert [o.cached for o in again.outcomes] == [False, True]
    with RunLog(log) as fresh:
        assert fresh.status == "completed" and fresh.metrics
        assert cache.reusable(log, key).ok


class _Recording(LocalEngine):
    """This process's engine, recording the order in which it is given the runs' logs."""

    def __init__(self) -> None:
        super().__init__(1, in_process=True)
        self.order: list[str] = []

    def run(self, tasks, done=None):
        self.order = [Path(t.args[2]).parent.name for t in tasks]
        return super().run(tasks, done)


def test_a_plan_runs_longest_first_and_its_progress_line_counts_the_cache(tmp_path, capsys):
    """The runs go to the engine longest estimate first (physics steps x the engine's cost per
    step); the progress line counts runs done, from the cache, and the time left."""
    from balancectl.experiments.plan import ProgressLine, estimate_wall

    durations = {"short": 0.02, "long": 0.06, "mid": 0.04}
    items = [
        (ONE_FOOT, Variant((), (f"duration={d}",), tmp_path / name / "run.h5"))
        for name, d in durations.items()
    ]
    runs = plan_runs(items)
    by_name = {r.variant.log_path.parent.name: r.estimate for r in runs}
    assert by_name["long"] > by_name["mid"] > by_name["short"] > 0
    assert by_name["long"] == estimate_wall(load_scenario(ONE_FOOT, ["duration=0.06"]).scenario)
    engine = _Recording()
    run_plan(runs, engine, reuse=True, progress=ProgressLine(runs, 1, "[t]"))
    assert engine.order == ["long", "mid", "short"]
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1].startswith("[t] 3/3 runs (0 from the cache)") and "min left" in lines[-1]
    (tmp_path / "short" / "run.h5").unlink()
    run_plan(runs, engine, reuse=True, progress=ProgressLine(runs, 1, "[t]"))
    assert engine.order == ["short"]
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1].startswith("[t] 3/3 runs (2 from the cache)")


def test_a_run_planned_at_two_paths_is_simulated_once_and_both_logs_are_that_run(tmp_path):
    """Two compares sharing a variant (the same resolved scenario: the same key) plan it twice:
    the engine gets it once, the second path gets a copy of its log that the cache reuses as
    that run, and a run whose key differs (another override) is simulated on its own."""
    from balancectl.experiments.plan import ProgressLine

    paper = ("duration=0.03", "controller.variant=corrected", "controller.postural=paper")
    default = ("duration=0.03", "controller.variant=corrected")  # postural's default is paper
    other = ("duration=0.03", "controller.variant=classical")
    items = [
        (ONE_FOOT, Variant((), paper, tmp_path / "a" / "run.h5")),
        (ONE_FOOT, Variant((), default, tmp_path / "b" / "run.h5")),
        (ONE_FOOT, Variant((), other, tmp_path / "c" / "run.h5")),
    ]
    runs = plan_runs(items)
    assert runs[0].key == runs[1].key != runs[2].key
    engine = _Recording()
    outcomes = run_plan(runs, engine, reuse=True, progress=ProgressLine(runs, 1, "[t]"))
    assert sorted(engine.order) == ["a", "c"]
    assert [o.status for o in outcomes] == ["completed"] * 3
    assert outcomes[1].same_as == tmp_path / "a" / "run.h5" and outcomes[0].same_as is None
    for name in ("a", "b"):
        assert cache.reusable(tmp_path / name / "run.h5", runs[0].key).ok
    with RunLog(tmp_path / "a" / "run.h5") as a, RunLog(tmp_path / "b" / "run.h5") as b:
        assert _same(a.metrics, b.metrics) and a.resolved_yaml == b.resolved_yaml
    assert (tmp_path / "b" / "metrics.json").read_text() == (
        tmp_path / "a" / "metrics.json"
    ).read_text()
    assert not list(tmp_path.rglob("*.copying"))
    again = run_plan(runs, engine, reuse=True)
    assert engine.order == [] and all(o.cached for o in again)
    (tmp_path / "a" / "run.h5").unlink()  # without --force the copy keeps an existing log
    kept = (tmp_path / "b" / "run.h5").stat().st_mtime_ns
    ran, refused = run_plan(runs[:2], engine)
    assert ran.status == "completed" and refused.status is None
    assert "exists; pass --force" in refused.error
    assert (tmp_path / "b" / "run.h5").stat().st_mtime_ns == kept


def test_the_time_left_counts_each_distinct_run_once_at_the_pace_of_the_runs_done():
    """The progress line's time left: the estimates of the distinct runs not done yet (a run
    planned twice counts once, a copy takes no time) over the slots, times how long the runs
    simulated so far took against their estimates (their own wall times)."""
    import io

    from balancectl.experiments.plan import PlannedRun, ProgressLine

    def key(name: str) -> cache.RunKey:
        return cache.RunKey(name, "code", "3.11", "", ())

    def planned(name: str, estimate: float, k: str) -> PlannedRun:
        return PlannedRun("s.yaml", Variant((), (), Path(name) / "run.h5"), estimate, key(k))

    runs = [planned("a", 60.0, "A"), planned("b", 60.0, "A"), planned("c", 120.0, "C")]
    runs.append(planned("d", 240.0, "D"))
    out = io.StringIO()
    line = ProgressLine(runs, 2, "[t]", out)
    line(VariantOutcome(runs[0].variant, "completed", None, 90.0), 1, 4)  # 1.5x its estimate
    assert out.getvalue().splitlines()[-1].split(", ~")[1].startswith("4.5 min left")  # 360/2*1.5
    line(VariantOutcome(runs[1].variant, "completed", None, 90.0, same_as=Path("a/run.h5")), 2, 4)
    assert out.getvalue().splitlines()[-1].split(", ~")[1].startswith("4.5 min left")
    line(VariantOutcome(runs[2].variant, "completed", None, 120.0), 3, 4)  # 210 / 180 of pace
    assert out.getvalue().splitlines()[-1].split(", ~")[1].startswith("2.3 min left")  # 120*7/6/60


def test_another_commit_or_diff_of_the_same_code_is_the_same_run(first):
    """The git commit and diff are not the key: a log whose commit and diff differ (a commit or
    an edit of README, docs/, tests/) but whose code digest is this code's is reused."""
    log = first.runs.entries[0].path
    _set_attr(log, "", schema.ATTR_GIT_COMMIT, "0" * 40)
    _set_attr(log, "", schema.ATTR_GIT_DIFF_SHA256, "0" * 64)
    key = plan_runs([(ONE_FOOT, first.outcomes[0].variant)])[0].key
    assert cache.reusable(log, key).ok
    with RunLog(log) as made:
        assert made.provenance["code_sha256"] == key.code_sha256 == provenance.code_digest()


def _tree(root: Path) -> Path:
    """A copy of the package and models/ in ``root``, with a README, docs/ and tests/ beside."""
    repo = Path(__file__).resolve().parents[1]
    shutil.copytree(
        repo / "balancectl", root / "balancectl", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copytree(repo / "models", root / "models")
    for name in ("README.md", "docs/index.md", "tests/test_x.py"):
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text("text\n")
    return root


def _planned_digest(root: Path) -> str:
    """The run cache's code digest as a process running the code at ``root`` computes it."""
    code = "from balancectl.experiments.cache import current_code; print(current_code()[0])"
    env = {**os.environ, "PYTHONPATH": str(root)}
    env.pop("BALANCECTL_MODELS", None)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_the_code_digest_keeps_docs_edits_and_sees_code_edits(tmp_path):
    """The key's code part, computed by the code of a copied checkout: editing README, docs/ or
    tests/ (or a byte-code cache) keeps it, so the cache keeps every run; editing a balancectl
    .py file, a C source, a built extension, a robot model, or adding a module changes it."""
    root = _tree(tmp_path)
    digest = _planned_digest(root)
    assert digest == provenance.code_digest(root / "balancectl", root / "models")
    for keep in ("README.md", "docs/index.md", "tests/test_x.py"):
        (root / keep).write_text("edited\n")
    (root / "balancectl" / "__pycache__").mkdir(exist_ok=True)
    (root / "balancectl" / "__pycache__" / "runner.cpython-311.pyc").write_bytes(b"x")
    assert _planned_digest(root) == digest
    seen = {digest}
    for edit in (
        "balancectl/runner.py",
        "balancectl/controllers/_momentum_kernel.c",
        "models/icub.yaml",
        "balancectl/controllers/new_module.py",
        next(p for p in (root / "balancectl").rglob("*.so")).relative_to(root),
    ):
        path = root / edit
        path.write_bytes((path.read_bytes() if path.exists() else b"") + b"\n# edited\n")
        now = provenance.code_digest(root / "balancectl", root / "models")
        assert now not in seen, edit
        seen.add(now)
    assert _planned_digest(root) == now


def test_the_code_files_are_the_package_the_models_and_the_plugins_only():
    names = [name for name, _ in provenance.code_files()]
    assert "balancectl/runner.py" in names and "models/icub.yaml" in names
    assert any(n.endswith(".so") for n in names) and "balancectl/_buffers.h" in names
    assert not [n for n in names if n.split("/")[0] not in ("balancectl", "models", "plugin")]
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    env = {
        "BALANCECTL_PYBULLET_IO": "python",
        "BALANCECTL_RESULTS": "/x",
        "BALANCECTL_DEMO_SCALE": "1",
    }
    assert provenance.code_environment(env) == '{"BALANCECTL_PYBULLET_IO": "python"}'


def test_a_plugins_code_is_in_the_digest(tmp_path, monkeypatch):
    """A plug-in controller edited in place (an editable install keeps its version) is new code:
    its package's files are in the digest, found from its entry point without importing it."""
    from balancectl import plugins

    site = tmp_path / "site"
    (site / "myctl").mkdir(parents=True)
    (site / "myctl" / "__init__.py").write_text("ENTRY = None\n")
    (site / "myctl" / "controller.py").write_text("GAIN = 1.0\n")
    info = site / "myctl-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: myctl\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[balancectl.controllers]\nmyctl = myctl:ENTRY\n")
    monkeypatch.syspath_prepend(str(site))
    plugins.rescan()
    try:
        names = dict(provenance.code_files())
        assert names["plugin/myctl/myctl/controller.py"] == site / "myctl" / "controller.py"
        before = provenance.code_digest()
        (site / "myctl" / "controller.py").write_text("GAIN = 2.0\n")
        assert provenance.code_digest() != before
        assert "myctl" not in sys.modules  # located, not imported
    finally:
        monkeypatch.undo()
        plugins.rescan()
