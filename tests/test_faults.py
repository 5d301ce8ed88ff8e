"""Faults that once hung, crashed or silently lost a run (issue 15), and crash logs that open
anywhere (issue 16, item 5). Each case must end in bounded time with one line naming the file,
a documented exit code and no traceback.

Every test has a time limit: subprocesses run with ``timeout=``, in-process tests under the
``watchdog`` fixture (SIGALRM), so that a hang fails the test instead of stalling CI. The full
disk and the read-only folder are real (a small tmpfs, mounted when the tests run as root); the
HDF5-layer write failures are injected in-process as well, so that those paths are tested on any
machine.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np
import pytest

from balancectl.errors import (
    BalancectlError,
    LogFormatError,
    LogWriteError,
    OutputBusyError,
    OutputLocationError,
)
from balancectl.log import RunLog, schema
from balancectl.log import blocks as blocks_module
from balancectl.log import space as space_module
from balancectl.log import writer as writer_module
from balancectl.log.checksum import seal_attrs
from balancectl.log.claim import OutputClaim, lock_path, writer_alive
from balancectl.log.reader import repair_log
from balancectl.log.superblock import (
    SuperblockError,
    check_complete,
    lookup3,
    read_superblock,
)
from balancectl.paths import REPO_ROOT
from balancectl.scenario import InvalidScenarioError, load_scenario
from balancectl.scenario import loader as loader_module
from tests.test_log_crash import BLOCK, CHILD, check_log
from tests.test_log_writer import make_writer, standard_row, write_rows

STAND = REPO_ROOT / "scenarios" / "stand.yaml"
CLI = [sys.executable, "-m", "balancectl.cli"]
LIMIT = 60  # [s] of one subprocess: far beyond what any case takes, far below a hang


@pytest.fixture(autouse=True)
def watchdog() -> Iterator[None]:
    """Fail an in-process test that runs for more than LIMIT seconds (SIGALRM)."""

    def expire(signum: int, frame: object) -> None:
        raise TimeoutError(f"the test ran for more than {LIMIT} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(LIMIT)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def cli(*args: object, cwd: Path | None = None, **kwargs: object) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*CLI, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=LIMIT,
        cwd=cwd or REPO_ROOT,
        **kwargs,  # type: ignore[arg-type]
    )


def error_lines(stderr: str) -> list[str]:
    """The lines of stderr but the run's progress lines."""
    return [line for line in stderr.splitlines() if line and ": t = " not in line]


def assert_one_clear_line(proc: subprocess.CompletedProcess, *needles: str) -> str:
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@contextlib.contextmanager
def tmpfs(where: Path, options: str) -> Iterator[Path]:
    """A tmpfs mounted at ``where`` (root only); skips the test when mounting is impossible."""
    where.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True, timeout=30)


def killed_log(path: Path) -> Path:
    """A log whose writer was killed after two blocks (the crash test's child)."""
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(BLOCK), "plain"],
        stderr=subprocess.DEVNULL,
        cwd=REPO_ROOT,
    )
    try:
        deadline = time.monotonic() + LIMIT
        while time.monotonic() < deadline:
            with contextlib.suppress(BalancectlError):
                with RunLog(path) as log:  # live: the child holds the claim, no repair
                    if len(log) >= 2 * BLOCK:
                        break
            time.sleep(0.01)
    finally:
        child.kill()
        child.wait(timeout=LIMIT)
    return path


# ------------------------------------------------------------------ truncated logs (finding 1)
def test_lookup3_is_the_checksum_hdf5_writes(tmp_path: Path) -> None:
    """The superblock checksum HDF5 wrote equals our lookup3 of the bytes before it, and
    lookup3 matches Bob Jenkins' published test value hashlittle("", 0) = 0xdeadbeef."""
    assert lookup3(b"") == 0xDEADBEEF
    assert lookup3(b"Four score and seven years ago") == 0x17770551  # lookup3.c driver5
    path = tmp_path / "run.h5"
    write_rows(path, 10)
    raw = path.read_bytes()[:48]
    assert read_superblock(path).version == 3  # parsing verifies the checksum, too
    assert int.from_bytes(raw[44:48], "little") == lookup3(raw[:44])


@pytest.mark.parametrize("libver", ["earliest", "latest"])
def test_end_of_file_address_after_a_user_block(tmp_path: Path, libver: str) -> None:
    """Superblock versions 0 and 3, behind a 512-byte user block: the end-of-file address is
    the file size that HDF5 wrote, and a copy one byte short is refused."""
    path = tmp_path / "x.h5"
    with h5py.File(path, "w", libver=libver, userblock_size=512) as f:
        f["x"] = np.arange(1000.0)
    sb = check_complete(path)
    assert (sb.offset, sb.end) == (512, path.stat().st_size)
    assert sb.version == (0 if libver == "earliest" else 3)
    with open(path, "r+b") as fh:
        fh.truncate(sb.end - 1)
    with pytest.raises(SuperblockError, match="truncated"):
        check_complete(path)


@pytest.mark.parametrize("fraction", [0.01, 0.05, 0.5, 0.99])
def test_a_truncated_log_is_refused_at_once_naming_the_file(
    tmp_path: Path, fraction: float
) -> None:
    """A finished log cut to 1-99 %: RunLog raises a LogFormatError that names the file (cut
    to 1-5 %, opening it waited for good; cut further, a RuntimeError without the name)."""
    path = tmp_path / "run.h5"
    write_rows(path, 1200, block_rows=100)
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(int(size * fraction))
    with pytest.raises(LogFormatError, match=rf"{path}: truncated: the file has \d+ bytes"):
        RunLog(path)


def test_plot_of_a_truncated_log_exits_2_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "copy.h5"
    write_rows(path, 1200, block_rows=100)
    os.truncate(path, path.stat().st_size // 100)
    proc = cli("plot", path, "--out", tmp_path / "plots")
    assert proc.returncode == 2
    assert_one_clear_line(proc, str(path), "truncated")


def test_a_damaged_log_and_a_folder_are_errors_naming_them(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    write_rows(path, 300, block_rows=100)
    with pytest.raises(BalancectlError, match=f"{tmp_path}: is a folder"):
        RunLog(tmp_path)
    with open(path, "r+b") as fh:  # zero the 4 kB after the superblock (the root's metadata)
        fh.seek(48)
        fh.write(bytes(4096))
    with pytest.raises(LogFormatError, match=f"{path}: "):
        with RunLog(path) as log:
            for key in log.signals():
                log[key]


# ----------------------------------------------------------- crash logs that open anywhere
def test_a_killed_log_opens_with_plain_h5py_after_any_balancectl_command(tmp_path: Path) -> None:
    """kill -9: plain h5py refuses the log; RunLog repairs it (no writer alive), after which
    plain h5py reads every committed row, status interrupted, and HDF5's flags are clear."""
    path = killed_log(tmp_path / "run.h5")
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(path, "r")
    assert read_superblock(path).open_for_write
    T = check_log(path, schema.REASON_NO_FINAL_STATUS, whole_blocks=True)  # via RunLog
    assert T >= 2 * BLOCK
    assert not read_superblock(path).open_for_write
    with h5py.File(path, "r") as f:
        assert f["time"].shape == (T,)
        assert all(f[k].shape[0] == T for k in ("state/joint_positions", "controller/I_H"))
        assert f["status"].attrs["status"] == "interrupted"
        assert "repaired" in f["status"].attrs
        np.testing.assert_array_equal(f["time"][()], np.arange(T) * 1e-3)
    assert not lock_path(path).exists()


def test_log_repair_command(tmp_path: Path) -> None:
    path = killed_log(tmp_path / "run.h5")
    proc = cli("log", "repair", path, tmp_path / "missing.h5")
    assert proc.returncode == 2  # one of the two is missing
    assert proc.stdout.startswith(f"{path}: repaired; ") and "status interrupted" in proc.stdout
    assert_one_clear_line(proc, str(tmp_path / "missing.h5"), "no such file")
    with h5py.File(path, "r") as f:
        assert f["status"].attrs["status"] == "interrupted"
    assert repair_log(path) == {
        "repaired": False,
        "rows": len(RunLog(path)),
        "status": "interrupted",
    }


def test_a_log_being_written_is_read_live_not_repaired(tmp_path: Path) -> None:
    path = tmp_path / "run.h5"
    w = make_writer(path, block_rows=10)
    for i in range(25):
        w.append(i * 1e-3, standard_row(i))
    assert writer_alive(path)
    with RunLog(path) as log:
        assert len(log) == 20
    assert read_superblock(path).open_for_write  # untouched
    with pytest.raises(OutputBusyError, match=f"{path} is being written by another run"):
        repair_log(path)
    w.close("completed")
    assert not writer_alive(path) and not lock_path(path).exists()
    with RunLog(path) as log:
        assert (log.status, len(log)) == ("completed", 25)


# ----------------------------------------------------------------- full disk (finding 2)
def test_a_failed_hdf5_write_keeps_the_flushed_blocks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A write that fails inside HDF5 (injected: ENOSPC from the third block's dataset write):
    append raises one LogWriteError naming the file; close neither raises again nor writes
    through the handle; the log holds exactly the two blocks flushed before."""
    real = blocks_module.write_block
    calls = {"n": 0}

    def fail_third_block(ds: h5py.Dataset, start: int, block: np.ndarray) -> None:
        if start >= 20:
            calls["n"] += 1
            raise OSError(errno.ENOSPC, "Can't write data (file write failed, errno = 28)")
        real(ds, start, block)

    monkeypatch.setattr(blocks_module, "write_block", fail_third_block)
    path = tmp_path / "run.h5"
    w = make_writer(path, block_rows=10)
    with pytest.raises(LogWriteError) as info:
        for i in range(40):
            w.append(i * 1e-3, standard_row(i))
    message = str(info.value)
    assert message.startswith(f"{path}: writing the block ending at t = 0.029 s failed")
    assert "No space left on device" in message and "rows up to t = 0.019 s" in message
    assert "\n" not in message
    with pytest.raises(LogWriteError):
        w.append(1.0, standard_row(100))
    w.close("error", message)  # no second exception
    with RunLog(path) as log:
        assert (log.status, len(log)) == ("interrupted", 20)
        np.testing.assert_array_equal(log["state/joint_positions"][:, 0], np.arange(20.0))


@pytest.mark.parametrize("room_at_close", [True, False])
def test_a_full_disk_stops_the_writer_before_hdf5_writes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, room_at_close: bool
) -> None:
    """The space reservation of a block fails (injected: fallocate says ENOSPC): nothing is
    written by HDF5; close writes /status error with the reason and /metrics when the final
    /status can have its room, and else leaves the committed rows as after kill -9."""
    real = space_module.fallocate_keep_size
    full = {"on": False}

    def fallocate(fd: int, offset: int, length: int) -> None:
        if full["on"]:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, offset, length)

    monkeypatch.setattr(space_module, "fallocate_keep_size", fallocate)
    path = tmp_path / "run.h5"
    w = make_writer(path, block_rows=10)
    for i in range(20):
        w.append(i * 1e-3, standard_row(i))
    full["on"] = True
    with pytest.raises(LogWriteError, match=rf"^{path}: the disk is full \(\d+ bytes free"):
        for i in range(20, 40):
            w.append(i * 1e-3, standard_row(i))
    w.set_metrics({"fell": False})
    full["on"] = not room_at_close
    if room_at_close:
        w.close("error", "disk")
    else:
        with pytest.raises(LogWriteError, match="writing|the final /status needs"):
            w.close("error", "disk")
    with RunLog(path) as log:
        assert len(log) == 20
        np.testing.assert_array_equal(log["state/joint_positions"][:, 0], np.arange(20.0))
        if room_at_close:
            assert (log.status, log.metrics) == ("error", {"fell": False})
            assert "the disk is full" in log.reason and "rows up to t = 0.019 s" in log.reason
        else:
            assert log.status == "interrupted"


def test_a_header_that_cannot_be_written_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = os.write

    def no_space(fd: int, data: bytes) -> int:
        if os.readlink(f"/proc/self/fd/{fd}").endswith(".part"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr(writer_module.os, "write", no_space)
    path = tmp_path / "run.h5"
    with pytest.raises(LogWriteError, match=f"{path}: writing the log's header failed"):
        make_writer(path)
    assert list(tmp_path.iterdir()) == []  # no .part, no lock left


def run_on_tmpfs(
    tmp_path: Path, size: str, script: str
) -> tuple[subprocess.CompletedProcess, Path]:
    # The log's provenance keeps the checkout's diff (up to 1 MiB): a developer's uncommitted
    # changes would fill these small disks before the first block. Not stored here.
    script = "import balancectl.log.schema as s\ns.GIT_DIFF_MAX_BYTES = 0\n" + script
    with tmpfs(tmp_path / "mnt", f"size={size}") as mnt:
        proc = subprocess.run(
            [sys.executable, "-c", script, str(STAND), str(mnt / "out")],
            capture_output=True,
            text=True,
            timeout=LIMIT,
            cwd=REPO_ROOT,
        )
        copy = tmp_path / "copy.h5"
        if (mnt / "out" / "run.h5").exists():
            shutil.copy(mnt / "out" / "run.h5", copy)
        left = sorted(p.name for p in (mnt / "out").iterdir()) if (mnt / "out").exists() else []
    assert proc.returncode != -signal.SIGSEGV, proc.stderr[-2000:]
    assert set(left) <= {"run.h5", "metrics.json"}, left  # no .part, no lock
    return proc, copy


RUN_CLI = """
import sys
from balancectl.cli import main
sys.argv = ["balancectl", "run", sys.argv[1], "--set", "duration=6", "--out", sys.argv[2]]
main()
"""
# HDF5 meets the full disk itself: the writer's space reservation switched off (a negative
# length: fallocate refuses it, and the fallback free-space check always passes).
RUN_CLI_NO_CHECK = "import balancectl.log.space as s; s.SPACE_MARGIN = -(10**15)\n" + RUN_CLI


def test_full_disk_run_stops_with_status_error(tmp_path: Path) -> None:
    """A real full disk (tmpfs of 1.5 MB): exit 2, one line naming the log, and a log with
    every block flushed before, /status error with the reason, /metrics written."""
    proc, copy = run_on_tmpfs(tmp_path, "1500k", RUN_CLI)
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = assert_one_clear_line(proc, "out/run.h5: the disk is full", "free some space")
    with RunLog(copy) as log:
        assert log.status == "error" and "the disk is full" in log.reason
        assert log.metrics["status"] == "error"
        # The rows the message promises are those in the log (the blocks flushed before).
        if len(log):
            assert f"keeps its rows up to t = {log.t_end:.3f} s" in line
            np.testing.assert_allclose(np.diff(log.time), 1 / 200)  # no row lost in between
        else:
            assert "keeps no rows" in line


@pytest.mark.parametrize("size", ["8k", "250k"])
def test_full_disk_inside_hdf5_ends_cleanly(tmp_path: Path, size: str) -> None:
    """HDF5 itself meets ENOSPC (the writer's reservation switched off; 8 kB: in the header,
    250 kB: in a block): exit 2 with one line, no segfault (HDF5 2.0 crashed), and the log,
    if any, opens at once (repaired once copied where there is space) as status interrupted,
    its rows whole and in order. (HDF5 may have indexed a chunk it could not write: the rows
    of that chunk are then lost, README.)"""
    proc, copy = run_on_tmpfs(tmp_path, size, RUN_CLI_NO_CHECK)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert_one_clear_line(proc, "out/run.h5: writing the ", "No space left on device")
    if size == "8k":
        assert not copy.exists()
        return
    with RunLog(copy) as log:
        assert log.status == "interrupted"
        np.testing.assert_allclose(log.time, np.arange(len(log)) / 200, atol=1e-9)
        q = log["state/joint_positions"]
        assert q.shape == (len(log), len(log.joint_names)) and np.isfinite(q).all()
    with h5py.File(copy, "r") as f:
        assert f["time"].shape == (len(log),)


# ------------------------------------------------------ two runs on one folder (finding 3)
def test_a_claim_is_exclusive_and_a_stale_lock_is_taken_over(tmp_path: Path) -> None:
    log = tmp_path / "run.h5"
    lock_path(log).write_text("pid 1 on a host that crashed\n")  # stale: nobody holds it
    with OutputClaim(log) as claim:
        assert claim.held and writer_alive(log)
        assert f"pid {os.getpid()}" in lock_path(log).read_text()
        with pytest.raises(OutputBusyError, match=rf"\(pid {os.getpid()} on "):
            OutputClaim(log).acquire()
    assert not lock_path(log).exists() and not writer_alive(log)


def test_a_second_run_on_the_same_out_refuses_with_exit_2(tmp_path: Path) -> None:
    """While a run holds the claim of out/run.h5 (here this process, by the same OutputClaim a
    run takes), ``balancectl run --out out --force`` refuses in one line; once it is released,
    the stale lock file left behind does not stop the next run."""
    out = tmp_path / "out"
    with OutputClaim(out / "run.h5"):
        proc = cli("run", STAND, "--set", "duration=0.01", "--out", out, "--force")
        assert proc.returncode == 2
        assert_one_clear_line(
            proc, f"{out / 'run.h5'} is being written by another run (pid {os.getpid()} on "
        )
        assert not (out / "run.h5").exists()


# --------------------------------------------------------- scenario limits (finding 4)
def alias_bomb(levels: int, under: str) -> str:
    lines = ["name: bomb", "controller: {type: posture_pd}", "duration: 1.0", 'a0: &a0 ["x"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels + 1)]
    return "\n".join([*lines, f"{under}: *a{levels}", ""])


@pytest.mark.parametrize("under", ["pushes", "description"])
def test_an_alias_bomb_is_refused_without_expanding_it(tmp_path: Path, under: str) -> None:
    """9 levels of 9 aliases (once 7 GB and killed after 120 s): refused with its node count."""
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb(9, under))
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(path)
    # ["x"] has 2 nodes, a_i = [*a_(i-1) x 9] has s_i = 1 + 9 s_(i-1); the document: the root
    # mapping, name, controller {type: posture_pd}, duration, 10 keys a_i with their lists, and
    # the key ``under`` with a_9 again.
    s = [2]
    for _ in range(9):
        s.append(1 + 9 * s[-1])
    count = 1 + 2 + 4 + 2 + 10 + sum(s) + 1 + s[9]
    assert str(info.value) == (
        f"{loader_module.display_path(path)}: {count} YAML nodes once its aliases are expanded; the limit is 50000"
        " (an alias bomb, or a file far larger than a scenario)"
    )


def test_expanded_size_counts_aliases_from_the_definition() -> None:
    """``expanded_size`` = the nodes that yaml.compose's tree has when walked with aliases
    followed: counted here by a plain recursive walk of a small bomb."""
    import yaml

    text = "a: &a [1, 2]\nb: &b [*a, *a, *a]\nc: [*b, *b]\n"
    node = yaml.compose(text)

    def walk(n: yaml.Node) -> int:
        if isinstance(n, yaml.MappingNode):
            return 1 + sum(walk(k) + walk(v) for k, v in n.value)
        if isinstance(n, yaml.SequenceNode):
            return 1 + sum(walk(i) for i in n.value)
        return 1

    # the root; a and [1, 2]; b and [3 x [1, 2]]; c and [2 x b's list]
    assert walk(node) == 1 + (1 + 3) + (1 + 1 + 3 * 3) + (1 + 1 + 2 * 10)
    assert loader_module.expanded_size(node) == walk(node)


def test_file_size_nesting_and_issue_count_are_capped(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    big.write_text("name: big\n" + "# padding\n" * 20000)
    big_name = loader_module.display_path(big)
    with pytest.raises(InvalidScenarioError, match=rf"^{big_name}: \d+ bytes; .* at most 131072"):
        load_scenario(big)
    deep = tmp_path / "deep.yaml"
    deep.write_text("name: d\ndescription: " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(InvalidScenarioError, match="nested 5000 deep; the limit is 64"):
        load_scenario(deep)
    keys = tmp_path / "keys.yaml"
    keys.write_text("name: k\nduration: 1.0\n" + "".join(f"k{i}: {i}\n" for i in range(3000)))
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(keys)
    lines = str(info.value).splitlines()
    assert len(lines) == loader_module.MAX_ISSUES + 1
    assert lines[-1].endswith("more issues (the first 50 shown)")
    long = tmp_path / "long.yaml"
    long.write_text(
        "name: l\nduration: 1.0\ncontroller: {type: posture_pd}\ndescription: ["
        + "1, " * 20000
        + "1]\n"
    )
    with pytest.raises(InvalidScenarioError) as info:
        load_scenario(long)
    assert max(map(len, str(info.value).splitlines())) < 400


def test_validate_of_a_bomb_exits_2_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb(9, "description"))
    proc = cli("validate", path)
    assert proc.returncode == 2
    assert (
        proc.stdout.count("\n") == 1 and "YAML nodes once its aliases are expanded" in proc.stdout
    )


# --------------------------------------------------- a read-only output folder (finding 5)
@contextlib.contextmanager
def read_only_folder(tmp_path: Path) -> Iterator[Path]:
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            yield ro
        finally:
            ro.chmod(0o755)
    else:  # root writes anywhere: a read-only mount
        with tmpfs(tmp_path / "ro", "ro,size=64k") as ro:
            yield ro


def test_run_and_sweep_into_a_read_only_folder_exit_2(tmp_path: Path) -> None:
    with read_only_folder(tmp_path) as ro:
        run = cli("run", STAND, "--set", "duration=0.01", "--out", ro / "x")
        sweep = cli(
            "sweep", STAND, "--set", "duration=0.01", "--grid", "seed=1,2", "--out", ro / "sw"
        )
    for proc in (run, sweep):
        assert proc.returncode == 2, proc.stderr
        assert_one_clear_line(proc, f"{ro}", "cannot write there", "choose another --out")
    assert isinstance(OutputLocationError(ro, "x"), BalancectlError)


# ------------------------------------------------------------------------ SIGTERM (finding 6)
def test_sigterm_ends_a_run_like_ctrl_c_with_exit_143(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [*CLI, "run", str(STAND), "--set", "duration=30", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )
    try:
        deadline = time.monotonic() + LIMIT
        while True:  # until the loop has flushed rows (read live)
            assert proc.poll() is None and time.monotonic() < deadline
            with contextlib.suppress(BalancectlError):
                with RunLog(out / "run.h5") as log:
                    if len(log):
                        break
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=LIMIT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr
    assert "status      interrupted (terminated by SIGTERM" in stdout
    with h5py.File(out / "run.h5", "r") as f:  # closed cleanly
        assert f["status"].attrs["status"] == "interrupted"
        assert "SIGTERM" in f["status"].attrs["reason"]
        assert f["metrics"].attrs["status"] == "interrupted"
        assert f["metrics"].attrs["t_end"] > 0


# ----------------------------------------------------------------- smaller items (finding 7)
def test_a_duration_below_one_step_and_a_nan_force_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(InvalidScenarioError, match="duration 1e-06 s is shorter than one"):
        load_scenario(STAND, ["duration=1e-6"])
    push = REPO_ROOT / "scenarios" / "push_forward.yaml"
    proc = cli("run", push, "--set", "pushes.0.force=[.nan,0,0]", "--out", tmp_path)
    assert proc.returncode == 2
    assert_one_clear_line(proc, "expected 3 finite numbers [x, y, z], got [.nan, 0, 0]")


def test_the_sweep_table_shows_the_log_status_beside_a_short_error(tmp_path: Path) -> None:
    from balancectl.experiments import sweep

    plan = sweep.plan_sweep(STAND, [sweep.parse_grid("seed=1")], ["duration=0.01"], tmp_path)
    point = plan.points[0]
    point.log_path.parent.mkdir(parents=True, exist_ok=True)
    write_rows(point.log_path, 5)
    with h5py.File(point.log_path, "r+") as f:
        f["status"].attrs["status"] = "interrupted"
        seal_attrs(f)  # as the run would have closed it
    dask = "the worker running this point died (" + "x" * 400 + ")"
    outcome = sweep.PointOutcome(point, error=dask)
    table = sweep.read_table(plan, [outcome])
    row = table.rows[0]
    assert row.status == "interrupted"
    assert len(row.error) < 200 and row.error.startswith("the worker running this point died")


def test_a_full_disk_at_the_last_flush_ends_as_a_full_disk(tmp_path: Path, monkeypatch) -> None:
    """The run's rows still buffered at the end are flushed when the metrics read them back
    (LogWriter.written): a full disk found there ends the run as one found in the loop, with the
    disk-full error raised (the CLI's exit 2 and its one line), /status error with its reason and
    /metrics from the rows kept; not as an internal error ("the summary metrics failed"). Once
    timing-dependent on a real tmpfs (tests above): made certain here."""
    from balancectl.errors import LogWriteError
    from balancectl.runner import run

    original_written = writer_module.LogWriter.written
    original_reserve = writer_module.LogWriter._reserve

    def written(self, key):
        self._at_end = True
        return original_written(self, key)

    def reserve(self, need, t, what="", margin=None):
        if getattr(self, "_at_end", False) and self._failed is None:
            raise self._disk_full(1000, need, t, what)
        return original_reserve(self, need, t, what, margin)

    monkeypatch.setattr(writer_module.LogWriter, "written", written)
    monkeypatch.setattr(writer_module.LogWriter, "_reserve", reserve)
    monkeypatch.setattr(space_module, "SPACE_MARGIN", 0)
    loaded = load_scenario(STAND, ["duration=0.3"])
    with pytest.raises(LogWriteError, match="the disk is full") as caught:
        run(loaded, tmp_path / "out")
    with RunLog(tmp_path / "out" / "run.h5") as log:
        assert log.status == "error" and "the disk is full" in log.reason
        assert "summary metrics failed" not in log.reason
        assert log.metrics["status"] == "error"
        assert str(caught.value) == log.reason
