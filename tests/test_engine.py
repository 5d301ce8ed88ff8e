"""The batch engine of compare, sweep, max-push and the demo (balancectl/experiments/engine.py):
results in order, a dead worker fails only its task, and no worker outlives its parent: ``kill -9``
of ``compare``'s process leaves no process behind, SIGTERM to it alone ends its runs as Ctrl-C does
(logs ``interrupted`` with their metrics.json, exit 143)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from balancectl.experiments.engine import LocalEngine, Task, make_engine

REPO_ROOT = Path(__file__).resolve().parents[1]
STAND = REPO_ROOT / "scenarios" / "stand.yaml"
CLI = [sys.executable, "-m", "balancectl.cli"]
LIMIT = 60  # [s] any wait of these tests: far beyond what a case takes, far below a hang


def square_or_die(x: int) -> dict:
    """A test task: x squared, or the worker exits (as in a crash) for x < 0."""
    if x < 0:
        os._exit(7)
    return {"x": x * x, "pid": os.getpid()}


def test_local_engine_keeps_order_and_a_dead_worker_fails_only_its_task():
    """Five tasks on two workers, one of which exits: the results come back in the order of the
    tasks, the dead worker's task has the error and the others ran (a new worker replaced it)."""
    done: list[int] = []
    with LocalEngine(2) as engine:
        results = engine.run(
            [Task(square_or_die, (x,), noun="point") for x in (1, 2, -1, 3, 4)],
            lambda i, r: done.append(i),
        )
    assert [r.data["x"] for r in results if r.data] == [1, 4, 9, 16]
    assert results[2].data is None
    assert "the worker running this point died (exit code 7)" in results[2].error
    assert sorted(done) == [0, 1, 2, 3, 4]
    assert all(r.data["pid"] != os.getpid() for r in results if r.data)


def test_in_process_engine_and_the_default_engine():
    """``in_process`` runs here; without a scheduler the default engine is local processes."""
    results = LocalEngine(1, in_process=True).run([Task(square_or_die, (3,))])
    assert results[0].data == {"x": 9, "pid": os.getpid()}
    assert isinstance(make_engine(2), LocalEngine)


def _children(pid: int) -> list[int]:
    """The PIDs whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for a reaper is dead)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _left(pids: list[int], within: float = 0.0) -> list[str]:
    """The command lines of the ``pids`` still alive after ``within`` seconds."""
    deadline = time.monotonic() + within
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    return [Path(f"/proc/{p}/cmdline").read_text().replace("\0", " ") for p in pids if _alive(p)]


def _compare(
    tmp_path: Path, sweep: bool = False, dask: bool = False
) -> tuple[subprocess.Popen, list[Path]]:
    """``balancectl compare stand.yaml`` of two 30 s variants (``sweep``: ``balancectl sweep`` of
    the same two points; ``dask``: on a local Dask cluster), once both runs are in their loop
    (both logs exist and have rows)."""
    command = ["sweep", STAND, "--grid"] if sweep else ["compare", STAND, "--vary"]
    scheduler = ["--scheduler", "dask"] if dask else []
    # SIGINT may be ignored by whoever started pytest (a background job), and the command keeps
    # an ignored SIGINT ignored (nohup's rule, balancectl/cli/signals.py): give the child the
    # default disposition, so that SIGINT reaches it as Ctrl-C in a terminal (test_log_crash.py)
    proc = subprocess.Popen(
        [*CLI, *command, "seed=1,2", "--workers", "2", *scheduler, "--out", tmp_path],
        cwd=REPO_ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    if sweep:
        from balancectl.experiments.sweep import plan_sweep

        plan = plan_sweep(STAND, ["seed=1,2"], [], tmp_path)
        logs = [p.log_path for p in plan.points]
    else:
        logs = [tmp_path / f"seed-{s}" / "run.h5" for s in (1, 2)]
    deadline = time.monotonic() + LIMIT
    while not all(p.is_file() and p.stat().st_size > 40_000 for p in logs):
        if time.monotonic() > deadline or proc.poll() is not None:
            proc.kill()
            pytest.fail(f"compare did not start its runs (exit {proc.poll()})")
        time.sleep(0.2)
    time.sleep(0.5)  # past the runner's interrupt flag, into the loop
    return proc, logs


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and PR_SET_PDEATHSIG")
def test_kill_9_of_compare_leaves_no_worker_behind(tmp_path):
    """``kill -9`` of compare's process: 10 s later none of its worker processes is alive, and
    each run closed its log as interrupted by SIGTERM, the parent-death signal (a closed log:
    its metrics.json is written at the close only)."""
    from balancectl.log import RunLog

    proc, logs = _compare(tmp_path)
    workers = _children(proc.pid)
    assert len(workers) >= 2
    proc.kill()
    proc.wait(LIMIT)
    time.sleep(10.0)
    assert _left(workers) == []
    for path in logs:
        with RunLog(path) as log:
            assert log.status == "interrupted" and "SIGTERM" in log.reason
        assert json.loads((path.parent / "metrics.json").read_text())["status"] == "interrupted"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
@pytest.mark.parametrize("sweep", [False, True], ids=["compare", "sweep"])
def test_sigterm_to_the_command_alone_ends_its_runs_as_ctrl_c(tmp_path, sweep):
    """SIGTERM to compare's (sweep's) PID only, not its workers: exit 143 within seconds, both
    logs closed as interrupted by SIGTERM with their metrics.json, no worker left."""
    from balancectl.log import RunLog

    proc, logs = _compare(tmp_path, sweep)
    workers = _children(proc.pid)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(LIMIT) == 143
    assert time.monotonic() - t0 < 20.0  # the 30 s runs did not finish
    assert _left(workers, within=5.0) == []
    for path in logs:
        with RunLog(path) as log:
            assert log.status == "interrupted" and "SIGTERM" in log.reason
            assert log.time[-1] < 29.0
        metrics = json.loads((path.parent / "metrics.json").read_text())
        assert metrics["status"] == "interrupted"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
@pytest.mark.parametrize(
    ("sweep", "signum"),
    [(True, signal.SIGTERM), (False, signal.SIGINT)],
    ids=["sweep-sigterm", "compare-sigint"],
)
def test_dask_signal_to_the_command_closes_its_runs_as_interrupted(tmp_path, sweep, signum):
    """``--scheduler dask``: the runs sit in Dask worker threads, which no signal reaches; SIGTERM
    (SIGINT) to the command's PID alone still closes both logs as interrupted by that signal with
    their metrics.json (not cancelled mid-run as crash logs), exit 143 (130), within seconds."""
    from balancectl.log import RunLog

    proc, logs = _compare(tmp_path, sweep, dask=True)
    t0 = time.monotonic()
    proc.send_signal(signum)
    assert proc.wait(LIMIT) == (143 if signum == signal.SIGTERM else 130)
    assert time.monotonic() - t0 < 25.0  # the 30 s runs did not finish
    cause = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
    for path in logs:
        with RunLog(path) as log:
            assert log.status == "interrupted" and cause in log.reason, (log.status, log.reason)
            assert log.time[-1] < 29.0
        metrics = json.loads((path.parent / "metrics.json").read_text())
        assert metrics["status"] == "interrupted"


def test_a_run_in_another_thread_is_stopped_through_the_stops_register(tmp_path):
    """What a Dask worker does, without Dask: a run in a thread that is not the main one (no
    signal reaches it) registers its stop; ``stops.stop_runs(SIGTERM)`` ends it at its next step,
    its log closed as interrupted by SIGTERM with metrics.json; afterwards nothing is left
    registered, and a stop with nothing registered stops nothing."""
    import threading

    from balancectl import stops
    from balancectl.log import RunLog
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    loaded = load_scenario(STAND, ["duration=30"])
    out = tmp_path / "run.h5"
    results: list = []
    thread = threading.Thread(target=lambda: results.append(run(loaded, out)))
    thread.start()
    deadline = time.monotonic() + LIMIT
    while not (out.is_file() and out.stat().st_size > 40_000):
        assert time.monotonic() < deadline and thread.is_alive(), "the run did not start"
        time.sleep(0.1)
    assert stops.stop_runs(signal.SIGTERM, [thread.ident]) == 1
    thread.join(LIMIT)
    assert not thread.is_alive() and results[0].status == "interrupted"
    with RunLog(out) as log:
        assert log.status == "interrupted" and "SIGTERM" in log.reason
        assert len(log) >= 1 and log.time[-1] < 29.0
    assert json.loads((tmp_path / "metrics.json").read_text())["status"] == "interrupted"
    assert stops.stop_runs(signal.SIGTERM) == 0
