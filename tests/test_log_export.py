"""``balancectl export``: the robot-log-visualizer ``.mat`` read back by robot-log-visualizer's own
loader (headless) and by mat73, and the CSV, each compared with the HDF5 log's arrays read with
h5py directly. robot-log-visualizer and mat73 come with the ``rlv`` extra (``make setup``)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import mat73
import numpy as np
import pytest
from typer.testing import CliRunner

import balancectl.controllers  # noqa: F401  (the registry: the controllers' declared signals)
from balancectl.cli import app
from balancectl.errors import BalancectlError, LogFormatError, UnknownNameError
from balancectl.log import RunLog
from balancectl.log.export import (
    DEFAULT_CSV_SIGNALS,
    RLV_CHANNELS,
    export_csv,
    export_log,
    export_rlv,
    rlv_channel,
)
from balancectl.model.config import load_robot_config
from tests.test_log_writer import ATTRS, FEET, make_writer, standard_row

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")  # before anything imports Qt
from robot_log_visualizer.signal_provider.matfile_signal_provider import (  # noqa: E402
    MatfileSignalProvider,
)

ICUB_JOINTS = list(load_robot_config("icub").joints)
T = 157


def write_icub_log(path: Path, n_rows: int = T, nan_signal: bool = True) -> Path:
    """A log of every standard signal over iCub's 23 joints, plus controller signals: a (3,) one,
    a per-joint one, a scalar and one NaN throughout (a reference the controller lacks)."""
    w = make_writer(path, attrs=ATTRS, joint_names=ICUB_JOINTS)
    n = len(ICUB_JOINTS)
    for i in range(n_rows):
        row = standard_row(i, n=n)
        row["controller/tau_0"] = np.sin(i + np.arange(n))
        row["controller/qp_status"] = float(i % 2)
        if nan_signal:
            row["controller/unused_reference"] = np.full(2, np.nan)
        w.append(0.25 + i * 2e-3, row)
    w.set_metrics({"fell": False})
    w.close("completed")
    return path


def h5_arrays(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """time and every time series of a log, read with h5py alone (not RunLog)."""
    out: dict[str, np.ndarray] = {}
    with h5py.File(path, "r") as f:
        time = f["time"][()]

        def visit(name: str, obj: object) -> None:
            static = ("scenario", "model", "disturbances", "status", "metrics", "provenance")
            if (
                isinstance(obj, h5py.Dataset)
                and name != "time"
                and name.split("/")[0] not in static
            ):
                out[name] = obj[()]

        f.visititems(visit)
    return time, out


@pytest.fixture(scope="module")
def icub_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_icub_log(tmp_path_factory.mktemp("export") / "run.h5")


@pytest.fixture(scope="module")
def rlv_file(icub_log: Path) -> Path:
    return export_rlv(icub_log, icub_log.with_suffix(".mat")).path


def channel(data: dict, path: str) -> dict:
    for part in path.split("/"):
        data = data[part]
    return data


def test_robot_log_visualizer_loads_the_names_lengths_and_data_written(
    icub_log: Path, rlv_file: Path
) -> None:
    """MatfileSignalProvider(0.03, "robot_logger_device").open(): the joint list, the robot name,
    the length, and for every signal of the log its data, timestamps and element names, equal to
    the log's arrays as h5py reads them."""
    time, arrays = h5_arrays(icub_log)
    provider = MatfileSignalProvider(0.03, "robot_logger_device")
    assert provider.open(str(rlv_file))
    assert provider.joints_name == ICUB_JOINTS
    assert provider.robot_name == "iCubGazeboV2_5"
    assert len(provider) == T
    np.testing.assert_array_equal(provider.timestamps, time)
    root = provider.data["robot_logger_device"]
    expected = {k for k, v in arrays.items() if not np.isnan(v.astype(float)).all()}
    assert "controller/unused_reference" not in expected
    found: set[str] = set()
    for key in expected:
        ch = channel(root, rlv_channel(key))
        values = arrays[key].astype(np.float64).reshape(T, -1)
        np.testing.assert_array_equal(ch["data"], np.squeeze(values), err_msg=key)
        np.testing.assert_array_equal(ch["timestamps"], time, err_msg=key)
        assert len(ch["elements_names"]) == values.shape[1], key
        found.add(key)
    assert found == expected
    for key, path in RLV_CHANNELS.items():  # the visualizer's names for the state
        assert path.split("/")[0] in ("joints_state", "base") and key in found
    js = root["joints_state"]
    assert js["positions"]["elements_names"] == ICUB_JOINTS
    assert channel(root, "controller/tau_0")["elements_names"] == ICUB_JOINTS
    assert channel(root, f"contacts/{FEET[0]}/wrench")["elements_names"] == [
        "fx",
        "fy",
        "fz",
        "mx",
        "my",
        "mz",
    ]
    assert channel(root, "base/orientation")["elements_names"] == ["qx", "qy", "qz", "qw"]
    # The 3-D view's robot state: the joints of row 5, and the base pose picked in the GUI.
    provider.robot_state_path.base_position_path = ["base", "position"]
    provider.robot_state_path.base_orientation_path = ["base", "orientation"]
    state = provider.get_robot_state_at_index(5)
    np.testing.assert_array_equal(state["joints_position"], arrays["state/joint_positions"][5])
    np.testing.assert_array_equal(state["base_position"], arrays["state/base_position"][5])


def test_the_export_is_a_mat_v73_file_that_mat73_reads(icub_log: Path, rlv_file: Path) -> None:
    """The 512-byte user block holds the MAT 7.3 header; every variable has its MATLAB_class;
    mat73 (a MATLAB-minded reader) gives n x 1 x N data, 1 x N timestamps, the names and units as
    text and ``version`` 0.1.0."""
    raw = rlv_file.read_bytes()[:128]
    assert raw.startswith(b"MATLAB 7.3 MAT-file")
    assert raw[124:128] == b"\x00\x02IM"
    time, arrays = h5_arrays(icub_log)
    with h5py.File(rlv_file, "r") as f:
        assert f.userblock_size == 512
        assert sorted(f) == ["#refs#", "robot_logger_device", "version"]
        unclassed: list[str] = []
        f.visititems(
            lambda name, obj: (
                unclassed.append(name)
                if not name.startswith("#refs#") and "MATLAB_class" not in obj.attrs
                else None
            )
        )
        assert unclassed == []
        pos = f["robot_logger_device/joints_state/positions"]
        assert pos.attrs["MATLAB_class"] == b"struct"
        assert pos["data"].shape == (T, 1, len(ICUB_JOINTS))
        assert pos["timestamps"].shape == (T, 1)
        assert pos["elements_names"].shape == (1, len(ICUB_JOINTS))
        assert f["robot_logger_device/description_list"].attrs["MATLAB_class"] == b"cell"
        assert [bytes(x) for x in pos.attrs["MATLAB_fields"]] == [
            b"data",
            b"description",
            b"elements_names",
            b"timestamps",
            b"units",
        ]
    m = mat73.loadmat(str(rlv_file))
    assert m["version"] == "0.1.0"
    root = m["robot_logger_device"]
    assert root["yarp_robot_name"] == "iCubGazeboV2_5"
    assert [s[0] for s in root["description_list"]] == ICUB_JOINTS
    com = root["com"]["position"]
    np.testing.assert_array_equal(com["data"], arrays["com/position"].T[:, None, :])
    np.testing.assert_array_equal(np.ravel(com["timestamps"]), time)
    assert [s[0] for s in com["elements_names"]] == ["x", "y", "z"]
    assert [s[0] for s in com["units"]] == ["m", "m", "m"]
    mom = root["momentum"]["centroidal"]
    assert [s[0] for s in mom["units"]] == ["kg m/s"] * 3 + ["kg m^2/s"] * 3
    assert [s[0] for s in root["joints_state"]["torques"]["units"]] == ["N m"] * len(ICUB_JOINTS)
    contact = root["contacts"][FEET[1]]["in_contact"]
    np.testing.assert_array_equal(
        np.ravel(contact["data"]), arrays[f"contacts/{FEET[1]}/in_contact"].astype(float)
    )


def test_mat_text_cells_and_empty_text_read_back_with_mat73(tmp_path: Path) -> None:
    """char as UTF-16 code units (non-ASCII survives), MATLAB's empty char, a cell of chars."""
    from balancectl.log.export import _mat_header, _MatFile

    path = tmp_path / "t.mat"
    with h5py.File(path, "w", userblock_size=512) as f:
        mat = _MatFile(f)
        mat.char(f, "empty", "")
        mat.char(f, "word", "café ω τ_0")
        mat.cell_of_text(f, "cell", ["a", "bc", "N m"])
        mat.finish()
    with path.open("r+b") as fh:
        fh.write(_mat_header())
    assert mat73.loadmat(str(path)) == {
        "cell": [["a"], ["bc"], ["N m"]],
        "empty": "",
        "word": "café ω τ_0",
    }


def test_channel_names_are_matlab_field_names() -> None:
    assert rlv_channel("state/joint_positions") == "joints_state/positions"
    assert rlv_channel("contacts/l_sole/wrench") == "contacts/l_sole/wrench"
    assert rlv_channel("contacts/left-foot.1/cop") == "contacts/left_foot_1/cop"
    assert rlv_channel("controller/2nd") == "controller/x2nd"
    assert len(rlv_channel("controller/" + "a" * 80).split("/")[1]) == 63


def test_signals_nan_throughout_are_left_out_and_reported(icub_log: Path, tmp_path: Path) -> None:
    result = export_rlv(icub_log, tmp_path / "x.mat")
    assert result.skipped == {"controller/unused_reference": "NaN throughout"}
    with RunLog(icub_log) as log:
        assert set(result.exported) == set(log.signals()) - {"controller/unused_reference"}


@pytest.mark.slow
def test_the_visualizer_finds_the_icub_model_from_the_yarp_robot_name(rlv_file: Path) -> None:
    """robot-log-visualizer's MeshcatProvider looks ``yarp_robot_name`` up in GAZEBO_MODEL_PATH
    (icub-models' share/iCub/robots, and share/ for the package://iCub meshes) and loads the model
    reduced to the exported joints. In a child process: its meshcat server (127.0.0.1) ends with
    it."""
    script = textwrap.dedent(
        """
        import json, os, sys
        from pathlib import Path
        import icub_models
        share = Path(icub_models.get_model_file("iCubGazeboV2_5")).parents[3]
        os.environ["GAZEBO_MODEL_PATH"] = os.pathsep.join([str(share / "iCub" / "robots"), str(share)])
        from robot_log_visualizer.signal_provider.matfile_signal_provider import MatfileSignalProvider
        from robot_log_visualizer.robot_visualizer.meshcat_provider import MeshcatProvider
        p = MatfileSignalProvider(0.03, "robot_logger_device")
        p.open(sys.argv[1])
        m = MeshcatProvider(0.03)
        ok = m.load_model(p.joints_name, p.robot_name)
        m._meshcat_visualizer.viewer.window.server_proc.kill()
        print(json.dumps({"ok": ok, "path": m.model_path, "joints": len(m.model_joints_index),
                          "frames": m.robot_frames()}))
        """
    )
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    out = subprocess.run(
        [sys.executable, "-c", script, str(rlv_file)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["ok"] is True
    assert result["path"].endswith(os.path.join("iCubGazeboV2_5", "model.urdf"))
    assert result["joints"] == len(ICUB_JOINTS)
    assert {"root_link", "l_sole", "r_sole"} <= set(result["frames"])


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def test_csv_columns_are_the_chosen_signals_elements_with_units_and_exact_values(
    icub_log: Path, tmp_path: Path
) -> None:
    """Globs choose signals in the given order; one column per element, named with its units;
    every value parses back to the log's float64 bits."""
    time, arrays = h5_arrays(icub_log)
    out = tmp_path / "a.csv"
    result = export_csv(icub_log, out, signals=["com/*", "contacts/*/cop", "state/joint_positions"])
    chosen = [
        "com/position",
        "com/position_desired",
        *(f"contacts/{foot}/cop" for foot in FEET),
        "state/joint_positions",
    ]
    assert list(result.exported) == chosen
    header, table = read_csv(out)
    assert header[:4] == [
        "time [s]",
        "com/position/x [m]",
        "com/position/y [m]",
        "com/position/z [m]",
    ]
    assert f"contacts/{FEET[1]}/cop/y [m]" in header
    assert header[-1] == f"state/joint_positions/{ICUB_JOINTS[-1]} [rad]"
    assert len(header) == 1 + 3 + 3 + 2 * 2 + len(ICUB_JOINTS)
    expected = np.hstack([time[:, None], *(arrays[k].reshape(T, -1) for k in chosen)])
    assert table.shape == expected.shape
    assert np.array_equal(table, expected)  # exact: repr round-trips


def test_csv_default_and_all_and_unknown_signals(icub_log: Path, tmp_path: Path) -> None:
    with RunLog(icub_log) as log:
        everything = log.signals()
    default = export_csv(icub_log, tmp_path / "d.csv")
    assert set(default.exported) <= set(everything)
    assert "control/joint_torques" in default.exported
    assert f"contacts/{FEET[0]}/wrench" in default.exported
    assert "control/solve_time" not in default.exported
    assert len(DEFAULT_CSV_SIGNALS) < len(default.exported)  # the contact glob matched each foot
    assert list(export_csv(icub_log, tmp_path / "e.csv", signals=["all"]).exported) == everything
    with pytest.raises(UnknownNameError, match="unknown signal 'com/velocity'"):
        export_csv(icub_log, tmp_path / "f.csv", signals=["com/velocity"])


def test_export_errors(icub_log: Path, tmp_path: Path) -> None:
    with pytest.raises(UnknownNameError, match="unknown export format 'mat'"):
        export_log(icub_log, "mat")
    with pytest.raises(BalancectlError, match="overwrite the log"):
        export_log(icub_log, "csv", out=icub_log)
    with pytest.raises(BalancectlError, match="--signals applies to --format csv"):
        export_log(icub_log, "rlv", out=tmp_path / "x.mat", signals=["com/position"])
    empty = tmp_path / "empty.h5"
    make_writer(empty, joint_names=ICUB_JOINTS).close("error", "failed before the first row")
    with pytest.raises(LogFormatError, match="no rows"):
        export_rlv(empty, tmp_path / "empty.mat")


def test_cli_export_writes_beside_the_log_and_exits_2_on_bad_input(
    icub_log: Path, tmp_path: Path
) -> None:
    log = tmp_path / "run.h5"
    log.write_bytes(icub_log.read_bytes())
    r = CliRunner().invoke(app, ["export", str(log), "--format", "rlv"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "run.mat").is_file()
    assert "left out controller/unused_reference: NaN throughout" in r.output
    r = CliRunner().invoke(
        app, ["export", str(log), "--format", "csv", "--signals", "com/position,time_x"]
    )
    assert r.exit_code == 2 and "unknown signal 'time_x'" in r.output
    r = CliRunner().invoke(
        app, ["export", str(log), "--format", "csv", "--out", str(tmp_path / "c.csv")]
    )
    assert r.exit_code == 0 and (tmp_path / "c.csv").is_file()


def test_known_controller_signals_get_units_and_element_names(icub_log: Path) -> None:
    """A controller's own signals take their units from its declaration, which the log schema
    asks (N m for tau_0, per joint), once the registry is imported."""
    with RunLog(icub_log) as log:
        assert log.units("controller/tau_0") == "N m"
        assert log.elements("controller/tau_0") == [(j, "N m") for j in ICUB_JOINTS]
        assert log.units("controller/qp_status") == "-"
        assert log.units("controller/unused_reference") == "unspecified"


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["nava_two_feet.yaml", "ramv_stand.yaml"])
def test_every_signal_of_the_shipped_controllers_has_units(scenario: str, tmp_path: Path) -> None:
    """A few ticks of the momentum-based and the RAM/V controller: no signal in the log, the
    controller's own included, is left with unspecified units, and each vector's element units
    agree with its dataset's units."""
    from balancectl.paths import REPO_ROOT
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    loaded = load_scenario(REPO_ROOT / "scenarios" / scenario, ["duration=0.02"])
    result = run(loaded, tmp_path / "run.h5")
    with RunLog(result.path) as log:
        assert any(k.startswith("controller/") for k in log.signals())
        unspecified = [k for k in log.signals() if log.units(k) == "unspecified"]
        assert unspecified == []
        for key in log.signals():
            units = {u for _, u in log.elements(key)}
            assert units <= set(log.units(key).split("; ")) | {log.units(key)}, key
