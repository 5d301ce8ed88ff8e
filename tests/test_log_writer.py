"""Tests of ``balancectl.log.writer.LogWriter``: the layout of DESIGN.md, errors, determinism."""

from __future__ import annotations

import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import h5py
import numpy as np
import pytest

import balancectl
from balancectl.errors import BalancectlError, LogFormatError
from balancectl.log import LogWriter, RunLog, SignalSpec, dataset_digest, schema
from balancectl.log import final as final_module
from balancectl.log import writer as writer_module

JOINTS = [f"joint_{i}" for i in range(7)]
FEET = ["l_sole", "r_sole"]
ATTRS = {
    "robot": "icub",
    "controller": "momentum_based",
    "scenario_name": "stand",
    "dt_sim": 1e-3,
    "dt_control": 2e-3,
    "seed": 42,
    "pinocchio_version": "4.1.0",
    "pybullet_version": "3.2.7",
}
PUSHES = [
    {"link": "torso", "t_start": 0.5, "duration": 0.1, "force": [60.0, 0, 0], "point": [0, 0, 0.1]},
    {
        "link": "l_hand",
        "t_start": 1.0,
        "duration": 0.05,
        "force": [0, -20.0, 0],
        "point": [0, 0, 0],
    },
]
RESOLVED = "name: stand\ncontroller:\n  variant: corrected  # ω, π: UTF-8 survives\n"
SOURCE = "name: stand\n"
URDF = '<robot name="icub"><link name="root_link"/></robot>'
I_H_SPEC = SignalSpec("kg m^2/s", (3,), "integral of the angular momentum")


def standard_row(i: int, n: int = len(JOINTS), feet: list[str] = FEET) -> dict[str, object]:
    """Every time series of DESIGN.md plus one controller signal, a function of the row index."""
    x = float(i)
    row: dict[str, object] = {
        "state/base_position": x + np.arange(3) / 8,
        "state/base_orientation": np.array([0.0, 0.0, 0.0, 1.0]) + x,
        "state/base_linear_velocity": -x + np.arange(3),
        "state/base_angular_velocity": 2 * x + np.arange(3),
        "state/joint_positions": x + np.arange(n) / 16,
        "state/joint_velocities": x - np.arange(n) / 16,
        "com/position": x + np.array([0.0, 0.0, 0.5]),
        "com/position_desired": np.array([0.0, 0.0, 0.5]),
        "momentum/centroidal": x + np.arange(6),
        "momentum/desired": np.zeros(6),
        "control/joint_torques": 3 * x + np.arange(n),
        "control/solve_time": 1e-4,
        "controller/I_H": x * np.ones(3),
    }
    for k, foot in enumerate(feet):
        row[f"contacts/{foot}/wrench"] = x + k + np.arange(6)
        row[f"contacts/{foot}/wrench_desired"] = x + k - np.arange(6)
        row[f"contacts/{foot}/cop"] = np.array([x, -x]) / 1024
        row[f"contacts/{foot}/in_contact"] = (i + k) % 3 != 0
        row[f"contacts/{foot}/sole_pose"] = x + np.arange(7) / 4
    return row


def make_writer(path: Path, **kwargs: object) -> LogWriter:
    args: dict[str, object] = {
        "attrs": ATTRS,
        "joint_names": JOINTS,
        "foot_names": FEET,
        "scenario_resolved_yaml": RESOLVED,
        "scenario_source_yaml": SOURCE,
        "urdf": URDF,
        "pushes": PUSHES,
        "signal_specs": {"controller/I_H": I_H_SPEC},
    }
    args.update(kwargs)
    return LogWriter(path, **args)  # type: ignore[arg-type]


def write_rows(path: Path, n_rows: int, **kwargs: object) -> None:
    w = make_writer(path, **kwargs)
    for i in range(n_rows):
        w.append(i * 1e-3, standard_row(i))
    w.set_metrics({"fell": False, "com_rms_error": 0.0125, "n_ticks": n_rows, "note": "ok"})
    w.close("completed")


def is_utf8_vlen(dtype: np.dtype) -> bool:
    info = h5py.check_string_dtype(dtype)
    return info is not None and info.encoding == "utf-8" and info.length is None


def test_layout_after_1234_rows_with_blocks_of_100(tmp_path: Path) -> None:
    """Every root attribute, group and dataset of DESIGN.md the writer owns has the right shape,
    dtype, chunking, compression, units and values after 1234 rows (not a multiple of 100)."""
    path = tmp_path / "run.h5"
    T, n = 1234, len(JOINTS)
    write_rows(path, T, block_rows=100)
    with h5py.File(path, "r") as f:
        a = f.attrs
        assert a["format"] == "balancectl-log"
        assert a["format_version"] == 1
        datetime.strptime(a["created_utc"], "%Y-%m-%dT%H:%M:%SZ")
        assert a["balancectl_version"] == balancectl.__version__
        assert a["python_version"] == ".".join(map(str, sys.version_info[:3]))
        assert a["numpy_version"] == np.__version__
        assert a["h5py_version"] == h5py.__version__
        assert a["hdf5_version"] == h5py.version.hdf5_version
        for key, value in ATTRS.items():
            assert a[key] == value, key
        assert ("git_commit" in a) == (writer_module.git_commit() is not None)
        for key in a:
            if isinstance(a[key], str):
                assert is_utf8_vlen(a.get_id(key).dtype), key

        status = f["status"].attrs
        assert (status["status"], status["reason"]) == ("completed", "")
        assert status["t_end"] == (T - 1) * 1e-3
        assert dict(f["metrics"].attrs) == {
            "fell": False,
            "com_rms_error": 0.0125,
            "n_ticks": T,
            "note": "ok",
        }

        for name, text in (
            ("scenario/resolved_yaml", RESOLVED),
            ("scenario/source_yaml", SOURCE),
            ("model/urdf", URDF),
        ):
            ds = f[name]
            assert ds.shape == () and is_utf8_vlen(ds.dtype), name
            assert ds.asstr()[()] == text, name
        names = f["model/joint_names"]
        assert names.shape == (n,) and is_utf8_vlen(names.dtype)
        assert list(names.asstr()[()]) == JOINTS
        assert list(f["model/foot_names"].asstr()[()]) == FEET

        pushes = f["disturbances/pushes"]
        assert pushes.shape == (2,)
        assert pushes.dtype.names == ("link", "t_start", "duration", "force", "point")
        assert pushes.dtype["force"].shape == (3,) and pushes.dtype["point"].shape == (3,)
        assert pushes[1]["link"].decode() == "l_hand"
        np.testing.assert_array_equal(pushes[0]["force"], [60.0, 0, 0])
        assert "t_start: s" in pushes.attrs["units"]

        expected_rows = [standard_row(i) for i in range(T)]
        assert f["time"].shape == (T,) and f["time"].dtype == np.float64
        assert f["time"].attrs["units"] == "s"
        np.testing.assert_array_equal(f["time"][()], np.arange(T) * 1e-3)
        for key in expected_rows[0]:
            ds = f[key]
            spec = schema.signal_spec(key) or I_H_SPEC
            per_tick = schema.resolve_shape(spec.shape, n)
            assert ds.shape == (T, *per_tick), key
            assert ds.maxshape == (None, *per_tick), key
            assert ds.chunks == (100, *per_tick), key
            assert ds.compression == "lzf" and ds.shuffle, key
            assert ds.dtype == (np.bool_ if spec.dtype == "bool" else np.float64), key
            assert ds.attrs["units"] == spec.units, key
            assert ds.attrs["description"], key
            np.testing.assert_array_equal(ds[()], np.array([r[key] for r in expected_rows]), key)
        assert set(f["contacts"]) == set(FEET)
        for static in ("scenario/resolved_yaml", "model/joint_names", "disturbances/pushes"):
            assert "units" in f[static].attrs and "description" in f[static].attrs


def test_gzip_level_1_is_available(tmp_path: Path) -> None:
    """compression="gzip" stores deflate level 1, for readers without the lzf filter."""
    path = tmp_path / "run.h5"
    write_rows(path, 10, compression="gzip")
    with h5py.File(path, "r") as f:
        ds = f["state/joint_positions"]
        assert (ds.compression, ds.compression_opts) == ("gzip", 1)


def test_rows_reach_the_disk_after_flush_seconds_and_can_be_read_live(tmp_path: Path) -> None:
    """With a huge block, rows are still written after flush_seconds, and a reader sees them
    while the writer keeps the file open (SWMR)."""
    path = tmp_path / "run.h5"
    w = make_writer(path, block_rows=100_000, flush_seconds=0.05)
    for i in range(5):
        w.append(i * 1e-3, standard_row(i))
    with RunLog(path) as log:
        assert len(log) == 0 and log.status == "interrupted"
    time.sleep(0.1)
    w.append(5e-3, standard_row(5))  # past the deadline: flushes the six rows
    with RunLog(path) as log:
        assert len(log) == 6
        assert log.status == "interrupted"
        assert log.reason == schema.REASON_NO_FINAL_STATUS
        assert log.t_end == 5e-3
        np.testing.assert_array_equal(log["controller/I_H"][:, 0], np.arange(6.0))
    w.close("fell", "base height below 0.3 m")
    with RunLog(path) as log:
        assert (log.status, log.reason, len(log)) == ("fell", "base height below 0.3 m", 6)


def test_a_row_with_other_keys_is_an_error_naming_them(tmp_path: Path) -> None:
    """A row whose keys differ from the first row's raises, listing missing and unexpected keys."""
    w = make_writer(tmp_path / "run.h5")
    w.append(0.0, standard_row(0))
    row = standard_row(1)
    del row["com/position"]
    row["com/velocity"] = np.zeros(3)
    with pytest.raises(LogFormatError) as err:
        w.append(1e-3, row)
    msg = str(err.value)
    assert "missing: ['com/position']" in msg and "unexpected: ['com/velocity']" in msg
    row = standard_row(1)
    del row["control/solve_time"]
    with pytest.raises(
        LogFormatError, match=r"missing: \['control/solve_time'\], unexpected: \[\]"
    ):
        w.append(1e-3, row)
    w.append(1e-3, standard_row(1))  # the writer is still usable
    w.close("completed")
    assert len(RunLog(tmp_path / "run.h5")) == 2


def test_a_later_row_of_another_shape_is_an_error_naming_the_signal(tmp_path: Path) -> None:
    """A value that does not fit the first row's per-tick shape names the signal and shapes."""
    w = make_writer(tmp_path / "run.h5")
    w.append(0.0, standard_row(0))
    row = standard_row(1)
    row["state/joint_positions"] = np.zeros(len(JOINTS) + 1)
    with pytest.raises(LogFormatError, match=r"'state/joint_positions' at t=0.001.*\(8,\).*\(7,\)"):
        w.append(1e-3, row)


def test_standard_signals_must_have_the_documented_shape_and_dtype(tmp_path: Path) -> None:
    """The first row is checked against DESIGN.md: joint count, quaternion size, bool contacts,
    and contact groups must be known feet."""
    w = make_writer(tmp_path / "run.h5")
    row = standard_row(0)
    row["state/joint_positions"] = np.zeros(6)
    with pytest.raises(
        LogFormatError, match=r"'state/joint_positions'.*\(6,\).*says \(7,\) \[rad\]"
    ):
        w.append(0.0, row)
    row = standard_row(0)
    row["contacts/l_sole/in_contact"] = 1.0
    with pytest.raises(LogFormatError, match="in_contact.*expected bool"):
        w.append(0.0, row)
    row = standard_row(0)
    row["contacts/left_foot/cop"] = np.zeros(2)
    with pytest.raises(BalancectlError, match=r"unknown foot 'left_foot'.*\['l_sole', 'r_sole'\]"):
        w.append(0.0, row)
    with pytest.raises(LogFormatError, match="reserved"):
        w.append(0.0, {"model/mass": 30.0})


def test_time_must_increase_strictly(tmp_path: Path) -> None:
    """A row at a time not after the previous row's is refused, with both times."""
    w = make_writer(tmp_path / "run.h5")
    w.append(0.0, standard_row(0))
    with pytest.raises(LogFormatError, match=r"got t=0.0 after t=0.0"):
        w.append(0.0, standard_row(1))
    with pytest.raises(LogFormatError, match="increase strictly"):
        w.append(float("nan"), standard_row(1))


def test_bad_constructor_arguments_are_errors(tmp_path: Path) -> None:
    """Missing run attributes, writer-owned attributes and malformed pushes are refused."""
    attrs = {k: v for k, v in ATTRS.items() if k != "seed"}
    with pytest.raises(LogFormatError, match=r"missing the run attributes \['seed'\]"):
        make_writer(tmp_path / "a.h5", attrs=attrs)
    with pytest.raises(LogFormatError, match=r"\['format'\] are written by LogWriter"):
        make_writer(tmp_path / "b.h5", attrs={**ATTRS, "format": "x"})
    with pytest.raises(LogFormatError, match=r"pushes\[0\].force: expected 3 numbers"):
        make_writer(tmp_path / "c.h5", pushes=[{**PUSHES[0], "force": [1.0, 2.0]}])
    with pytest.raises(LogFormatError, match=r"pushes\[0\]: missing keys \['point'\]"):
        make_writer(
            tmp_path / "d.h5", pushes=[{k: v for k, v in PUSHES[0].items() if k != "point"}]
        )
    with pytest.raises(LogFormatError, match=r"duplicate names \['joint_0'\]"):
        make_writer(tmp_path / "e.h5", joint_names=["joint_0", "joint_0"])
    with pytest.raises(LogFormatError, match=r"attrs\['seed'\] = None"):
        make_writer(tmp_path / "f.h5", attrs={**ATTRS, "seed": None})


def test_the_file_is_a_log_from_the_start_and_without_rows(tmp_path: Path) -> None:
    """Right after construction the file reads as an interrupted log without rows; closing it
    without rows records the status and metrics."""
    path = tmp_path / "run.h5"
    w = make_writer(path)
    with RunLog(path) as log:
        assert (log.status, log.reason, len(log)) == (
            "interrupted",
            schema.REASON_NO_FINAL_STATUS,
            0,
        )
        assert log.joint_names == JOINTS and log.signals() == []
    w.set_metrics({"fell": True})
    w.close("error", "the controller failed at t=0")
    with RunLog(path) as log:
        assert (log.status, log.reason, log.metrics) == (
            "error",
            "the controller failed at t=0",
            {"fell": True},
        )
    assert not path.with_name("run.h5.part").exists()


def test_close_is_idempotent_and_checks_the_status(tmp_path: Path) -> None:
    """An unknown status lists the valid ones; a second close changes nothing."""
    path = tmp_path / "run.h5"
    w = make_writer(path)
    w.append(0.0, standard_row(0))
    with pytest.raises(BalancectlError, match=r"unknown status 'done'.*'completed'.*'fell'"):
        w.close("done")
    w.close("fell", "torso below 0.4 m")
    w.close("completed")
    with pytest.raises(BalancectlError, match="closed"):
        w.set_metrics({"x": 1})
    with RunLog(path) as log:
        assert (log.status, log.reason, len(log)) == ("fell", "torso below 0.4 m", 1)


def test_context_manager_records_an_exception_as_error(tmp_path: Path) -> None:
    """An exception inside ``with`` closes the log with status error and the exception text,
    keeping the rows, and propagates."""
    path = tmp_path / "run.h5"
    with pytest.raises(RuntimeError, match="QP infeasible"):
        with make_writer(path, block_rows=7) as w:
            for i in range(10):
                w.append(i * 1e-3, standard_row(i))
            raise RuntimeError("QP infeasible at t=0.009")
    with RunLog(path) as log:
        assert log.status == "error"
        assert log.reason == "RuntimeError: QP infeasible at t=0.009"
        assert len(log) == 10 and log.t_end == 9 * 1e-3


def test_context_manager_records_ctrl_c_as_interrupted(tmp_path: Path) -> None:
    """KeyboardInterrupt inside ``with`` gives status interrupted with the Ctrl-C reason."""
    path = tmp_path / "run.h5"
    with pytest.raises(KeyboardInterrupt):
        with make_writer(path) as w:
            w.append(0.0, standard_row(0))
            raise KeyboardInterrupt
    with RunLog(path) as log:
        assert (log.status, log.reason, len(log)) == ("interrupted", schema.REASON_CTRL_C, 1)


def test_context_manager_ends_completed_or_keeps_an_explicit_status(tmp_path: Path) -> None:
    """Leaving ``with`` normally means completed, unless close() gave another status."""
    for status in ("completed", "diverged"):
        path = tmp_path / f"{status}.h5"
        with make_writer(path) as w:
            w.append(0.0, standard_row(0))
            if status != "completed":
                w.close(status, "momentum norm above 1e3")
        assert RunLog(path).status == status


def test_final_status_is_written_even_if_hdf5_refuses_attributes_under_swmr(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """If writing /status under SWMR fails (an HDF5 build enforcing the documented restriction),
    close() reopens the file without SWMR and writes it there."""
    real = final_module.set_final_attrs
    calls: list[int] = []

    def refuse_first(*args: object) -> None:
        calls.append(1)
        if len(calls) == 1:
            raise OSError("attribute modification not allowed in SWMR mode")
        real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(final_module, "set_final_attrs", refuse_first)
    path = tmp_path / "run.h5"
    w = make_writer(path)
    w.append(0.0, standard_row(0))
    w.set_metrics({"fell": False})
    w.close("completed")
    assert len(calls) == 2
    with RunLog(path) as log:
        assert (log.status, log.metrics, len(log)) == ("completed", {"fell": False}, 1)


def test_identical_writes_give_identical_datasets(tmp_path: Path) -> None:
    """Two writers fed the same rows produce datasets with the same bytes (digests), whatever
    the wall-clock signal; a single changed value changes the digest of that dataset only."""
    digests = []
    for k, solve_time in enumerate((1e-4, 7e-4, 1e-4)):
        path = tmp_path / f"run{k}.h5"
        w = make_writer(path, block_rows=64)
        for i in range(300):
            row = standard_row(i)
            row["control/solve_time"] = solve_time
            if k == 2 and i == 123:
                row["com/position"] = row["com/position"] + 1e-12  # type: ignore[operator]
            w.append(i * 1e-3, row)
        w.close("completed")
        digests.append(dataset_digest(path))
    assert "control/solve_time" not in digests[0]
    assert "time" in digests[0] and "model/urdf" in digests[0]
    assert digests[0] == digests[1]
    assert [k for k in digests[0] if digests[0][k] != digests[2][k]] == ["com/position"]


def test_the_log_package_imports_neither_pinocchio_nor_pybullet() -> None:
    """balancectl.log stays below the model and sim layers: importing it loads neither engine."""
    code = "import sys, balancectl.log; print(sorted({'pinocchio', 'pybullet'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_value_that_is_not_a_number_names_the_signal(tmp_path: Path) -> None:
    """Text where a number is expected names the signal; appending after close is refused."""
    w = make_writer(tmp_path / "run.h5")
    w.append(0.0, standard_row(0))
    row = standard_row(1)
    row["momentum/desired"] = ["a"] * 6
    with pytest.raises(LogFormatError, match=r"signal 'momentum/desired' at t=0.001"):
        w.append(1e-3, row)
    w.close("completed")
    with pytest.raises(BalancectlError, match="the log is closed"):
        w.append(1e-3, standard_row(1))


def test_first_row_reuses_the_header_image_with_the_same_content(tmp_path: Path) -> None:
    """The first row builds the file from the header's image (written by __init__, the same
    static content and status): the log is the one that writing the static content again gives,
    every dataset, attribute and checksum (benchmarks/compare_logs.py), and RunLog verifies it."""
    from benchmarks.compare_logs import compare

    paths = [tmp_path / "reused.h5", tmp_path / "written.h5"]
    for path in paths:
        w = make_writer(path, block_rows=50)
        assert w._header is not None and w._header[:2] == (
            schema.RunStatus.INTERRUPTED.value,
            schema.REASON_NO_FINAL_STATUS,
        )
        if path.name == "written.h5":
            w._header = None  # the static content written anew at the first row
        for i in range(120):
            w.append(i * 1e-3, standard_row(i))
        w.set_metrics({"n_ticks": 120})
        w.close("completed")
    assert compare(str(paths[1]), str(paths[0])) == []
    for path in paths:
        with RunLog(path) as log:
            assert log.status == "completed" and len(log["time"]) == 120
