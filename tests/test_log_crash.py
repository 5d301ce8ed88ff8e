"""Crash safety of the run log: a writer killed (SIGKILL) or interrupted (SIGINT) at any moment
leaves a log that opens, says ``interrupted`` and holds exactly the rows written so far.

The writer runs in a child process (``sys.executable -c``) that appends rows forever; each value
is a function of the row index, so the parent can check every value read back.
``BALANCECTL_CRASH_KILLS=N`` runs N kill moments instead of the default five.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from balancectl.errors import BalancectlError
from balancectl.log import RunLog, schema

BLOCK = 50
N_JOINTS = 23
FEET = ("l_sole", "r_sole")
# ~25 datasets of widths 1 to 23, as an iCub run logs them: name -> per-tick width (0 = scalar).
WIDTHS = {
    "state/base_position": 3,
    "state/base_orientation": 4,
    "state/base_linear_velocity": 3,
    "state/base_angular_velocity": 3,
    "state/joint_positions": N_JOINTS,
    "state/joint_velocities": N_JOINTS,
    "com/position": 3,
    "com/position_desired": 3,
    "momentum/centroidal": 6,
    "momentum/desired": 6,
    "control/joint_torques": N_JOINTS,
    "control/solve_time": 0,
    "controller/I_H": 3,
    **{
        f"contacts/{foot}/{name}": w
        for foot in FEET
        for name, w in [("wrench", 6), ("wrench_desired", 6), ("cop", 2), ("sole_pose", 7)]
    },
}
BOOLS = tuple(f"contacts/{foot}/in_contact" for foot in FEET)

# The child: a realistic writer loop that never ends by itself. argv: path, block_rows, mode.
CHILD = f"""
import sys
import numpy as np
from balancectl.log import LogWriter

WIDTHS = {WIDTHS!r}
BOOLS = {BOOLS!r}
path, block_rows, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
base = {{key: np.arange(max(w, 1)) / 1024 + k / 32 for k, (key, w) in enumerate(WIDTHS.items())}}
w = LogWriter(
    path,
    attrs=dict(robot="icub", controller="c", scenario_name="crash", dt_sim=1e-3, dt_control=1e-3,
               seed=0),
    joint_names=[f"j{{i}}" for i in range({N_JOINTS})], foot_names={list(FEET)!r},
    scenario_resolved_yaml="name: crash\\n", scenario_source_yaml="name: crash\\n", urdf="<robot/>",
    pushes=[], block_rows=block_rows, flush_seconds=3600.0,
)

def rows():
    i = 0
    while True:
        row = {{key: (base[key] + i) if WIDTHS[key] else float(base[key][0] + i) for key in WIDTHS}}
        for k, key in enumerate(BOOLS):
            row[key] = (i + k) % 3 == 0
        yield i * 1e-3, row
        i += 1

if mode == "with":
    with w:
        for t, row in rows():
            w.append(t, row)
else:
    for t, row in rows():
        w.append(t, row)
"""


def expected(key: str, T: int) -> np.ndarray:
    """What the child wrote to ``key`` in rows 0..T-1."""
    i = np.arange(T)
    if key in BOOLS:
        return (i + BOOLS.index(key)) % 3 == 0
    k = list(WIDTHS).index(key)
    base = np.arange(max(WIDTHS[key], 1)) / 1024 + k / 32
    return base[None, :] + i[:, None] if WIDTHS[key] else base[0] + i


def start_child(path: Path, mode: str) -> subprocess.Popen[bytes]:
    # SIGINT may be ignored by whoever started pytest (a background job); give the child the
    # default disposition, so that Python turns SIGINT into KeyboardInterrupt as in a terminal.
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(BLOCK), mode],
        stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def wait_for_rows(path: Path, child: subprocess.Popen[bytes], min_rows: int) -> None:
    """Poll the log (read-only, SWMR) until it holds ``min_rows`` rows."""
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline:
        if child.poll() is not None:
            raise AssertionError(f"the writer died: {child.stderr.read().decode()}")  # type: ignore[union-attr]
        if path.exists():
            if min_rows == 0:
                return
            try:
                with RunLog(path) as log:
                    if len(log) >= min_rows:
                        return
            except BalancectlError:
                pass  # the file is being replaced; try again
        time.sleep(0.005)
    raise AssertionError(f"{path} never held {min_rows} rows")


def check_log(path: Path, reason: str, *, whole_blocks: bool) -> int:
    """The log opens, says interrupted, and every row it holds is exactly what was written."""
    with RunLog(path) as log:
        assert log.status == "interrupted"
        assert log.reason == reason
        T = len(log)
        assert log.time.shape == (T,)
        assert np.all(np.diff(log.time) > 0)
        np.testing.assert_array_equal(log.time, np.arange(T) * 1e-3)
        if T:
            assert log.t_end == log.time[-1]
        if whole_blocks:
            assert T % BLOCK == 0, T
        # Killed before the first append created the series, the log has none (and no rows).
        assert log.signals() in ([], sorted([*WIDTHS, *BOOLS]))
        assert T == 0 or log.signals()
        for key in log.signals():
            values = log[key]
            assert values.shape[0] == T, key
            np.testing.assert_array_equal(values, expected(key, T), err_msg=key)
    return T


def kill_delays() -> list[float]:
    n = int(os.environ.get("BALANCECTL_CRASH_KILLS", "5"))
    if n == 5:
        return [0.0, 0.011, 0.043, 0.12, 0.31]
    return [(0.0137 * k) % 0.5 for k in range(n)]


@pytest.mark.parametrize("delay", kill_delays())
def test_sigkill_leaves_a_readable_interrupted_log(tmp_path: Path, delay: float) -> None:
    """kill -9 at some moment after the first block: the log holds >= 1 whole block, every
    series as long as /time, with the values written, and /status says interrupted."""
    path = tmp_path / "run.h5"
    child = start_child(path, "plain")
    try:
        wait_for_rows(path, child, BLOCK)
        time.sleep(delay)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    T = check_log(path, schema.REASON_NO_FINAL_STATUS, whole_blocks=True)
    assert T >= BLOCK


def test_sigkill_before_the_first_block_leaves_a_readable_log(tmp_path: Path) -> None:
    """kill -9 as soon as the file exists (while the datasets are being created): it still
    opens as an interrupted log, with whole blocks only (maybe none)."""
    path = tmp_path / "run.h5"
    child = start_child(path, "plain")
    try:
        wait_for_rows(path, child, 0)
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    check_log(path, schema.REASON_NO_FINAL_STATUS, whole_blocks=True)


def test_sigint_closes_the_log_as_interrupted_by_the_user(tmp_path: Path) -> None:
    """Ctrl-C (SIGINT -> KeyboardInterrupt) in a ``with LogWriter`` loop writes the rows still
    buffered and /status interrupted with the Ctrl-C reason; the file is closed cleanly."""
    path = tmp_path / "run.h5"
    child = start_child(path, "with")
    try:
        wait_for_rows(path, child, 2 * BLOCK)
        time.sleep(0.017)
        # CPython drops a KeyboardInterrupt raised inside a weakref callback or a finalizer
        # ("Exception ignored in ..."; h5py keeps its objects in a WeakValueDictionary): about
        # 1 Ctrl-C in 30 is lost that way here. Like a user, press again if one was lost.
        for _ in range(5):
            child.send_signal(signal.SIGINT)
            try:
                _, stderr = child.communicate(timeout=1.0)
                break
            except subprocess.TimeoutExpired:
                continue
        else:
            raise AssertionError("the writer ignored five SIGINTs")
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert b"KeyboardInterrupt" in stderr
    T = check_log(path, schema.REASON_CTRL_C, whole_blocks=False)
    assert T >= 2 * BLOCK
    with h5py.File(path, "r") as f:  # no SWMR flag left: closed cleanly
        assert f["status"].attrs["t_end"] == (T - 1) * 1e-3
