"""The second fault pass on the commands (issue 20, items 4-8): signals at every moment, a full
disk or an unwritable folder under ``export``/``plot``/``compare``/``sweep``, what ``validate``
must refuse for ``run``, non-regular scenario files, names that would leave the results folder.

Each case ends in bounded time: every subprocess runs with a timeout (``LIMIT``, or a tighter
one where the issue states a bound), in-process tests under test_faults' ``watchdog``. The full
disks and read-only folders are real tmpfs mounts (root only; skipped elsewhere).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from balancectl.errors import BalancectlError, OutputLocationError
from balancectl.log import RunLog
from balancectl.outputs import MIN_FREE_BYTES, atomic_output, check_writable
from balancectl.paths import REPO_ROOT
from balancectl.scenario import InvalidScenarioError, load_scenario
from tests.test_faults import (  # noqa: F401  (watchdog: the time limit of in-process tests)
    CLI,
    LIMIT,
    STAND,
    assert_one_clear_line,
    cli,
    read_only_folder,
    tmpfs,
    watchdog,
)

PUSH = REPO_ROOT / "scenarios" / "push_forward.yaml"


@pytest.fixture(scope="module")
def log_2s(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 2 s run of stand.yaml: its csv and rlv exports are about 650 kB each."""
    out = tmp_path_factory.mktemp("log") / "run"
    proc = cli("run", STAND, "--set", "duration=2", "--out", out)
    assert proc.returncode == 0, proc.stderr
    return out / "run.h5"


def leftovers(folder: Path) -> list[str]:
    """Part files and empty files below ``folder``: what an interrupted or failed write leaves."""
    if not folder.exists():
        return []
    return sorted(
        str(p)
        for p in folder.rglob("*")
        if p.is_file() and (p.name.endswith(".part") or p.stat().st_size == 0)
    )


@contextlib.contextmanager
def nearly_full(where: Path, free: int) -> Iterator[Path]:
    """A 2 MB tmpfs with about ``free`` bytes left (a filler file takes the rest)."""
    with tmpfs(where, "size=2m") as mnt:
        st = os.statvfs(mnt)
        fill = st.f_bavail * st.f_frsize - free
        if fill > 0:
            with contextlib.suppress(OSError), (mnt / "filler").open("wb") as fh:
                fh.write(b"\0" * fill)  # (to the last byte: a full disk may refuse the tail)
        yield mnt


# ------------------------------------------------------ a full disk, a read-only folder (5)
@pytest.mark.parametrize("fmt", ["csv", "rlv"])
@pytest.mark.parametrize("free", [0, 300 * 1024], ids=["full", "300k-left"])
def test_export_onto_a_full_2mb_tmpfs_exits_2_and_leaves_nothing(
    tmp_path: Path, log_2s: Path, fmt: str, free: int
) -> None:
    """Full: refused before the work (the pre-check); 300 kB left: the write itself meets
    ENOSPC (rlv: HDF5 used to meet it and segfault, exit 139). Both: exit 2, one line naming
    the file, no .part, no output."""
    with nearly_full(tmp_path / "mnt", free) as mnt:
        target = mnt / "out" / f"z.{fmt}"
        proc = cli("export", log_2s, "--format", fmt, "--out", target)
        left = leftovers(mnt)
        exists = target.exists()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("left out")]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert str(mnt) in lines[0] and "the disk is full" in lines[0], lines[0]
    assert left == [] and not exists


def test_plot_onto_a_full_disk_leaves_no_empty_figure(tmp_path: Path, log_2s: Path) -> None:
    """plot meets the full disk part way: exit 2, one line naming the figure it could not
    write; every figure left is whole (no 0-byte summary.png, no .part)."""
    with nearly_full(tmp_path / "mnt", 300 * 1024) as mnt:
        proc = cli("plot", log_2s, "--out", mnt / "plots", "--format", "png")
        left = leftovers(mnt)
        figures = sorted((mnt / "plots").glob("*")) if (mnt / "plots").exists() else []
        heads = {p.name: p.read_bytes()[:4] for p in figures}
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert_one_clear_line(proc, f"{mnt}/plots/", "the disk is full")
    assert left == []
    for name, head in heads.items():  # whole files: each starts with its format's signature
        assert head == (b"\x89PNG" if name.endswith(".png") else b"%PDF"), name


def test_export_and_plot_into_a_read_only_folder_exit_2(tmp_path: Path, log_2s: Path) -> None:
    with read_only_folder(tmp_path) as ro:
        procs = [
            cli("export", log_2s, "--format", "csv", "--out", ro / "z.csv"),
            cli("export", log_2s, "--format", "rlv", "--out", ro / "sub" / "z.mat"),
            cli("plot", log_2s, "--out", ro / "plots"),
        ]
    for proc in procs:
        assert proc.returncode == 2, proc.stderr[-2000:]
        lines = [line for line in proc.stderr.splitlines() if not line.startswith("left out")]
        assert len(lines) == 1 and f"{ro}" in lines[0] and "cannot write there" in lines[0]


def test_sweep_and_compare_find_a_full_disk_before_any_cluster_or_pool(tmp_path: Path) -> None:
    """The pre-flight check (free space below MIN_FREE_BYTES is full) ends both in one line
    before a Dask cluster (seconds to start) or a process pool exists."""
    with nearly_full(tmp_path / "mnt", 0) as mnt:
        t0 = time.monotonic()
        sweep = cli("sweep", STAND, "--set", "duration=0.01", "--grid", "seed=1,2", "--out", mnt)
        compare = cli("compare", STAND, "--vary", "seed=1,2", "--out", mnt / "cmp")
        wall = time.monotonic() - t0
        left = sorted(p.name for p in mnt.iterdir())
    for proc in (sweep, compare):
        assert proc.returncode == 2, proc.stderr[-2000:]
        assert_one_clear_line(proc, str(mnt), "the disk is full")
    assert left == ["filler"]
    assert wall < 20  # two CLI start-ups; a cluster would have started in the sweep


def test_atomic_output_removes_its_part_on_any_exception(tmp_path: Path) -> None:
    target = tmp_path / "f.txt"
    for exc in (KeyboardInterrupt(), OSError(28, "No space left on device"), ValueError("x")):
        with contextlib.suppress(BaseException):
            with atomic_output(target, "w") as fh:
                fh.write("half")
                raise exc
        assert list(tmp_path.iterdir()) == []
    with pytest.raises(OutputLocationError, match=r"f\.txt: cannot write there, the disk is full"):
        with atomic_output(target, "w"):
            raise OSError(28, "No space left on device")
    with atomic_output(target, "w") as fh:
        fh.write("whole")
    assert target.read_text() == "whole" and sorted(tmp_path.iterdir()) == [target]
    with pytest.raises(OutputLocationError, match="the disk is full"):
        check_writable(tmp_path, min_free=1 << 62)  # more than any disk has
    assert MIN_FREE_BYTES > 0


def test_compare_names_every_failed_variant_and_what_it_left(monkeypatch, tmp_path: Path) -> None:
    """Both variants met the full disk after their logs existed: the message says they left
    logs (it said "no variant produced a log") and names each with its error."""
    from balancectl.experiments import compare

    def fail_all(scenario, variants, workers, force, progress, *engine_args):
        outcomes = []
        for v in variants:
            v.log_path.parent.mkdir(parents=True, exist_ok=True)
            v.log_path.write_bytes(b"")
            outcomes.append(compare.VariantOutcome(v, "error", f"{v.log_path}: the disk is full"))
        return outcomes

    monkeypatch.setattr(compare, "run_variants", fail_all)
    with pytest.raises(BalancectlError) as info:
        compare.compare_scenario(STAND, ["seed=1,2"], out_dir=tmp_path / "c")
    text = str(info.value)
    assert text.startswith("every variant failed (2 left a log with its status): ")
    assert "seed=1: " in text and "seed=2: " in text and text.count("the disk is full") == 2


# ------------------------------------------------------------------------- signals (item 4)
def catches_sigterm(pid: int) -> bool:
    """The process has a handler for SIGTERM (its SigCgt mask in /proc/<pid>/status)."""
    with contextlib.suppress(OSError):
        for row in Path(f"/proc/{pid}/status").read_text().splitlines():
            if row.startswith("SigCgt:"):
                return bool(int(row.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


def popen_cli(args: list[object]) -> subprocess.Popen:
    """The CLI started from the checkout, stdout and stderr captured as text."""
    return subprocess.Popen(
        [*CLI, *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )


def signalled(args: list[object], sig: int, when: float | Path, out: Path | None = None):
    """Run the CLI, send ``sig`` ``when`` seconds after it catches SIGTERM (or once the file
    ``when`` has content), and
    return (returncode, stderr lines but progress and notes, leftovers below ``out``)."""
    proc = popen_cli(args)
    try:
        deadline = time.monotonic() + LIMIT
        if isinstance(when, Path):
            while not (when.exists() and when.stat().st_size):  # (written, not just created)
                assert proc.poll() is None, proc.communicate()
                assert time.monotonic() < deadline
                time.sleep(0.005)
        else:
            # from the moment balancectl catches SIGTERM (its first handlers, installed before
            # the commands are imported): before that the interpreter itself is starting
            while not catches_sigterm(proc.pid) and proc.poll() is None:
                assert time.monotonic() < deadline
                time.sleep(0.002)
            time.sleep(when)
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=LIMIT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines = [
        line
        for line in stderr.splitlines()
        if line and ": t = " not in line and not line.startswith("left out")
    ]
    return proc.returncode, lines, leftovers(out) if out is not None else []


def expected_codes(sig: int) -> tuple[int, ...]:
    # Ctrl-C: 130, or Python ends the process by SIGINT itself (CPython does so when the
    # interrupt went through a string eval; a shell reports 130 for both: cli/signals.py)
    return (143,) if sig == signal.SIGTERM else (130, -signal.SIGINT)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["TERM", "INT"])
@pytest.mark.parametrize("command", ["plot", "csv", "rlv"])
def test_a_signal_during_plot_or_export_exits_with_its_code_and_one_line(
    tmp_path: Path, log_2s: Path, command: str, sig: int
) -> None:
    """Once while the commands are imported (at once after balancectl's first handlers),
    once during the work (0.9 s later; the imports take about 0.3 s): the signal's code, its
    one line, and no .part or empty file."""
    args = {
        "plot": ["plot", log_2s, "--out", tmp_path / "o"],
        "csv": ["export", log_2s, "--format", "csv", "--out", tmp_path / "o" / "z.csv"],
        "rlv": ["export", log_2s, "--format", "rlv", "--out", tmp_path / "o" / "z.mat"],
    }[command]
    message = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted (Ctrl-C)"
    for when in (0.0, 0.9):
        code, lines, left = signalled(args, sig, when, tmp_path / "o")
        if code == 0:  # the command was done before the signal came: nothing to check
            continue
        assert code in expected_codes(sig), (when, code, lines)
        assert lines == [message], (when, lines)
        assert left == [], when


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["TERM", "INT"])
def test_a_signal_during_the_start_up_of_run(tmp_path: Path, sig: int) -> None:
    """Sent once the run has claimed its log path (its pid written into run.h5.lock: the model
    and the engine are being built next, the header written): the signal's code and one line,
    no run.h5.part, no lock file (a run that got as far as its log closes it interrupted)."""
    out = tmp_path / "out"
    code, lines, left = signalled(
        ["run", STAND, "--set", "duration=30", "--out", out], sig, out / "run.h5.lock", out
    )
    assert code in expected_codes(sig), (code, lines)
    assert len(lines) == 1 and lines[0].startswith(
        "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted (Ctrl-C)"
    ), lines
    assert left == [] and not (out / "run.h5.part").exists()
    if (out / "run.h5").exists():
        with RunLog(out / "run.h5") as log:
            assert log.status == "interrupted"


# ------------------------------------------------------- what validate must refuse (item 6)
def scenario_file(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


STAND_TEXT = STAND.read_text()
# Lines 1-6; each case below appends its block from line 7 (or sets duration / dt_sim).
BASE = """name: s
robot: icub
duration: {duration}
dt_sim: {dt_sim}
controller:
  type: posture_pd
"""


# (block appended to BASE, BASE's numbers set, "line key" expected, what the message says)
REFUSED = dict(
    zip(
        ["restitution", "stiffness", "duration", "dt_sim", "push-link", "posture", "swing"],
        [
            (
                "plant: {engine: mujoco}\ncontact: {restitution: 0.5}\n",
                {},
                "8 contact.restitution",
                "no restitution coefficient",
            ),
            (
                "plant: {engine: mujoco}\ncontact:\n  contact_stiffness: 1.0e+5\n",
                {},
                "9 contact.contact_stiffness",
                "no MuJoCo equivalent",
            ),
            (
                "",
                {"duration": "1.0e+308"},
                "3 duration",
                "physics steps; a run may have at most 1e+09",
            ),
            (
                "",
                {"dt_sim": "1.0e-308"},
                "3 duration",
                "physics steps; a run may have at most 1e+09",
            ),
            (
                "pushes:\n  - {link: torsoo, t_start: 0.1, duration: 0.1, force: [1, 0, 0]}\n",
                {},
                "8 pushes.0.link",
                "unknown link 'torsoo' (did you mean 'torso'?)",
            ),
            (
                "initial_state:\n  posture:\n    l_kneee: 5\n",
                {},
                "9 initial_state.posture.l_kneee",
                "unknown joint 'l_kneee'",
            ),
            (
                "references:\n  swing_foot: {type: lift, height: 0.02, duration: 1}\n",
                {},
                "8 references.swing_foot",
                "needs a one-foot stance",
            ),
        ],
        strict=True,
    )
)


def test_validate_refuses_what_run_would_with_file_and_line(tmp_path: Path) -> None:
    """Each case passed the schema alone and failed the run (exit 2 without file:line, an
    OverflowError exit 3, or a log with status error): validate of all the files at once names
    each file, the line of the key and what is wrong (one line each), exit 2."""
    paths = []
    for name, (block, numbers, _, _) in REFUSED.items():
        text = BASE.format(**{"duration": "1.0", "dt_sim": "0.001", **numbers}) + block
        paths.append(scenario_file(tmp_path, f"{name}.yaml", text))
    proc = cli("validate", *paths, cwd=tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    out = proc.stdout.splitlines()
    assert len(out) == len(REFUSED), out
    for row, (name, (_, _, where, needle)) in zip(out, REFUSED.items(), strict=True):
        assert row.startswith(f"{name}.yaml:{where}: ") and needle in row, row


def test_run_of_a_scenario_validate_refuses_exits_2_with_file_and_line(tmp_path: Path) -> None:
    """run never exits 3 for a bad scenario: the overflow and the unknown push link end as
    validate's line (on stderr after ``error:``), exit 2, before any log is written."""
    push = PUSH.read_text().replace("link: torso", "link: torsoo")
    (tmp_path / "stand.yaml").write_text(STAND_TEXT)
    bad_link = scenario_file(tmp_path, "p.yaml", push)
    for args in ([bad_link], [STAND, "--set", "duration=1e308"], [STAND, "--set", "dt_sim=1e-308"]):
        proc = cli("run", *args, "--out", tmp_path / "o", cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        line = assert_one_clear_line(proc, "error: ")
        assert "p.yaml:8 pushes.0.link: unknown link 'torsoo'" in line or "physics steps" in line
    assert not [p for p in (tmp_path / "o").rglob("*") if p.is_file()]  # no log, no lock


def test_the_rigid_engine_servo_is_refused_where_the_engine_has_none(tmp_path: Path) -> None:
    """The table of engine_options.py holds the engines whose plant implements its own
    position servo (Plant.apply_position_servo overridden), and validate refuses
    rigid_engine on the others with file:line."""
    from typing import get_args

    from balancectl.engine_options import POSITION_SERVO_ENGINES
    from balancectl.scenario.schema import PlantEngine
    from balancectl.sim.plant import Plant, engine_installed, plant_class

    for engine in get_args(PlantEngine):
        if not engine_installed(engine):
            continue
        own = plant_class(engine).apply_position_servo is not Plant.apply_position_servo
        assert own == (engine in POSITION_SERVO_ENGINES), engine
    ramv = (REPO_ROOT / "scenarios" / "ramv_stand.yaml").read_text()
    with pytest.raises(InvalidScenarioError, match=r"controller\.servo\.type: rigid_engine is"):
        load_scenario(
            scenario_file(tmp_path, "r.yaml", ramv),
            ["plant.engine=mujoco", "controller.servo.type=rigid_engine"],
        )


# ------------------------------------------- scenario files that are not files (item 7)
def _vm_hwm_kb(pid: int) -> int:
    """The peak resident size of process ``pid`` since its exec (/proc/<pid>/status VmHWM, kB);
    0 once it has exited."""
    with contextlib.suppress(OSError):
        for row in Path(f"/proc/{pid}/status").read_text().splitlines():
            if row.startswith("VmHWM:"):
                return int(row.split()[1])
    return 0


def run_bounded(args: list[object], limit: float) -> tuple[subprocess.CompletedProcess, int]:
    """The CLI with a time limit of ``limit`` s; also its peak memory (kB): VmHWM polled while it
    runs. Not wait4's ru_maxrss: Linux carries the forking parent's peak across fork and exec into
    it, so a child of a pytest that has grown to 1.2 GB reports 1.2 GB whatever it did."""
    proc = popen_cli(args)
    deadline = time.monotonic() + limit
    peak_kb = 0
    try:
        while True:
            peak_kb = max(peak_kb, _vm_hwm_kb(proc.pid))
            pid, status, _usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            assert time.monotonic() < deadline, f"{args} ran for more than {limit} s"
            time.sleep(0.02)
        proc.returncode = os.waitstatus_to_exitcode(status)
        stdout, stderr = proc.stdout.read(), proc.stderr.read()  # type: ignore[union-attr]
    finally:
        if proc.returncode is None:
            proc.kill()
            proc.wait()
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), peak_kb


def test_dev_zero_and_a_fifo_as_the_scenario_exit_2_at_once(tmp_path: Path) -> None:
    """/dev/zero (it read 3.8 GB in 7 s) and a FIFO with no writer (it hung), as the scenario of
    validate, run, sweep (its sweep-file probe too) and compare: one line naming the file as
    what it is, exit 2, within 5 s and 300 MB; an ``extends:`` of /dev/zero too."""
    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    ext = scenario_file(tmp_path, "e.yaml", "extends: /dev/zero\nname: e\n")
    cases = [
        (["validate", "/dev/zero"], "/dev/zero is a character device, not a regular file"),
        (["run", "/dev/zero", "--out", tmp_path / "o"], "/dev/zero is a character device"),
        (["validate", fifo], "is a FIFO (named pipe), not a regular file"),
        (["run", fifo, "--out", tmp_path / "o"], "is a FIFO (named pipe)"),
        (["validate", ext], "e.yaml:1 extends: cannot read '/dev/zero': /dev/zero is a character"),
        (["validate", tmp_path], "is a folder, not a regular file"),
        (["sweep", "/dev/zero", "--grid", "seed=1,2"], "/dev/zero is a character device"),
        (["sweep", fifo, "--grid", "seed=1,2"], "is a FIFO (named pipe)"),
        (["compare", fifo, "--vary", "seed=1,2"], "is a FIFO (named pipe)"),
    ]
    for args, needle in cases:
        proc, peak_kb = run_bounded(args, 5.0)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        text = (proc.stdout + proc.stderr).strip().splitlines()
        assert len(text) == 1 and needle in text[0], (args, text)
        assert peak_kb < 300_000, (args, peak_kb)


# ---------------------------------------------------------------- a name that escapes (8)
@pytest.mark.parametrize("name", ["../x", "../../../../tmp/x/ESC", "/tmp/abs", "a/b", ".."])
def test_a_name_that_is_not_a_plain_folder_name_is_refused(tmp_path: Path, name: str) -> None:
    text = STAND_TEXT.replace("name: stand", f"name: {name!r}".replace("'", '"'), 1)
    path = scenario_file(tmp_path, "n.yaml", text)
    with pytest.raises(InvalidScenarioError, match=r"n\.yaml:1 name: expected a plain name"):
        load_scenario(path)


def test_name_dotdot_exits_2_in_validate_and_run_and_writes_nothing(tmp_path: Path) -> None:
    """``name: ../x``: validate and run (without --out: the default path) exit 2 with file:line
    within 5 s and 300 MB; nothing appears beside or inside the results folder."""
    results = tmp_path / "results"
    results.mkdir()
    path = scenario_file(tmp_path, "n.yaml", STAND_TEXT.replace("name: stand", "name: ../x", 1))
    env = {**os.environ, "BALANCECTL_RESULTS": str(results)}
    for args in (["validate", path], ["run", path]):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(os, "environ", env)
            proc, peak_kb = run_bounded(args, 5.0)
        assert proc.returncode == 2, (proc.stdout, proc.stderr)
        text = (proc.stdout + proc.stderr).strip().splitlines()
        assert len(text) == 1 and "n.yaml:1 name: expected a plain name" in text[0], text
        assert "got '../x'" in text[0] and peak_kb < 300_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["n.yaml", "results"]
    assert list(results.iterdir()) == []


def test_the_default_log_path_refuses_a_name_that_would_leave_the_results_folder() -> None:
    from balancectl.runner import default_log_path

    with pytest.raises(BalancectlError, match="not a plain folder name"):
        default_log_path("../x")
    assert default_log_path("stand").parent.parent.name == "stand"
