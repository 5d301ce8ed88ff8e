"""The log writer's side of a full disk and of a failed write (``writer.py``'s module docstring,
"A full disk"): the room reserved before HDF5 writes (``fallocate`` keeping the size), the
one-line errors naming the file and what it keeps, and the abandoning of an HDF5 handle whose
write failed."""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import functools
import math
import os
import re
from pathlib import Path
from typing import Any

import h5py

from balancectl.errors import LogWriteError, shorten

# A flush starts only with this much free space beyond the block's raw bytes, which leaves room
# for HDF5's metadata and the final /status and /metrics when the disk is filling up [byte].
SPACE_MARGIN = 256 * 1024
# ... and the final /status and /metrics get this much (a few kB are written). A block is
# written only with SPACE_MARGIN to spare, so this room is there when a later block is refused.
FINAL_ROOM = 64 * 1024
# What h5py raises when HDF5 cannot write (OSError "Can't write data", RuntimeError from a flush).
H5_WRITE_ERRORS = (OSError, RuntimeError)
NO_ROOM = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)
ABANDON_COPY_LIMIT = 512 * 1024 * 1024  # [byte] see abandon
_FALLOC_FL_KEEP_SIZE = 1  # linux/falloc.h


def free_bytes(folder: Path) -> int | None:
    """Bytes free for an unprivileged user in ``folder``'s file system; None if unknown."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


def kept(t_end: float) -> str:
    """What the log keeps, for a message: no rows, or its rows up to ``t_end``."""
    if not math.isfinite(t_end):
        return "keeps no rows"
    return f"keeps its rows up to t = {t_end:.3f} s"


def write_error(path: Path, t_end: float, exc: BaseException, what: str) -> LogWriteError:
    """The one-line error of a failed write of ``what``; the caller raises it."""
    code = getattr(exc, "errno", None) or errno_in(str(exc))
    cause = os.strerror(code) if code else shorten(exc, 200)
    hint = "free some space or choose another --out" if code in NO_ROOM else "check the disk"
    return LogWriteError(f"{path}: writing {what} failed ({cause}); the log {kept(t_end)}; {hint}")


def disk_full(
    path: Path, t_end: float, free: int | None, need: int, t: float | None, what: str = ""
) -> LogWriteError:
    """The one-line error of a disk without room for ``what`` (the next block by default)."""
    if what:
        outcome = f"the log {kept(t_end)} (status interrupted)"
    elif t is None:
        what, outcome = "the log's header", "nothing was written"
    else:
        what, outcome = (
            "the next block",
            f"the run stopped at t = {t:.3f} s and the log {kept(t_end)}",
        )
    return LogWriteError(
        f"{path}: the disk is full ({free} bytes free, {what} needs"
        f" {need}); {outcome}; free some space or choose another --out"
    )


@functools.lru_cache(maxsize=1)
def _libc_fallocate() -> Any:
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        fn = libc.fallocate
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64]
    fn.restype = ctypes.c_int
    return fn


def fallocate_keep_size(fd: int, offset: int, length: int) -> None:
    """Linux ``fallocate(fd, FALLOC_FL_KEEP_SIZE, offset, length)``; OSError(EOPNOTSUPP) where
    it does not exist."""
    fn = _libc_fallocate()
    if fn is None:
        raise OSError(errno.EOPNOTSUPP, "no fallocate")
    if fn(fd, _FALLOC_FL_KEEP_SIZE, offset, length) != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code))


def errno_in(text: str) -> int | None:
    """The ``errno = N`` HDF5 puts in its messages (h5py's OSError often has no errno)."""
    m = re.search(r"errno = (\d+)", text)
    return int(m.group(1)) if m else None


def abandon(f: h5py.File) -> None:
    """Close an HDF5 file whose writes failed, without writing anything more to it.

    HDF5 flushes its dirty metadata on close and has no way to drop it; after a failed write
    that flush fails again (h5py then prints "Exception ignored" for every object, and HDF5
    2.0 crashed). So the file descriptor is first pointed at an anonymous memory copy of the
    file: what HDF5 still reads comes from there, what it writes goes there, and the log on disk
    keeps the state of the last completed flush, as after ``kill -9`` (SWMR orders those
    writes, see the module docstring of ``writer.py``).
    """
    try:
        fd = f.id.get_vfd_handle()
        if isinstance(fd, int) and fd >= 0:
            scratch = os.memfd_create("balancectl-abandoned-log")
            try:
                size = min(os.fstat(fd).st_size, ABANDON_COPY_LIMIT)
                done = 0
                while done < size:
                    chunk = os.pread(fd, min(1 << 20, size - done), done)
                    if not chunk:
                        break
                    os.pwrite(scratch, chunk, done)
                    done += len(chunk)
                os.dup2(scratch, fd)
            finally:
                os.close(scratch)
    except (OSError, AttributeError, RuntimeError, ValueError):
        pass
    try:
        f.close()
    except Exception:  # noqa: BLE001 - nothing more can be done with this handle
        pass
