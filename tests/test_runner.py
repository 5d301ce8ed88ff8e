"""The runner end to end on the posture baseline (issue 3 acceptance): real PyBullet runs, real logs."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from balancectl.log import RunLog, dataset_digest
from balancectl.runner import LogExistsError, run
from balancectl.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
MASS = 33.0617  # [kg]


@pytest.fixture(scope="module")
def stand_log(tmp_path_factory) -> RunLog:
    """The full 30 s of scenarios/stand.yaml."""
    out = tmp_path_factory.mktemp("stand")
    result = run(load_scenario(SCENARIOS / "stand.yaml"), out)
    assert result.status == "completed", result.reason
    return RunLog(result.path)


def test_posture_baseline_stands_30_s(stand_log):
    """iCub on two feet with the default posture_pd gains stands for 30 s: no fall, both feet in
    contact at every logged tick, joint error below 0.01 rad at the end."""
    assert stand_log.status == "completed"
    assert stand_log.time[-1] == pytest.approx(30.0)
    for side in ("left", "right"):
        assert stand_log[f"contacts/{side}/in_contact"].all()
    assert stand_log.metrics["joint_error_norm_end"] < 0.01
    assert stand_log["state/base_position"][:, 2].min() > 0.5


def test_quiet_standing_wrenches_carry_the_weight_and_cop_is_in_the_feet(stand_log):
    """Logged contact wrenches sum to m g within 1% (after 1 s), and each CoP lies in its foot."""
    t = stand_log.time
    late = t > 1.0
    fz = stand_log["contacts/left/wrench"][late, 2] + stand_log["contacts/right/wrench"][late, 2]
    assert np.abs(fz / (MASS * 9.81) - 1.0).max() < 0.01
    fxy = stand_log["contacts/left/wrench"][late, :2] + stand_log["contacts/right/wrench"][late, :2]
    assert np.abs(fxy).max() < 0.01 * MASS * 9.81
    for side in ("left", "right"):
        cop = stand_log[f"contacts/{side}/cop"][late]
        assert np.all(np.abs(cop[:, 0]) < 0.08) and np.all(np.abs(cop[:, 1]) < 0.036)
    assert stand_log.metrics["cop_margin_min"] > 0.0


def test_log_has_the_design_layout(stand_log):
    """The datasets and attributes of DESIGN.md are there, with the exact URDF and resolved YAML."""
    n = 23
    T = len(stand_log.time)
    shapes = {
        "state/base_position": (T, 3),
        "state/base_orientation": (T, 4),
        "state/joint_positions": (T, n),
        "state/base_linear_velocity": (T, 3),
        "state/base_angular_velocity": (T, 3),
        "state/joint_velocities": (T, n),
        "com/position": (T, 3),
        "com/position_desired": (T, 3),
        "momentum/centroidal": (T, 6),
        "momentum/desired": (T, 6),
        "control/joint_torques": (T, n),
        "control/solve_time": (T,),
        "contacts/left/wrench": (T, 6),
        "contacts/left/cop": (T, 2),
        "contacts/left/in_contact": (T,),
        "contacts/left/sole_pose": (T, 7),
        "contacts/right/wrench_desired": (T, 6),
    }
    for key, shape in shapes.items():
        assert stand_log[key].shape == shape, key
    for attr in (
        "format",
        "format_version",
        "created_utc",
        "balancectl_version",
        "robot",
        "controller",
        "scenario_name",
        "dt_sim",
        "dt_control",
        "seed",
        "pinocchio_version",
        "pybullet_version",
    ):
        assert attr in stand_log.attrs, attr
    assert stand_log.attrs["robot"] == "icub" and stand_log.attrs["controller"] == "posture_pd"
    assert "<robot" in stand_log.urdf and "package://" not in stand_log.urdf
    assert "name: stand" in stand_log.resolved_yaml
    assert stand_log.joint_names[0] == "torso_pitch"


def test_push_changes_base_velocity_by_impulse_over_mass(tmp_path):
    """A 40 N, 0.1 s forward torso push: right after it, the base velocity along x has grown by
    the impulse / mass (4 N s / 33.06 kg) within 15%."""
    result = run(load_scenario(SCENARIOS / "push_forward.yaml", ["duration=1.5"]), tmp_path)
    log = RunLog(result.path)
    t, v = log.time, log["state/base_linear_velocity"][:, 0]
    dv = v[np.searchsorted(t, 1.1)] - v[np.searchsorted(t, 1.0)]
    assert dv == pytest.approx(4.0 / MASS, rel=0.15)
    assert log.pushes[0]["link"] == "torso"


def test_rerun_is_bit_identical(tmp_path):
    """Same scenario and seed twice: every dataset but wall-clock timings hashes the same."""
    loaded = load_scenario(SCENARIOS / "push_forward.yaml", ["duration=1.2"])
    a = run(loaded, tmp_path / "a")
    b = run(loaded, tmp_path / "b")
    da, db = dataset_digest(a.path), dataset_digest(b.path)
    assert da == db
    assert "state/joint_positions" in da


def test_absurd_gains_end_diverged_with_a_valid_log(tmp_path):
    """posture_pd with kp = 1e9 blows up: status diverged, and the log opens with its rows."""
    result = run(
        load_scenario(SCENARIOS / "stand.yaml", ["duration=2", "controller.gains.kp=1e9"]), tmp_path
    )
    assert result.status == "diverged", (result.status, result.reason)
    log = RunLog(result.path)
    assert log.status == "diverged" and len(log.time) >= 1
    assert log.metrics["status"] == "diverged"


def test_never_overwrites_without_force(tmp_path):
    """A second run into the same folder is refused unless force=True."""
    loaded = load_scenario(SCENARIOS / "stand.yaml", ["duration=0.05"])
    run(loaded, tmp_path)
    with pytest.raises(LogExistsError, match="pass --force"):
        run(loaded, tmp_path)
    assert run(loaded, tmp_path, force=True).status == "completed"


def test_foot_roll_start_rests_on_the_toe_edges(tmp_path):
    """foot_roll_toes.yaml starts with both soles pitched 3 deg, heels up, toe edges on the ground."""
    from balancectl.model.robot import load_robot
    from balancectl.sim.initial import initial_state

    robot = load_robot("icub")
    s = initial_state(robot, load_scenario(SCENARIOS / "foot_roll_toes.yaml").scenario)
    for side in ("left", "right"):
        T = robot.model.frame_pose(s, robot.config.feet[side].sole_frame)
        toe = T.translation + T.rotation @ np.array([0.08, 0.0, 0.0])
        heel = T.translation + T.rotation @ np.array([-0.08, 0.0, 0.0])
        assert abs(toe[2]) < 1e-4
        assert heel[2] == pytest.approx(0.16 * np.sin(np.radians(3.0)), abs=1e-4)
    assert run(
        load_scenario(SCENARIOS / "foot_roll_toes.yaml", ["duration=0.5"]), tmp_path
    ).status in ("completed", "fell")


def _start_run(tmp_path: Path, extra: list[str]) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "balancectl.cli",
        "run",
        str(SCENARIOS / "stand.yaml"),
        "--out",
        str(out),
        "--set",
        "duration=60",
        *extra,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "run.h5"
    deadline = time.time() + 60
    while time.time() < deadline:  # wait until rows have been flushed
        if log.exists():
            try:
                with RunLog(log) as lg:
                    if len(lg.time) > 300:
                        return proc, log
            except Exception:
                pass
        time.sleep(0.3)
    proc.kill()
    raise AssertionError("the run never flushed rows")


def test_kill_9_leaves_a_readable_interrupted_log(tmp_path):
    """SIGKILL mid-run: h5py opens the log, every flushed block is there, status 'interrupted'."""
    proc, log = _start_run(tmp_path, [])
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    with RunLog(log) as lg:
        assert lg.status == "interrupted"
        assert len(lg.time) > 300 and np.all(np.diff(lg.time) > 0)
        assert lg["state/joint_positions"].shape == (len(lg.time), 23)


def test_ctrl_c_leaves_a_complete_log_and_exits_130(tmp_path):
    """SIGINT mid-run: exit status 130, log status 'interrupted' with the Ctrl-C reason, metrics written."""
    proc, log = _start_run(tmp_path, [])
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    with RunLog(log) as lg:
        assert lg.status == "interrupted"
        assert "Ctrl-C" in lg.reason
        assert "joint_error_norm_end" in lg.metrics


def test_metrics_report_joint_limit_contact(stand_log):
    """/metrics says how often a joint sat on its URDF limit (never, while standing at home)."""
    assert stand_log.metrics["joint_limit_fraction"] == 0.0
    assert stand_log.metrics["joints_at_limit"] == ""
