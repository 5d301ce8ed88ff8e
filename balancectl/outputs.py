"""Files a command publishes beside a log (exports, figures): written to ``<path>.part`` and
renamed over ``path`` only once whole, so that a full disk, a read-only folder, Ctrl-C or SIGTERM
leave either the finished file or nothing (no ``.part``, no 0-byte file; README, "Faults").

An ``OSError`` of an unusable location (full disk, read-only, no permission) becomes one
``OutputLocationError`` naming the file (its folder first); any other exception, and Ctrl-C or
SIGTERM, propagate unchanged after the part file is removed.
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from balancectl.errors import OutputLocationError

# An OSError with one of these is an unusable output location (exit 2), not an internal error.
LOCATION_ERRNOS = frozenset(
    {
        errno.EACCES,
        errno.EPERM,
        errno.EROFS,
        errno.ENOSPC,
        errno.EDQUOT,
        errno.ENOTDIR,
        errno.EISDIR,
    }
)


# A folder whose file system has less free than this is full for a command's outputs: the
# smallest log of a run (its header, ``/scenario``, ``/model``, ``/provenance``) is ~0.2 MB, a figure ~0.1 MB.
MIN_FREE_BYTES = 256 * 1024


def part_path(path: Path) -> Path:
    """Where ``path`` is written before it is renamed into place: ``<path>.part``."""
    return path.with_name(path.name + ".part")


def make_folder(folder: Path) -> None:
    """``folder`` and its parents, or OutputLocationError naming it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        if exc.errno in LOCATION_ERRNOS or exc.errno == errno.EEXIST:
            raise OutputLocationError(folder, exc) from exc
        raise


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike[str], mode: str = "wb", **kwargs: Any) -> Iterator[IO]:
    """An open file on ``<path>.part``; on leaving the block without an exception it is flushed,
    synced, closed and renamed to ``path``. On any exception (also KeyboardInterrupt and the
    CLI's SIGTERM) the part file is removed; an OSError of an unusable location is raised as
    OutputLocationError naming ``path``."""
    path = Path(path)
    make_folder(path.parent)
    part = part_path(path)
    try:
        fh = open(part, mode, **kwargs)  # noqa: SIM115  (closed below, also on failure)
    except OSError as exc:
        if exc.errno in LOCATION_ERRNOS:
            raise OutputLocationError(path, exc) from exc
        raise
    try:
        try:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        finally:
            fh.close()  # (a close that flushes onto a full disk raises here)
        os.replace(part, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            part.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno in LOCATION_ERRNOS:
            raise OutputLocationError(path, exc) from exc
        raise


def write_atomic(path: str | os.PathLike[str], *chunks: bytes | bytearray | memoryview) -> Path:
    """The ``chunks`` one after the other at ``path``, whole or not at all (``atomic_output``)."""
    with atomic_output(path, "wb") as fh:
        for chunk in chunks:
            fh.write(chunk)
    return Path(path)


def check_writable(folder: str | os.PathLike[str], min_free: int = MIN_FREE_BYTES) -> None:
    """OutputLocationError (exit 2) if ``folder`` cannot be created or written, or its file
    system has less than ``min_free`` bytes free (a full disk, found before any run, pool or
    cluster starts); no side effect (its nearest existing ancestor is checked: a folder, not on
    a read-only mount, writable)."""
    existing = Path(folder)
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputLocationError(existing, "not a folder")
    try:
        read_only = bool(os.statvfs(existing).f_flag & os.ST_RDONLY)
    except OSError:
        read_only = False
    if read_only:
        raise OutputLocationError(existing, os.strerror(errno.EROFS))
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputLocationError(existing, os.strerror(errno.EACCES))
    try:
        st = os.statvfs(existing)
    except OSError:
        return
    if st.f_bavail * st.f_frsize < min_free:
        full = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        raise OutputLocationError(existing, full)
