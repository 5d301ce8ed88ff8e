"""``RunLog``: reads a ``run.h5`` written by ``LogWriter``, finished, crashed or still running.

Before h5py touches a file, its HDF5 superblock is read (``superblock.py``): a file shorter than
the end-of-file address stored there is refused as truncated (HDF5 itself skips that check in
SWMR mode and may then loop for good on the zeros past the end).

A log whose writer was killed keeps HDF5's "SWMR writer" flag, and so does a log being written.
The writer holds the log's claim (``claim.py``) while it runs; a flagged log without a live
writer is a crash log, and opening it repairs it (:func:`repair_log`, on a copy renamed over the
log once a plain-h5py read verifies it: the flags cleared, the stored end of allocation raised
to the file size, every series cut to its committed rows, ``/status`` interrupted) so that plain
``h5py.File(p)`` opens it afterwards; a log that cannot be repaired stays as it was and is read
as it is (``RunLog.repair_error`` says why); a log being written is read live in SWMR-read mode.
Opening a log reads every dataset once (:func:`verify_datasets`), so that a changed byte
anywhere (a chunk's Fletcher-32 checksum, a static dataset's sha256) is a ``damaged log`` error
before any number is used. After a crash the series may
differ in length by up to a block; every series is cut to the rows that all of them hold and
whose time is at most ``/status`` ``t_end`` (the writer's commit mark, see ``writer.py``).
Every error names the file.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from balancectl.errors import (
    BalancectlError,
    LogFormatError,
    OutputBusyError,
    OutputLocationError,
    shorten,
)
from balancectl.log import schema
from balancectl.log.checksum import (
    ATTRS_SHA256_ATTR,
    SHA256_ATTR,
    attrs_sha256,
    bad_chunk,
    content_sha256,
    seal_attrs,
)
from balancectl.log.claim import OutputClaim, writer_alive
from balancectl.log.superblock import (
    SuperblockError,
    check_complete,
    read_superblock,
    rewrite_superblock,
)

# A log verified in this process is not verified again while its file is the same one, unchanged:
# the same device, inode, size, modification and status-change times (ns) as when it was
# verified, and both times older than the verification's start by VERIFIED_AGE_NS, so that a
# change after the verification (which sets the status-change time, even through os.utime, to
# the kernel's coarse clock, a few ms at most behind) cannot leave all five the same. A command
# that reads one log several times (the demo's sections: table, claims, figures) reads every
# dataset once.
VERIFIED_AGE_NS = 100_000_000
_VERIFIED: dict[str, tuple[int, ...]] = {}


def file_identity(path: str | os.PathLike[str]) -> tuple[int, ...]:
    """(device, inode, size, mtime, ctime [ns]) of ``path``: what stays the same while the file
    does (OSError when it is not there)."""
    st = os.stat(path)
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def settled(identity: tuple[int, ...], started_ns: int) -> bool:
    """Whether a file of ``identity`` (:func:`file_identity`) was last changed VERIFIED_AGE_NS or
    more before ``started_ns``: then a judgement of it begun at ``started_ns`` may be kept while
    its identity stays the same (a later change moves its ctime past ``started_ns``)."""
    return max(identity[3], identity[4]) < started_ns - VERIFIED_AGE_NS


# h5py raises these for a damaged file (RuntimeError: "Can't decode global heap prefix", ...).
_H5_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError)


class RunLog:
    """A read-only view of one run log; every series is truncated to a common length."""

    def __init__(self, path: str | os.PathLike[str], *, verify: bool = True) -> None:
        """``verify``: read every dataset once now (:func:`verify_datasets`), so that a changed
        byte anywhere in the log is an error before any number is used, not only in the series
        a command happens to read."""
        self.path = Path(path)
        started = time.time_ns()
        self._file, repair_error = _open(self.path)
        # Why the crash log this was could not be repaired (it is then read as it is, in
        # SWMR-read mode, unchanged on disk); None when it needed no repair or was repaired.
        self.repair_error: str | None = repair_error
        try:
            key = str(self.path.resolve())
            identity = file_identity(self.path)
            if verify and _VERIFIED.get(key) == identity:
                verify = False  # verified in this process, the same file since (_VERIFIED)
            self._check_format()  # first: a newer format may check its attributes otherwise
            if verify:
                verify_attrs(self._file, self.path)
            self._read_status()
            self._signals = _signal_names(self._file)
            if verify:
                verify_datasets(self._file, self.path)
                if settled(identity, started) and not self._file.swmr_mode and not repair_error:
                    _VERIFIED[key] = identity
            self._n = _committed_rows(self._file, self._signals, self._t_end_mark)
            self._time: np.ndarray = self._file[schema.TIME][: self._n] if self._n else np.zeros(0)
        except _H5_ERRORS as exc:
            self._file.close()
            raise _damaged(self.path, "/", exc) from exc
        except BaseException:
            self._file.close()
            raise

    # --------------------------------------------------------------- content
    @property
    def t_end(self) -> float:
        """[s] Time of the last row on disk (``/status`` ``t_end``); NaN for a log without rows."""
        if math.isfinite(self._t_end_mark) or not self._n:
            return self._t_end_mark
        return float(self._time[-1])

    @property
    def attrs(self) -> dict[str, Any]:
        """Root attributes: format, versions, robot, controller, dt_sim, ..."""
        return {k: _py(v) for k, v in self._file.attrs.items()}

    @property
    def attrs_checked(self) -> bool:
        """Whether the log carries the sha256 of its attributes (``/status`` ``attrs_sha256``,
        checked when it is opened with ``verify``): False for a log closed before balancectl
        stored it, or never closed (a crash log)."""
        g = self._file.get(schema.STATUS_GROUP)
        return g is not None and ATTRS_SHA256_ATTR in g.attrs

    @property
    def metrics(self) -> dict[str, Any]:
        """The summary numbers (``/metrics`` attributes); empty for a crashed run."""
        g = self._file.get(schema.METRICS_GROUP)
        return {} if g is None else {k: _py(v) for k, v in g.attrs.items()}

    @property
    def joint_names(self) -> list[str]:
        """Controlled joints, in the order of every (T, n) signal."""
        return [str(s) for s in self._static(schema.MODEL_JOINT_NAMES).asstr()[()]]

    @property
    def feet(self) -> list[str]:
        """Contact names: the groups of ``/contacts``, in the writer's order."""
        if schema.MODEL_FOOT_NAMES in self._file:
            return [str(s) for s in self._file[schema.MODEL_FOOT_NAMES].asstr()[()]]
        g = self._file.get(schema.CONTACTS_GROUP)
        return [] if g is None else list(g.keys())

    @property
    def time(self) -> np.ndarray:
        """(T,) [s] simulation time of each row."""
        return self._time

    @property
    def pushes(self) -> list[dict[str, Any]]:
        """The ``/disturbances/pushes`` table as dicts: link, t_start, duration, force, point."""
        out = []
        for row in self._static(schema.DISTURBANCES_PUSHES)[()]:
            link = row["link"]
            out.append(
                {
                    "link": link.decode() if isinstance(link, bytes) else str(link),
                    "t_start": float(row["t_start"]),
                    "duration": float(row["duration"]),
                    "force": np.array(row["force"], dtype=np.float64),
                    "point": np.array(row["point"], dtype=np.float64),
                }
            )
        return out

    @property
    def resolved_yaml(self) -> str:
        """The full scenario after defaults and overrides."""
        return self._text(schema.SCENARIO_RESOLVED_YAML)

    @property
    def source_yaml(self) -> str:
        """The scenario file as given."""
        return self._text(schema.SCENARIO_SOURCE_YAML)

    @property
    def urdf(self) -> str:
        """The exact URDF text both engines loaded."""
        return self._text(schema.MODEL_URDF)

    def signals(self) -> list[str]:
        """Dataset paths of every time series except ``time`` (sorted)."""
        return list(self._signals)

    def units(self, key: str) -> str:
        """The ``units`` attribute of a dataset."""
        return str(_py(self._dataset(key).attrs.get("units", schema.UNSPECIFIED_UNITS)))

    def description(self, key: str) -> str:
        """The ``description`` attribute of a dataset ('' if none)."""
        return str(_py(self._dataset(key).attrs.get("description", "")))

    def elements(self, key: str) -> list[tuple[str, str]]:
        """(name, units) of each element of a time series, in C order (``schema.signal_elements``):
        ``[("x", "m"), ("y", "m"), ("z", "m")]`` for ``com/position``, joint names for joints."""
        ds = self._dataset(key)
        controller = self.attrs.get("controller")
        return schema.signal_elements(
            key.strip("/"),
            tuple(ds.shape[1:]),
            self.units(key),
            self.joint_names,
            controller if isinstance(controller, str) else None,
        )

    def shape(self, key: str) -> tuple[int, ...]:
        """The shape of a time series as the reader returns it: ``(T, *per_row_shape)``."""
        return (self._n, *self._dataset(key).shape[1:])

    def dtype(self, key: str) -> str:
        """The dtype of a time series (``float64``, ``bool``, ...)."""
        return str(self._dataset(key).dtype)

    def signals_under(self, group: str) -> list[str]:
        """The time series at or under ``group`` (``"com"``, ``"contacts/l_sole"``, a dataset
        path; ``""`` for all); an error naming the groups there are when there is none."""
        group = group.strip("/")
        found = [k for k in self._signals if not group or k == group or k.startswith(group + "/")]
        if not found:
            groups = sorted({k.rsplit("/", 1)[0] for k in self._signals} | set(self._signals))
            raise LogFormatError(
                f"{self.path}: no time series at or under {group!r}. Groups and signals: {groups}"
            )
        return found

    def dataframe(self, group: str = "") -> Any:
        """A pandas DataFrame of every time series at or under ``group``, indexed by ``time`` [s],
        one column per element named ``<path>/<element>`` (``com/position/x``); the units of each
        column in ``df.attrs["units"]``. Needs pandas (``pip install 'balancectl[pandas]'``)."""
        try:
            import pandas as pd
        except ImportError as exc:
            raise BalancectlError(
                "RunLog.dataframe needs pandas, which is not installed: pip install pandas"
                " (or pip install 'balancectl[pandas]')"
            ) from exc
        columns: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        for key in self.signals_under(group):
            data = self[key]
            values = data.reshape(self._n, int(np.prod(data.shape[1:], dtype=np.int64)))
            for j, (name, unit) in enumerate(self.elements(key)):
                columns[f"{key}/{name}"] = values[:, j]
                units[f"{key}/{name}"] = unit
        df = pd.DataFrame(columns, index=pd.Index(self._time, name=schema.TIME))
        df.attrs["units"] = units
        df.attrs["log"] = str(self.path)
        return df

    @property
    def provenance(self) -> dict[str, Any]:
        """What ``/provenance`` and the provenance root attributes hold (empty for older logs):
        overrides, pip_freeze (lines), git_diff (bytes), git_untracked, git_dirty,
        git_diff_sha256, hostname, cpu and the group's attributes (platform, argv, ...)."""
        out: dict[str, Any] = {
            k: _py(self._file.attrs[k]) for k in schema.PROVENANCE_ATTRS if k in self._file.attrs
        }
        g = self._file.get(schema.PROVENANCE_GROUP)
        if g is None:
            return out
        out.update({k: _py(v) for k, v in g.attrs.items()})
        f = self._file
        if schema.PROVENANCE_OVERRIDES in f:
            out["overrides"] = [str(s) for s in f[schema.PROVENANCE_OVERRIDES].asstr()[()]]
        if schema.PROVENANCE_PIP_FREEZE in f:
            out["pip_freeze"] = self._text(schema.PROVENANCE_PIP_FREEZE).splitlines()
        if schema.PROVENANCE_GIT_DIFF in f:
            out["git_diff"] = f[schema.PROVENANCE_GIT_DIFF][()].tobytes()
        if schema.PROVENANCE_GIT_UNTRACKED in f:
            out["git_untracked"] = [str(s) for s in f[schema.PROVENANCE_GIT_UNTRACKED].asstr()[()]]
        return out

    def __getitem__(self, key: str) -> np.ndarray:
        """A time series, (T, ...) with T = ``len(self.time)``."""
        ds = self._dataset(key)
        try:
            return ds[: self._n] if self._n else np.zeros((0, *ds.shape[1:]), dtype=ds.dtype)
        except _H5_ERRORS as exc:
            raise _damaged(self.path, f"/{key.strip('/')}", exc, ds) from exc

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and (key.strip("/") in self._signals or key == schema.TIME)

    def __len__(self) -> int:
        return self._n

    @property
    def closed(self) -> bool:
        return not self._file.id.valid

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RunLog({str(self.path)!r}, status={self.status!r}, rows={self._n})"

    # ------------------------------------------------------------- internals
    def _check_format(self) -> None:
        fmt = _py(self._file.attrs.get(schema.ATTR_FORMAT))
        if fmt != schema.FORMAT:
            found = "missing" if fmt is None else f"is {fmt!r}"
            raise LogFormatError(
                f"{self.path}: not a balancectl log (format attribute {found},"
                f" expected {schema.FORMAT!r})"
            )
        version = _py(self._file.attrs.get(schema.ATTR_FORMAT_VERSION))
        if not isinstance(version, int) or version > schema.FORMAT_VERSION:
            raise LogFormatError(
                f"{self.path}: format_version {version!r}; this balancectl reads versions up to"
                f" {schema.FORMAT_VERSION}"
            )

    def _read_status(self) -> None:
        g = self._file.get(schema.STATUS_GROUP)
        if g is None:
            raise LogFormatError(f"{self.path}: no /status group")
        try:
            status = str(_py(g.attrs[schema.STATUS_ATTR_STATUS]))
            reason = str(_py(g.attrs[schema.STATUS_ATTR_REASON]))
        except (KeyError, OSError, ValueError) as exc:  # killed while close() wrote them
            status = schema.RunStatus.INTERRUPTED.value
            reason = f"{schema.REASON_NO_FINAL_STATUS}; /status unreadable: {exc}"
        try:
            t_end = float(g.attrs[schema.STATUS_ATTR_T_END])
        except (KeyError, OSError, ValueError, TypeError):
            t_end = math.nan
        if status not in schema.STATUSES:
            raise LogFormatError(
                f"{self.path}: /status status is {status!r}, expected one of {schema.STATUSES}"
            )
        self.status: str = status
        self.reason: str = reason
        self._t_end_mark = t_end

    def _dataset(self, key: str) -> h5py.Dataset:
        key = key.strip("/")
        if key == schema.TIME:
            return self._file[schema.TIME]
        if key not in self._signals:
            raise LogFormatError(
                f"{self.path}: no signal {key!r}. Available signals: {list(self._signals)}"
            )
        return self._file[key]

    def _static(self, path: str) -> h5py.Dataset:
        try:
            return self._file[path]
        except _H5_ERRORS as exc:
            raise LogFormatError(f"{self.path}: no readable /{path} dataset ({exc})") from exc

    def _text(self, path: str) -> str:
        if path not in self._file:
            raise LogFormatError(f"{self.path}: no /{path} dataset")
        try:
            return str(self._file[path].asstr()[()])
        except _H5_ERRORS as exc:
            raise LogFormatError(f"{self.path}: cannot read /{path}: {shorten(exc)}") from exc


def _signal_names(f: h5py.File) -> tuple[str, ...]:
    """Dataset paths of every time series but ``time`` (sorted)."""
    found: list[str] = []

    def visit(name: str, obj: object) -> None:
        top = name.split("/", 1)[0]
        if isinstance(obj, h5py.Dataset) and name != schema.TIME:
            if top not in schema.STATIC_GROUPS:
                found.append(name)

    f.visititems(visit)
    return tuple(sorted(found))


def _committed_rows(f: h5py.File, signals: Iterable[str], t_end: float) -> int:
    """Rows that every series holds and whose time is at most the ``t_end`` commit mark."""
    if schema.TIME not in f:
        return 0
    time_ds = f[schema.TIME]
    n = min([time_ds.shape[0], *(f[k].shape[0] for k in signals)])
    if not n:
        return 0
    t = time_ds[:n]
    finite = np.isfinite(t)
    if not finite.all():  # a chunk HDF5 indexed but could not write reads as the NaN fill
        n = int(np.argmin(finite))
    if n and math.isfinite(t_end):
        n = int(np.searchsorted(t[:n], t_end, side="right"))
    return n


REPAIR_SPACE = 1024 * 1024  # [byte] free space a repair needs beyond a copy of the log
VERIFY_READ_BYTES = 8 * 1024 * 1024  # [byte] at most this much decoded data in memory at once


def _free_bytes(folder: Path) -> int:
    try:
        st = os.statvfs(folder)
    except OSError:
        return 1 << 62  # unknown: let the copy itself find a full disk
    return st.f_bavail * st.f_frsize


def _check_file(path: Path) -> bool:
    """Exists, is a file, is a complete HDF5 file; returns whether a writer has it open."""
    if path.is_dir():
        raise BalancectlError(f"{path}: is a folder; expected a run log (run.h5)")
    if not path.is_file():
        work = repairing_path(path)
        if work.is_file():  # the only copy left: kept, never removed (clear_leftover_repair)
            raise BalancectlError(
                f"{path}: no such file ({work.name} beside it, left by a repair killed midway,"
                f" was kept; check it with `balancectl log info {work}`)"
            )
        raise BalancectlError(f"{path}: no such file")
    try:
        sb = check_complete(path)
    except SuperblockError as exc:
        if "signature" in str(exc):
            raise LogFormatError(f"{path}: not a balancectl log (not an HDF5 file)") from exc
        raise LogFormatError(f"{path}: {exc}") from exc
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    return sb.open_for_write


def _damaged(
    path: Path, where: str, exc: BaseException, ds: h5py.Dataset | None = None
) -> LogFormatError:
    """The one-line error of data that HDF5 cannot read back. When a chunk of ``ds`` fails its
    Fletcher-32 checksum (recomputed from its stored bytes, ``checksum.py``), it says so and
    names the rows that chunk holds."""
    bad = None
    if ds is not None:
        try:
            bad = bad_chunk(ds)
        except _H5_ERRORS:
            bad = None
    if bad is not None:
        return LogFormatError(
            f"damaged log: {path}: {where} rows {bad.first_row}-{bad.first_row + bad.rows - 1}:"
            f" Fletcher-32 checksum mismatch in the {bad.size} bytes stored at byte"
            f" {bad.byte_offset} (they changed after they were written; copy the log again"
            " from its source)"
        )
    text = shorten(exc)
    if "checksum" in text.lower():  # HDF5's own metadata checksums
        return LogFormatError(f"damaged log: {path}: {where}: checksum mismatch ({text})")
    return LogFormatError(f"damaged log: {path}: {where}: {text}")


def verify_attrs(f: h5py.File, path: Path) -> None:
    """Compare the sha256 of every object's attributes with the one ``close`` stored
    (``checksum.attrs_sha256``; a log without it is left unchecked): a changed byte in a units
    string, a description or a status raises ``damaged log: <path>: attributes: sha256 checksum
    mismatch``."""
    try:
        g = f.get(schema.STATUS_GROUP)
        if g is None or ATTRS_SHA256_ATTR not in g.attrs:
            return
        stored = str(_py(g.attrs[ATTRS_SHA256_ATTR]))
        found = attrs_sha256(f)
    except _H5_ERRORS as exc:
        raise _damaged(path, "attributes", exc) from exc
    if found != stored:
        raise LogFormatError(
            f"damaged log: {path}: attributes: sha256 checksum mismatch (stored"
            f" {stored[:12]}..., content {found[:12]}...; an attribute's stored bytes changed"
            " after the log was closed; copy the log again from its source)"
        )


def verify_datasets(f: h5py.File, path: Path) -> None:
    """Check every dataset of ``f``: a time series is read through HDF5's filter pipeline, at
    most VERIFY_READ_BYTES at a time, so that each chunk's Fletcher-32 checksum is checked (HDF5
    checks it only when it reads the chunk); a static dataset's content is compared with the
    sha256 the writer stored beside it (``checksum.SHA256_ATTR``; logs written before it have
    none). A changed byte raises ``damaged log: <path>: /<dataset> ...: ... checksum mismatch``
    instead of reading as a wrong number."""
    names: list[str] = []
    try:
        f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    except _H5_ERRORS as exc:
        raise _damaged(path, "/", exc) from exc
    for name in names:
        ds = None
        try:
            ds = f[name]
            stored = ds.attrs.get(SHA256_ATTR)
            if stored is not None:
                stored = _py(stored)
                found = content_sha256(ds)
                if found != stored:
                    raise LogFormatError(
                        f"damaged log: {path}: /{name}: sha256 checksum mismatch (stored"
                        f" {stored[:12]}..., content {found[:12]}...; the stored bytes changed"
                        " after they were written; copy the log again from its source)"
                    )
            elif ds.chunks is None or not ds.shape or ds.dtype.kind == "O":
                ds[()]
            else:
                row_bytes = max(1, ds.dtype.itemsize * int(np.prod(ds.shape[1:], dtype=np.int64)))
                B = ds.chunks[0]
                step = max(B, VERIFY_READ_BYTES // row_bytes // B * B)
                buf = np.empty((min(step, ds.shape[0]), *ds.shape[1:]), dtype=ds.dtype)
                for a in range(0, ds.shape[0], step):
                    b = min(a + step, ds.shape[0])
                    ds.read_direct(buf, np.s_[a:b], np.s_[: b - a])
        except _H5_ERRORS as exc:
            raise _damaged(path, f"/{name}", exc, ds) from exc


def _open(path: Path) -> tuple[h5py.File, str | None]:
    """Open read-only. A log left open for writing is read in SWMR-read mode while its writer
    lives, and repaired first when it is gone (when its folder can be written; else read as is).
    Returns the file and, when the repair failed, why (the log is then read as it is, in
    SWMR-read mode: the repair never changed it, see :func:`repair_log`)."""
    open_for_write = _check_file(path)
    clear_leftover_repair(path)
    repair_error: str | None = None
    if open_for_write and not writer_alive(path) and _writable(path):
        try:
            repair_log(path)
        except OutputBusyError:
            pass  # a writer started meanwhile: read it live
        except LogFormatError as exc:
            repair_error = str(exc)
        else:
            open_for_write = False
    try:
        return h5py.File(path, "r", swmr=open_for_write), repair_error
    except _H5_ERRORS as exc:
        extra = f" (and {repair_error})" if repair_error else ""
        raise LogFormatError(f"{path}: cannot open the log: {shorten(exc)}{extra}") from exc


def _writable(path: Path) -> bool:
    """A repair writes a copy beside the log and renames it over the log."""
    return os.access(path.parent, os.W_OK | os.X_OK) and os.access(path, os.R_OK)


def repair_log(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Make a log left by a killed writer plain-h5py-readable, keeping every committed row;
    a log that cannot be repaired is left byte for byte as it was.

    Works on a copy beside the log (``<name>.repairing``), from what is on disk: clears HDF5's
    "open for (SWMR) writing" flags and raises the superblock's stored end of allocation to
    the file size (``h5clear -s --increment=0``: a writer killed between its raw-data and its
    superblock writes leaves objects past the recorded end, which HDF5 then refuses as "addr
    overflow"), cuts every series to the rows committed by ``/status`` ``t_end`` (the rows a
    reader would show), keeps the ``/status`` status ``interrupted`` and its reason and notes the
    repair in the ``/status`` attribute ``repaired``. The copy is then verified by a plain
    ``h5py.File(copy, "r")`` read of every dataset (checksums included) and only then renamed
    over the log. Refuses while a writer holds the log's claim (OutputBusyError). Returns
    ``{"repaired": bool, "rows": int, "status": str}``; ``repaired`` is False for a log that
    was closed cleanly (nothing to do). A log that cannot be repaired raises LogFormatError
    "cannot be repaired (...); the log is unchanged".
    """
    path = Path(path)
    open_for_write = _check_file(path)
    clear_leftover_repair(path)
    if not open_for_write:
        with RunLog(path) as log:
            return {"repaired": False, "rows": len(log), "status": log.status}
    with OutputClaim(path):  # OutputBusyError while a writer lives
        size = path.stat().st_size
        free = _free_bytes(path.parent)
        if free < size + REPAIR_SPACE:
            raise LogFormatError(
                f"{path}: not enough free space to repair the log ({free} bytes free, a repaired"
                f" copy needs {size + REPAIR_SPACE}); the log is unchanged and read as it is"
            )
        work = repairing_path(path)
        try:
            rows = _repair_copy(path, work)
            _fsync_folder(path.parent)
            os.replace(work, path)
            _fsync_folder(path.parent)
        except (LogFormatError, SuperblockError, *_H5_ERRORS) as exc:
            why = str(exc).removeprefix(f"{work}: ")
            raise LogFormatError(
                f"{path}: cannot be repaired ({shorten(why)}); the log is unchanged"
            ) from exc
        finally:
            work.unlink(missing_ok=True)
    with RunLog(path) as log:
        return {"repaired": True, "rows": rows, "status": log.status}


REPAIRING_SUFFIX = ".repairing"


def repairing_path(path: Path) -> Path:
    """The work copy of a repair of ``path``: ``run.h5.repairing``."""
    return path.with_name(path.name + REPAIRING_SUFFIX)


def clear_leftover_repair(path: Path) -> str | None:
    """Remove ``run.h5.repairing`` left by a repair killed midway (``kill -9``, a power cut) and
    say so in one line on stderr; returns that line, or None when there was nothing to do.

    Such a copy is never the newest valid state of the log: a repair changes only its copy of
    the log and renames it over the log atomically, so while the log is there it is the state
    the copy was made from (the repair is redone from it when needed), and the copy a
    half-written or unverified derivative of it. The log itself is never touched here. When the
    log is missing the copy is the only one left and is kept (:func:`_check_file` says so).
    Under the log's claim, so that a repair at work right now keeps its copy; a folder that
    cannot be written keeps it too (said in the line)."""
    work = repairing_path(path)
    if not os.path.lexists(work) or not path.is_file():
        return None
    if not _writable(path):
        line = f"{work}: left by a repair killed midway; not removed (the folder is read-only)"
    else:
        try:
            with OutputClaim(path):
                work.unlink(missing_ok=True)
        except OutputBusyError:
            return None  # a repair (or a writer) holds the log now: the copy may be its own
        except (OSError, OutputLocationError) as exc:
            why = exc.strerror if isinstance(exc, OSError) else str(exc)
            line = f"{work}: left by a repair killed midway; cannot remove it: {why}"
        else:
            line = (
                f"{work}: removed, a copy left by a repair killed midway (the log beside it"
                " was never changed by that repair)"
            )
    print(line, file=sys.stderr, flush=True)
    return line


def _repair_copy(path: Path, work: Path) -> int:
    """The repair of ``path`` written to ``work`` and verified; returns the rows kept."""
    shutil.copyfile(path, work)
    shutil.copymode(path, work)
    size = work.stat().st_size
    sb = read_superblock(work)
    rewrite_superblock(
        work,
        flags=0 if sb.flags_at is not None else None,
        eof_address=max(sb.eof_address, size),
    )
    try:
        f = h5py.File(work, "r+")
    except _H5_ERRORS as exc:
        raise LogFormatError(f"{work}: {shorten(exc)}") from exc
    try:
        sealed = ATTRS_SHA256_ATTR in f.require_group(schema.STATUS_GROUP).attrs
        if sealed:  # killed in close() after the seal: the attributes are checked first
            verify_attrs(f, work)
        rows = _cut_to_committed(f)
        if sealed:  # the repair changed /status: sealed again, over what was checked
            seal_attrs(f)
        f.flush()  # a write failure raises here (in close() it may crash HDF5)
    except _H5_ERRORS as exc:
        from balancectl.log.space import abandon

        abandon(f)
        raise LogFormatError(f"{work}: {shorten(exc)}") from exc
    f.close()
    _verify_plain(work, rows)
    with open(work, "rb") as fh:
        os.fsync(fh.fileno())
    return rows


def _verify_plain(work: Path, rows: int) -> None:
    """A plain ``h5py.File(work, "r")`` opens the repaired copy, it is a balancectl log with a
    /status, every series holds ``rows`` rows and every dataset reads back (checksums)."""
    try:
        with h5py.File(work, "r") as f:
            if _py(f.attrs.get(schema.ATTR_FORMAT)) != schema.FORMAT:
                raise LogFormatError(f"{work}: not a balancectl log after the repair")
            if schema.STATUS_GROUP not in f:
                raise LogFormatError(f"{work}: no /status group after the repair")
            for key in (*_signal_names(f), schema.TIME):
                if key in f and f[key].shape[0] != rows:
                    raise LogFormatError(f"{work}: /{key} has {f[key].shape[0]} rows, not {rows}")
            verify_attrs(f, work)
            verify_datasets(f, work)
    except _H5_ERRORS as exc:
        raise LogFormatError(f"{work}: a plain h5py read fails: {shorten(exc)}") from exc


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _cut_to_committed(f: h5py.File) -> int:
    g = f.require_group(schema.STATUS_GROUP)
    try:
        t_end = float(g.attrs[schema.STATUS_ATTR_T_END])
    except _H5_ERRORS:
        t_end = math.nan
    signals = _signal_names(f)
    n = _committed_rows(f, signals, t_end)
    for key in (*signals, schema.TIME):
        if key in f and f[key].shape[0] != n:
            f[key].resize(n, axis=0)
    try:
        status = str(_py(g.attrs[schema.STATUS_ATTR_STATUS]))
        _py(g.attrs[schema.STATUS_ATTR_REASON])
    except _H5_ERRORS:  # killed while close() wrote them
        status = ""
    if status not in schema.STATUSES:
        g.attrs[schema.STATUS_ATTR_STATUS] = schema.RunStatus.INTERRUPTED.value
        g.attrs[schema.STATUS_ATTR_REASON] = schema.REASON_NO_FINAL_STATUS
    if n:
        g.attrs[schema.STATUS_ATTR_T_END] = np.float64(f[schema.TIME][n - 1])
    g.attrs["repaired"] = (
        "HDF5's open-for-writing flags of a killed writer cleared, the end of allocation raised"
        f" to the file size and the series cut to their {n} committed rows by balancectl"
    )
    return n


def _py(value: Any) -> Any:
    """An attribute value as plain Python: str, int, float, bool (arrays stay arrays)."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def dataset_digest(
    path: str | os.PathLike[str], exclude: Iterable[str] = schema.WALL_CLOCK_SIGNALS
) -> dict[str, str]:
    """sha256 of the stored bytes (with dtype and shape) of every dataset but ``exclude``.

    Two runs of the same scenario and seed must give the same digests; wall-clock signals
    (``control/solve_time``) are excluded by default, and ``/provenance`` always (it describes
    the machine and the code, not the run: another host gives another one).
    """
    skip = {e.strip("/") for e in exclude}
    with RunLog(path) as log:
        names: list[str] = []
        log._file.visititems(
            lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None
        )
        return {
            name: content_sha256(log._file[name])
            for name in sorted(names)
            if name not in skip and name.split("/", 1)[0] != schema.PROVENANCE_GROUP
        }
