"""``OutputClaim``: one writer per log path, for the whole run.

A run claims ``<log>.lock`` (``run.h5.lock``) before it checks whether the log exists and keeps it
until the log is closed: the file is opened with ``O_CREAT`` and locked with ``flock(LOCK_EX |
LOCK_NB)``; a second run on the same path finds the lock held and refuses (``OutputBusyError``,
exit 2). The kernel drops the lock when its holder dies, even by ``kill -9``, so a lock file left
behind is *stale* by construction: the next run takes it over, nobody has to delete it. After
locking, the claim checks that the path still names the inode it locked (a run that ends unlinks
its lock file, and a second run may have opened it just before).

Readers ask :func:`writer_alive` whether a log that HDF5 says is open for writing still has its
writer (then it is read live, in SWMR mode) or whether the writer is gone (then the reader may
repair the file, see ``reader.repair_log``). ``flock`` locks are advisory and local to a host;
two hosts writing one path on NFS are not detected.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import socket
from pathlib import Path
from types import TracebackType

from balancectl.errors import OutputBusyError, OutputLocationError


def lock_path(log: str | os.PathLike[str]) -> Path:
    log = Path(log)
    return log.with_name(log.name + ".lock")


class OutputClaim:
    """The claim of one log path; a context manager. ``acquire`` raises ``OutputBusyError``."""

    def __init__(self, log: str | os.PathLike[str]) -> None:
        self.log = Path(log)
        self.path = lock_path(self.log)
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> OutputClaim:
        if self._fd is not None:
            return self
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputLocationError(self.path.parent, exc) from exc
        for _ in range(10):  # a race with a run that unlinks its lock file: retry
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise OutputLocationError(self.path.parent, exc) from exc
            try:
                if self._take(fd):
                    self._fd = fd
                    return self
            except BaseException:  # busy, unwritable, or Ctrl-C / SIGTERM right now
                os.close(fd)
                raise
            os.close(fd)
        raise OutputBusyError(self.log, self.path, "")  # pragma: no cover (10 lost races)

    def _take(self, fd: int) -> bool:
        """Lock ``fd`` (the lock file just opened) and write this process into it; False when
        the file was unlinked meanwhile (retry). An interrupt once the lock is taken removes the
        file again (no empty lock file is left behind)."""
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _read_holder(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputBusyError(self.log, self.path, holder) from None
            raise OutputLocationError(self.path.parent, exc) from exc
        try:
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                return False
            if not same:
                return False
            os.ftruncate(fd, 0)
            os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode())
            return True
        except OSError as exc:
            raise OutputLocationError(self.path.parent, exc) from exc
        except BaseException:  # ours (we hold its lock): no empty lock file left
            with contextlib.suppress(OSError):
                if os.fstat(fd).st_ino == os.stat(self.path).st_ino:
                    self.path.unlink()
            raise

    def release(self) -> None:
        """Unlink the lock file, then drop the lock. Idempotent."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        except OSError:
            pass  # a read-only folder by now: the lock file stays, stale, harmless
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> OutputClaim:
        return self.acquire()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()


def writer_alive(log: str | os.PathLike[str]) -> bool:
    """Whether a process (this one included) holds the claim of ``log``."""
    path = lock_path(log)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # closing drops the shared lock we may have taken
    return False


def _read_holder(fd: int) -> str:
    try:
        return os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
    except OSError:
        return ""
