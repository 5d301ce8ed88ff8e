"""Provenance in the log (git state, installed packages, host, the --set overrides), metrics.json
beside the log, and RunLog.dataframe. Each checked against an independent source: git's own
commands and ``git apply`` on a fresh clone, ``pip list --format=freeze``, h5py's arrays."""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from balancectl.errors import BalancectlError, LogFormatError
from balancectl.log import RunLog, provenance, schema
from balancectl.log.checksum import ATTRS_SHA256_ATTR
from balancectl.log.writer import metrics_json_path
from balancectl.paths import REPO_ROOT
from tests.test_log_writer import FEET, JOINTS, make_writer, standard_row

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def git(root: Path, *args: str) -> bytes:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, check=True).stdout


def make_repo(root: Path) -> Path:
    root.mkdir()
    git(root, "init", "-q")
    git(root, "config", "user.email", "t@example.invalid")
    git(root, "config", "user.name", "t")
    (root / ".gitignore").write_text("ignored.txt\n")
    (root / "a.txt").write_text("one\ntwo\n")
    (root / "b.bin").write_bytes(bytes(range(256)))
    git(root, "add", "-A")
    git(root, "commit", "-qm", "first")
    return root


@needs_git
def test_git_state_dirty_flag_diff_and_its_hash_reconstruct_the_tree(tmp_path: Path) -> None:
    """Clean: not dirty, the hash of nothing. Ignored files change nothing. An untracked file
    makes the tree dirty and is listed, without changing the diff. Edited tracked files (text and
    binary): dirty, and the stored diff applied by ``git apply`` to a fresh clone of HEAD gives
    back exactly the edited files."""
    repo = make_repo(tmp_path / "repo")
    clean = provenance.git_state(repo)
    assert clean is not None
    assert (clean.dirty, clean.diff, clean.untracked) == (False, b"", ())
    assert clean.diff_sha256 == hashlib.sha256(b"").hexdigest()

    (repo / "ignored.txt").write_text("x")
    assert provenance.git_state(repo) == clean
    (repo / "new file.txt").write_text("untracked")
    untracked = provenance.git_state(repo)
    assert untracked is not None and untracked.dirty
    assert untracked.untracked == ("new file.txt",) and untracked.diff == b""
    (repo / "new file.txt").unlink()

    (repo / "a.txt").write_text("one\nTWO\nthree\n")
    edited_bin = bytes(reversed(range(256))) + b"\x00tail"
    (repo / "b.bin").write_bytes(edited_bin)
    dirty = provenance.git_state(repo)
    assert dirty is not None and dirty.dirty and dirty.untracked == ()
    assert dirty.diff_sha256 == hashlib.sha256(dirty.diff).hexdigest() != clean.diff_sha256

    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(repo), str(clone)], check=True)
    assert (clone / "a.txt").read_text() == "one\ntwo\n"
    patch = tmp_path / "diff.patch"
    patch.write_bytes(dirty.diff)
    git(clone, "apply", str(patch))
    assert (clone / "a.txt").read_text() == "one\nTWO\nthree\n"
    assert (clone / "b.bin").read_bytes() == edited_bin

    assert provenance.git_state(tmp_path / "not-a-repo") is None


def write_log(path: Path, n_rows: int = 40, **kwargs: object) -> Path:
    w = make_writer(path, **kwargs)
    for i in range(n_rows):
        w.append(i * 1e-3, standard_row(i))
    w.set_metrics({"fell": False, "com_error_rms": 0.0125, "recovery_time": math.nan, "n": 3})
    w.close("completed")
    return path


def pip_list_freeze() -> list[str]:
    out = subprocess.run(
        [sys.executable, "-m", "pip", "list", "--format=freeze", "--disable-pip-version-check"],
        capture_output=True,
        text=True,
        check=True,
    )
    return sorted(out.stdout.split(), key=str.lower)


def test_the_log_records_packages_host_overrides_and_the_checkout(tmp_path: Path) -> None:
    """pip_freeze is what pip lists for this interpreter; hostname, CPU, core count and argv are
    those of this process; the overrides are kept as given and apart from the scenario; the git
    attributes match git's own status and diff of the checkout holding balancectl."""
    overrides = ["pushes.0.force=[60,0,0]", "controller.gains.k_p=2.5"]
    path = write_log(tmp_path / "run.h5", overrides=overrides)
    with RunLog(path) as log:
        prov = log.provenance
        attrs = log.attrs
        resolved = log.resolved_yaml
    canon = lambda lines: sorted(  # noqa: E731  (pip normalises some names, e.g. '_' -> '-')
        (line.split("==")[0].lower().replace("_", "-"), line.split("==")[1]) for line in lines
    )
    assert canon(prov["pip_freeze"]) == canon(pip_list_freeze())
    assert prov["overrides"] == overrides
    assert "k_p=2.5" not in resolved  # the resolved scenario is a separate dataset
    assert attrs["hostname"] == prov["hostname"] == socket.gethostname()
    assert prov["cpu"] and prov["cpu"] == attrs["cpu"]
    assert prov["cpu_count"] >= 1
    assert json.loads(prov["argv"]) == sys.argv
    if shutil.which("git") and (REPO_ROOT / ".git").exists():
        status = git(REPO_ROOT, "status", "--porcelain", "--untracked-files=normal")
        diff = git(REPO_ROOT, "diff", "--binary", "--no-color", "--no-ext-diff", "HEAD")
        assert attrs["git_dirty"] is bool(status.strip())
        assert attrs["git_diff_sha256"] == hashlib.sha256(diff).hexdigest()
        if len(diff) <= schema.GIT_DIFF_MAX_BYTES:
            assert prov["git_diff"] == diff
        assert prov["git_diff_bytes"] == len(diff)
        assert "git_untracked" in prov


def test_provenance_is_not_a_signal_and_not_in_the_digest(tmp_path: Path) -> None:
    path = write_log(tmp_path / "run.h5")
    with RunLog(path) as log:
        assert not any(s.startswith("provenance") for s in log.signals())
    from balancectl.log import dataset_digest

    assert not any(k.startswith("provenance/") for k in dataset_digest(path))
    with pytest.raises(LogFormatError, match="reserved"):
        w = make_writer(tmp_path / "b.h5")
        w.append(0.0, {**standard_row(0), "provenance/x": 1.0})


def test_a_log_without_provenance_reads_with_an_empty_one(tmp_path: Path) -> None:
    """Logs written before provenance existed still open."""
    path = write_log(tmp_path / "run.h5")
    with h5py.File(path, "r+") as f:
        del f["provenance"]
        for key in schema.PROVENANCE_ATTRS:
            if key in f.attrs:
                del f.attrs[key]
        del f["status"].attrs[ATTRS_SHA256_ATTR]  # nor the sha256 of the attributes
    with RunLog(path) as log:
        assert log.provenance == {}
        assert not log.attrs_checked


def test_the_caller_cannot_pass_the_provenance_attributes(tmp_path: Path) -> None:
    from tests.test_log_writer import ATTRS

    with pytest.raises(LogFormatError, match="written by LogWriter itself"):
        make_writer(tmp_path / "a.h5", attrs={**ATTRS, "git_dirty": False})


def test_metrics_json_beside_the_log_at_close(tmp_path: Path) -> None:
    """metrics.json beside run.h5 (x.metrics.json beside x.h5): status, reason, t_end, rows and
    /metrics as the log holds them, NaN as null; none before close."""
    path = write_log(tmp_path / "run.h5")
    data = json.loads((tmp_path / "metrics.json").read_text())
    with RunLog(path) as log:
        assert data["status"] == log.status == "completed"
        assert data["t_end"] == log.t_end and data["rows"] == len(log) == 40
        expected = {
            k: (None if isinstance(v, float) and math.isnan(v) else v)
            for k, v in log.metrics.items()
        }
        assert data["metrics"] == expected
    assert data["metrics"]["recovery_time"] is None and data["log"] == "run.h5"

    other = tmp_path / "b" / "sweep_point.h5"
    w = make_writer(other)
    w.append(0.0, standard_row(0))
    w.flush()
    assert not metrics_json_path(other).exists()
    w.close("fell", "base below 0.3 m")
    assert metrics_json_path(other) == other.with_name("sweep_point.metrics.json")
    data = json.loads(metrics_json_path(other).read_text())
    assert (data["status"], data["reason"], data["rows"]) == ("fell", "base below 0.3 m", 1)

    empty = tmp_path / "c" / "run.h5"
    make_writer(empty).close("error", "no rows")
    data = json.loads((empty.parent / "metrics.json").read_text())
    assert (data["status"], data["t_end"], data["rows"]) == ("error", None, 0)


def test_dataframe_of_a_group_equals_the_h5py_arrays(tmp_path: Path) -> None:
    """One column per element named <path>/<element>, indexed by time, units in attrs; a group,
    a nested group, a single dataset, and every series with ""."""
    import pandas as pd  # installed by make setup (extra 'pandas')

    path = write_log(tmp_path / "run.h5")
    with h5py.File(path, "r") as f:
        time = f["time"][()]
        com = f["com/position"][()]
        wrench = f[f"contacts/{FEET[1]}/wrench"][()]
        q = f["state/joint_positions"][()]
        contact = f[f"contacts/{FEET[1]}/in_contact"][()]
    with RunLog(path) as log:
        df = log.dataframe("com")
        assert isinstance(df, pd.DataFrame)
        assert list(df.columns) == [f"com/position{s}/{a}" for s in ("", "_desired") for a in "xyz"]
        np.testing.assert_array_equal(df.index.to_numpy(), time)
        assert df.index.name == "time"
        np.testing.assert_array_equal(
            df[["com/position/x", "com/position/y", "com/position/z"]], com
        )
        assert df.attrs["units"]["com/position/z"] == "m"

        foot = log.dataframe(f"contacts/{FEET[1]}")
        np.testing.assert_array_equal(foot[f"contacts/{FEET[1]}/wrench/mz"], wrench[:, 5])
        assert foot.attrs["units"][f"contacts/{FEET[1]}/wrench/fx"] == "N"
        assert foot[f"contacts/{FEET[1]}/in_contact/in_contact"].dtype == bool
        np.testing.assert_array_equal(foot[f"contacts/{FEET[1]}/in_contact/in_contact"], contact)

        joints = log.dataframe("state/joint_positions")
        assert list(joints.columns) == [f"state/joint_positions/{j}" for j in JOINTS]
        np.testing.assert_array_equal(joints.to_numpy(), q)

        everything = log.dataframe()
        width = sum(len(log.elements(k)) for k in log.signals())
        assert everything.shape == (len(log), width)
        with pytest.raises(LogFormatError, match="no time series at or under 'comm'"):
            log.dataframe("comm")


def test_dataframe_without_pandas_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = write_log(tmp_path / "run.h5", n_rows=3)
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas -> ImportError
    with RunLog(path) as log, pytest.raises(BalancectlError, match=r"pip install pandas"):
        log.dataframe("com")


@pytest.mark.slow
def test_a_run_keeps_its_set_overrides_apart(tmp_path: Path) -> None:
    """balancectl's runner passes the --set texts to the log; metrics.json sits beside run.h5."""
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    sets = ["duration=0.02", "seed=7"]
    loaded = load_scenario(REPO_ROOT / "scenarios" / "stand.yaml", sets)
    result = run(loaded, tmp_path / "out")
    with RunLog(result.path) as log:
        assert log.provenance["overrides"] == sets
        assert "seed: 7" in log.resolved_yaml and "seed: 7" not in log.source_yaml
    data = json.loads((result.path.parent / "metrics.json").read_text())
    assert data["status"] == result.status and data["metrics"]["t_end"] == pytest.approx(0.02)
