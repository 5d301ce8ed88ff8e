"""Tests of ``balancectl.log.reader``: ``RunLog`` and ``dataset_digest``."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from balancectl.errors import BalancectlError, LogFormatError
from balancectl.log import LogWriter, RunLog, dataset_digest, schema
from balancectl.log.checksum import ATTRS_SHA256_ATTR, seal_attrs

JOINTS = ["l_hip_pitch", "l_knee", "r_hip_pitch", "r_knee"]
FEET = ["l_sole", "r_sole"]
ATTRS = {
    "robot": "icub",
    "controller": "classical",
    "scenario_name": "nava_one_foot",
    "dt_sim": 1e-3,
    "dt_control": 1e-3,
    "seed": 3,
}
PUSH = {"link": "torso", "t_start": 0.2, "duration": 0.1, "force": [40, 0, 0], "point": [0, 0, 0]}


def row(i: int) -> dict[str, object]:
    return {
        "state/joint_positions": i + np.arange(len(JOINTS)) / 8,
        "control/solve_time": 2e-4,
        "contacts/l_sole/wrench": np.full(6, float(i)),
        "contacts/l_sole/in_contact": i % 2 == 0,
        "contacts/r_sole/cop": np.array([i, -i]) / 64,
        "controller/I_H": np.array([i, 0.0, 0.0]),
    }


def write_log(path: Path, n_rows: int, status: str = "completed", **kwargs: object) -> None:
    w = LogWriter(
        path,
        attrs=ATTRS,
        joint_names=JOINTS,
        foot_names=FEET,
        scenario_resolved_yaml="name: nava_one_foot\nduration: 1.0\n",
        scenario_source_yaml="name: nava_one_foot\n",
        urdf="<robot name='icub'/>",
        pushes=[PUSH],
        **kwargs,  # type: ignore[arg-type]
    )
    for i in range(n_rows):
        w.append(i * 1e-3, row(i))
    w.set_metrics({"fell": False, "recovery_time": 0.35})
    w.close(status, "" if status == "completed" else "CoM left the support polygon")


def test_reader_presents_every_part_of_the_log(tmp_path: Path) -> None:
    """attrs, metrics, names, feet, time, signals, pushes and texts read back as written."""
    path = tmp_path / "run.h5"
    write_log(path, 250, status="fell", block_rows=100)
    with RunLog(path) as log:
        assert (log.status, log.reason) == ("fell", "CoM left the support polygon")
        assert log.t_end == 249 * 1e-3
        assert {k: log.attrs[k] for k in ATTRS} == ATTRS
        assert log.attrs["format"] == schema.FORMAT and isinstance(log.attrs["seed"], int)
        assert log.metrics == {"fell": False, "recovery_time": 0.35}
        assert log.joint_names == JOINTS and log.feet == FEET
        np.testing.assert_array_equal(log.time, np.arange(250) * 1e-3)
        assert log.signals() == sorted(row(0))
        assert "state/joint_positions" in log and "/time" not in log and "time" in log
        assert "model/urdf" not in log and "state/base_position" not in log
        q = log["state/joint_positions"]
        assert q.shape == (250, 4) and q[17, 1] == 17 + 1 / 8
        assert log["contacts/l_sole/in_contact"].dtype == np.bool_
        assert log.units("state/joint_positions") == "rad"
        (push,) = log.pushes
        assert (push["link"], push["t_start"], push["duration"]) == ("torso", 0.2, 0.1)
        np.testing.assert_array_equal(push["force"], [40.0, 0, 0])
        assert log.resolved_yaml == "name: nava_one_foot\nduration: 1.0\n"
        assert log.source_yaml == "name: nava_one_foot\n"
        assert log.urdf == "<robot name='icub'/>"
        assert len(log) == 250
        assert not log.closed
    assert log.closed


def test_unknown_signal_lists_the_available_ones(tmp_path: Path) -> None:
    """Asking for a signal the log lacks names the file, the signal and the available ones."""
    path = tmp_path / "run.h5"
    write_log(path, 3)
    with RunLog(path) as log, pytest.raises(LogFormatError) as err:
        log["com/position"]
    msg = str(err.value)
    assert str(path) in msg and "'com/position'" in msg and "'controller/I_H'" in msg


def test_reader_rejects_an_hdf5_file_that_is_not_a_balancectl_log(tmp_path: Path) -> None:
    """Another HDF5 file is refused with a message naming the file and the format attribute."""
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["time"] = np.arange(3.0)
    with pytest.raises(LogFormatError) as err:
        RunLog(path)
    assert str(err.value) == (
        f"{path}: not a balancectl log (format attribute missing, expected 'balancectl-log')"
    )
    with h5py.File(path, "a") as f:
        f.attrs["format"] = "rosbag"
    with pytest.raises(
        LogFormatError, match=r"other.h5: not a balancectl log \(format attribute is 'rosbag'"
    ):
        RunLog(path)


def test_reader_rejects_files_that_are_not_hdf5_or_missing(tmp_path: Path) -> None:
    """A text file and a missing file both give errors naming the path."""
    text = tmp_path / "run.h5"
    text.write_text("not hdf5\n")
    with pytest.raises(LogFormatError, match=r"run.h5: not a balancectl log \(not an HDF5 file\)"):
        RunLog(text)
    with pytest.raises(BalancectlError, match=r"missing.h5: no such file"):
        RunLog(tmp_path / "missing.h5")


def test_reader_rejects_a_newer_format_version(tmp_path: Path) -> None:
    """A log of a later format version is refused rather than misread."""
    path = tmp_path / "run.h5"
    write_log(path, 2)
    with h5py.File(path, "a") as f:
        f.attrs["format_version"] = schema.FORMAT_VERSION + 1
    with pytest.raises(
        LogFormatError, match="format_version 2; this balancectl reads versions up to 1"
    ):
        RunLog(path)


def test_series_of_unequal_length_are_cut_to_the_common_length(tmp_path: Path) -> None:
    """After a crash mid-flush some datasets may hold one more block: all are cut to the rows
    every series holds."""
    path = tmp_path / "run.h5"
    write_log(path, 100, block_rows=50)
    with h5py.File(path, "a") as f:
        for name in ("time", "state/joint_positions"):  # one block more, as if killed mid-flush
            ds = f[name]
            ds.resize(150, axis=0)
            ds[100:] = ds[:50]
        f["status"].attrs["t_end"] = np.nan  # no commit mark: lengths alone decide
        del f["status"].attrs[ATTRS_SHA256_ATTR]  # a crash log: never closed, never sealed
    with RunLog(path) as log:
        assert len(log) == 100 and log.time.shape == (100,)
        assert all(log[k].shape[0] == 100 for k in log.signals())
        assert log.t_end == 99 * 1e-3


def test_rows_after_the_t_end_commit_mark_are_ignored(tmp_path: Path) -> None:
    """Rows past /status t_end (written but not committed when the writer died) are cut."""
    path = tmp_path / "run.h5"
    write_log(path, 100, block_rows=50)
    with h5py.File(path, "a") as f:
        f["status"].attrs["t_end"] = 49 * 1e-3
        f["status"].attrs["status"] = "interrupted"
        del f["status"].attrs[ATTRS_SHA256_ATTR]  # a crash log: never closed, never sealed
    with RunLog(path) as log:
        assert len(log) == 50 and log["controller/I_H"].shape == (50, 3)
        assert log.t_end == log.time[-1] == 49 * 1e-3


def test_an_unknown_status_value_is_a_format_error(tmp_path: Path) -> None:
    """A /status outside the five values is refused with the valid values."""
    path = tmp_path / "run.h5"
    write_log(path, 2)
    with h5py.File(path, "a") as f:
        f["status"].attrs["status"] = "ok"
        seal_attrs(f)  # as another program would have written it
    with pytest.raises(LogFormatError, match=r"status is 'ok', expected one of \('completed'"):
        RunLog(path)


def test_digest_covers_every_dataset_but_the_excluded_ones(tmp_path: Path) -> None:
    """dataset_digest hashes every dataset (series and static), excludes solve_time by default
    and whatever else is asked, and tells the time series of two logs apart."""
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    write_log(a, 20)
    write_log(b, 21)
    da = dataset_digest(a)
    assert sorted(da) == sorted(
        [k for k in row(0) if k != "control/solve_time"]
        + ["time", "scenario/resolved_yaml", "scenario/source_yaml", "model/urdf"]
        + ["model/joint_names", "model/foot_names", "disturbances/pushes"]
    )
    assert all(len(v) == 64 for v in da.values())
    assert "time" not in dataset_digest(a, exclude=("time", "control/solve_time"))
    assert "control/solve_time" in dataset_digest(a, exclude=())
    db = dataset_digest(b)
    assert da["model/urdf"] == db["model/urdf"] and da["time"] != db["time"]
