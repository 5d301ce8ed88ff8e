"""``log repair`` never makes a log worse (issue 20, item 1).

A crash log whose superblock's stored end of allocation (EOA) lies behind the file's real size
(a writer killed after HDF5 wrote raw data and object headers past the EOA its superblock last
recorded: 1 kill in 380 in the fault pass) is crafted deterministically: a child writes four
blocks, notes the EOA after the first, and kills itself (SIGKILL); the parent writes that first
EOA back into the superblock. The old repair failed on it ("addr overflow") and its own ``r+``
open left the flags at 0x01, after which nothing opened the file.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from balancectl.errors import LogFormatError
from balancectl.log import RunLog
from balancectl.log.reader import REPAIRING_SUFFIX, repair_log
from balancectl.log.superblock import (
    FLAG_SWMR_WRITE,
    FLAG_WRITE,
    read_superblock,
    rewrite_superblock,
)
from balancectl.paths import REPO_ROOT
from tests.test_log_writer import standard_row

LIMIT = 60  # [s] of one subprocess
BLOCK, BLOCKS = 50, 4
CLI = [sys.executable, "-m", "balancectl.cli"]

# argv: path. Writes BLOCKS blocks, prints [EOA after each block], then SIGKILLs itself.
CHILD = f"""
import json, os, signal, sys
from pathlib import Path
from balancectl.log.superblock import read_superblock
from tests.test_log_writer import make_writer, standard_row
path = Path(sys.argv[1])
w = make_writer(path, block_rows={BLOCK}, flush_seconds=3600.0)
eoa = []
for i in range({BLOCK * BLOCKS}):
    w.append(i * 1e-3, standard_row(i))
    if (i + 1) % {BLOCK} == 0:
        eoa.append(read_superblock(path).eof_address)
print(json.dumps(eoa), flush=True)
os.kill(os.getpid(), signal.SIGKILL)
"""


def killed_log(path: Path) -> list[int]:
    """A log whose writer killed itself right after its last block; the EOA after each block."""
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(path)],
        capture_output=True,
        text=True,
        timeout=LIMIT,
        cwd=REPO_ROOT,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    return json.loads(proc.stdout)


def stale_eoa_log(path: Path) -> int:
    """Case 1 of issue 20: a SWMR-flagged crash log whose stored EOA is the one of its first
    block, behind the file's size. Returns the number of committed rows."""
    eoa = killed_log(path)
    sb = read_superblock(path)
    assert sb.flags == FLAG_WRITE | FLAG_SWMR_WRITE  # 0x05, as the killed writer left it
    assert eoa[0] < eoa[-1] == os.path.getsize(path)
    rewrite_superblock(path, eof_address=eoa[0])
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(path, "r")
    with h5py.File(path, "r", swmr=True) as f:  # what is on disk is intact
        assert f["time"].shape == (BLOCK * BLOCKS,)
    return BLOCK * BLOCKS


def cli(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*CLI, *map(str, args)], capture_output=True, text=True, timeout=LIMIT, cwd=REPO_ROOT
    )


def assert_plain_h5py_reads_every_row(path: Path, rows: int) -> None:
    with h5py.File(path, "r") as f:  # plain: no swmr
        assert f["time"].shape == (rows,)
        np.testing.assert_array_equal(f["time"][()], np.arange(rows) * 1e-3)
        for key in ("control/joint_torques", "state/joint_positions", "contacts/l_sole/wrench"):
            expected = np.array([standard_row(i)[key] for i in range(rows)])
            np.testing.assert_array_equal(f[key][()], expected, err_msg=key)
        assert f["status"].attrs["status"] == "interrupted"
        assert "end of allocation raised" in f["status"].attrs["repaired"]
    sb = read_superblock(path)
    assert sb.flags == 0 and sb.eof_address == os.path.getsize(path)


def test_a_stale_eoa_crash_log_is_repaired_by_log_repair(tmp_path: Path) -> None:
    """The crafted stale-EOA log: ``balancectl log repair`` exits 0 and plain h5py then opens it
    with every committed row, each value as written; no work file is left."""
    path = tmp_path / "run.h5"
    rows = stale_eoa_log(path)
    proc = cli("log", "repair", path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"{path}: repaired; {rows} rows, status interrupted"
    assert_plain_h5py_reads_every_row(path, rows)
    assert not path.with_name(path.name + REPAIRING_SUFFIX).exists()


def test_a_log_the_old_repair_broke_is_repaired(tmp_path: Path) -> None:
    """What the old repair left (flags 0x01 after its failed ``r+`` open, EOA still stale: no
    command, not even ``swmr=True``, opened it) is repaired too, through RunLog."""
    path = tmp_path / "run.h5"
    rows = stale_eoa_log(path)
    rewrite_superblock(path, flags=FLAG_WRITE)
    for swmr in (False, True):
        with pytest.raises(OSError):
            h5py.File(path, "r", swmr=swmr)
    with RunLog(path) as log:
        assert (len(log), log.status, log.repair_error) == (rows, "interrupted", None)
    assert_plain_h5py_reads_every_row(path, rows)


def flip_chunk(path: Path, key: str, n: int = 64) -> None:
    """Invert ``n`` bytes in the middle of the stored bytes of the second chunk of ``key``."""
    with h5py.File(path, "r", swmr=True) as f:
        info = f[key].id.get_chunk_info(1)
    start = info.byte_offset + info.size // 2 - n // 2
    assert n <= info.size
    with open(path, "r+b") as fh:
        fh.seek(start)
        raw = fh.read(n)
        fh.seek(start)
        fh.write(bytes(b ^ 0xFF for b in raw))


def zero_root_metadata(path: Path) -> None:
    with open(path, "r+b") as fh:  # the 4 kB after the superblock: the root object header
        fh.seek(48)
        fh.write(bytes(4096))


@pytest.mark.parametrize(
    ("damage", "needle"),
    [
        (lambda p: flip_chunk(p, "control/joint_torques"), "Fletcher-32 checksum mismatch"),
        (zero_root_metadata, "cannot be repaired"),
    ],
    ids=["flipped-chunk", "zeroed-root-header"],
)
def test_an_unrepairable_log_stays_byte_identical(tmp_path: Path, damage, needle: str) -> None:
    """A crash log that cannot be repaired: ``log repair`` exits 2 in one line naming it, and
    the file is byte for byte what it was (also after RunLog tried); no work file is left."""
    path = tmp_path / "run.h5"
    stale_eoa_log(path)
    damage(path)
    before = path.read_bytes()
    proc = cli("log", "repair", path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"{path}: cannot be repaired (" in lines[0] and needle in lines[0], lines[0]
    assert "the log is unchanged" in lines[0]
    assert path.read_bytes() == before
    with pytest.raises(LogFormatError, match=str(path)):
        RunLog(path)
    assert path.read_bytes() == before
    assert not path.with_name(path.name + REPAIRING_SUFFIX).exists()


def test_runlog_says_why_a_repair_failed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A repair that fails (injected: the verifying plain-h5py read fails) leaves the log
    unchanged; RunLog reads it as it is (SWMR) and ``repair_error`` says why, instead of the
    failure vanishing; ``repair_log`` raises it."""
    from balancectl.log import reader

    path = tmp_path / "run.h5"
    rows = stale_eoa_log(path)
    before = path.read_bytes()

    def refuse(work: Path, rows: int) -> None:
        raise LogFormatError(f"{work}: a plain h5py read fails: injected")

    monkeypatch.setattr(reader, "_verify_plain", refuse)
    with pytest.raises(LogFormatError, match=rf"{path}: cannot be repaired \(.*injected"):
        repair_log(path)
    assert path.read_bytes() == before
    with RunLog(path) as log:
        assert len(log) == rows
        assert log.repair_error is not None and "injected" in log.repair_error
    assert path.read_bytes() == before
    monkeypatch.undo()
    with RunLog(path) as log:  # repaired now
        assert log.repair_error is None
    assert_plain_h5py_reads_every_row(path, rows)


@pytest.mark.skipif(  # CI installs it (make browser): there a missing h5clear fails
    shutil.which("h5clear") is None and not os.environ.get("CI"),
    reason="h5clear (Debian hdf5-tools) absent: apt-get install hdf5-tools",
)
def test_the_superblock_rewrite_is_what_h5clear_writes(tmp_path: Path) -> None:
    """On the crafted stale-EOA log, clearing the flags and raising the end of allocation to the
    file size gives the very bytes of ``h5clear -s --increment=0`` (HDF5's own tool)."""
    path = tmp_path / "run.h5"
    stale_eoa_log(path)
    theirs = tmp_path / "h5clear.h5"
    shutil.copyfile(path, theirs)
    done = subprocess.run(
        ["h5clear", "-s", "--increment=0", str(theirs)],
        capture_output=True,
        text=True,
        timeout=LIMIT,
    )
    assert done.returncode == 0, done.stderr
    rewrite_superblock(path, flags=0, eof_address=os.path.getsize(path))
    assert path.read_bytes() == theirs.read_bytes()


# argv: path. ``repair_log`` killed (SIGKILL) once its copy is written, before it is verified and
# renamed over the log: what a kill at that moment leaves.
KILLED_REPAIR = """
import os, signal, sys
from balancectl.log import reader
def killed(*args):
    os.kill(os.getpid(), signal.SIGKILL)
reader._verify_plain = killed
reader.repair_log(sys.argv[1])
"""


def killed_repair(path: Path) -> Path:
    """``path`` (a crash log) with the work copy of a repair killed midway beside it; the log
    itself byte-identical to before the repair."""
    before = path.read_bytes()
    proc = subprocess.run(
        [sys.executable, "-c", KILLED_REPAIR, str(path)],
        capture_output=True,
        text=True,
        timeout=LIMIT,
        cwd=REPO_ROOT,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    work = path.with_name(path.name + REPAIRING_SUFFIX)
    assert work.is_file() and path.read_bytes() == before
    return work


def test_log_repair_after_a_repair_killed_midway(tmp_path: Path) -> None:
    """A repair killed midway leaves run.h5.repairing and the log unchanged; the next
    ``log repair`` removes the leftover, says so in one line and repairs the log."""
    path = tmp_path / "run.h5"
    rows = stale_eoa_log(path)
    work = killed_repair(path)
    proc = cli("log", "repair", path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"{work}: removed, a copy left by a repair killed midway (the log beside it was never"
        " changed by that repair)"
    ]
    assert proc.stdout.strip() == f"{path}: repaired; {rows} rows, status interrupted"
    assert not work.exists()
    assert_plain_h5py_reads_every_row(path, rows)


def test_a_command_that_opens_the_log_clears_a_half_written_leftover(tmp_path: Path) -> None:
    """A closed log with a half-copied run.h5.repairing beside it: ``log info`` (any command
    that opens the log) removes the leftover with one line, the log byte-identical."""
    path = tmp_path / "run.h5"
    rows = stale_eoa_log(path)
    assert repair_log(path)["repaired"]
    before = path.read_bytes()
    work = path.with_name(path.name + REPAIRING_SUFFIX)
    work.write_bytes(before[: len(before) // 2])
    proc = cli("log", "info", path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("\n") == 1 and f"{work}: removed" in proc.stderr
    assert f"{rows}" in proc.stdout
    assert not work.exists() and path.read_bytes() == before
    proc = cli("log", "info", path)  # nothing left to say
    assert (proc.returncode, proc.stderr) == (0, "")


def test_a_leftover_without_its_log_is_kept(tmp_path: Path) -> None:
    """The log gone, run.h5.repairing is the only copy left: kept byte for byte, and the
    command's one line (exit 2) names it."""
    path = tmp_path / "run.h5"
    stale_eoa_log(path)
    work = killed_repair(path)
    path.unlink()
    kept = work.read_bytes()
    proc = cli("log", "repair", path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert f"{path}: no such file ({work.name} beside it" in proc.stderr
    assert work.read_bytes() == kept


def test_a_log_killed_after_its_attributes_were_sealed(tmp_path: Path) -> None:
    """Killed in close() after the sha256 of the attributes was stored, before HDF5 cleared its
    flags: the repair checks that sha256 first, changes /status and seals again (the log then
    opens, attributes checked); with an attribute changed it cannot be repaired, unchanged."""
    from tests.test_log_writer import write_rows

    path = tmp_path / "run.h5"
    write_rows(path, 120, block_rows=BLOCK)
    rewrite_superblock(path, flags=FLAG_WRITE | FLAG_SWMR_WRITE)  # as the killed close left it
    bad = tmp_path / "bad.h5"
    raw = bytearray(path.read_bytes())
    at = raw.find(b"joint torques applied")
    assert at > 0
    raw[at] ^= 0x01
    bad.write_bytes(bytes(raw))
    done = repair_log(path)
    assert (done["repaired"], done["rows"]) == (True, 120)
    with RunLog(path) as log:
        assert log.attrs_checked and log.status == "completed"
    before = bad.read_bytes()
    with pytest.raises(LogFormatError, match="cannot be repaired .*attributes: sha256 checksum"):
        repair_log(bad)
    assert bad.read_bytes() == before
